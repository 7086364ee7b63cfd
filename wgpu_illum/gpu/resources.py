"""GPU resources that outlive a frame: buffers, map textures and bind groups.

:class:`GpuResources` holds a renderer's caches and the rule by which each entry is reused:

- the frame uniform buffer and the light buffer (one each, rewritten every frame; the light
  buffer grows to the next power of two of records, never shrinks, and a new one drops every
  bind group);
- mesh buffers by what defines the mesh (``ObjectPlan.mesh_key``), with the surface derivatives
  added once a bump map asks for them;
- per object index a uniform buffer and, for Gouraud/flat, the compute pass's colour buffer
  (grown when the mesh grows, which drops that object's bind groups);
- map textures (base colour, environment cube, bump, light map) by their plan keys;
- bind groups by pipeline, group and every resource they reference.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core import layout
from wgpu_illum.core.geometry import surface_derivatives
from wgpu_illum.gpu import bindings
from wgpu_illum.gpu.context import Context
from wgpu_illum.gpu.pipelines import UNIFORM_LIGHTS_MAX, gpu_lights
from wgpu_illum.gpu.textures import GpuCube, GpuTexture
from wgpu_illum.plan.frame import FramePlan, ObjectPlan
from wgpu_illum.plan.maps import EnvPlan


class GpuResources:
    """A renderer's buffers, map textures and bind groups (see the module docstring)."""

    def __init__(self, ctx: Context):
        self.ctx = ctx
        self.mesh_buffers: dict = {}
        self.object_slots: dict = {}
        self.frame_buf = None
        self.light_buf = None
        self.light_cap = 0
        self.bind_groups: dict = {}
        self.textures: dict = {}

    # -- buffers -------------------------------------------------------------------------------------
    def upload_frame(self, plan: FramePlan):
        """Write the frame uniforms and the lights (gpu_lights) into their buffers."""
        wgpu = self.ctx.wgpu
        if self.frame_buf is None:
            self.frame_buf = self.ctx.buffer(size=layout.dtype("Frame").itemsize,
                                             usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self.ctx.queue.write_buffer(self.frame_buf, 0, plan.frame.tobytes())
        records = gpu_lights(plan)
        n = max(len(records), UNIFORM_LIGHTS_MAX)          # the uniform array is bound whole
        if n > self.light_cap:
            cap = 1 << (n - 1).bit_length()
            if self.light_buf is not None:
                self.light_buf.destroy()
                self.bind_groups.clear()
            self.light_buf = self.ctx.buffer(size=cap * layout.dtype("Light").itemsize,
                                             usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.UNIFORM
                                             | wgpu.BufferUsage.COPY_DST)
            self.light_cap = cap
        if len(records):
            self.ctx.queue.write_buffer(self.light_buf, 0, records.tobytes())

    def mesh(self, obj: ObjectPlan) -> dict:
        """The mesh arrays of ``obj`` as storage buffers (indices also an index buffer)."""
        key = obj.mesh_key
        if key not in self.mesh_buffers:
            S = self.ctx.wgpu.BufferUsage
            m = obj.mesh
            self.mesh_buffers[key] = {
                # storage for the compute passes, vertex buffers for the render passes (VERTEX_BUFFERS)
                "positions": self.ctx.buffer(np.ascontiguousarray(m.positions, np.float32), S.STORAGE | S.VERTEX),
                "normals": self.ctx.buffer(np.ascontiguousarray(m.normals, np.float32), S.STORAGE | S.VERTEX),
                "indices": self.ctx.buffer(np.ascontiguousarray(m.faces, np.uint32), S.STORAGE | S.INDEX),
                "n_indices": int(m.faces.size),
                "uvs": None if m.uvs is None else self.ctx.buffer(np.ascontiguousarray(m.uvs, np.float32), S.STORAGE),
                "derivs": None,
                "uvs2": None if m.uvs2 is None else self.ctx.buffer(np.ascontiguousarray(m.uvs2, np.float32), S.STORAGE),
            }
        if obj.bump is not None and self.mesh_buffers[key]["derivs"] is None:
            pu, pv = surface_derivatives(obj.mesh)
            d = np.concatenate([pu, pv], 1).astype(np.float32)
            self.mesh_buffers[key]["derivs"] = self.ctx.buffer(np.ascontiguousarray(d), self.ctx.wgpu.BufferUsage.STORAGE)
        return self.mesh_buffers[key]

    def object_slot(self, obj: ObjectPlan) -> dict:
        """Per object index: its uniform buffer (written with obj.record) and, for Gouraud/flat,
        its colour buffer."""
        S = self.ctx.wgpu.BufferUsage
        slot = self.object_slots.get(obj.index)
        if slot is None:
            slot = {"uniform": self.ctx.buffer(size=layout.dtype("Object").itemsize, usage=S.UNIFORM | S.COPY_DST),
                    "colors": None, "colors_n": 0}
            self.object_slots[obj.index] = slot
        n = obj.mesh.faces.shape[0] if obj.shading == "flat" else obj.mesh.positions.shape[0]
        if obj.texture is not None:
            n *= 3                       # SPLIT_TERMS: ambient, diffuse, specular apart
        if obj.shading in ("flat", "gouraud") and slot["colors_n"] < n:
            if slot["colors"] is not None:
                slot["colors"].destroy()
                # drop this object's bind groups (they reference the old buffer)
                self.bind_groups = {k: v for k, v in self.bind_groups.items()
                                    if not (k[1][0] == "object" and k[1][1] == obj.index)}
            slot["colors"] = self.ctx.buffer(size=16 * n, usage=S.STORAGE | S.COPY_SRC)
            slot["colors_n"] = n
        record = obj.record.copy()       # the maps' texel format words are the uploaded textures'
        if obj.texture is not None:
            record["tex_format"] = self.texture(obj).fmt
        if obj.bump is not None:
            record["bump_format"] = self.bump(obj).fmt
        if obj.lightmap is not None:
            record["lightmap_format"] = self.lightmap(obj).fmt
        if obj.emission_map is not None:
            record["emission_format"] = self.emission_map(obj).fmt
        self.ctx.queue.write_buffer(slot["uniform"], 0, record.tobytes())
        return slot

    def objects(self, plan: FramePlan) -> list:
        """(object, slot, mesh buffers) of every object of the frame, in plan order."""
        return [(obj, self.object_slot(obj), self.mesh(obj)) for obj in plan.objects]

    # -- map textures --------------------------------------------------------------------------------
    def texture(self, obj: ObjectPlan):
        key = obj.texture.key
        if key not in self.textures:
            self.textures[key] = GpuTexture(self.ctx, obj.texture.image, mipmaps=True, label=str(key[1]))
        return self.textures[key]

    def cube(self, obj: ObjectPlan | None = None, env: EnvPlan | None = None):
        """The environment cube map of ``obj`` (or of ``env``, the frame's background)."""
        e = env if env is not None else obj.env
        key = e.key
        if key not in self.textures:
            self.textures[key] = GpuCube(self.ctx, faces=e.faces, equirect=e.equirect, size=e.size)
        return self.textures[key]

    def _level0_map(self, kind: str, m, label: str):
        """The level-0-only texture of a bump, light or emission map (cached by kind and key)."""
        key = (kind,) + tuple(m.key)
        if key not in self.textures:
            self.textures[key] = GpuTexture(self.ctx, m.image, mipmaps=False, label=label)
        return self.textures[key]

    def bump(self, obj: ObjectPlan):
        return self._level0_map("bump", obj.bump, "bump map")

    def lightmap(self, obj: ObjectPlan):
        return self._level0_map("lightmap", obj.lightmap, "light map")

    def emission_map(self, obj: ObjectPlan):
        return self._level0_map("emission", obj.emission_map, "emission map")

    # -- bind groups ---------------------------------------------------------------------------------
    def bind(self, pipeline, group: int, key, entries_fn):
        """The cached bind group ``group`` of ``pipeline`` for ``key`` (made from entries_fn())."""
        k = (id(pipeline), key, group)
        if k not in self.bind_groups:
            self.bind_groups[k] = self.ctx.device.create_bind_group(
                layout=pipeline.get_bind_group_layout(group), entries=entries_fn())
        return self.bind_groups[k]

    def frame_group(self, pipeline, feats, only=None):
        """Group 0 of a mesh pass: the frame uniforms and the lights (``only``: the names its
        entry point uses, as bindings.entries)."""
        def entries():
            lights = {"buffer": self.light_buf}
            if "LIGHTS_UNIFORM" in feats:     # the first records only: the buffer may be far larger
                lights.update(offset=0, size=UNIFORM_LIGHTS_MAX * layout.dtype("Light").itemsize)
            # every pass of render_mesh.wgsl and cs_shade_mesh.wgsl shares group 0 ("frame")
            return bindings.entries("render_mesh.wgsl", 0, feats, {"frame": self.frame_buf, "lights": lights}, only)
        return self.bind(pipeline, 0, ("frame", id(self.light_buf)), entries)

    def object_group(self, pipeline, feats, obj: ObjectPlan, slot, mesh, entry: str):
        """Group 1 of a mesh pass: the object's uniforms, mesh arrays, colours and maps."""
        tex = self.texture(obj) if "HAS_TEXTURE" in feats else None
        bump = self.bump(obj) if "HAS_BUMP" in feats else None
        lmap = self.lightmap(obj) if "HAS_LIGHTMAP" in feats else None
        emap = self.emission_map(obj) if "HAS_EMISSION_MAP" in feats else None
        cube = self.cube(obj) if "HAS_ENV" in feats else None

        def view(t):
            return None if t is None else t.view

        def entries():
            return bindings.entries(entry, 1, feats, {
                "object": slot["uniform"], "positions": mesh["positions"], "normals": mesh["normals"],
                "indices": mesh["indices"], "colors": slot["colors"], "uvs": mesh["uvs"],
                "base_texture": view(tex), "base_mips": None if tex is None else tex.mips_view,
                "map_lut": None if tex is None else tex.lut_buffer, "env_map": view(cube), "derivs": mesh["derivs"],
                "bump_texture": view(bump), "uvs2": mesh["uvs2"], "lightmap_texture": view(lmap),
                "emission_texture": view(emap)})
        return self.bind(pipeline, 1, ("object", obj.index, obj.mesh_key, id(slot["colors"]), id(tex), id(cube),
                                       id(bump), id(lmap), id(emap)), entries)

    def background_group(self, pipeline, env: EnvPlan):
        """Group 0 of the background pass: the frame uniforms and the environment cube."""
        cube = self.cube(env=env)
        return self.bind(pipeline, 0, ("background", id(cube)), lambda: bindings.entries(
            "render_background.wgsl", 0, (), {"frame": self.frame_buf, "env_map": cube.view}))
