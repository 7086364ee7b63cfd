"""Conformance figures and the report: how far GPU values are from their float64 twin, against
per-value bounds; the heat map of err/bound; the report's JSON and Markdown.

Every measured figure is printed beside its tolerance, the same figure computed from the bound:

=================  ======================================  ===========================================
figure             measured                                tolerance (from the per-value bound B)
=================  ======================================  ===========================================
max abs            max |g - r|                             max B
max rel            max |g - r| / |r| (|r| >= 1e-3 max|r|)  max B / |r| over the same values
max ULP            max |g - r| / ulp32(r) (same values)    max B / ulp32(r)
RMS                sqrt(mean (g - r)^2)                    sqrt(mean B^2)
over tolerance     share of values with |g - r| > B        0
err/bound          max |g - r| / B                         1
FLIP (images)      mean FLIP(r, g), LDR, sRGB, clamped     max(mean FLIP(r, r + B), mean FLIP(r, r - B))
=================  ======================================  ===========================================
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

FLT_MIN = np.float32(1.1754944e-38)


# -- figures --------------------------------------------------------------------------------------

@dataclass
class Figures:
    n: int
    max_abs: float
    max_abs_tol: float
    max_rel: float
    max_rel_tol: float
    max_ulp: float
    max_ulp_tol: float
    rms: float
    rms_tol: float
    over: float              # share of values over their bound
    worst_ratio: float       # max err / bound (<= 1 conforms)
    flip: float | None = None
    flip_tol: float | None = None

    @property
    def ok(self) -> bool:
        return self.over == 0 and self.worst_ratio <= 1 and (self.flip is None or self.flip <= self.flip_tol + 1e-12)


def ulp32(x) -> np.ndarray:
    """The spacing of float32 at |x| (at least that of the smallest normal)."""
    return np.spacing(np.maximum(np.abs(np.asarray(x)).astype(np.float32), FLT_MIN)).astype(np.float64)


def figures(g, r, bound) -> Figures:
    """Figures of GPU values ``g`` against float64 ``r`` with absolute bounds ``bound`` (same shape)."""
    g = np.asarray(g, np.float64).ravel()
    r = np.asarray(r, np.float64).ravel()
    b = np.asarray(bound, np.float64).ravel()
    if g.size == 0:
        return Figures(0, *([0.0] * 10))
    err = np.abs(g - r)
    mag = np.abs(r)
    big = mag >= 1e-3 * max(mag.max(), 1e-300)
    rel = np.where(big, err / np.maximum(mag, 1e-300), 0.0)
    rel_tol = np.where(big, b / np.maximum(mag, 1e-300), 0.0)
    u = ulp32(r)
    ulps = np.where(big, err / u, 0.0)
    ulps_tol = np.where(big, np.minimum(b, 1e30) / u, 0.0)
    ratio = err / np.maximum(b, 1e-300)
    return Figures(int(g.size), float(err.max()), float(b.max()), float(rel.max()), float(rel_tol.max()),
                   float(ulps.max()), float(ulps_tol.max()),
                   float(np.sqrt(np.mean(err ** 2))), float(np.sqrt(np.mean(np.minimum(b, 1e30) ** 2))),
                   float((err > b).mean()), float(ratio.max()))


def flip_mean(reference_rgb, test_rgb) -> float | None:
    """Mean LDR FLIP between two linear images (sRGB-encoded and clamped first); None without
    the flip-evaluator package."""
    try:
        import flip_evaluator as flip
    except ImportError:
        return None
    from wgpu_illum.images.color import linear_to_srgb
    r = np.ascontiguousarray(linear_to_srgb(reference_rgb), dtype=np.float32)
    t = np.ascontiguousarray(linear_to_srgb(test_rgb), dtype=np.float32)
    _, mean, _ = flip.evaluate(r, t, "LDR", inputsRGB=True, applyMagma=False)
    return float(mean)


# -- heat maps ------------------------------------------------------------------------------------

_RAMP = np.array([[0.05, 0.05, 0.3], [0.0, 0.4, 1.0], [0.0, 0.9, 0.4], [1.0, 0.9, 0.0], [1.0, 0.1, 0.0]])


def heatmap_rgba(ratio: np.ndarray, covered: np.ndarray, partial: np.ndarray | None = None) -> np.ndarray:
    """err/bound (H, W) as a linear RGBA heat map: log scale, dark blue 1e-4, green 1e-2, red 1
    (= the bound), white above the bound; grey where ``partial`` (not held to the bound), black
    where not covered."""
    from wgpu_illum.images.color import srgb_to_linear
    q = np.asarray(ratio, np.float64)
    t = np.clip((np.log10(np.maximum(q, 1e-12)) + 4.0) / 4.0, 0.0, 1.0)
    k = t * (len(_RAMP) - 1)
    i0 = np.minimum(k.astype(int), len(_RAMP) - 2)
    f = (k - i0)[..., None]
    rgb = _RAMP[i0] * (1 - f) + _RAMP[i0 + 1] * f
    rgb[q > 1] = 1.0
    if partial is not None:
        rgb[partial] = 0.45
    rgb[~covered] = 0.0
    return np.concatenate([srgb_to_linear(rgb), np.ones(q.shape + (1,))], -1).astype(np.float32)


# -- the report -----------------------------------------------------------------------------------

@dataclass
class Report:
    terms: dict = field(default_factory=dict)
    images: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)
    adapter: str = ""

    @property
    def ok(self) -> bool:
        terms_ok = all(f.ok for v in self.terms.values() for k, f in v.items() if not k.startswith("_"))
        nonfinite = sum(v["_meta"]["nonfinite"] for v in self.terms.values())
        return terms_ok and nonfinite == 0 and all(r.ok for r in self.images)

    def to_json(self) -> dict:
        terms = {v: {k: (asdict(f) if isinstance(f, Figures) else f) for k, f in d.items()} for v, d in self.terms.items()}
        images = [dict(asdict(r), ok=r.ok) for r in self.images]
        return {"adapter": self.adapter, "ok": self.ok, "terms": terms, "images": images, **self.extra}


def table_figure(x) -> str:
    """A figure in the report's Markdown tables: floats to 3 significant digits, '-' where none."""
    if x is None:
        return "-"
    return f"{x:.3g}" if isinstance(x, float) else str(x)


