"""The bench's plot: speed against error (against the ground truth and against the float64 twin)
with the Pareto front, the cost-scaling panels with peak memory, the light-culling panel, and the
peers' images side by side."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from wgpu_illum.bench.configs import SHADINGS, Config, fmt_cull, image_base, pareto_front, same_image, scene_triangles
from wgpu_illum.bench.report import record_label


COLORS = {"flat": "tab:orange", "gouraud": "tab:green", "phong": "tab:blue",
          "auto": "tab:brown"}             # not purple: the NumPy float64 reference peer is purple
COLOR_TEXT = {"auto": "auto (Gouraud or Phong per object, by budget)"}
MARKERS = {"density": "o", "samples": "s", "format": "D", "lights": "^", "specular": "v", "size": "P",
           "specialise": "X", "cull": "<", "flat_varyings": "*", "rt_samples": "p"}
MARKER_TEXT = {"density": "sphere density", "samples": "MSAA 4", "format": "output format", "lights": "lights",
               "specular": "specular model", "size": "resolution", "specialise": "all-features pipeline",
               "cull": "light culling", "flat_varyings": "lights and material per fragment from uniforms",
               "rt_samples": "ray traced, samples per pixel"}


def _place_labels(ax, items, fontsize=7.5, avoid=()):
    """Annotate points without overlaps: each label takes the first of a few offsets around its
    point whose box overlaps no label placed before (and stays inside the axes); else the last."""
    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    placed = [a.get_window_extent(renderer) for a in avoid]
    axbox = ax.get_window_extent(renderer)
    offsets = [(5, 4), (5, -11), (-5, 4), (-5, -11), (6, 14), (6, -21), (-6, 14), (-6, -21), (12, -4), (-12, -4),
               (8, 25), (8, -32), (-8, 25), (-8, -32)]
    for x, y, text, bold in sorted(items, key=lambda t: (not t[3], t[1])):
        best = None
        for dx, dy in offsets:
            ann = ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points", fontsize=fontsize,
                              ha="left" if dx >= 0 else "right", fontweight="bold" if bold else "normal",
                              color="black" if bold else "0.25", zorder=4)
            bb = ann.get_window_extent(renderer).expanded(1.02, 1.08)
            inside = axbox.x0 <= bb.x0 and bb.x1 <= axbox.x1 and axbox.y0 <= bb.y0 and bb.y1 <= axbox.y1
            if inside and not any(bb.overlaps(o) for o in placed):
                best = (ann, bb)
                break
            ann.remove()
        if best is None:
            ann = ax.annotate(text, (x, y), xytext=(5, 4), textcoords="offset points", fontsize=fontsize - 1,
                              color="0.45", zorder=4)
            best = (ann, ann.get_window_extent(renderer))
        placed.append(best[1])


def _logfmt(ax):
    """Plain numbers on a log y axis: the decades, and the 2s and 5s between them (every minor
    tick where the axis spans less than 3x, else a narrow range would show no number)."""
    from matplotlib.ticker import FuncFormatter

    def minor(v, _):
        lo, hi = sorted(ax.get_ylim())
        return f"{v:g}" if (lo > 0 and hi / lo < 3) or f"{v:.0e}"[0] in "25" else ""
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(FuncFormatter(minor))


def cull_panel(ax, recs: list, base: Config) -> None:
    """Light culling: wall ms against the error vs the float64 twin (which shades every light), one
    line per configuration from exact through the thresholds, each point labelled."""
    from matplotlib.ticker import FuncFormatter
    groups: dict = {}
    for r in recs:
        c = Config(**r["config"])
        groups.setdefault(c.replace(cull=None), []).append((c.cull, r))
    items, pts = [], []
    for key, rows in groups.items():
        if all(t is None for t, _ in rows):
            continue
        rows.sort(key=lambda tr: -1.0 if tr[0] is None else tr[0])
        line = []
        for t, r in rows:
            x = (r.get("err_ref") or {}).get("rms")
            y = r["wall_ms"]["median"]
            line.append((x, y))
            n = r.get("culled") or []
            text = record_label(r, base) + " exact" if t is None else \
                f"cull {fmt_cull(t)} ({','.join(map(str, n)) if any(n) else 'none'} culled)"
            items.append((x, y, text, t is None, key.shading))
        pts.append((key.shading, line))
    xs = [x for _, line in pts for x, _ in line if x is not None and x > 0]
    zero_x = min(xs) / 3 if xs else 1e-9
    label_items = []
    for shading, line in pts:
        line = [((x if x > 0 else zero_x), y) for x, y in line if x is not None]
        if line:
            ax.plot([x for x, _ in line], [y for _, y in line], "-", color=COLORS.get(shading, "k"), lw=1.2, alpha=0.6,
                    zorder=2)
    for x, y, text, exact, shading in items:
        if x is None:
            continue
        x = x if x > 0 else zero_x
        ax.scatter([x], [y], c=COLORS.get(shading, "k"), marker="o" if exact else MARKERS["cull"], s=40, zorder=3)
        label_items.append((x, y, text, exact))
    ax.set_xscale("log")
    ax.set_yscale("log")
    _logfmt(ax)
    ax.xaxis.set_major_formatter(FuncFormatter(_exp_label))
    ax.tick_params(axis="both", which="both", labelsize=7.5)
    ax.set_xlabel("RMS error vs the float64 twin, all lights (log)", fontsize=9)
    ax.set_ylabel("wall ms, median", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.set_title("light culling: exact, then each threshold", fontsize=10)
    ax.autoscale_view()
    ax.margins(x=0.25, y=0.2)
    ax.figure.canvas.draw()
    _place_labels(ax, label_items, fontsize=7)


PEER_LINES = {"pygfx": ("--", "pygfx MeshPhong, same pixels (time only: its own light model)"),
              "pygfx (defaults)": (":", "pygfx MeshPhong, its defaults: 2x2 SSAA + DDAA (time only)"),
              "fill floor": ("-.", "fill-rate floor: constant colour, same geometry, + readback")}


def _exp_label(v, _=None) -> str:
    """A log axis's tick as 1e-3 (not 1e-03)."""
    return f"{v:.0e}".replace("e-0", "e-")


