"""The renderer: a Scene in, a linear float32 RGBA NumPy image out.

One :class:`Renderer` holds a GPU context and caches everything that survives a frame: shader
modules and pipelines (by the feature set that defines their WGSL text), mesh buffers (by what
defines the mesh), per-object uniform and colour buffers, render targets (by size, samples and
format) and bind groups.  Moving a light or the camera re-uploads a few hundred bytes and reuses
everything else.

Passes of one frame::

    compute  cs_shade_vertices   per Gouraud object: I at each vertex -> colour buffer
    compute  cs_shade_faces      per flat object: I at each face centroid -> colour buffer
    render   vs_/fs_phong | vs_/fs_gouraud | vs_/fs_flat, depth-tested, into rgba32float
             (rgba16float with MSAA: rgba32float is not multisample-resolvable on lavapipe)
    render   vs_/fs_visibility (on request) into rgba32uint: object, face, barycentrics
    copy     textures -> buffers (rows padded to 256 bytes) -> NumPy
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from wgpu_illum.core import layout
from wgpu_illum.core.constants import DISPATCH_GROUPS_MAX, FIXED_LIGHT_COUNT_MAX, WORKGROUP_SIZE, workgroups
from wgpu_illum.gpu import bindings
from wgpu_illum.gpu.unrolled import light_kind_override
from wgpu_illum.gpu.varyings import FLAT_LIGHTS_MAX, FLAT_MATERIAL_LOCATIONS, light_locations
from wgpu_illum.core.errors import InputError
from wgpu_illum.gpu.context import Context
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.frame import FramePlan, ObjectPlan, make_plan, pixels_per_triangle
from wgpu_illum.plan.maps import EnvPlan
from wgpu_illum.scene.model import Scene

COLOR_FORMAT = "rgba32float"
MSAA_COLOR_FORMAT = "rgba16float"
DEPTH_FORMAT = "depth32float"
VIS_FORMAT = "rgba32uint"
COLOR_FORMATS = ("rgba32float", "rgba16float", "rgba8unorm")
# render_frame(dtype=...): the element type of RenderResult.color, and the target format each
# non-default one needs (the target's own values, read back without conversion)
COLOR_DTYPES = {"float32": None, "float16": "rgba16float", "uint8": "rgba8unorm"}


@dataclass
class RenderResult:
    color: np.ndarray                    # (H, W, 4) linear RGBA, row 0 = top: float32, or as render_frame(dtype=)
    depth: np.ndarray | None = None      # (H, W) float32 z-buffer value in [0, 1] (1 = background)
    visibility: np.ndarray | None = None # (H, W, 4) uint32: object id + 1 (0 = background), face, b1, b2 bits
    plan: FramePlan | None = None
    timings: dict = field(default_factory=dict)
    # on request: per object, the compute pass's intensities - (n_vertices, 4) for Gouraud,
    # (n_faces, 4) for flat, None for Phong (evaluated per fragment)
    vertex_colors: list | None = None

    def barycentrics(self) -> np.ndarray:
        """(H, W, 3) float32 barycentrics (b0, b1, b2) of the visibility buffer."""
        b12 = self.visibility[..., 2:4].copy().view(np.float32)
        return np.concatenate([1.0 - b12.sum(-1, keepdims=True), b12], axis=-1)


# Phong pipelines of scenes with up to FIXED_LIGHT_COUNT_MAX (core/constants.py) lights (and no
# light culling) are compiled for their exact light count (wgsl/light_loop.wgsl: LIGHT_COUNT_FIXED);
# more lights use the loop over frame.num_lights, so that a scene adding lights one by one does not
# compile a pipeline each time.
# Specialised passes of scenes with up to UNIFORM_LIGHTS_MAX lights read them from a uniform
# array<Light, UNIFORM_LIGHTS_MAX> (wgsl/bindings_frame.wgsl: LIGHTS_UNIFORM; the WGSL const is
# generated from the same layout.uniform_lights_max), as many records as WebGPU's guaranteed
# 64 KiB uniform binding holds; more lights, and the all-features pipeline, read the storage
# array.  False only to measure the difference.
LIGHTS_UNIFORM = True
UNIFORM_LIGHTS_MAX = layout.uniform_lights_max()
# A specialised Phong render pass can read its lights (at most FLAT_LIGHTS_MAX), material and the
# frame's ambient in the vertex stage and hand them to the fragment stage as flat varyings
# (wgsl/render_mesh.wgsl: FLAT_LIGHTS, FLAT_MATERIAL), at the locations of wgpu_illum/gpu/varyings.py.
# On lavapipe a fragment shader loads each uniform lane by lane; see Renderer(flat_varyings=...).
# ... for an object whose triangles cover at least this many pixels each (plan.pixels_per_triangle):
# flat varyings cost the rasteriser's per-triangle set-up, uniform loads cost per fragment
FLAT_MIN_PIXELS_PER_TRIANGLE = 4.0
# the element type of each colour format's four channels (its bytes per pixel: 4 x the itemsize)
CHANNEL_DTYPE = {"rgba32float": np.dtype(np.float32), "rgba16float": np.dtype(np.float16),
                 "rgba8unorm": np.dtype(np.uint8)}


def _bpp(fmt: str) -> int:
    return 4 * CHANNEL_DTYPE[fmt].itemsize


def _shading_features(shading: str, specular_model: str, plan: FramePlan, specialise: bool = True) -> set:
    """The WGSL features of one pass.  ``specialise=False`` gives the all-features variant (every
    light kind, the specular model chosen per material at run time), for measuring what
    specialisation gains."""
    f = {f"SHADING_{shading.upper()}"}
    if not specialise:
        f |= {"HAS_LIGHTS", "HAS_SPOT", "HAS_DIRECTIONAL"}
        return f | ({"LIGHT_LIST"} if plan.light_indices is not None else set())
    kinds = plan.light_kinds
    if len(plan.lights):
        f.add("HAS_LIGHTS")
    if layout.LIGHT_SPOT in kinds:
        f.add("HAS_SPOT")
    if layout.LIGHT_DIRECTIONAL in kinds:
        f.add("HAS_DIRECTIONAL")
    f.add("SPECULAR_PHONG" if specular_model == "phong" else "SPECULAR_BLINN")
    if plan.light_indices is not None and len(plan.lights):
        f.add("LIGHT_LIST")
    return f


def _gpu_lights(plan: FramePlan) -> np.ndarray:
    """The Light records the light buffer holds: the frame's lights, or with light culling
    (LIGHT_LIST) every object's surviving lights, copied out in object order
    (plan.lights[plan.light_indices]; Object.light_offset/light_count index into it), so that the
    shader reads lights[offset + k] without going through an index buffer."""
    if plan.light_indices is None:
        return plan.lights
    return plan.lights[plan.light_indices]


def _gpu_light_count(plan: FramePlan) -> int:
    """len(_gpu_lights(plan)), without copying the records (asked once per pass)."""
    return len(plan.lights) if plan.light_indices is None else len(plan.light_indices)


def _fixed_kinds(plan: FramePlan, n_fixed: int) -> tuple:
    """The kinds of the first ``n_fixed`` lights (the LIGHT_KIND_i overrides, gpu/unrolled.py), from the
    very records the frame uploads; () for a pass that keeps the run-time loop."""
    return tuple(int(k) for k in plan.lights["kind"][:n_fixed]) if n_fixed else ()


def _light_constants(plan: FramePlan, n_fixed: int) -> dict:
    """Pipeline-overridable constants of a pass specialised to the frame's lights."""
    c = {"LIGHT_COUNT": n_fixed}
    for i, k in enumerate(_fixed_kinds(plan, n_fixed)):
        c[light_kind_override(i)] = k
    return c


