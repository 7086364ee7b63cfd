"""The shadow overhead (issue 14): ms per Phong frame of the bench scene with shadows from both of
its lights against the same frame without, render + readback, medians of interleaved rounds in
one process after a warm-up frame of each (pipelines compiled, the BVH built).

    python benchmarks/shadow_overhead.py [--size 512] [--rounds 7]
"""

import argparse
import dataclasses
import statistics
import time

from wgpu_illum import Renderer
from wgpu_illum.bench.configs import bench_scene


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=512, help="square frame side (the bench's own is 1024)")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--density", default="80k")
    args = ap.parse_args(argv)
    r = Renderer()
    off = bench_scene("phong", args.density, (args.size, args.size), lights=2)
    on = dataclasses.replace(off, lights=[dataclasses.replace(light, shadows=True) for light in off.lights])
    for scene in (off, on):
        r.render(scene)
    times = {"off": [], "on": []}
    for _ in range(args.rounds):
        for name, scene in (("off", off), ("on", on)):
            t = time.perf_counter()
            r.render(scene)
            times[name].append(time.perf_counter() - t)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"{args.size}x{args.size} Phong, bench scene ({args.density}), median of {args.rounds}: "
          f"unshadowed {med['off'] * 1e3:.1f} ms, shadows from both lights {med['on'] * 1e3:.1f} ms, "
          f"ratio {med['on'] / med['off']:.1f} (target 2.5); BVH builds {r.shadow_scene.builds}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