def _front_points(group: list, key: str, base: Config, img: Config, peers_c: dict, peer_err: dict, on_base: bool):
    """The points of one speed-vs-error panel: (error, ms), label and (colour, marker) per
    configuration of the image, and beside the bench image the peers whose image is our model's."""
    pts, labels, styles = [], [], []
    for rec in group:
        c = Config(**rec["config"])
        pts.append(((rec.get(key) or {}).get("rms"), rec["wall_ms"]["median"]))
        labels.append(record_label(rec, base))
        styles.append((COLORS.get(c.shading, "k"), MARKERS[c.varied(img)]))
    if key == "err_gt" and on_base:       # peers whose image is our model's
        for name, col, marker in (("Mesa GL", "black", "*"), ("NumPy float64 reference", "tab:purple", "h")):
            if name in peer_err and name in peers_c:
                pts.append((peer_err[name]["vs_gt"]["rms"], peers_c[name]["wall_ms"]["median"]))
                labels.append(name + (" Gouraud" if name == "Mesa GL" else ""))
                styles.append((col, marker))
    xs = [p[0] for p in pts if p[0] is not None and p[0] > 0]
    zero_x = min(xs) / 3 if xs else 1e-9          # an exact 0 error is drawn at the left edge
    pts = [((p[0] if p[0] is None or p[0] > 0 else zero_x), p[1]) for p in pts]
    return pts, labels, styles


def _draw_front(ax, pts: list, labels: list, styles: list) -> list:
    """Scatter the points, ring and join the Pareto front in red; returns the label items."""
    front = pareto_front(pts)
    items = []
    for (x, y), lab, (col, mk), f in zip(pts, labels, styles, front):
        if x is None:
            continue
        ax.scatter([x], [y], c=col, marker=mk, s=160 if mk == "*" else 60, zorder=3,
                   edgecolors="crimson" if f else "none", linewidths=2.2 if f else 0)
        items.append((x, y, lab, f))
    fp = sorted((p for p, f in zip(pts, front) if f), key=lambda p: p[0])
    if fp:
        sx, sy = [fp[0][0]], [fp[0][1]]
        for x, y in fp[1:]:
            sx += [x, x]
            sy += [sy[-1], y]
        ax.plot(sx, sy, color="crimson", lw=1.8, alpha=0.7, zorder=2)
    return items


def _peer_time_lines(ax, peers_c: dict) -> list:
    """Horizontal lines at the peers timed without a comparable error (pygfx, the floor); their labels."""
    line_labels = []
    for name, (ls, txt) in PEER_LINES.items():
        if name in peers_c and peers_c[name]["wall_ms"]["n"]:
            y = peers_c[name]["wall_ms"]["median"]
            ax.axhline(y, color="0.45", ls=ls, lw=1.2, zorder=1)
            line_labels.append(ax.annotate(
                f"{txt}: {y:.0f} ms", (0.99, y), xycoords=("axes fraction", "data"), xytext=(0, 3),
                textcoords="offset points", fontsize=8, color="0.3", ha="right", zorder=2,
                bbox={"fc": "white", "ec": "none", "alpha": 0.75, "pad": 0.5}))
    return line_labels