def _texture_features(obj: ObjectPlan) -> set:
    """The WGSL features of an object's base-colour texture (none without one)."""
    t = obj.texture
    if t is None:
        return set()
    f = {"HAS_TEXTURE", "NEEDS_NORMALS", "UV_MESH" if t.uv == "mesh" else "UV_INTERMEDIATE",
         {"nearest": "TEX_NEAREST", "linear": "TEX_BILINEAR", "trilinear": "TEX_TRILINEAR"}[t.filter]}
    if t.modulate == "kd+ka":
        f.add("TEX_MODULATE_KA")
    return f


class Renderer:
    """Renders many frames on one device.

    >>> r = Renderer()
    >>> img = r.render(scene)                  # (H, W, 4) float32 linear RGBA
    >>> res = r.render_frame(scene, depth=True, visibility=True)

    specialise: compile pipelines for what the scene uses (False: the all-features variant, to
    measure the difference).  light_cull: the default ``render_frame(light_cull=)``.
    cull_backfaces: drop back faces where that is exact.  flat_varyings: hand the lights and the
    material of Phong passes from the vertex to the fragment stage as flat varyings (None: on a
    CPU adapter); the image is the same either way.
    """

    def __init__(self, context: Context | None = None, meshes: AssetCache | None = None, specialise: bool = True,
                 light_cull: float | None = None, cull_backfaces: bool = True, flat_varyings: bool | None = None):
        self.ctx = context or Context.default()
        self.specialise = specialise
        # specialised Phong passes: read the lights (at most FLAT_LIGHTS_MAX) and the material in
        # the vertex stage and pass them on as flat varyings (the same image, bit for bit).
        # None: where the adapter is a CPU (lavapipe, whose fragment shaders load every uniform
        # lane by lane); a GPU keeps its uniform loads, which it makes once per wave.
        if flat_varyings is None:
            flat_varyings = str(self.ctx.adapter.info.get("adapter_type", "")).upper() == "CPU"
        self.flat_varyings = bool(flat_varyings)
        self.light_cull = light_cull
        # draw only the front faces of closed, outward meshes that the near plane does not cut
        # (plan.backface_cullable: exact); False draws every face of every object
        self.cull_backfaces = cull_backfaces
        self.meshes = meshes if meshes is not None else AssetCache()
        self._mesh_buffers: dict = {}
        self._object_slots: dict = {}
        self._targets: dict = {}
        self._frame_buf = None
        self._light_buf = None
        self._light_cap = 0
        self._bind_groups: dict = {}
        self._textures: dict = {}
        self._displaced: dict = {}
        self.frames = 0

    # -- public API --------------------------------------------------------------------------------
    def render(self, scene: Scene, **kw) -> np.ndarray:
        """Render ``scene``; returns (H, W, 4) float32 linear RGBA.  Options as render_frame."""
        return self.render_frame(scene, **kw).color

    def render_frame(self, scene: Scene, *, size: tuple[int, int] | None = None, samples: int | None = None,
                     shading: str | None = None, depth: bool = False, visibility: bool = False,
                     color_format: str | None = None, gpu_timing: bool = False,
                     light_cull: float | None = None, vertex_colors: bool = False,
                     dtype: str = "float32") -> RenderResult:
        """Render ``scene`` (after ``size=(w, h)``, ``samples`` and ``shading`` overrides).

        color_format: the render target, "rgba32float" (default; with MSAA "rgba16float", since
        rgba32float is not resolvable), "rgba16float" or "rgba8unorm" (linear, quantised to 1/255);
        the result is float32 either way, unless ``dtype`` asks for the target's own values:
        "uint8" with rgba8unorm (byte k is k/255; what PNG writers and video encoders take, and
        4x fewer bytes to touch than float32), "float16" with rgba16float.  gpu_timing: per-pass GPU milliseconds in
        ``timings["gpu_ms"]`` from timestamp queries, where the adapter has them.
        light_cull: drop, per object, the lights whose contribution anywhere on it is provably below
        this (absolute, linear) value, and spotlights whose cone misses it; the error this adds is
        at most ``plan.objects[i].cull_error`` (see plan.cull_lights).  None (default): exact."""
        t0 = time.perf_counter()
        if color_format is not None and color_format not in COLOR_FORMATS:
            raise InputError("<api>", "color_format", f"must be one of {', '.join(COLOR_FORMATS)} (got {color_format!r})")
        dtype = np.dtype(dtype).name if not isinstance(dtype, str) else dtype
        if dtype not in COLOR_DTYPES:
            raise InputError("<api>", "dtype", f"must be one of {', '.join(COLOR_DTYPES)} (got {dtype!r})")
        if COLOR_DTYPES[dtype] is not None and color_format != COLOR_DTYPES[dtype]:
            raise InputError("<api>", "dtype", f"{dtype} needs color_format={COLOR_DTYPES[dtype]!r} "
                                               f"(got {color_format!r}); float32 works with every format")
        if size is not None or samples is not None or shading is not None:
            w, h = size if size is not None else (None, None)
            scene = scene.with_overrides(width=w, height=h, shading=shading, samples=samples)
        plan = make_plan(scene, self.meshes, self.ctx.limits.get("max-texture-dimension-2d", 8192),
                         light_cull if light_cull is not None else self.light_cull, self.cull_backfaces)
        for obj in plan.objects:
            if obj.displace is not None:
                self._apply_displacement(obj)
        t1 = time.perf_counter()
        # refuse, before allocating, a frame whose targets the device cannot hold
        px = plan.width * plan.height
        need = px * (16 if plan.samples == 1 else 8 * plan.samples + 8)
        limit = int(self.ctx.limits.get("max-buffer-size", 1 << 30))
        if need > limit:
            raise InputError(scene.source or "<scene>", "output",
                             f"a {plan.width}x{plan.height} frame with {plan.samples} sample(s) needs {need >> 20} MiB of "
                             f"render target; this device allows {limit >> 20} MiB (lower the size)")
        res = self.ctx.checked(f"drawing a {plan.width}x{plan.height} frame", lambda: self._draw(
            plan, depth, visibility, color_format, gpu_timing and "timestamp-query" in self.ctx.features, vertex_colors,
            dtype))
        res.plan = plan
        res.timings.update(prepare_s=t1 - t0, gpu_and_readback_s=time.perf_counter() - t1)
        self.frames += 1
        return res

    def stats(self) -> dict:
        """Cached GPU object counts (for leak checks)."""
        return dict(self.ctx.counters, mesh_buffers=len(self._mesh_buffers), targets=len(self._targets),
                    bind_groups=len(self._bind_groups), meshes=len(self.meshes), frames=self.frames)

    # -- resources -----------------------------------------------------------------------------------
    def _frame_buffers(self, plan: FramePlan):
        wgpu = self.ctx.wgpu
        if self._frame_buf is None:
            self._frame_buf = self.ctx.buffer(size=layout.dtype("Frame").itemsize,
                                              usage=wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self.ctx.queue.write_buffer(self._frame_buf, 0, plan.frame.tobytes())
        records = _gpu_lights(plan)
        n = max(len(records), UNIFORM_LIGHTS_MAX)          # the uniform array is bound whole
        if n > self._light_cap:
            cap = 1 << (n - 1).bit_length()
            if self._light_buf is not None:
                self._light_buf.destroy()
                self._bind_groups.clear()
            self._light_buf = self.ctx.buffer(size=cap * layout.dtype("Light").itemsize,
                                              usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.UNIFORM
                                              | wgpu.BufferUsage.COPY_DST)
            self._light_cap = cap
        if len(records):
            self.ctx.queue.write_buffer(self._light_buf, 0, records.tobytes())

    def _mesh_gpu(self, obj: ObjectPlan):
        key = obj.mesh_key
        if key not in self._mesh_buffers:
            wgpu = self.ctx.wgpu
            S = wgpu.BufferUsage
            m = obj.mesh
            self._mesh_buffers[key] = {
                "positions": self.ctx.buffer(np.ascontiguousarray(m.positions, np.float32), S.STORAGE),
                "normals": self.ctx.buffer(np.ascontiguousarray(m.normals, np.float32), S.STORAGE),
                "indices": self.ctx.buffer(np.ascontiguousarray(m.faces, np.uint32), S.STORAGE | S.INDEX),
                "n_indices": int(m.faces.size),
                "uvs": None if m.uvs is None else self.ctx.buffer(np.ascontiguousarray(m.uvs, np.float32), S.STORAGE),
                "derivs": None,
                "uvs2": None if m.uvs2 is None else self.ctx.buffer(np.ascontiguousarray(m.uvs2, np.float32), S.STORAGE),
            }
        if obj.bump is not None and self._mesh_buffers[key]["derivs"] is None:
            from wgpu_illum.core.geometry import surface_derivatives
            pu, pv = surface_derivatives(obj.mesh)
            d = np.concatenate([pu, pv], 1).astype(np.float32)
            self._mesh_buffers[key]["derivs"] = self.ctx.buffer(np.ascontiguousarray(d), self.ctx.wgpu.BufferUsage.STORAGE)
        return self._mesh_buffers[key]

    def _object_slot(self, obj: ObjectPlan):
        """Per object index: its uniform buffer and, for Gouraud/flat, its colour buffer."""
        wgpu = self.ctx.wgpu
        S = wgpu.BufferUsage
        slot = self._object_slots.get(obj.index)
        if slot is None:
            slot = {"uniform": self.ctx.buffer(size=layout.dtype("Object").itemsize, usage=S.UNIFORM | S.COPY_DST),
                    "colors": None, "colors_n": 0}
            self._object_slots[obj.index] = slot
        n = obj.mesh.faces.shape[0] if obj.shading == "flat" else obj.mesh.positions.shape[0]
        if obj.texture is not None:
            n *= 3                       # SPLIT_TERMS: ambient, diffuse, specular apart
        if obj.shading in ("flat", "gouraud") and slot["colors_n"] < n:
            if slot["colors"] is not None:
                slot["colors"].destroy()
                # drop this object's bind groups (they reference the old buffer)
                self._bind_groups = {k: v for k, v in self._bind_groups.items()
                                     if not (k[1][0] == "object" and k[1][1] == obj.index)}
            slot["colors"] = self.ctx.buffer(size=16 * n, usage=S.STORAGE | S.COPY_SRC)
            slot["colors_n"] = n
        self.ctx.queue.write_buffer(slot["uniform"], 0, obj.record.tobytes())
        return slot

    def _target(self, w: int, h: int, samples: int, want_vis: bool, color_format: str | None):
        fmt = color_format or COLOR_FORMAT
        if samples > 1 and fmt == "rgba32float":
            fmt = MSAA_COLOR_FORMAT
        key = (w, h, samples, want_vis, fmt)
        if key in self._targets:
            return self._targets[key]
        wgpu = self.ctx.wgpu
        T = wgpu.TextureUsage
        t = {"format": fmt}
        t["color"] = self.ctx.device.create_texture(size=(w, h, 1), format=fmt, usage=T.RENDER_ATTACHMENT | T.COPY_SRC)
        if samples > 1:
            t["msaa"] = self.ctx.device.create_texture(size=(w, h, 1), format=fmt, sample_count=samples,
                                                       usage=T.RENDER_ATTACHMENT)
            t["msaa_depth"] = self.ctx.device.create_texture(size=(w, h, 1), format=DEPTH_FORMAT,
                                                             sample_count=samples, usage=T.RENDER_ATTACHMENT)
        t["depth"] = self.ctx.device.create_texture(size=(w, h, 1), format=DEPTH_FORMAT,
                                                    usage=T.RENDER_ATTACHMENT | T.COPY_SRC)
        if want_vis:
            t["vis"] = self.ctx.device.create_texture(size=(w, h, 1), format=VIS_FORMAT,
                                                      usage=T.RENDER_ATTACHMENT | T.COPY_SRC)
        self.ctx.counters["textures"] += len([k for k in t if k != "format"])
        # drop targets of other sizes (a renderer re-used at many sizes keeps only the current ones)
        for k in [k for k in self._targets if k[:3] != key[:3] or k[4] != key[4]]:
            for name, tex in self._targets.pop(k).items():
                if name != "format":
                    tex.destroy()
        self._targets[key] = t
        return t

    # -- pipelines ----------------------------------------------------------------------------------
    def _compute_pipeline(self, obj: ObjectPlan, plan: FramePlan):
        feats = _shading_features(obj.shading, obj.specular_model, plan, self.specialise)
        feats.add("NEEDS_NORMALS" if obj.shading == "gouraud" else "NEEDS_INDICES")
        if obj.texture is not None:
            feats.add("SPLIT_TERMS")
        n_fixed = self._fix_light_count(feats, plan)
        feats = frozenset(feats)
        entry = "cs_shade_vertices" if obj.shading == "gouraud" else "cs_shade_faces"
        module, _ = self.ctx.shader("cs_shade_mesh.wgsl", feats)

        def create():
            constants = {"constants": _light_constants(plan, n_fixed)} if n_fixed else {}
            return self.ctx.device.create_compute_pipeline(
                layout="auto", compute={"module": module, "entry_point": entry, **constants})
        return self.ctx.pipeline((entry, feats, n_fixed, _fixed_kinds(plan, n_fixed)), create), feats

    def _fix_light_count(self, feats: set, plan: FramePlan) -> int:
        """Specialise a pass to the frame's lights where that is allowed: LIGHTS_UNIFORM (the
        uniform light array) for at most UNIFORM_LIGHTS_MAX lights; LIGHT_COUNT_FIXED for at most
        FIXED_LIGHT_COUNT_MAX lights and no per-object light lists, returning the count, the value
        of the pipeline's LIGHT_COUNT override; 0 where the pass keeps the run-time loop.  The
        same rule for the Phong render pass and the Gouraud/flat compute passes."""
        if "HAS_LIGHTS" not in feats or not self.specialise:
            return 0
        if LIGHTS_UNIFORM and _gpu_light_count(plan) <= UNIFORM_LIGHTS_MAX:
            feats.add("LIGHTS_UNIFORM")
        if "LIGHT_LIST" not in feats and len(plan.lights) <= FIXED_LIGHT_COUNT_MAX:
            feats.add("LIGHT_COUNT_FIXED")
            return len(plan.lights)
        return 0

    def _flat_varyings(self, feats: set, n_fixed: int, obj: ObjectPlan | None = None,
                       plan: FramePlan | None = None) -> None:
        """Add to a Phong pass's ``feats`` what can travel from its vertex to its fragment stage
        as flat varyings, where the renderer allows it (``flat_varyings``), the pass is
        specialised and ``obj`` (when given) has triangles of at least FLAT_MIN_PIXELS_PER_TRIANGLE
        pixels: FLAT_LIGHTS and FLAT_LIGHT_0 .. FLAT_LIGHT_{n-1} for a pass fixed to
        1..FLAT_LIGHTS_MAX lights; FLAT_MATERIAL unless those lights reach its locations (4 flat
        lights do); every location below the device's max-inter-stage-shader-variables."""
        if not (self.flat_varyings and self.specialise):
            return
        if obj is not None and pixels_per_triangle(obj, plan) < FLAT_MIN_PIXELS_PER_TRIANGLE:
            return
        limit = int(self.ctx.limits.get("max-inter-stage-shader-variables", 16))
        taken = set()
        if 0 < n_fixed <= FLAT_LIGHTS_MAX and light_locations(n_fixed - 1).stop <= limit:
            feats.add("FLAT_LIGHTS")
            feats.update(f"FLAT_LIGHT_{i}" for i in range(n_fixed))
            taken = {loc for i in range(n_fixed) for loc in light_locations(i)}
        if not taken & set(FLAT_MATERIAL_LOCATIONS) and FLAT_MATERIAL_LOCATIONS.stop <= limit:
            feats.add("FLAT_MATERIAL")

    def _render_pipeline(self, mode: str, specular_model: str, plan: FramePlan, fmt: str, samples: int, obj=None,
                         cull: bool = False):
        n_fixed = 0
        if mode == "visibility":
            feats = frozenset({"VISIBILITY", "NEEDS_INDICES"})
        else:
            feats = {f"SHADING_{mode.upper()}"}
            if mode == "phong":
                feats = _shading_features(mode, specular_model, plan, self.specialise) | {"NEEDS_NORMALS"}
                n_fixed = self._fix_light_count(feats, plan)
                self._flat_varyings(feats, n_fixed, obj, plan)
            elif mode == "flat":
                feats.add("NEEDS_INDICES")
            if obj is not None:
                feats |= _texture_features(obj)
                if obj.env is not None and mode == "phong":
                    feats.add("HAS_ENV")
                if obj.lightmap is not None:
                    feats.add("HAS_LIGHTMAP")
                if obj.bump is not None and mode == "phong":
                    feats |= {"HAS_BUMP", "UV_MESH"} | ({"BUMP_NORMAL_MAP"} if obj.bump.kind == "normal" else set())
            feats = frozenset(feats)
        module, _ = self.ctx.shader("render_mesh.wgsl", feats)

        def create():
            return self.ctx.device.create_render_pipeline(
                layout="auto",
                vertex={"module": module, "entry_point": f"vs_{mode}", "buffers": []},
                primitive={"topology": "triangle-list", "cull_mode": "back" if cull else "none", "front_face": "ccw"},
                depth_stencil={"format": DEPTH_FORMAT, "depth_write_enabled": True, "depth_compare": "less"},
                multisample={"count": samples},
                fragment={"module": module, "entry_point": f"fs_{mode}", "targets": [{"format": fmt}],
                          **({"constants": _light_constants(plan, n_fixed)} if n_fixed else {})},
            )
        return self.ctx.pipeline((f"render_{mode}", feats, fmt, samples, cull, n_fixed, _fixed_kinds(plan, n_fixed)),
                                 create), feats

    def _bind(self, pipeline, group: int, key, entries_fn):
        k = (id(pipeline), key, group)
        if k not in self._bind_groups:
            self._bind_groups[k] = self.ctx.device.create_bind_group(
                layout=pipeline.get_bind_group_layout(group), entries=entries_fn())
        return self._bind_groups[k]

    def _frame_group(self, pipeline, feats):
        def entries():
            lights = {"buffer": self._light_buf}
            if "LIGHTS_UNIFORM" in feats:     # the first records only: the buffer may be far larger
                lights.update(offset=0, size=UNIFORM_LIGHTS_MAX * layout.dtype("Light").itemsize)
            # every pass of render_mesh.wgsl and cs_shade_mesh.wgsl shares group 0 ("frame")
            return bindings.entries("render_mesh.wgsl", 0, feats, {"frame": self._frame_buf, "lights": lights})
        return self._bind(pipeline, 0, ("frame", id(self._light_buf)), entries)

    def _texture_gpu(self, obj: ObjectPlan):
        from wgpu_illum.gpu.textures import GpuTexture
        key = obj.texture.key
        if key not in self._textures:
            self._textures[key] = GpuTexture(self.ctx, obj.texture.image, mipmaps=True, label=str(key[1]))
        return self._textures[key]

    def _cube_gpu(self, obj: ObjectPlan | None = None, env: EnvPlan | None = None):
        from wgpu_illum.gpu.textures import GpuCube
        e = env if env is not None else obj.env
        key = e.key
        if key not in self._textures:
            self._textures[key] = GpuCube(self.ctx, faces=e.faces, equirect=e.equirect, size=e.size)
        return self._textures[key]

    def _draw_background(self, rp, plan: FramePlan, fmt: str, samples: int):
        """The environment as the background: a full-screen triangle, no depth write."""
        ctx = self.ctx
        module, _ = ctx.shader("render_background.wgsl", ())
        pipeline = ctx.pipeline(("render_background", fmt, samples), lambda: ctx.device.create_render_pipeline(
            layout="auto", vertex={"module": module, "entry_point": "vs_background", "buffers": []},
            primitive={"topology": "triangle-list", "cull_mode": "none"},
            depth_stencil={"format": DEPTH_FORMAT, "depth_write_enabled": False, "depth_compare": "always"},
            multisample={"count": samples},
            fragment={"module": module, "entry_point": "fs_background", "targets": [{"format": fmt}]}))
        cube = self._cube_gpu(env=plan.background_env)
        bg = self._bind(pipeline, 0, ("background", id(cube)), lambda: bindings.entries(
            "render_background.wgsl", 0, (), {"frame": self._frame_buf, "env_map": cube.view}))
        rp.set_pipeline(pipeline)
        rp.set_bind_group(0, bg)
        rp.draw(3)

    def _apply_displacement(self, obj: ObjectPlan):
        """Replace obj.mesh by its displaced subdivision, made on the GPU (cs_displace) once per
        mesh, map, scale and level, and read back so the references see the GPU's own geometry."""
        from wgpu_illum.core.geometry import surface_derivatives
        from wgpu_illum.mesh.data import MeshData
        from wgpu_illum.core.geometry import subdivision_pattern
        from wgpu_illum.gpu.textures import GpuTexture
        d = obj.displace
        key = obj.mesh_key + ("displaced", d.key, d.scale, d.level)
        if key not in self._displaced:
            ctx = self.ctx
            S = ctx.wgpu.BufferUsage
            m = obj.mesh
            n = 1 << d.level
            pts, tris = subdivision_pattern(n)
            per = len(pts)
            nf = m.faces.shape[0]
            pu, pv = surface_derivatives(m)
            params = np.zeros(4, np.uint32)
            params[0], params[1] = n, nf
            params = params.view(np.float32)
            params[2] = d.scale
            tex = GpuTexture(ctx, d.image, mipmaps=False, label="displacement")
            bufs = {"params": ctx.buffer(params, S.UNIFORM)}
            for name, a in (("positions", m.positions), ("normals", m.normals), ("uvs", m.uvs),
                            ("derivs", np.concatenate([pu, pv], 1))):
                bufs[name] = ctx.buffer(np.ascontiguousarray(a, np.float32), S.STORAGE)
            bufs["indices"] = ctx.buffer(np.ascontiguousarray(m.faces, np.uint32), S.STORAGE)
            out = ctx.buffer(size=32 * nf * per, usage=S.STORAGE | S.COPY_SRC)
            module, _ = ctx.shader("cs_displace.wgsl", ())
            pipe = ctx.pipeline(("cs_displace",), lambda: ctx.device.create_compute_pipeline(
                layout="auto", compute={"module": module, "entry_point": "cs_displace"}))
            entries = bindings.entries("cs_displace.wgsl", 0, (), {**bufs, "height": tex.view, "out_vertices": out})
            bg = ctx.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=entries)
            groups = workgroups(nf * per)
            if groups > DISPATCH_GROUPS_MAX:
                raise InputError("<scene>", "displacement.level", f"{nf * per} displaced vertices exceed one dispatch "
                                 f"({DISPATCH_GROUPS_MAX} x {WORKGROUP_SIZE}); lower the level")
            ctx.run_compute(pipe, [bg], groups, "displacing a mesh")
            v = np.frombuffer(ctx.read_buffer(out), np.float32).reshape(nf * per, 8).copy()
            for b in [*bufs.values(), out]:
                b.destroy()
            tex.destroy()
            faces = (np.arange(nf)[:, None, None] * per + tris[None]).reshape(-1, 3).astype(np.uint32)
            self._displaced[key] = MeshData(v[:, :3], v[:, 3:6], faces, v[:, 6:8], True)
        mesh = self._displaced[key]
        obj.mesh, obj.mesh_key = mesh, key
        obj.record["num_vertices"] = mesh.positions.shape[0]
        obj.record["num_faces"] = mesh.faces.shape[0]

    def _lightmap_gpu(self, obj: ObjectPlan):
        from wgpu_illum.gpu.textures import GpuTexture
        key = ("lightmap",) + tuple(obj.lightmap.key)
        if key not in self._textures:
            self._textures[key] = GpuTexture(self.ctx, obj.lightmap.image, mipmaps=False, label="light map")
        return self._textures[key]

    def _bump_gpu(self, obj: ObjectPlan):
        from wgpu_illum.gpu.textures import GpuTexture
        key = ("bump",) + tuple(obj.bump.key)
        if key not in self._textures:
            self._textures[key] = GpuTexture(self.ctx, obj.bump.image, mipmaps=False, label="bump map")
        return self._textures[key]

    def _object_group(self, pipeline, feats, obj: ObjectPlan, slot, mesh, entry: str):
        tex = self._texture_gpu(obj) if "HAS_TEXTURE" in feats else None
        bump = self._bump_gpu(obj) if "HAS_BUMP" in feats else None
        lmap = self._lightmap_gpu(obj) if "HAS_LIGHTMAP" in feats else None
        cube = self._cube_gpu(obj) if "HAS_ENV" in feats else None

        def view(t):
            return None if t is None else t.view

        def entries():
            return bindings.entries(entry, 1, feats, {
                "object": slot["uniform"], "positions": mesh["positions"], "normals": mesh["normals"],
                "indices": mesh["indices"], "colors": slot["colors"], "uvs": mesh["uvs"],
                "base_texture": view(tex), "env_map": view(cube), "derivs": mesh["derivs"],
                "bump_texture": view(bump), "uvs2": mesh["uvs2"], "lightmap_texture": view(lmap)})
        return self._bind(pipeline, 1, ("object", obj.index, obj.mesh_key, id(slot["colors"]), id(tex), id(cube),
                                        id(bump), id(lmap)), entries)

    # -- the frame ----------------------------------------------------------------------------------
    def _timestamps(self):
        if getattr(self, "_query", None) is None:
            S = self.ctx.wgpu.BufferUsage
            self._query = (self.ctx.device.create_query_set(type="timestamp", count=6),
                           self.ctx.buffer(size=48, usage=S.QUERY_RESOLVE | S.COPY_SRC))
        return self._query

    def _draw(self, plan: FramePlan, want_depth: bool, want_vis: bool, color_format=None,
              timing: bool = False, want_colors: bool = False, dtype: str = "float32") -> RenderResult:
        ctx = self.ctx
        device = ctx.device
        w, h, samples = plan.width, plan.height, plan.samples
        self._frame_buffers(plan)
        target = self._target(w, h, samples, want_vis or (want_depth and samples > 1), color_format)
        fmt = target["format"]
        encoder = device.create_command_encoder(label="wgpu-illum frame")
        qs = self._timestamps()[0] if timing else None
        passes = []

        def stamp(name):
            if qs is None:
                return None
            k = len(passes)
            passes.append(name)
            return {"query_set": qs, "beginning_of_pass_write_index": 2 * k, "end_of_pass_write_index": 2 * k + 1}

        objs = []
        for obj in plan.objects:
            objs.append((obj, self._object_slot(obj), self._mesh_gpu(obj)))

        # 1. per-vertex (Gouraud) and per-face (flat) shading in compute
        compute = [(o, s, m) for o, s, m in objs if o.shading in ("gouraud", "flat")]
        if compute:
            cp = encoder.begin_compute_pass(label="shade vertices/faces", timestamp_writes=stamp("compute"))
            for obj, slot, mesh in compute:
                pipeline, feats = self._compute_pipeline(obj, plan)
                cp.set_pipeline(pipeline)
                cp.set_bind_group(0, self._frame_group(pipeline, feats))
                cp.set_bind_group(1, self._object_group(pipeline, feats, obj, slot, mesh, "cs_shade_mesh.wgsl"))
                n = obj.mesh.positions.shape[0] if obj.shading == "gouraud" else obj.mesh.faces.shape[0]
                cp.dispatch_workgroups(workgroups(n))
            cp.end()

        # 2. the shading render pass
        bg = plan.background
        color_att = {"clear_value": tuple(float(x) for x in bg), "load_op": "clear", "store_op": "store"}
        if samples > 1:
            color_att.update(view=target["msaa"].create_view(), resolve_target=target["color"].create_view(),
                             store_op="discard")
            depth_view = target["msaa_depth"].create_view()
        else:
            color_att["view"] = target["color"].create_view()
            depth_view = target["depth"].create_view()
        # front to back (by eye-space depth of the object's origin): early depth test saves shading
        draw_order = sorted(objs, key=lambda o: -o[0].model_view[2, 3])
        rp = encoder.begin_render_pass(
            color_attachments=[color_att], timestamp_writes=stamp("render"),
            depth_stencil_attachment={"view": depth_view, "depth_clear_value": 1.0, "depth_load_op": "clear",
                                      "depth_store_op": "store"})
        if plan.background_env is not None:
            self._draw_background(rp, plan, fmt, samples)
        for obj, slot, mesh in draw_order:
            pipeline, feats = self._render_pipeline(obj.shading, obj.specular_model, plan, fmt, samples, obj,
                                                    obj.cull_back)
            rp.set_pipeline(pipeline)
            rp.set_bind_group(0, self._frame_group(pipeline, feats))
            rp.set_bind_group(1, self._object_group(pipeline, feats, obj, slot, mesh, "render_mesh.wgsl"))
            if obj.shading == "flat":
                rp.draw(mesh["n_indices"])
            else:
                rp.set_index_buffer(mesh["indices"], "uint32")
                rp.draw_indexed(mesh["n_indices"])
        rp.end()

        # 3. visibility pass (also the depth source under MSAA)
        if "vis" in target:
            rp = encoder.begin_render_pass(
                color_attachments=[{"view": target["vis"].create_view(), "clear_value": (0, 0, 0, 0),
                                    "load_op": "clear", "store_op": "store"}], timestamp_writes=stamp("visibility"),
                depth_stencil_attachment={"view": target["depth"].create_view(), "depth_clear_value": 1.0,
                                          "depth_load_op": "clear", "depth_store_op": "store"})
            for obj, slot, mesh in objs:
                pipeline, feats = self._render_pipeline("visibility", "", plan, VIS_FORMAT, 1, cull=obj.cull_back)
                rp.set_pipeline(pipeline)
                rp.set_bind_group(0, self._frame_group(pipeline, feats))
                rp.set_bind_group(1, self._object_group(pipeline, feats, obj, slot, mesh, "render_mesh.wgsl"))
                rp.draw(mesh["n_indices"])
            rp.end()
        if qs is not None:
            encoder.resolve_query_set(qs, 0, 2 * len(passes), self._query[1], 0)
        # the colour readback's copy goes into the frame's own submission, into the target's
        # persistent staging buffer: one submission and one wait per frame, not two (measured on
        # lavapipe, bench scene: 1-light Phong at rgba32float 56 -> 52 ms, Gouraud at 8 bits 25 -> 23)
        stage = self._color_stage(target, w, h)
        copy_to_stage(encoder, target["color"], stage, fmt, w, h)
        ctx.checked("submitting the frame", lambda: ctx.queue.submit([encoder.finish()]))
        res = RenderResult(color=ctx.checked("reading back the frame", lambda: read_stage(ctx, stage, fmt, w, h, dtype)))
        if qs is not None:
            t = np.frombuffer(ctx.read_buffer(self._query[1], 16 * len(passes)), dtype=np.uint64)
            res.timings["gpu_ms"] = {n: float(t[2 * k + 1] - t[2 * k]) * 1e-6 for k, n in enumerate(passes)}
        if want_depth:
            res.depth = self._read_texture(target["depth"], w, h, 4, np.float32, aspect="depth-only")[..., 0]
        if want_vis:
            res.visibility = self._read_texture(target["vis"], w, h, 16, np.uint32)
        if want_colors:
            res.vertex_colors = []
            for obj, slot, _ in objs:
                if obj.shading == "phong":
                    res.vertex_colors.append(None)
                    continue
                n = obj.mesh.positions.shape[0] if obj.shading == "gouraud" else obj.mesh.faces.shape[0]
                raw = ctx.read_buffer(slot["colors"], 16 * n * (3 if obj.texture is not None else 1))
                shape = (n, 3, 4) if obj.texture is not None else (n, 4)   # SPLIT_TERMS: ambient, diffuse, specular
                res.vertex_colors.append(np.frombuffer(raw, np.float32, count=int(np.prod(shape))).reshape(shape).copy())
        return res

    def _read_texture(self, tex, w, h, bpp, dtype, aspect="all"):
        raw = self.ctx.checked("reading back a texture", lambda: self.ctx.queue.read_texture(
            {"texture": tex, "mip_level": 0, "origin": (0, 0, 0), "aspect": aspect},
            {"offset": 0, "bytes_per_row": _pad256(w * bpp), "rows_per_image": h}, (w, h, 1)))
        a = np.frombuffer(raw, dtype=np.uint8).reshape(h, _pad256(w * bpp))[:, : w * bpp]
        return np.ascontiguousarray(a).view(dtype).reshape(h, w, -1)

    def _color_stage(self, target: dict, w: int, h: int):
        """The target's persistent staging buffer for the colour readback (made with the target,
        destroyed with it)."""
        if "stage" not in target:
            target["stage"] = stage_buffer(self.ctx, target["format"], w, h)
        return target["stage"]


