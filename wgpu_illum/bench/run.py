"""``wgpu-illum bench``: speed against error, beside the peers, on one bench scene (the command line).

    python -m wgpu_illum.bench.run                      # the bench scene with the peers (< 10 min on 2 cores)
    python -m wgpu_illum.bench.run --sweep full         # every axis over its whole range (long)
    python -m wgpu_illum.bench.run --sweep scaling      # cost + memory vs pixels x lights, vertices x lights (scaling.py)
    python -m wgpu_illum.bench.run --repeat 3           # the targets' head-to-head 3 more times: each ratio's spread
    python -m wgpu_illum.bench.run --axes shading=phong,gouraud lights=1,16,256 --peers none
    python -m wgpu_illum.bench.run --axes shading=phong,auto lights=32 cull=none,1e-2 auto_error=4/255 --peers none

The bench scene (built in code, :func:`bench_scene`): 1024x1024, a sphere of 80,000 triangles on a
ground plane, one point light with radial attenuation and one spotlight.  A frame is
``Renderer.render_frame`` (render + readback into NumPy).

For each configuration (shading mode, with ``auto`` and its error budget, sphere density,
resolution, number of lights, specular model, output format, MSAA samples, specialised or
all-features pipelines, light-culling threshold, flat varyings or uniform loads in the Phong
fragment stage):

- wall time per frame: the median of ``--frames`` frames after ``--warmup`` frames, with the spread
  (min, max, quartiles) in the JSON;
- GPU time per pass, from timestamp queries (``render_frame(gpu_timing=True)``), the median of
  ``--gpu-frames`` separate frames (so the query readback is not in the wall time);
- error against the float64 twin at the same resolution (``reference.image.reshade`` of the
  frame's own visibility buffer, on at most ``--ref-budget`` pixel-lights, a seeded random subset
  of the covered pixels beyond that) and against the ground truth: a per-fragment Phong image of the
  densest sphere, rendered ``--gt-ss`` x ``--gt-ss`` times larger and box-downsampled.  Errors are
  on linear RGB clamped to [0, 1] (what a display shows; rgba8unorm clamps anyway), RMS and max
  over the covered pixels; a separate frame (with the visibility pass) gives them;
- with light culling (``render_frame(light_cull=t)``): the renderer's bound on what culling dropped
  (``cull_bound``, the max over objects of ``plan.objects[i].cull_error``), the lights culled per
  object, and the measured error against the exact (unculled) frame of the same configuration;
- with ``shading = "auto"``: the mode each object resolved to and its predicted Gouraud error;
- peak memory: the process's peak RSS (VmHWM, reset through /proc/self/clear_refs) over two frames
  of the configuration; with lavapipe the GPU's memory is the process's, so this is the frame's
  whole footprint (and everything else the process holds).

Then the peers (``peers.py``): pygfx's MeshPhongMaterial, Mesa's fixed-function GL (Gouraud) on
llvmpipe, the float64 NumPy reference, and the fill-rate floor (a constant-colour pass of the same
geometry plus the renderer's own readback, raw wgpu, below).  They are timed in one group per
comparison (:data:`PEER_GROUPS`), each in interleaved rounds, shuffled per round, so that the
machine's noise and the frame-before effects hit each comparison's contestants alike.  The ratios
come headline first (equal work: the same triangles, pixels and delivered format), then the
informative ones; last, the issue-18 targets with PASS/MISS (targets.py), and with ``--repeat N``
their spread over N more runs of the head-to-head groups.  Our 8-bit contestants hand back uint8 arrays
(``render_frame(dtype="uint8")``), as the peers do.

f16 shader arithmetic is not implemented by the renderer (``f16probe.py`` measures why): the bench
says so and does not fake it.
"""


from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import sys
import time
from pathlib import Path

from wgpu_illum.bench import report, targets
from wgpu_illum.bench.accuracy import GroundTruth
from wgpu_illum.bench.configs import (AXES, DENSITIES, Config, density_segments, mark_pareto, parse_axes,
                                      product_configs, sphere_triangles, sweep_configs)
from wgpu_illum.bench.contest import peer_ratios, run_peers
from wgpu_illum.bench.plot import plot, plot_peer_images
from wgpu_illum.bench.timing import Bench
from wgpu_illum.core.text import size_argument