def front_panel(ax, key: str, xlabel: str, title: str, result: dict, img: Config) -> None:
    """One speed-vs-error panel (``key``: err_gt or err_ref) of the configurations rendering ``img``."""
    from matplotlib.ticker import FuncFormatter
    base = Config(**result["base"])
    peers_c = (result.get("peers") or {}).get("contestants", {})
    peer_err = (result.get("peers") or {}).get("errors", {})
    on_base = img == base               # the peers render the bench image: drawn only beside it
    group = [r for r in result["configs"] if same_image(Config(**r["config"]), img)]
    items = _draw_front(ax, *_front_points(group, key, base, img, peers_c, peer_err, on_base))
    line_labels = _peer_time_lines(ax, peers_c) if on_base else []
    ax.set_xscale("log")
    ax.set_yscale("log")
    _logfmt(ax)
    ax.xaxis.set_major_formatter(FuncFormatter(_exp_label))
    ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _: _exp_label(v) if f"{v:.0e}"[0] in "25" else ""))
    ax.tick_params(axis="x", which="minor", labelsize=7.5)
    ax.set_xlabel(xlabel + " (log)")
    ax.set_ylabel("wall ms per frame: render + readback into NumPy, median (log)")
    ax.grid(True, which="both", alpha=0.25)
    ax.set_title(title + "; Pareto front in red", fontsize=10)
    ax.autoscale_view()
    ax.figure.canvas.draw()
    _place_labels(ax, items, avoid=line_labels)


def _scaling_rows(recs: list, base: Config, axis: tuple, xval, shading: str) -> list:
    """(x, wall ms, peak MiB) of the configurations of ``shading`` that differ from base only in ``axis``."""
    rows = []
    for r in recs:
        c = Config(**r["config"])
        others = dataclasses.replace(c, **{k: getattr(base, k) for k in axis})
        if c.shading == shading and others == base.replace(shading=shading):
            rows.append((xval(c), r["wall_ms"]["median"], r.get("peak_rss_mib")))
    return sorted(rows)