# -- colour readback through a persistent staging buffer (the renderer and bench.FillFloor) -----------
def stage_buffer(ctx: Context, fmt: str, w: int, h: int):
    """A MAP_READ buffer that holds one (w, h) image of ``fmt`` with 256-byte-aligned rows."""
    S = ctx.wgpu.BufferUsage
    return ctx.buffer(size=_pad256(w * _bpp(fmt)) * h, usage=S.MAP_READ | S.COPY_DST, label="colour readback")


def copy_to_stage(encoder, texture, stage, fmt: str, w: int, h: int):
    """Record the copy of ``texture`` into ``stage`` in the frame's own command encoder, so the
    frame costs one submission and one wait (queue.read_texture adds a second of each, a fresh
    buffer and a copy of the bytes)."""
    encoder.copy_texture_to_buffer({"texture": texture, "mip_level": 0, "origin": (0, 0, 0)},
                                   {"buffer": stage, "offset": 0, "bytes_per_row": _pad256(w * _bpp(fmt)),
                                    "rows_per_image": h}, (w, h, 1))


def read_stage(ctx: Context, stage, fmt: str, w: int, h: int, dtype: str = "float32") -> np.ndarray:
    """Map ``stage`` (after the submission that filled it), convert or copy straight out of the
    mapped memory into a new (h, w, 4) array, unmap.  dtype as Renderer.render_frame."""
    bpp = _bpp(fmt)
    row = _pad256(w * bpp)
    stage.map_sync(ctx.wgpu.MapMode.READ, 0, row * h)
    try:
        m = np.frombuffer(stage.read_mapped(0, row * h, copy=False), np.uint8).reshape(h, row)[:, : w * bpp]
        m = m.view(CHANNEL_DTYPE[fmt]).reshape(h, w, 4)
        if fmt == "rgba8unorm" and dtype != "uint8":
            return np.divide(m, np.float32(255.0), dtype=np.float32)   # one pass; correctly rounded k/255
        if fmt == "rgba16float" and dtype != "float16":
            return m.astype(np.float32)
        return m.copy()          # a new array: the mapping goes away below
    finally:
        stage.unmap()


def _pad256(n: int) -> int:
    return (n + 255) // 256 * 256


_default_renderer: Renderer | None = None


def render(scene: Scene | str, **kw) -> np.ndarray:
    """Render a Scene (or a scene file path) with a process-wide Renderer; (H, W, 4) float32 RGBA."""
    global _default_renderer
    if not isinstance(scene, Scene):
        from wgpu_illum.scene.files import load_scene
        scene = load_scene(scene)
    if _default_renderer is None:
        _default_renderer = Renderer()
    return _default_renderer.render(scene, **kw)