def format_terms(report: Report) -> str:
    lines = ["| viewer | term | values | max abs (tol) | max rel (tol) | max ULP (tol) | RMS (tol) | over | err/bound | ok |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for v, d in report.terms.items():
        for k, f in d.items():
            if k.startswith("_"):
                continue
            lines.append(f"| {v} | {k} | {f.n} | {table_figure(f.max_abs)} ({table_figure(f.max_abs_tol)}) | {table_figure(f.max_rel)} "
                         f"({table_figure(f.max_rel_tol)}) | {table_figure(f.max_ulp)} ({table_figure(f.max_ulp_tol)}) | {table_figure(f.rms)} "
                         f"({table_figure(f.rms_tol)}) | {table_figure(f.over)} | {f.worst_ratio:.3f} | {'yes' if f.ok else 'NO'} |")
    return "\n".join(lines)


def format_images(report: Report) -> str:
    lines = ["| case | shading | full / partial / empty px | coverage mismatches | max abs (tol) | max rel (tol) | "
             "max ULP (tol) | RMS (tol) | err/bound | FLIP (tol) | ok |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in report.images:
        f, c = r.figures, r.coverage
        lines.append(f"| {r.name} | {r.shading} | {c['full']} / {c['partial']} / {c['empty']} | "
                     f"{c['full_mismatch'] + c['empty_mismatch']} | {table_figure(f.max_abs)} ({table_figure(f.max_abs_tol)}) | "
                     f"{table_figure(f.max_rel)} ({table_figure(f.max_rel_tol)}) | {table_figure(f.max_ulp)} ({table_figure(f.max_ulp_tol)}) | "
                     f"{table_figure(f.rms)} ({table_figure(f.rms_tol)}) | {f.worst_ratio:.3f} | {table_figure(f.flip)} ({table_figure(f.flip_tol)}) | "
                     f"{'yes' if r.ok else 'NO'} |")
    return "\n".join(lines)


def format_markdown(report: Report) -> str:
    md = ["# wgpu-illum conformance report\n", f"Adapter: {report.adapter}\n",
          f"Result: **{'conforms' if report.ok else 'BOUND VIOLATED'}**\n",
          "Tolerances are derived from WGSL's accuracy rules (wgpu_illum/reference/bounds.py) and the "
          "float32 vertex/interpolation allowances (wgpu_illum/reference/image.py); see "
          "wgpu_illum/conform/report.py for how each figure's tolerance is computed.\n"]
    if report.terms:
        md += ["## Terms (random shading points, cs_shade_points vs float64)\n", format_terms(report), ""]
    if report.images:
        md += ["## Images (FULL pixels vs the float64 re-shading of the GPU's visibility buffer)\n",
               format_images(report), ""]
    for k, v in report.extra.items():
        if isinstance(v, str):
            md += [f"## {k}\n", v, ""]
    return "\n".join(md) + "\n"


def write_report(report: Report, out_dir: Path):
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, text in (("report.json", json.dumps(report.to_json(), indent=1, default=str)),
                       ("report.md", format_markdown(report))):
        tmp = out_dir / f".{name}.tmp"
        tmp.write_text(text)
        tmp.replace(out_dir / name)