def scaling_panel(ax, recs: list, base: Config, axis: tuple, xval, xlabel: str) -> None:
    """Cost scaling along one axis (the others at the base), per shading mode, with the peak memory
    dotted on a second axis."""
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FuncFormatter, NullFormatter
    xs_all = set()
    mem = []
    for shading in SHADINGS:
        rows = _scaling_rows(recs, base, axis, xval, shading)
        if len(rows) >= 2:
            xs_all.update(x for x, _, _ in rows)
            ax.plot([x for x, _, _ in rows], [y for _, y, _ in rows], "o-", color=COLORS[shading], label=shading)
            m = [(x, v) for x, _, v in rows if v is not None]
            if len(m) >= 2:
                mem.append((shading, m))
    if mem:    # peak memory on a second axis, dotted
        ax2 = ax.twinx()
        for shading, m in mem:
            ax2.plot([x for x, _ in m], [v for _, v in m], ":", marker=".", color=COLORS[shading], alpha=0.75)
        ax2.set_ylabel("peak RSS MiB (dotted)", fontsize=8)
        ax2.tick_params(axis="y", labelsize=7.5)
        ax2.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.0f}"))
    ax.set_xscale("log")
    ax.set_yscale("log")
    _logfmt(ax)
    if xs_all:
        ax.set_xticks(sorted(xs_all))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.2g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel(xlabel, fontsize=9)
    ax.set_ylabel("wall ms, median", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    if ax.get_lines():
        h, _ = ax.get_legend_handles_labels()
        if mem:
            h = h + [Line2D([], [], color="0.4", ls=":", marker=".", label="peak RSS (right axis)")]
        ax.legend(handles=h, fontsize=8, loc="upper left")
    else:
        ax.text(0.5, 0.5, "not in this sweep", transform=ax.transAxes, ha="center", color="0.5")


def _legend(fig, recs: list) -> None:
    """The figure's legend: colours per shading mode, markers per varied axis, the peers, the front."""
    from matplotlib.lines import Line2D
    shown = {Config(**r["config"]).shading for r in recs}
    handles = [Line2D([], [], color=c, marker="o", ls="none", label=COLOR_TEXT.get(s, s)) for s, c in COLORS.items()
               if s in SHADINGS or s in shown]
    handles += [Line2D([], [], color="0.4", marker=m, ls="none", label=f"varied: {MARKER_TEXT[k]}")
                for k, m in MARKERS.items() if k not in ("lights", "specular", "size")]
    handles += [Line2D([], [], color="black", marker="*", ls="none", markersize=11, label="Mesa GL fixed-function (Gouraud)"),
                Line2D([], [], color="tab:purple", marker="h", ls="none", label="NumPy float64 reference"),
                Line2D([], [], color="crimson", lw=1.8, marker="o", mfc="none", mec="crimson",
                       label="Pareto front (red ring: on it)")]
    fig.legend(handles=handles, loc="lower center", ncol=6, fontsize=9, frameon=False)


def plot(result: dict, path: str) -> str:
    """Speed vs error (two panels: against the ground truth, against the float64 twin), the Pareto
    front of the bench image's configurations marked; three scaling panels (lights, pixels, triangles) with the
    peak memory on a second axis; and, where the sweep culls lights, speed vs error per threshold."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    base = Config(**result["base"])
    recs = result["configs"]
    has_cull = any(Config(**r["config"]).cull is not None for r in recs)
    has_mem = any(r.get("peak_rss_mib") is not None for r in recs)
    rows = 4 if has_cull else 3
    fig = plt.figure(figsize=(21, 14.5 if has_cull else 12), dpi=100)
    gs = fig.add_gridspec(rows, 3, width_ratios=(1.0, 1.0, 0.62), hspace=0.5 if has_cull else 0.42,
                          wspace=0.22 if has_mem else 0.18)
    ax_gt, ax_ref = fig.add_subplot(gs[:, 0]), fig.add_subplot(gs[:, 1])
    ax_l, ax_p, ax_t = fig.add_subplot(gs[0, 2]), fig.add_subplot(gs[1, 2]), fig.add_subplot(gs[2, 2])
    ax_c = fig.add_subplot(gs[3, 2]) if has_cull else None
    fig.canvas.draw()

    img = image_base(recs, base)       # base, unless no configuration renders the bench image
    front_panel(ax_gt, "err_gt", "RMS error vs ground truth (per-fragment Phong, densest sphere, supersampled)",
                "the error a user sees: tessellation, aliasing, shading, format", result, img)
    front_panel(ax_ref, "err_ref", "RMS error vs the float64 twin at the same resolution and coverage",
                "shading arithmetic and output format only", result, img)
    # scaling panels: one axis at a time, the others at the base
    scaling_panel(ax_l, recs, base, ("lights",), lambda c: c.lights, "number of lights (base scene otherwise)")
    ax_l.set_title("cost scaling", fontsize=10)
    scaling_panel(ax_p, recs, base, ("width", "height"), lambda c: c.width * c.height / 1e6,
                  "megapixels (base scene otherwise)")
    scaling_panel(ax_t, recs, base, ("density",), lambda c: scene_triangles(c.density) / 1e3,
                  "thousand triangles, sphere + ground (base scene otherwise)")
    if ax_c is not None:
        cull_panel(ax_c, recs, base)
    _legend(fig, recs)
    m = result["meta"]
    fig.suptitle(f"wgpu-illum bench on {m['adapter']}: the {'bench ' if img == base else ''}image ({img.width}x{img.height}, "
                 f"sphere {base.density} triangles on a ground plane, {img.lights} lights, {img.specular}) per shading "
                 f"mode, density, format, MSAA{', light culling' if has_cull else ''};\n{m['frames']} frames per point "
                 f"in interleaved rounds after {m['warmup']} warm-up, medians", fontsize=11)
    fig.subplots_adjust(left=0.045, right=0.965 if has_mem else 0.99, top=0.92 if not has_cull else 0.93,
                        bottom=0.10 if not has_cull else 0.09)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_peer_images(images: dict, path: str) -> str | None:
    """The peers' images side by side (sRGB-encoded for the screen), for a look."""
    if not images:
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from wgpu_illum.images.color import linear_to_srgb
    n = len(images)
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 4.0), dpi=100)
    axes = np.atleast_1d(axes)
    for ax, (name, img) in zip(axes, images.items()):
        img = np.asarray(img)
        shown = img if img.dtype == np.uint8 else linear_to_srgb(np.clip(img, 0, 1))
        ax.imshow(shown)
        ax.set_title(name, fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
