"""The bench's report: the table of configurations, the peers' table and ratios as printed, the
JSON's meta block and the JSON file itself."""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from wgpu_illum.bench.accuracy import GT_MAX_PIXELS, GT_MAX_SIDE
from wgpu_illum.bench.configs import Config, sphere_triangles
from wgpu_illum.bench.timing import MEMORY_FRAMES, PEAK_RSS_RESET


F16_NOTE = ("f16 shader arithmetic: the renderer has no f16 pipeline variant (the f16 probe below says why); "
            "rgba16float is measured as an output format")


def fmt_e(x, width=8):
    """An error, 1.2e-03, right-aligned in ``width`` ('-' for None)."""
    return f"{'-':>{width}}" if x is None else f"{x:{width}.1e}"


def fmt_ms(x, width=8):
    """Milliseconds, one decimal below 1000 ('-' for None)."""
    return f"{'-':>{width}}" if x is None else (f"{x:{width}.1f}" if x < 1000 else f"{x:{width}.0f}")


def record_label(rec: dict, base: Config) -> str:
    """A record's label: the configuration's, and for shading = "auto" the modes its objects got
    ('auto 4/255->gouraud,phong')."""
    c = Config(**rec["config"])
    lab = c.label(base)
    if c.shading == "auto" and rec.get("shadings"):
        lab += "->" + ",".join(rec["shadings"])
    return lab


def fmt_mib(x, width=6):
    """MiB, no decimals ('-' for None)."""
    return f"{'-':>{width}}" if x is None else f"{x:{width}.0f}"


def format_table(records, base: Config) -> str:
    """The table of configurations, one line each, P marking the Pareto front."""
    head = (f"{'configuration':42} {'tris':>6} {'size':>9} {'L':>3} {'spec':5} {'format':11} {'AA':>2} | "
            f"{'wall ms':>8} {'min-max':>15} {'GPU ms':>8} {'peak MiB':>8} | {'ref RMS':>8} {'ref max':>8} | "
            f"{'GT RMS':>8} {'GT max':>8} | {'culled':>7} {'cull bd':>8} {'vs exact':>8} | P")
    lines = [head, "-" * len(head)]
    for rec in records:
        c = Config(**rec["config"])
        culled = "-" if c.cull is None or not rec.get("culled") else ",".join(str(n) for n in rec["culled"])
        w = rec["wall_ms"]
        g = rec.get("gpu_ms") or {}
        er, eg = rec.get("err_ref") or {}, rec.get("err_gt") or {}
        spread = f"{w['min']:.0f}-{w['max']:.0f}" if w["n"] else "-"
        tris = rec["sphere_triangles"]
        tris_s = f"{tris / 1e6:.1f}M" if tris >= 1e6 else f"{tris / 1e3:.0f}k"
        lines.append(
            f"{record_label(rec, base)[:42]:42} {tris_s:>6} {f'{c.width}x{c.height}':>9} {c.lights:3d} {c.specular:5} "
            f"{c.effective_format:11} {c.samples:2d} | {fmt_ms(w['median'])} {spread:>15} {fmt_ms(g.get('total'))} "
            f"{fmt_mib(rec.get('peak_rss_mib'), 8)} | "
            f"{fmt_e(er.get('rms'))} {fmt_e(er.get('max'))} | {fmt_e(eg.get('rms'))} {fmt_e(eg.get('max'))} | "
            f"{culled[:7]:>7} {fmt_e(rec.get('cull_bound'))} {fmt_e((rec.get('err_exact') or {}).get('max'))} | "
            f"{'*' if rec.get('pareto') else ''}")
    return "\n".join(lines)


