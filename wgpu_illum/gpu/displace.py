"""Displacement mapping on the GPU: a mesh subdivided and moved along its normals (cs_displace).

The displaced mesh is made once per mesh, map, scale and level and read back to a MeshData, so
that the rest of the frame (and the float64 references) see the GPU's own geometry; the twin is
reference/displace.py.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core.constants import DISPATCH_GROUPS_MAX, WORKGROUP_SIZE, workgroups
from wgpu_illum.core.errors import InputError
from wgpu_illum.core.geometry import subdivision_pattern, surface_derivatives
from wgpu_illum.gpu import bindings
from wgpu_illum.gpu.context import Context
from wgpu_illum.gpu.textures import GpuTexture
from wgpu_illum.mesh.data import MeshData
from wgpu_illum.plan.frame import ObjectPlan


def apply_displacement(ctx: Context, obj: ObjectPlan, cache: dict) -> None:
    """Replace obj.mesh (and its key and record counts) by its displaced subdivision, from
    ``cache`` (keyed by the mesh, map, scale and level) or made on the GPU into it."""
    d = obj.displace
    key = obj.mesh_key + ("displaced", d.key, d.scale, d.level)
    if key not in cache:
        cache[key] = displace_mesh(ctx, obj)
    mesh = cache[key]
    obj.mesh, obj.mesh_key = mesh, key
    obj.record["num_vertices"] = mesh.positions.shape[0]
    obj.record["num_faces"] = mesh.faces.shape[0]


def displace_mesh(ctx: Context, obj: ObjectPlan) -> MeshData:
    """Run cs_displace over obj.mesh with obj.displace; the displaced subdivision, read back."""
    d = obj.displace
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
    pipe = ctx.pipeline(("cs_displace", tex.fmt), lambda: ctx.device.create_compute_pipeline(
        layout="auto", compute={"module": module, "entry_point": "cs_displace", "constants": {"HEIGHT_FORMAT": tex.fmt}}))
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
    return MeshData(v[:, :3], v[:, 3:6], faces, v[:, 6:8], True)
