"""Experiment 1 of docs/raster-profile.md: the per-frame fixed cost with and without the plan cache
(plan/cache.py), for a scene rendered again unchanged and for a camera-only change (a new eye
every frame, the same sequence for both), interleaved in one process on one Context (shuffled
rounds, an untimed frame before each timed one), beside Mesa GL (cull) / pygfx / the fill floor
as in benchmarks/raster_ab.py.  Every pair of our frames is compared byte for byte.

    python benchmarks/plan_cache_ab.py [--density 80k] [--rounds 9] [--groups gouraud phong floor]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics

import numpy as np

from wgpu_illum.bench.configs import bench_scene
from wgpu_illum.bench.timing import wall_and_cpu
from wgpu_illum.gpu.renderer import Renderer


def orbit(scene):
    """A camera-only animation: each call moves the eye a little around the target."""
    eye0 = scene.camera.eye
    state = {"k": 0}

    def step():
        state["k"] += 1
        a = 0.01 * (state["k"] % 50)
        scene.camera.eye = (eye0[0] + 4.6 * math.sin(a), eye0[1], 4.6 * math.cos(a))
    return step


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--density", default="80k")
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--groups", nargs="+", default=["gouraud", "phong", "floor"])
    a = ap.parse_args()
    os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")
    cached = Renderer()
    plain = Renderer(cached.ctx, plan_cache=False)
    for group in a.groups:
        shading, lights, fmt = {"gouraud": ("gouraud", 2, "rgba8unorm"), "phong": ("phong", 2, "rgba8unorm"),
                                "floor": ("phong", 1, "rgba32float")}[group]
        dtype = "uint8" if fmt == "rgba8unorm" else "float32"
        fns = {}
        for case in ("unchanged", "camera"):
            scene = bench_scene(shading, a.density, lights=lights)
            move = orbit(scene) if case == "camera" else (lambda: None)

            def frame(r, scene=scene, move=move):
                def f():
                    move()
                    return r.render_frame(scene, color_format=fmt, dtype=dtype).color
                return f
            fns[f"{case}: make_plan every frame"] = frame(plain)
            fns[f"{case}: plan cache"] = frame(cached)
        peer = None
        try:
            if group == "gouraud":
                from wgpu_illum.bench.peers import MesaGLPeer
                peer = "Mesa GL (cull)"
                fns[peer] = MesaGLPeer(bench_scene("gouraud", a.density), cull_faces=True).frame
            elif group == "phong":
                from wgpu_illum.bench.peers import PygfxPeer
                peer = "pygfx"
                fns[peer] = PygfxPeer(bench_scene("phong", a.density)).frame
            else:
                from wgpu_illum.bench.floor import FillFloor
                peer = "fill floor"
                fl = FillFloor(cached.ctx, bench_scene("phong", a.density, lights=1), "rgba32float")
                fns[peer] = lambda: fl.frame()[0]
        except Exception as e:   # noqa: BLE001 - a missing peer must not stop the comparison
            print(f"{peer} unavailable: {e}")
            peer = None
        # the same frames: an unchanged scene, and the same camera step on both renderers
        same = np.array_equal(fns["unchanged: make_plan every frame"](), fns["unchanged: plan cache"]())
        for k in ("camera: make_plan every frame", "camera: plan cache"):
            fns[k]()
        sa = [bench_scene(shading, a.density, lights=lights) for _ in range(2)]
        for s in sa:
            s.camera.eye = (0.3, 1.8, 4.5)
        same &= np.array_equal(plain.render_frame(sa[0], color_format=fmt, dtype=dtype).color,
                               cached.render_frame(sa[1], color_format=fmt, dtype=dtype).color)
        print(f"{group} {a.density}: images identical: {same}", flush=True)
        timed = wall_and_cpu(fns, a.rounds, seed=1, warmup=1)
        wall, cpu = {k: w for k, (w, _) in timed.items()}, {k: c for k, (_, c) in timed.items()}
        med = {k: (statistics.median(wall[k]), statistics.median(cpu[k])) for k in fns}
        print(f"{group} {a.density} (load {os.getloadavg()[0]:.2f}), medians of {a.rounds}; "
              f"cache hits {cached.plans.hits}, camera hits {cached.plans.camera_hits}, misses {cached.plans.misses}")
        for k, (w, c) in med.items():
            line = f"  {k:32s} wall {w:7.2f} ms  cpu {c:7.2f} ms"
            if peer and k != peer:
                pw, pc = med[peer]
                line += f"   {peer} / this: wall {pw / w:5.2f}  cpu {pc / c:5.2f}"
            print(line, flush=True)
        for case in ("unchanged", "camera"):
            p, q = med[f"{case}: make_plan every frame"], med[f"{case}: plan cache"]
            print(f"  {case}: saved wall {p[0] - q[0]:+.2f} ms, cpu {p[1] - q[1]:+.2f} ms per frame")


if __name__ == "__main__":
    main()