PEERS = ("pygfx", "gl", "numpy", "floor")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sweep", choices=("quick", "default", "full", "scaling", "scaling-quick"), default="default",
                   help="quick: the bench point in each shading mode; default: densities x modes and one-axis "
                        "variations (< 10 min with the peers); full: every axis over its range (long); scaling: "
                        "cost and memory against pixels x lights (Phong) and vertices x lights (Gouraud), each point "
                        "in a fresh process, with the peers and the fitted exponents (bench/scaling.py, ~10 min; "
                        "out/bench-scaling.{md,json,png}); scaling-quick: the same design on tiny sizes")
    p.add_argument("--axes", nargs="+", metavar="AXIS=V1,V2",
                   help=f"instead of --sweep, the product of these axes around the base ({', '.join(AXES)}); "
                        "e.g. shading=phong,gouraud lights=1,16,256 size=512x512,2048x2048 format=rgba8unorm; "
                        "shading=phong,auto cull=none,1e-2 auto_error=4/255 (auto_error applies to auto only)")
    p.add_argument("--size", type=size_argument, default=(1024, 1024), help="base resolution WxH (default 1024x1024)")
    p.add_argument("--density", default="80k", help=f"base sphere density: {', '.join(DENSITIES)} or SEGxRINGS (default 80k)")
    p.add_argument("--frames", type=int, default=9, help="timed frames per configuration (default 9)")
    p.add_argument("--warmup", type=int, default=2, help="warm-up frames before timing (default 2)")
    p.add_argument("--gpu-frames", type=int, default=3, help="separate frames with GPU timestamp queries (default 3)")
    p.add_argument("--rounds", type=int, default=None, help="interleaved rounds of the peer comparison (default: --frames)")
    p.add_argument("--gt-ss", type=int, default=4, help="ground truth supersampling per axis (default 4)")
    p.add_argument("--gt-density", default="320k", help="ground truth sphere density (default 320k, or the densest swept)")
    p.add_argument("--ref-budget", type=int, default=1_000_000,
                   help="pixel-lights re-shaded in float64 per configuration (default 1M; a seeded random subset "
                        "of the covered pixels beyond)")
    p.add_argument("--no-errors", action="store_true", help="time only")
    p.add_argument("--no-f16-probe", action="store_false", dest="f16_probe",
                   help="skip the f16-vs-f32 arithmetic probe (wgpu_illum/bench/f16probe.py)")
    p.add_argument("--cold-runs", type=int, default=5,
                   help="fresh `wgpu-illum render` processes per cold-start condition, and staged ones for the "
                        "breakdown (default 5; 0: skip)")
    p.add_argument("--repeat", type=int, default=0, metavar="N",
                   help="time the head-to-head groups of the targets N more times and print each target's ratio "
                        "with its spread (median, min-max over the 1 + N runs)")
    p.add_argument("--big-density", default="1.3M",
                   help="the big mesh of the targets' second head-to-head (Gouraud vs Mesa GL culled, Phong vs "
                        "pygfx), at the base size and lights (default 1.3M; none: skip)")
    p.add_argument("--peers", default="all", help=f"comma list of {', '.join(PEERS)}, or all / none (default all)")
    p.add_argument("--no-peers", action="store_const", const="none", dest="peers", help="same as --peers none")
    p.add_argument("--json", default="out/bench.json", help="JSON output (default out/bench.json)")
    p.add_argument("--plot", default="out/bench.png", help="speed-vs-error plot, PNG (default out/bench.png)")
    p.add_argument("--no-plot", action="store_const", const="", dest="plot", help="no plot")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--verbose", action="store_true", help="print every peer round")
    p.add_argument("--replot", metavar="JSON", help="only redraw the plot (--plot) from a bench JSON")
    p.add_argument("--raycast", action="store_true",
                   help="only the ray-casting bench: rays/s beside Embree, BVH build times (JSON: out/bench-raycast.json)")
    p.add_argument("--gi-axes", action="store_true",
                   help="also soft-shadow samples (a sphere light, 1..256) and ray-traced samples (1, 4, 16) as "
                        "speed-vs-error points at 128x128 (bench/gi_axes.py; a plot beside --plot, *_gi.png)")
    p.add_argument("--shadow-peer", action="store_true",
                   help="only pygfx's shadow maps against our exact shadows: acne, leaks, edge error per map size, "
                        "frame times (bench/shadow_peer.py; default size 512x512; out/bench-shadow-peer.json and .png)")
    p.add_argument("--rays", type=int, default=262_144, help="incoherent rays per set of --raycast (default 262144)")


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``bench`` sub-command to the ``wgpu-illum`` parser (``func=run_cli``)."""
    p = subparsers.add_parser("bench", help="speed vs error per configuration, beside pygfx, Mesa GL and the NumPy "
                                            "reference; table, JSON and plot")
    add_arguments(p)
    p.set_defaults(func=run_cli)
    return p


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="wgpu-illum bench", description=__doc__.split("\n\n")[0])
    add_arguments(p)
    p.set_defaults(func=run_cli)
    return p


def check_options(opts) -> set:
    """Check the numbers and densities of ``opts`` (``--rounds`` defaults to ``--frames``); returns the
    peers asked for.  ValueError with a one-line reason."""
    if opts.rounds is None:
        opts.rounds = opts.frames
    if opts.big_density in ("none", ""):
        opts.big_density = None
    if opts.big_density is not None:
        density_segments(opts.big_density)
    for name in ("frames", "rounds", "gpu_frames", "warmup", "repeat", "cold_runs"):
        if getattr(opts, name) < (1 if name in ("frames", "rounds") else 0):
            raise ValueError(f"--{name.replace('_', '-')} must be >= {1 if name in ('frames', 'rounds') else 0}")
    density_segments(opts.density)
    density_segments(opts.gt_density)
    which = set(PEERS) if opts.peers == "all" else (set() if opts.peers in ("none", "") else
                                                    {x.strip() for x in opts.peers.split(",") if x.strip()})
    unknown = which - set(PEERS)
    if unknown:
        raise ValueError(f"--peers: unknown {', '.join(sorted(unknown))} (known: {', '.join(PEERS)}, all, none)")
    return which


def measure_configs(bench: Bench, cfgs: list, gt: GroundTruth, log) -> list[dict]:
    """Every configuration's record: its frames timed in interleaved rounds, then its details."""
    opts = bench.opts
    timed = bench.time_all(cfgs, opts.frames, opts.warmup)
    records = []
    for i, cfg in enumerate(cfgs):
        rec = bench.details(cfg, *timed[cfg], gt, errors=not opts.no_errors)
        records.append(rec)
        log(report.progress_line(i, len(cfgs), cfg, rec))
    return records