def jsonable(x):
    """``x`` with NumPy scalars as Python ones, tuples as lists, keys as strings and non-finite floats as None."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    return x


def progress_line(i: int, n: int, cfg: Config, rec: dict) -> str:
    """The log line of the ``i``-th of ``n`` configurations once its record is made."""
    w = rec["wall_ms"]
    g = rec.get("gpu_ms") or {}
    er, eg = rec.get("err_ref") or {}, rec.get("err_gt") or {}
    return (f"[{i + 1:2d}/{n}] {cfg.name():58} {w['median']:8.1f} ms (min {w['min']:.1f}, max {w['max']:.1f}, "
            f"n={w['n']}), GPU {fmt_ms(g.get('total'), 0)} ms, err ref {fmt_e(er.get('rms'), 0)}, "
            f"GT {fmt_e(eg.get('rms'), 0)}, peak {fmt_mib(rec.get('peak_rss_mib'), 0)} MiB"
            + ("" if cfg.cull is None else f", cull bound {fmt_e(rec.get('cull_bound'), 0)}")
            + ("" if cfg.shading != "auto" else f", auto -> {','.join(rec['shadings'])}")
            + f"  ({rec['seconds']:.1f} s)")


def meta(opts, ctx, gt_density: str) -> dict:
    """The JSON's meta block: the machine, the options and what each measure means."""
    return {"adapter": ctx.adapter.summary, "features": sorted(ctx.features),
            "adapter_has_shader_f16": "shader-f16" in ctx.adapter.features,
            "f16": F16_NOTE, "python": platform.python_version(), "machine": platform.machine(),
            "cpus": os.cpu_count(), "frames": opts.frames, "warmup": opts.warmup, "gpu_frames": opts.gpu_frames,
            "rounds": opts.rounds, "sweep": None if opts.axes else opts.sweep, "axes": opts.axes,
            "gt": {"density": gt_density, "triangles": sphere_triangles(gt_density), "ss": opts.gt_ss,
                   "max_side": GT_MAX_SIDE, "max_pixels": GT_MAX_PIXELS},
            "ref_budget_pixel_lights": opts.ref_budget,
            "peak_rss": (f"peak_rss_mib: peak RSS of the process over {MEMORY_FRAMES} frames of the configuration "
                         "(VmHWM reset through /proc/self/clear_refs where writable, else the process's peak, "
                         "not resettable: see each record's peak_rss_kind); lavapipe's GPU memory is process "
                         "memory, so this is the frame's whole footprint plus what the process holds"),
            "cull": ("cull: render_frame(light_cull=t), t absolute linear intensity, None = exact; cull_bound = "
                     "max over objects of the renderer's bound on what culling dropped (plan.objects[i]."
                     "cull_error), culled = lights culled per object, err_exact = measured against the exact "
                     "frame (linear, unclamped, covered pixels)"),
            "auto": ("shading = auto: per object Gouraud where its predicted error <= auto_error (None: 1/255), "
                     "else Phong; shadings = the resolved mode per object, auto_predicted = the prediction"),
            "error_domain": "linear RGB clamped to [0, 1]; RMS over channels of the covered pixels",
            "frame": "Renderer.render_frame: render + readback into NumPy (float32)",
            "scene": "bench_scene(): sphere (density axis) + ground plane refined with it (2048 triangles at "
                     "80k), point light with attenuation + spotlight (n > 2: extra dim point lights), viewer local",
            "time": time.strftime("%Y-%m-%d %H:%M:%S")}


