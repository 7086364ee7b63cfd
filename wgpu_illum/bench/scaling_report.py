"""The scaling sweep's outputs (bench/scaling.py): the progress lines, the markdown table with the
fitted slopes, the JSON and the plot (cost against pixels x lights for Phong and vertices x lights
for Gouraud, the peers on the same points, and the peak RSS and GPU memory under them)."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

from wgpu_illum.bench.scaling import AXES, MAIN_AXES, fmt_slope, peer_text
from wgpu_illum.core.paths import save_figure

COLORS = {"phong": "tab:blue", "gouraud": "tab:green"}
PEER_COLOR = {"pygfx": "tab:red", "Mesa GL (cull)": "black"}
FAMILY_MARKERS = {"bench": "*", "pixels": "o", "lights": "^", "vertices": "s", "corner": "D"}


def _size(rec: dict) -> str:
    c = rec["config"]
    return f"{c['width']}x{c['height']}"


def markdown(result: dict) -> str:
    """The table of points and the slopes, in markdown."""
    m = result["meta"]
    la = m.get("load_average")
    lines = [f"# Scaling sweep `{m['sweep']}` ({m['time']}, {len(result['records'])} points in {m['seconds']:.0f} s, "
             f"{m['cpus']} CPUs" + (f", load average {la[0]:.2f} at the end" if la else "") + ")", "",
             "Each point in a fresh process: rgba8unorm into a uint8 array (the peers' delivery); wall ms = median of "
             f"n frames after the first (n from a {m['budget_s']} s budget, at most {m['max_frames']}); cpu ms = "
             "process time per frame (lavapipe's threads included). " + m["memory"] + ".", "",
             "| mode | axis | size | MP | triangles | vertices | lights | n | wall ms (min-max) | cpu ms | "
             "peak RSS MiB (base) | GPU MiB | peer on the same point |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["records"]:
        c, w = r["config"], r["wall_ms"]
        lines.append(f"| {c['shading']} | {r['family']} | {_size(r)} | {r['pixels'] / 1e6:.2f} | {r['triangles']:,} | "
                     f"{r['vertices']:,} | {c['lights']} | {w['n']} | {w['median']:.1f} ({w['min']:.1f}-{w['max']:.1f}) | "
                     f"{r['cpu_ms']['median']:.1f} | {r['peak_rss_mib']:.0f} ({r['base_rss_mib']:.0f}) | "
                     f"{r['gpu_peak_mib']:.1f} | {peer_text(r)} |")
    for f in result.get("failed") or []:
        lines.append(f"| {f['name']} | {f['family']} | FAILED: {f['error'][:120]} |")
    lines += ["", "Fitted exponents, log-log least squares (+- one standard error from the residuals): *joint* "
                  "over all the mode's points at once, *axis* over that axis's points (the bench point included); "
                  "of the wall time, and of the process time (cpu), which a loaded machine inflates less.", "",
              "| mode | time | fit | " + " | ".join(AXES) + " | points | rms log residual |",
              "|---|---|---|" + "---|" * len(AXES) + "---|---|"]
    for key, label in (("fits", "wall"), ("fits_cpu", "cpu")):
        for shading, f in (result.get(key) or {}).items():
            j = f["joint"]
            if j:
                lines.append(f"| {shading} | {label} | joint | " + " | ".join(fmt_slope(j, a) for a in AXES)
                             + f" | {j['n']} | {j['rms_log_residual']:.3f} |")
            cells = [fmt_slope(f["per_axis"].get(a), a) for a in AXES]
            ns = "/".join(str(f["per_axis"][a]["n"]) if f["per_axis"].get(a) else "-" for a in AXES)
            lines.append(f"| {shading} | {label} | axis | " + " | ".join(cells) + f" | {ns} | - |")
    lines.append("")
    return "\n".join(lines)


def _x(rec: dict, shading: str) -> float:
    a1, a2 = MAIN_AXES[shading]
    v = {"pixels": rec["pixels"], "vertices": rec["vertices"], "lights": rec["config"]["lights"]}
    return float(v[a1] * v[a2])


def plot(result: dict, path: str) -> str:
    """Two columns (Phong: x = pixels x lights; Gouraud: x = vertices x lights): the wall time per
    point (marker: the axis it lies on) with the peer's on the same points, and under it the peak
    RSS and the GPU memory."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    fig, axes = plt.subplots(2, 2, figsize=(15, 10.5), dpi=100, sharex="col", gridspec_kw={"height_ratios": (1.6, 1)})
    for col, shading in enumerate(MAIN_AXES):
        a1, a2 = MAIN_AXES[shading]
        recs = sorted((r for r in result["records"] if r["config"]["shading"] == shading), key=lambda r: _x(r, shading))
        ax, axm = axes[0, col], axes[1, col]
        for r in recs:
            x = _x(r, shading)
            ax.scatter([x], [r["wall_ms"]["median"]], color=COLORS[shading], marker=FAMILY_MARKERS[r["family"]],
                       s=120 if r["family"] == "bench" else 45, zorder=3)
            ax.plot([x, x], [r["wall_ms"]["min"], r["wall_ms"]["max"]], color=COLORS[shading], lw=1, alpha=0.6)
            c = r["config"]
            lab = (f"{c['width']}x{c['height']} L{c['lights']}" if shading == "phong"
                   else f"{r['triangles'] / 1e3:.0f}k L{c['lights']}")
            ax.annotate(lab, (x, r["wall_ms"]["median"]), xytext=(4, -10), textcoords="offset points", fontsize=7,
                        color="0.3")
            p = r.get("peer")
            if p and "wall_ms" in p:
                ax.scatter([x], [p["wall_ms"]["median"]], facecolors="none", edgecolors=PEER_COLOR[p["name"]],
                           marker=FAMILY_MARKERS[r["family"]], s=60, linewidths=1.5, zorder=3)
                ax.plot([x, x], [p["ours_wall_ms"]["median"], p["wall_ms"]["median"]], color=PEER_COLOR[p["name"]],
                        lw=0.6, ls=":", zorder=2)
            axm.scatter([x], [r["peak_rss_mib"]], color=COLORS[shading], marker=FAMILY_MARKERS[r["family"]], s=35)
            axm.scatter([x], [max(r["gpu_peak_mib"], 1e-3)], facecolors="none", edgecolors=COLORS[shading],
                        marker=FAMILY_MARKERS[r["family"]], s=35)
        f = result["fits"].get(shading) or {}
        j = f.get("joint")
        slopes = ", ".join(f"{a} {fmt_slope(j, a)}" for a in AXES if j and a in j["slopes"])
        ax.set_title(f"{shading}: wall ms against {a1} x {a2} (log-log)\njoint fit exponents: {slopes}", fontsize=10)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylabel("wall ms per frame (median, min-max bar)")
        ax.grid(True, which="both", alpha=0.25)
        peer = next((r["peer"]["name"] for r in recs if r.get("peer")), None)
        h = [Line2D([], [], color=COLORS[shading], marker=m, ls="none", label=f"ours, {k} axis" if k not in ("bench", "corner")
                    else ("ours, bench point" if k == "bench" else "ours, corner")) for k, m in FAMILY_MARKERS.items()
             if any(r["family"] == k for r in recs)]
        if peer:
            h.append(Line2D([], [], color=PEER_COLOR[peer], marker="o", mfc="none", ls="none",
                            label=f"{peer}, same point (where it runs)"))
        ax.legend(handles=h, fontsize=8, loc="best")
        axm.set_xscale("log")
        axm.set_yscale("log")
        axm.set_xlabel(f"{a1} x {a2}")
        axm.set_ylabel("MiB (log)")
        axm.grid(True, which="both", alpha=0.25)
        axm.legend(handles=[Line2D([], [], color=COLORS[shading], marker="o", ls="none", label="peak RSS of the process"),
                            Line2D([], [], color=COLORS[shading], marker="o", mfc="none", ls="none",
                                   label="GPU memory held at most (buffers + textures; host memory on lavapipe)")],
                   fontsize=8, loc="best")
    m = result["meta"]
    fig.suptitle(f"wgpu-illum scaling sweep `{m['sweep']}`: {len(result['records'])} points, each in a fresh process, "
                 "rgba8unorm into uint8", fontsize=11)
    fig.tight_layout()
    return save_figure(fig, path)


def paths(opts) -> dict:
    """bench-scaling(.json, .md, .png) (or bench-scaling-quick...) beside ``opts.json``."""
    folder = Path(opts.json).parent if opts.json else Path("out")
    stem = "bench-" + opts.sweep
    return {k: folder / f"{stem}.{k}" for k in ("json", "md", "png")}


def write(result: dict, opts) -> None:
    """The JSON, the markdown table and (with matplotlib) the plot, each written atomically."""
    from wgpu_illum.bench.report import write_json
    p = paths(opts)
    write_json(result, p["json"])
    md = markdown(result)
    p["md"].parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(str(p["md"]) + ".tmp")
    tmp.write_text(md)
    os.replace(tmp, p["md"])
    print(md)
    print(f"json: {p['json']}\ntable: {p['md']}")
    if getattr(opts, "plot", "") == "":
        return
    if importlib.util.find_spec("matplotlib") is None:
        print("plot: matplotlib not installed (pip install matplotlib); no plot")
        return
    print(f"plot: {plot(result, p['png'])}")
