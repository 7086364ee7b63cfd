"""Ray casting on the GPU: the scene's triangles and instances in storage buffers (the bind group
of the set "raycast", wgsl/raycast.wgsl), and rays cast in a compute pass (cs_raycast.wgsl).

``SceneBVH(ctx, objects)`` takes each object as (positions in object space, triangles, model
matrix).  The triangles stay in object space; each object is an instance whose world -> object
matrix moves the ray, so :meth:`SceneBVH.update_transforms` rewrites only the instance records.
The twin is reference/raycast.py.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core import layout
from wgpu_illum.core.constants import DISPATCH_GROUPS_MAX, WORKGROUP_SIZE, workgroups
from wgpu_illum.core.errors import InputError
from wgpu_illum.core.rays import SOURCE, check_objects, check_rays
from wgpu_illum.gpu import bindings
from wgpu_illum.gpu.context import Context

FEATURES = frozenset({"RAYCAST"})
_ENTRY = "cs_raycast.wgsl"


def triangle_records(positions: np.ndarray, triangles: np.ndarray, order: np.ndarray | None = None) -> np.ndarray:
    """The rc_tris records of one object: (m, 3, 4) float32, vertex j of triangle k in [k, j, :3],
    the triangle's index in the object (bitcast u32) in [k, 0, 3]; in ``order`` if given."""
    order = np.arange(len(triangles)) if order is None else order
    rec = np.zeros((len(order), 3, 4), np.float32)
    rec[:, :, :3] = positions[triangles[order].astype(np.int64)]
    rec[:, 0, 3] = order.astype(np.uint32).view(np.float32)
    return rec


class SceneBVH:
    """The scene's triangles for ray casting on the GPU (group 2 of a pass with feature RAYCAST)."""

    def __init__(self, ctx: Context, objects):
        self.ctx = ctx
        objs = check_objects(objects)
        S = ctx.wgpu.BufferUsage
        counts = [len(t) for _, t, _ in objs]
        self.offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        tris = [triangle_records(p, t) for p, t, _ in objs]
        data = np.concatenate(tris) if sum(counts) else np.zeros((1, 3, 4), np.float32)
        self._tris = ctx.buffer(data, S.STORAGE, label="rc_tris")
        self._tri_bytes = data.nbytes
        self._inst = ctx.buffer(size=max(1, len(objs)) * layout.dtype("RcInstance").itemsize,
                                usage=S.STORAGE | S.COPY_DST, label="rc_instances")
        self._params = ctx.buffer(size=layout.dtype("RcParams").itemsize, usage=S.UNIFORM | S.COPY_DST,
                                  label="rc_params")
        self.num_objects = len(objs)
        self.num_triangles = int(sum(counts))
        self.update_transforms([m for _, _, m in objs])

    def update_transforms(self, models) -> None:
        """New model matrices, one per object: rewrites the instance records only."""
        models = [np.asarray(m, np.float64) for m in models]
        if len(models) != self.num_objects:
            raise InputError(SOURCE, "models", f"must be {self.num_objects} (4, 4) matrices, one per object")
        inst = layout.zeros("RcInstance", max(1, self.num_objects))
        for i, m in enumerate(models):
            if m.shape != (4, 4) or not np.isfinite(m).all() or abs(np.linalg.det(m[:3, :3])) < 1e-30:
                raise InputError(SOURCE, f"models[{i}]", "must be a finite, invertible (4, 4) matrix")
            inst[i]["world_to_object"] = np.linalg.inv(m).T     # the dtype's [c][r]: column-major
            inst[i]["tri_offset"] = self.offsets[i]
            inst[i]["tri_count"] = self.offsets[i + 1] - self.offsets[i]
            inst[i]["object"] = i
        params = layout.zeros("RcParams")
        params["num_instances"] = self.num_objects
        self.ctx.queue.write_buffer(self._inst, 0, inst.tobytes())
        self.ctx.queue.write_buffer(self._params, 0, params.tobytes())

    def resources(self) -> dict:
        """Binding name -> buffer resource, for bindings.entries of a set that includes "raycast"."""
        return {"rc_params": self._params,
                "rc_instances": {"buffer": self._inst, "size": max(1, self.num_objects) * layout.dtype("RcInstance").itemsize},
                "rc_tris": {"buffer": self._tris, "size": self._tri_bytes}}

    def entries(self, features=FEATURES) -> list[dict]:
        """The group-2 bind-group entries for a pipeline assembled with ``features``."""
        return bindings.set_entries("raycast", features, self.resources())

    def bind_group(self, pipeline, features=FEATURES):
        """The group-2 bind group for ``pipeline`` (its layout's group 2)."""
        return self.ctx.device.create_bind_group(layout=pipeline.get_bind_group_layout(2),
                                                 entries=self.entries(features))

    def _pipeline(self, query: str):
        ctx = self.ctx
        module, _ = ctx.shader(_ENTRY, FEATURES)
        return ctx.pipeline(("cs_raycast", query), lambda: ctx.device.create_compute_pipeline(
            layout="auto", compute={"module": module, "entry_point": "cs_raycast",
                                    "constants": {"OCCLUDED": query == "occluded"}}))

    def cast(self, origins, dirs, t_max, query: str = "closest") -> np.ndarray:
        """Cast rays (world space) through cs_raycast.  ``query="closest"``: a RayRecord array (t,
        hit, object, triangle, b1, b2); ``"occluded"``: a bool array, any hit with t in (0, t_max)."""
        o, d, t = check_rays(origins, dirs, t_max, query)
        n = len(o)
        if n == 0:
            return layout.zeros("RayRecord", 0) if query == "closest" else np.zeros(0, bool)
        rays = np.zeros((n, 2, 4), np.float32)
        rays[:, 0, :3], rays[:, 0, 3], rays[:, 1, :3] = o, np.minimum(t, np.finfo(np.float32).max), d
        ctx = self.ctx
        S = ctx.wgpu.BufferUsage
        pipe = self._pipeline(query)
        rec = layout.dtype("RayRecord").itemsize
        chunk = min(DISPATCH_GROUPS_MAX * WORKGROUP_SIZE, ctx.limits.get("max-storage-buffer-binding-size", 128 << 20) // rec)
        bg1 = ctx.device.create_bind_group(layout=pipe.get_bind_group_layout(1), entries=[])
        bg2 = self.bind_group(pipe)
        out = []
        for s in range(0, n, chunk):
            sub = rays[s:s + chunk]
            m = len(sub)
            ray_buf = ctx.buffer(sub, S.STORAGE, label="rays")
            hit_buf = ctx.buffer(size=m * rec, usage=S.STORAGE | S.COPY_SRC, label="hits")
            bg0 = ctx.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=bindings.entries(
                _ENTRY, 0, FEATURES, {"rays": {"buffer": ray_buf, "size": sub.nbytes},
                                      "hits": {"buffer": hit_buf, "size": m * rec}}))
            ctx.run_compute(pipe, [bg0, bg1, bg2], workgroups(m), f"casting rays ({query})")
            out.append(np.frombuffer(ctx.read_buffer(hit_buf, m * rec), layout.dtype("RayRecord")).copy())
            ray_buf.destroy()
            hit_buf.destroy()
        hits = np.concatenate(out)
        return hits if query == "closest" else hits["hit"].astype(bool)

    def destroy(self) -> None:
        for b in (self._tris, self._inst, self._params):
            b.destroy()


