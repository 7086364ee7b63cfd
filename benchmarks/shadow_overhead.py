"""The shadow overhead (issue 14): ms per Phong frame of the bench scene with shadows from both of
its lights against the same frame without, render + readback, medians of interleaved rounds in
one process after a warm-up frame of each (pipelines compiled, the BVH built).

    python benchmarks/shadow_overhead.py [--size 512] [--rounds 7] [--shape sphere|torus] [--paths both]

--shape torus puts a tilted torus of the same triangle count (400 x 100 segments at 80k) in the
sphere's place: a mesh that is not convex, so its shadow rays traverse its bottom level (only the
flat ground and the balls of wgsl/raycast.wgsl rc_passed help), with self-shadowing through the hole.
Wall-clock and process CPU time (lavapipe's threads included) are both reported.
--paths both: the shadowed frame both ways, interleaved in the same rounds: the shadow rays cast in
the Phong fragment stage ("fragment") and in the deferred compute pass ("deferred",
gpu/pipelines.py DEFERRED_SHADOWS); each ratio is against the same unshadowed frames.
"""

import argparse
import dataclasses
import math
import os
import statistics
import time

from wgpu_illum import Renderer
from wgpu_illum.gpu import pipelines
from wgpu_illum.bench.configs import bench_scene, density_segments
from wgpu_illum.scene.model import Primitive, Transform


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=512, help="square frame side (the bench's own is 1024)")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--density", default="80k")
    ap.add_argument("--shape", choices=("sphere", "torus"), default="sphere")
    ap.add_argument("--paths", choices=("default", "both"), default="default",
                    help="both: the shadowed frame with the rays in the fragment stage and deferred, interleaved")
    args = ap.parse_args(argv)
    r = Renderer()
    off = bench_scene("phong", args.density, (args.size, args.size), lights=2)
    if args.shape == "torus":
        seg, rings = density_segments(args.density)
        m = max(3, int(round(math.sqrt(seg * rings * 4))))         # 2 M N = the sphere's 2 seg rings triangles
        n = max(3, seg * rings // m)
        torus = dataclasses.replace(off.objects[0], primitive=Primitive("torus", {
            "major_radius": 0.7, "minor_radius": 0.3, "major_segments": m, "minor_segments": n}),
            transform=Transform(rotate=(60.0, 0.0, 20.0)))
        off = dataclasses.replace(off, objects=[torus, *off.objects[1:]])
    on = dataclasses.replace(off, lights=[dataclasses.replace(light, shadows=True) for light in off.lights])
    default = pipelines.DEFERRED_SHADOWS
    runs = [("off", off, default), ("on", on, default)]
    if args.paths == "both":
        runs = [("off", off, default), ("fragment", on, False), ("deferred", on, True)]
    for _, scene, deferred in runs:
        pipelines.DEFERRED_SHADOWS = deferred
        r.render(scene)
    times = {k: [] for name, _, _ in runs for k in (name, name + "_cpu")}
    for _ in range(args.rounds):
        for name, scene, deferred in runs:
            pipelines.DEFERRED_SHADOWS = deferred
            t, c = time.perf_counter(), time.process_time()
            r.render(scene)
            times[name].append(time.perf_counter() - t)
            times[name + "_cpu"].append(time.process_time() - c)
    pipelines.DEFERRED_SHADOWS = default
    med = {k: statistics.median(v) for k, v in times.items()}
    shadowed = ", ".join(f"{name} {med[name] * 1e3:.1f} ms (CPU {med[name + '_cpu'] * 1e3:.1f}), ratio "
                         f"{med[name] / med['off']:.2f}, CPU-time ratio {med[name + '_cpu'] / med['off_cpu']:.2f}"
                         for name, _, _ in runs[1:])
    print(f"{args.size}x{args.size} Phong, bench scene ({args.density}, {args.shape}), median of {args.rounds}: "
          f"unshadowed {med['off'] * 1e3:.1f} ms (CPU {med['off_cpu'] * 1e3:.1f}), shadows from both lights: "
          f"{shadowed} (target 2.5); BVH builds {r.shadow_scene.builds}; load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