def f16_and_cold_start(opts, base: Config, f16: bool, log, ratio_lines: list, ratios: dict):
    """The f16 probe (where the adapter has shader-f16) and the cold-start runs; the cold start's
    summary joins ``ratio_lines`` and ``ratios``.  Returns (f16 probe, cold start), None where skipped."""
    f16_probe = None
    if f16 and opts.f16_probe:
        from wgpu_illum.bench import f16probe
        log("f16 probe: the same full-screen Blinn-Phong pass in f32 and in f16")
        f16_probe = f16probe.probe(min(max(base.width, base.height), 2048))
    cold = None
    if opts.cold_runs > 0:
        from wgpu_illum.bench import coldstart
        log(f"cold start: {opts.cold_runs} fresh `wgpu-illum render` processes per condition")
        cold = coldstart.measure(runs=opts.cold_runs, log=log)
        log(f"cold start, stage by stage: {opts.cold_runs} fresh processes")
        cold["stages"] = coldstart.measure_stages(runs=opts.cold_runs, log=log)
        ratio_lines += coldstart.summary_lines(cold, target_s=1.0)
        ratio_lines += coldstart.stage_lines(cold["stages"], target_s=1.0)
        ratios["cold_start_s"] = cold["conditions"]["warm"]["median_s"]
        st = cold["stages"]
        ratios["cold_start_png_fraction"] = (st["stages_ms"]["encode"] + st["stages_ms"]["write"]) / st["total_ms"]
    return f16_probe, cold


def write_plots(result: dict, images: dict, opts, out) -> None:
    """The speed-vs-error plot (``--plot``) and the peers' images beside it, where matplotlib is installed."""
    if importlib.util.find_spec("matplotlib") is None:
        print("plot: matplotlib not installed (pip install matplotlib); no plot", file=out)
        return
    if not opts.no_errors:
        print(f"plot: {plot(report.jsonable(result), opts.plot)}", file=out)
    if result.get("gi_axes"):
        from wgpu_illum.bench import gi_axes
        print(f"gi axes plot: {gi_axes.plot(result['gi_axes'], Path(opts.plot).with_name(Path(opts.plot).stem + '_gi.png'))}",
              file=out)
    if images:
        ip = str(Path(opts.plot).with_name(Path(opts.plot).stem + "_peers.png"))
        print(f"peer images: {plot_peer_images(images, ip)}", file=out)