def ray_offset_gpu(ctx: Context, p, n) -> np.ndarray:
    """ray_offset (raycast.wgsl) on the GPU for points ``p`` and normals ``n`` (k, 3): (k, 3) float32."""
    p = np.asarray(p, np.float32).reshape(-1, 3)
    n = np.asarray(n, np.float32).reshape(-1, 3)
    k = len(p)
    if k == 0:
        return np.zeros((0, 3), np.float32)
    if k > DISPATCH_GROUPS_MAX * WORKGROUP_SIZE or n.shape != p.shape:
        raise InputError(SOURCE, "p", f"must be at most {DISPATCH_GROUPS_MAX * WORKGROUP_SIZE} points, n of the same shape")
    S = ctx.wgpu.BufferUsage
    pn = np.zeros((k, 2, 4), np.float32)
    pn[:, 0, :3], pn[:, 1, :3] = p, n
    module, _ = ctx.shader("cs_ray_offset.wgsl", FEATURES)
    pipe = ctx.pipeline(("cs_ray_offset",), lambda: ctx.device.create_compute_pipeline(
        layout="auto", compute={"module": module, "entry_point": "cs_ray_offset"}))
    src = ctx.buffer(pn, S.STORAGE)
    dst = ctx.buffer(size=16 * k, usage=S.STORAGE | S.COPY_SRC)
    bg = ctx.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=bindings.entries(
        "cs_ray_offset.wgsl", 0, FEATURES, {"offset_pn": src, "offset_points": {"buffer": dst, "size": 16 * k}}))
    ctx.run_compute(pipe, [bg], workgroups(k), "offsetting ray origins (cs_ray_offset)")
    out = np.frombuffer(ctx.read_buffer(dst, 16 * k), np.float32).reshape(k, 4)[:, :3].copy()
    src.destroy()
    dst.destroy()
    return out
