"""Batch throughput: frames/s of the executors against the serial loop, on the bench scene.

    python benchmarks/batch_throughput.py [--sizes 512,1024] [--frames 30,12] [--rounds 3] [--no-ray] [--json OUT]

The serial loop is what a user writes by hand: one Renderer, ``write_image(path, r.render(scene))``
per frame.  Each executor renders the same frames (the bench scene with the point light's intensity
stepped by 0.1%: equal work, distinct images) through ``run_batch`` into a fresh folder.  Per run:

- steady ms/frame: (time of the last frame on disk - time of the first) / (frames - 1), which leaves
  the workers' start-up out;
- overhead: steady ms/frame minus the median render + write time the workers measured themselves
  (manifest render_s + write_s): what the engine adds per frame (pipes, pickling, Ray's scheduling,
  the manifest), as a share of the serial loop's ms/frame;
- first frame: from run_batch's start to the first frame on disk (workers' start-up included).

Rounds are interleaved (serial, inline, local x1, local x2, ray x1, ray x2, then again) and the table
gives medians; the machine may be shared with other work, so compare within one run only.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from wgpu_illum.batch.local import InlineExecutor, LocalExecutor
from wgpu_illum.batch.output import MANIFEST
from wgpu_illum.batch.run import run_batch
from wgpu_illum.batch.sweep import sweep_of_scenes
from wgpu_illum.bench.configs import bench_scene
from wgpu_illum.gpu.renderer import Renderer
from wgpu_illum.images.write import write_image


def scenes(size: int, n: int) -> list:
    out = []
    for k in range(n):
        s = bench_scene(size=(size, size))
        s.lights[0].intensity = 1.0 + 0.001 * k
        out.append(s)
    return out


def serial(renderer: Renderer, frames: list, folder: Path) -> dict:
    renderer.render(frames[0])                                    # warm: pipelines and meshes cached
    t = []
    for k, s in enumerate(frames):
        t0 = time.perf_counter()
        write_image(folder / f"frame_{k:06d}.png", renderer.render(s))
        t.append(time.perf_counter() - t0)
    return {"ms_frame": 1e3 * statistics.median(t)}


def batch(executor, frames: list, folder: Path) -> dict:
    stamps = []
    rep = run_batch(sweep_of_scenes(frames), folder, executor=executor, progress=False,
                    on_frame=lambda o: stamps.append(time.perf_counter()))
    recs = [json.loads(line) for line in (folder / MANIFEST).read_text().splitlines()]
    own = statistics.median(r["render_s"] + r["write_s"] for r in recs)
    steady = (stamps[-1] - stamps[0]) / (len(stamps) - 1)
    return {"ms_frame": 1e3 * steady, "own_ms": 1e3 * own, "first_s": rep.first_frame_s, "wall_s": rep.wall_s,
            "workers": len({r["worker"] for r in recs})}


def ray_task_cost(n: int = 200) -> float:
    """ms per call of a trivial actor method, one at a time (Ray's scheduling round trip)."""
    import ray
    from wgpu_illum.batch.ray_exec import FrameActor
    a = ray.remote(num_cpus=1)(FrameActor).remote("probe")
    ray.get(a.pid.remote())
    t0 = time.perf_counter()
    for _ in range(n):
        ray.get(a.pid.remote())
    ms = 1e3 * (time.perf_counter() - t0) / n
    ray.kill(a)
    return ms


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="512,1024")
    ap.add_argument("--frames", default="30,12")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--no-ray", action="store_true")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    sizes = [int(x) for x in args.sizes.split(",")]
    counts = [int(x) for x in args.frames.split(",")]
    renderer = Renderer()
    extra = {}
    if not args.no_ray:
        import ray
        t0 = time.perf_counter()
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        extra["ray_init_s"] = time.perf_counter() - t0
        extra["ray_task_ms"] = ray_task_cost()
    from wgpu_illum.batch.ray_exec import RayExecutor
    kinds = {"inline": lambda: InlineExecutor(renderer), "local x1": lambda: LocalExecutor(1),
             "local x2": lambda: LocalExecutor(2)}
    if not args.no_ray:
        kinds.update({"ray x1": lambda: RayExecutor(actors=1), "ray x2": lambda: RayExecutor(actors=2)})
    results: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for size, n in zip(sizes, counts):
            frames = scenes(size, n)
            for r in range(args.rounds):
                d = Path(tmp) / f"{size}-{r}"
                (d / "serial").mkdir(parents=True)
                results.setdefault((size, "serial"), []).append(serial(renderer, frames, d / "serial"))
                for name, make in kinds.items():
                    results.setdefault((size, name), []).append(batch(make(), frames, d / name.replace(" ", "")))
    report(results, extra)
    if args.json:
        Path(args.json).write_text(json.dumps({"extra": extra, "runs": {f"{k[0]} {k[1]}": v
                                                                         for k, v in results.items()}}, indent=1))
    return 0


def report(results: dict, extra: dict) -> None:
    med = {k: {m: statistics.median(run[m] for run in v) for m in v[0]} for k, v in results.items()}
    print(f"{'size':>5} {'executor':10} {'ms/frame':>9} {'frames/s':>9} {'vs serial':>9} {'own ms':>7} "
          f"{'overhead':>9} {'first s':>8}")
    for (size, name), m in med.items():
        base = med[(size, "serial")]["ms_frame"]
        if name == "serial":
            print(f"{size:>5} {name:10} {m['ms_frame']:9.1f} {1e3 / m['ms_frame']:9.2f} {1.0:9.2f}")
            continue
        # the engine's share: only where one worker renders (with two, their own times overlap)
        over = f"{100 * (m['ms_frame'] - m['own_ms']) / base:8.1f}%" if m["workers"] == 1 else f"{'-':>9}"
        print(f"{size:>5} {name:10} {m['ms_frame']:9.1f} {1e3 / m['ms_frame']:9.2f} {base / m['ms_frame']:9.2f} "
              f"{m['own_ms']:7.1f} {over} {m['first_s']:8.2f}")
    for k, v in extra.items():
        print(f"{k}: {v:.3f}")


if __name__ == "__main__":
    raise SystemExit(main())