def _print_legend(result: dict, opts, gt, out) -> None:
    """What the table's columns mean: the scene, the timing, the errors, the f16 note, memory and culling."""
    m = result["meta"]
    print(f"\nwgpu-illum bench on {m['adapter']} ({os.cpu_count()} CPUs)", file=out)
    print("scene: sphere (tris column) on a ground plane refined with it (2048 triangles at 80k), point light with "
          "attenuation + spotlight; "
          "frame = render + readback into NumPy", file=out)
    print(f"wall ms: median of {opts.frames} frames after {opts.warmup} warm-up, min-max spread; GPU ms: timestamp "
          f"queries, median of {opts.gpu_frames} separate frames", file=out)
    if not opts.no_errors:
        gts = sorted({(k[0], k[1], v["ss"]) for k, v in gt._cache.items()})
        print(f"errors on linear RGB clamped to [0, 1], RMS and max over covered pixels: ref = vs the float64 twin "
              f"(reshade of the frame's visibility buffer, <= {opts.ref_budget:,} pixel-lights sampled); "
              f"GT = vs per-fragment Phong of the {m['gt']['density']} sphere, supersampled "
              + ", ".join(f"{k}x{k} at {w}x{h}" for w, h, k in gts), file=out)
    print(f"{F16_NOTE} (adapter shader-f16: {'yes' if m['adapter_has_shader_f16'] else 'no'})", file=out)
    if result["f16_probe"] is not None:
        from wgpu_illum.bench.f16probe import summary as f16_summary
        print(f16_summary(result["f16_probe"]), file=out)
    records = result["configs"]
    kinds = sorted({r.get("peak_rss_kind") for r in records if r.get("peak_rss_kind")})
    print(f"peak MiB: peak RSS during {MEMORY_FRAMES} frames of each configuration ("
          + ("; ".join(PEAK_RSS_RESET.split(": ")[0] if k == PEAK_RSS_RESET else k for k in kinds) or "-")
          + "); lavapipe's GPU memory is process memory", file=out)
    if any(Config(**r["config"]).cull is not None for r in records):
        print("culled: lights culled per object (sphere, ground); cull bd: the renderer's bound on what culling "
              "dropped (max over objects); vs exact: measured max against the exact frame", file=out)


def _print_peers(peer_out: dict, base: Config, opts, out) -> None:
    """The peers' table: each contestant's times and group, the unavailable ones, the peers' errors."""
    print(f"\npeers on the bench scene ({base.width}x{base.height}, {base.density} sphere), {opts.rounds} "
          f"interleaved rounds (shuffled) after {opts.warmup} warm-up, within each comparison group:", file=out)
    print(f"{'contestant':34} {'median ms':>10} {'min':>8} {'max':>8} {'IQR':>14}  {'GPU ms':>7}  group", file=out)
    for name, c in peer_out["contestants"].items():
        w = c["wall_ms"]
        gpu = c.get("gpu_ms")
        print(f"{name:34} {fmt_ms(w['median'], 10)} {fmt_ms(w['min'])} {fmt_ms(w['max'])} "
              f"{w['q1']:6.1f}-{w['q3']:<7.1f}  {fmt_ms(gpu, 7) if gpu is not None else '':>7}  "
              f"{c.get('group', 'apart (informative)')}", file=out)
    for name, why in peer_out["unavailable"].items():
        print(f"{name:34} unavailable: {why}", file=out)
    for name, e in peer_out["errors"].items():
        parts = [f"{k} RMS {v['rms']:.2e} max {v['max']:.2e}" for k, v in e.items() if v and v.get("rms") is not None]
        print(f"error of {name}: " + "; ".join(parts), file=out)


def print_report(result: dict, opts, base: Config, gt, ratio_lines: list, out) -> None:
    """The report on ``out``: the legend, the table of configurations, the peers and the ratios."""
    _print_legend(result, opts, gt, out)
    print(file=out)
    print(format_table(result["configs"], base), file=out)
    if not opts.no_errors:
        print("P: on the Pareto front of wall time vs GT error (no configuration of the same image - lights, "
              "specular model, size - both faster and more accurate)",
              file=out)
    if result["peers"]:
        _print_peers(result["peers"], base, opts, out)
    if ratio_lines:
        print("\nratios (same run):", file=out)
        for line in ratio_lines:
            print("  " + line, file=out)


def write_json(result: dict, path) -> None:
    """``result`` (made JSON-able) into ``path``, atomically (a temporary file beside it, then renamed)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(str(path) + ".tmp")
    tmp.write_text(json.dumps(jsonable(result), indent=1))
    os.replace(tmp, path)