def run(opts, log=None) -> dict:
    """Run the bench described by ``opts`` (the parsed arguments); returns the JSON-able result."""
    t_start = time.perf_counter()
    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    which = check_options(opts)
    base = Config(width=opts.size[0], height=opts.size[1], density=opts.density)
    cfgs = product_configs(parse_axes(opts.axes), base) if opts.axes else sweep_configs(opts.sweep, base)
    gt_density = max([opts.gt_density] + [c.density for c in cfgs], key=sphere_triangles)

    bench = Bench(opts, log)
    f16 = "shader-f16" in bench.ctx.adapter.features
    log(f"wgpu-illum bench on {bench.ctx.adapter.summary}: {len(cfgs)} configurations, {opts.frames} frames after "
        f"{opts.warmup} warm-up{'' if which else ', no peers'}")
    gt = GroundTruth(bench.renderer(True, "ground truth"), gt_density, opts.gt_ss, progress=log)
    records = measure_configs(bench, cfgs, gt, log)
    peer_out = run_peers(bench, base, which, gt, log, errors=not opts.no_errors) if which else None
    ratio_lines, ratios = peer_ratios(peer_out) if peer_out else ([], {})
    f16_probe, cold = f16_and_cold_start(opts, base, f16, log, ratio_lines, ratios)
    if not opts.no_errors:
        mark_pareto(records, base)
    gi = None
    if getattr(opts, "gi_axes", False):
        from wgpu_illum.bench import gi_axes
        gi = gi_axes.measure(bench.renderer(True, "gi axes"), gt, rounds=max(1, opts.frames // 3),
                             ref_budget=opts.ref_budget, seed=opts.seed, density=opts.density, log=log)

    images = peer_out.pop("images", {}) if peer_out else {}
    result = {
        "meta": report.meta(opts, bench.ctx, gt_density),
        "base": dataclasses.asdict(base),
        "configs": records,
        "peers": peer_out,
        "ratios": ratios,
        "cold_start": cold,
        "f16_probe": f16_probe,
    }
    if gi is not None:
        result["gi_axes"] = gi
    result["targets"] = targets.evaluate(ratios, (peer_out or {}).get("repeats"), opts.big_density, base)
    out = sys.stdout
    report.print_report(result, opts, base, gt, ratio_lines, out)
    if gi is not None:
        print("\n" + "\n".join(gi_axes.table_lines(gi)), file=out)
    print(f"\ntargets (issue 18), this run{', with ' + str(opts.repeat) + ' repeats of the head-to-head' if opts.repeat else ''}:",
          file=out)
    for line in targets.lines(result["targets"]):
        print("  " + line, file=out)
    total = time.perf_counter() - t_start
    result["meta"]["total_s"] = total
    if opts.json:
        report.write_json(result, opts.json)
        print(f"\njson: {opts.json}", file=out)
    if opts.plot:
        write_plots(result, images, opts, out)
    print(f"total {total:.0f} s", file=out)
    return result


def run_cli(args) -> int:
    if getattr(args, "replot", None):
        result = json.loads(Path(args.replot).read_text())
        print(plot(result, args.plot or "out/bench.png"))
        if result.get("gi_axes"):
            from wgpu_illum.bench import gi_axes
            p = Path(args.plot or "out/bench.png")
            print(gi_axes.plot(result["gi_axes"], p.with_name(p.stem + "_gi.png")))
        return 0
    try:
        if getattr(args, "raycast", False):
            return run_raycast(args)
        if getattr(args, "shadow_peer", False):
            from wgpu_illum.bench import shadow_peer
            check_options(args)
            return shadow_peer.run_cli(args)
        if getattr(args, "sweep", "") in ("scaling", "scaling-quick") and not getattr(args, "axes", None):
            return run_scaling(args)
        run(args)
    except ValueError as e:
        print(f"wgpu-illum: error: bench: {e}", file=sys.stderr)
        return 2
    return 0


def run_scaling(args) -> int:
    """wgpu-illum bench --sweep scaling|scaling-quick: bench/scaling.py's points, table, JSON and plot."""
    from wgpu_illum.bench import scaling, scaling_report
    check_options(args)
    scaling_report.write(scaling.run(args), args)
    return 0


def run_raycast(args) -> int:
    """wgpu-illum bench --raycast: bench/raycast.py's tables, and its JSON."""
    from wgpu_illum.bench import raycast
    from wgpu_illum.gpu.context import Context
    if args.rays < 1:
        raise ValueError(f"--rays must be >= 1 (got {args.rays})")
    result = raycast.run(Context.default(), size=args.size if args.size != (1024, 1024) else (512, 512),
                         rays=args.rays, rounds=max(1, args.frames // 2))
    path = Path(args.json if args.json != "out/bench.json" else "out/bench-raycast.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=1))
    print(f"JSON: {path}")
    return 0


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from wgpu_illum.core.errors import GPUError, InputError, NoAdapterError
    try:
        return args.func(args)
    except InputError as e:
        print(f"wgpu-illum: error: {e}", file=sys.stderr)
        return 2
    except NoAdapterError as e:
        print(f"wgpu-illum: error: {e}", file=sys.stderr)
        return 3
    except GPUError as e:
        print(f"wgpu-illum: error: {e}", file=sys.stderr)
        return 4


if __name__ == "__main__":
    sys.exit(main())
