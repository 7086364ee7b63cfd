"""Evaluate the WGSL model on arrays of shading points (``cs_shade_points``).

This is the conformance entry point: the inputs are the same structured arrays that
``wgpu_illum.reference.lighting.shade_points`` takes, so GPU and float64 CPU are compared at exactly
the same input values, term by term.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core import layout
from wgpu_illum.core.constants import DISPATCH_GROUPS_MAX, WORKGROUP_SIZE, workgroups
from wgpu_illum.gpu import bindings
from wgpu_illum.gpu.context import Context

# HAS_RANGE: range_window is exactly 1 for a light without a range, so every light is shaded
_FEATURES = frozenset({"HAS_LIGHTS", "HAS_SPOT", "HAS_DIRECTIONAL", "HAS_RANGE"})


def shade_points_gpu(points: np.ndarray, materials: np.ndarray, lights: np.ndarray, frame: np.ndarray,
                     ctx: Context | None = None) -> np.ndarray:
    """Run ``cs_shade_points`` and return a ``ShadeTerms`` array, one per point.

    points : (n,) ShadePoint      materials : (m,) Material
    lights : (k,) Light, k >= 1   frame : () Frame (projection unused)
    """
    ctx = ctx or Context.default()
    wgpu = ctx.wgpu
    points = np.ascontiguousarray(points, dtype=layout.dtype("ShadePoint"))
    materials = np.ascontiguousarray(materials, dtype=layout.dtype("Material"))
    lights = np.ascontiguousarray(lights, dtype=layout.dtype("Light"))
    if len(lights) == 0:
        lights = layout.zeros("Light", 1)
    n = len(points)
    if n == 0:
        return layout.zeros("ShadeTerms", 0)
    module, _ = ctx.shader("cs_shade_points.wgsl", _FEATURES)
    pipeline = ctx.pipeline(("cs_shade_points",), lambda: ctx.device.create_compute_pipeline(
        layout="auto", compute={"module": module, "entry_point": "cs_shade_points"}))
    S = wgpu.BufferUsage
    frame_buf = ctx.buffer(np.asarray(frame, dtype=layout.dtype("Frame")), S.UNIFORM)
    light_buf = ctx.buffer(lights, S.STORAGE)
    max_binding = ctx.limits.get("max-storage-buffer-binding-size", 128 << 20)
    chunk = max(1, min(n, max_binding // layout.dtype("ShadeTerms").itemsize, DISPATCH_GROUPS_MAX * WORKGROUP_SIZE))
    results = []
    for start in range(0, n, chunk):
        sub = points[start:start + chunk]
        m = len(sub)
        point_buf = ctx.buffer(sub, S.STORAGE)
        mat_buf = ctx.buffer(materials, S.STORAGE)
        out_buf = ctx.buffer(size=m * layout.dtype("ShadeTerms").itemsize, usage=S.STORAGE | S.COPY_SRC)
        resources = {"frame": frame_buf, "lights": {"buffer": light_buf, "size": lights.nbytes},
                     "points": {"buffer": point_buf, "size": sub.nbytes},
                     "materials": {"buffer": mat_buf, "size": materials.nbytes},
                     "terms": {"buffer": out_buf, "size": m * layout.dtype("ShadeTerms").itemsize}}
        bg0, bg1 = (ctx.device.create_bind_group(layout=pipeline.get_bind_group_layout(g), entries=bindings.entries(
            "cs_shade_points.wgsl", g, _FEATURES, resources)) for g in (0, 1))
        ctx.run_compute(pipeline, [bg0, bg1], workgroups(m), "shading points (cs_shade_points)")
        raw = ctx.read_buffer(out_buf, m * layout.dtype("ShadeTerms").itemsize)
        results.append(np.frombuffer(raw, dtype=layout.dtype("ShadeTerms")).copy())
        for b in (point_buf, mat_buf, out_buf):
            b.destroy()
    frame_buf.destroy()
    light_buf.destroy()
    return np.concatenate(results)
