"""The issue-18 targets with their verdicts, as ``wgpu-illum bench`` (``make bench``) prints them last:
each the measured figure from this run, the goal, PASS or MISS, and with ``--repeat N`` the spread
of the ratio over the first run and the N repeats of the head-to-head groups (median, min-max).

Ratios are peer / ours (above 1: ours faster) except the floor's, ours / floor (1 is the floor)."""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Target:
    key: str             # the ratios' key (contest.peer_ratios, run.py for the cold start)
    what: str            # {big}: the big mesh's density, {base}: the bench point, {size}: its size
    goal: float
    sense: str           # ">=" or "<="
    unit: str = "x"


TARGETS = (
    Target("gouraud_vs_mesa_gl_cull", "Gouraud vs Mesa GL with GL_CULL_FACE, bench point ({base})", 1.2, ">="),
    Target("gouraud_vs_mesa_gl_cull_big", "Gouraud vs Mesa GL with GL_CULL_FACE, {big} sphere at {size}", 1.2, ">="),
    Target("phong_vs_pygfx", "Phong vs pygfx, bench point ({base})", 4.0, ">="),
    Target("phong_vs_pygfx_big", "Phong vs pygfx, {big} sphere at {size}", 4.0, ">="),
    Target("phong1_over_fill_floor", "1-light Phong / (fill-rate floor + readback)", 1.4, "<="),
    Target("cold_start_s", "cold start: first PNG of a fresh `wgpu-illum render`, warm shader cache", 1.0, "<=", " s"),
    Target("cold_start_png_fraction", "cold start: PNG encode + write, fraction of the staged first image", 0.1, "<=",
           ""),
)


def verdict(value, goal: float, sense: str) -> str:
    """PASS, MISS, or 'not measured' (value None)."""
    if value is None:
        return "not measured"
    return "PASS" if (value >= goal if sense == ">=" else value <= goal) else "MISS"


def spread(values) -> dict | None:
    """Median, min and max of the measured values (None dropped); None when none is left."""
    v = [float(x) for x in values if x is not None]
    if not v:
        return None
    return {"median": float(np.median(v)), "min": min(v), "max": max(v), "n": len(v)}


def evaluate(ratios: dict, repeats: list | None = None, big: str | None = None, base=None) -> list[dict]:
    """One row per target: the measured value of this run, the goal, the verdict, and where the
    head-to-head was repeated, the spread over this run and the repeats (and its verdict on the median).
    ``big``: the big mesh's density; ``base``: the bench Config (for the rows' text)."""
    size = f"{base.width}x{base.height}" if base is not None else "1024x1024"
    desc = f"{base.density} sphere, {size}" if base is not None else "80k sphere, 1024x1024"
    rows = []
    for t in TARGETS:
        v = ratios.get(t.key)
        row = {"key": t.key, "what": t.what.format(big=big or "1.3M", base=desc, size=size), "value": v, "goal": t.goal, "sense": t.sense,
               "unit": t.unit, "verdict": verdict(v, t.goal, t.sense), "spread": None}
        runs = [v] + [r.get(t.key) for r in (repeats or [])]
        if repeats and any(r.get(t.key) is not None for r in repeats):
            sp = spread(runs)
            row["spread"] = sp
            row["verdict_median"] = verdict(sp["median"], t.goal, t.sense)
        rows.append(row)
    return rows


def _fmt(v, unit: str) -> str:
    if v is None:
        return "-"
    return f"{v:.2f}{unit}" if unit != "" else f"{v:.3f}"


def lines(rows: list[dict]) -> list[str]:
    """The targets as a markdown table (what make bench prints last)."""
    rep = any(r["spread"] for r in rows)
    out = ["| target | measured | goal | verdict |" + (" over runs: median (min-max), n | verdict on the median |" if rep else ""),
           "|---|---|---|---|" + ("---|---|" if rep else "")]
    for r in rows:
        s = f"| {r['what']} | {_fmt(r['value'], r['unit'])} | {r['sense']} {r['goal']:g}{r['unit']} | {r['verdict']} |"
        if rep:
            sp = r["spread"]
            s += (f" {_fmt(sp['median'], r['unit'])} ({_fmt(sp['min'], r['unit'])}-{_fmt(sp['max'], r['unit'])}), "
                  f"{sp['n']} | {r['verdict_median']} |") if sp else " - | - |"
        out.append(s)
    return out
