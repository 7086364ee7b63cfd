"""Experiment 2 of docs/raster-profile.md, its upper bound: how much of a 1.3M-triangle frame would
a small-triangle / back-face pre-pass save if the pre-pass itself were free?  The culled index
buffer is computed on the CPU (the conservative rule of ``keep_mask``) and swapped into the
renderer's mesh buffers per frame; the two contestants are interleaved in one process (shuffled
rounds, an untimed frame before each timed one), and their images must be equal byte for byte.

    python benchmarks/cull_upper_bound.py [--density 1.3M 80k] [--rounds 9] [--shading gouraud phong]
"""

from __future__ import annotations

import argparse
import os
import statistics

import numpy as np

from wgpu_illum.bench.configs import bench_scene
from wgpu_illum.bench.timing import wall_and_cpu
from wgpu_illum.gpu.renderer import Renderer
from wgpu_illum.reference.image import vertex_stage
from wgpu_illum.reference.raster import SUBPIXEL_BITS, _definitely_back_facing, project


def keep_mask(plan, obj) -> np.ndarray:
    """(n_faces,) bool: False only for triangles that provably produce no fragment.

    A triangle is dropped only when all three corners are in front of the near plane with w > 0
    (no clipping can make new corners) and either (a) cull_back is on and it is back-facing by a
    margin (reference.raster._definitely_back_facing: moving every corner by delta cannot flip the
    sign of its area), or (b) its window-space bounding box, grown by delta on every side, contains
    no pixel centre of the frame (k + 0.5 for 0 <= k < W, H).  delta = twice (the 2^-9 pixel
    snap to lavapipe's 8-bit sub-pixel grid x sqrt 2 + the float32 transform's window error),
    as reference/raster.py bounds coverage.  Coverage is only possible at a sample point inside
    the triangle, hence inside its bounding box, so (b) drops no fragment."""
    P, _, dP, _ = vertex_stage(obj)
    faces = obj.mesh.faces.astype(np.int64)
    win, _, w, err = project(plan, P, dP)
    near_z = -plan.projection[2, 3] / plan.projection[2, 2]
    v, wt = win[faces], w[faces]
    front = (P[:, 2][faces] <= near_z).all(1) & (wt > 0).all(1) & np.isfinite(v).all((1, 2))
    delta = 2 * (2.0 ** -(SUBPIXEL_BITS + 1) * np.sqrt(2) + err[faces].max(1))
    drop = np.zeros(len(faces), bool)
    if obj.cull_back:
        drop |= _definitely_back_facing(v, delta)
    lo = np.ceil(v.min(1) - 0.5 - delta[:, None])          # the first pixel index whose centre is >= min - delta
    hi = np.floor(v.max(1) - 0.5 + delta[:, None])         # the last whose centre is <= max + delta
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [plan.width - 1, plan.height - 1])
    drop |= ~(hi >= lo).all(1)
    return ~(drop & front)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--density", nargs="+", default=["1.3M"])
    ap.add_argument("--shading", nargs="+", default=["gouraud"])
    ap.add_argument("--rounds", type=int, default=9)
    a = ap.parse_args()
    os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")
    r = Renderer()
    for density in a.density:
        for shading in a.shading:
            scene = bench_scene(shading, density)
            res = r.render_frame(scene, color_format="rgba8unorm", dtype="uint8")
            plan = res.plan
            full, culled, kept, total = {}, {}, 0, 0
            for obj in plan.objects:
                key = obj.mesh_key
                m = r.resources.mesh_buffers[key]
                keep = keep_mask(plan, obj)
                idx = np.ascontiguousarray(obj.mesh.faces[keep], np.uint32)
                S = r.ctx.wgpu.BufferUsage
                c = dict(m)
                c["indices"] = r.ctx.buffer(idx if idx.size else np.zeros(3, np.uint32), S.STORAGE | S.INDEX)
                c["n_indices"] = int(idx.size)
                full[key], culled[key] = m, c
                kept += int(keep.sum())
                total += len(keep)

            def frame(bufs):
                def f():
                    r.resources.mesh_buffers.update(bufs)
                    return r.render_frame(scene, color_format="rgba8unorm", dtype="uint8").color
                return f
            fns = {"all triangles": frame(full), "culled on the CPU (free pre-pass)": frame(culled)}
            imgs = {k: f() for k, f in fns.items()}
            same = np.array_equal(*imgs.values())
            print(f"{shading} {density}: kept {kept} of {total} triangles ({100 * kept / total:.1f}%), "
                  f"images identical: {same}", flush=True)
            timed = wall_and_cpu(fns, a.rounds, seed=1)
            wall, cpu = {k: w for k, (w, _) in timed.items()}, {k: c for k, (_, c) in timed.items()}
            base = None
            print(f"  load {os.getloadavg()[0]:.2f}")
            for k in fns:
                w, c = statistics.median(wall[k]), statistics.median(cpu[k])
                base = base or (w, c)
                print(f"  {k:36s} wall {w:7.1f} ms  cpu {c:7.1f} ms  ratio {base[0] / w:5.2f} / {base[1] / c:5.2f}",
                      flush=True)
            r.resources.mesh_buffers.update(full)


if __name__ == "__main__":
    main()
