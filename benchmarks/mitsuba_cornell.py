"""The radiosity baker against Mitsuba 3 on the Cornell box: per-pixel error per bounce count, bake
time against error (against our converged high-resolution bake and against Mitsuba's converged
path tracer) beside Mitsuba at equal time and at equal error, the time to 1 % RMS, and the README's
side-by-side image.

    python benchmarks/mitsuba_cornell.py --plot out/gi   # 4 min here with the Mitsuba cache (load 4.5), 15 cold (load 8-11)

writes out/gi/speed_error.png, out/gi/results.json, out/gi/results.md and, in docs/ (--docs; --no-docs
for none), cornell-compare.png (the README's image), cornell-speed-error.png and cornell-mitsuba.md,
and prints the table and the time to 1 %.  Needs the `mitsuba` package (the `bench` extra); without
it, says so and exits 0.

Units (wgpu_illum/bench/mitsuba.py; exact, no fitted factor): our colour is radiance; a light map
holds L with C = E + k_d L, L = sum_j F_ij C_j = irradiance / pi.  So Mitsuba's `diffuse` BSDF takes
reflectance k_d (its radiance k_d / pi x irradiance), an `area` emitter radiance E (our emission is
the radiance the surface shows), and a point light intensity pi I (ours adds k_d I cos / d^2 with
no 1/pi, Mitsuba's (k_d / pi)(pi I) cos / d^2).  Only attenuation [0, 0, 1] (the inverse square law)
converts; a bake's direct light is cs_shade_points' diffuse term, the same function the renderer
uses.

Bounces: our bake with N bounces holds light that reflected off N + 1 diffuse surfaces before the
eye (0: direct light from the point light and the emitter; each Jacobi step adds one reflection).
Mitsuba's `max_depth` counts path segments from the camera: 1 sees emitters only, 2 adds direct
light (one reflection), so N + 1 reflections need max_depth = N + 2; "converge" is max_depth 64
(0.725^64 ~ 1e-9 of the energy left).  The emitter's own face (E, plus k_d L) is the same in both.

Error: RMS of the difference over the RMS of the reference, over the pixels whose 3 x 3
neighbourhood shows one face of one object (bench.mitsuba.interior with face_normals: ours is one
sample at the pixel centre, Mitsuba's a box-filtered pixel, so pixels across an edge or a crease
measure coverage, not light; the crease test took the short block's -7 % direct-light difference,
which was its top/front crease's row of pixels, out: per face at 192^2 it agrees within 0.2 %).
Mitsuba's reference is the mean of RUNS independent renders; the standard error of that mean, per
pixel, gives its noise floor (noise_floor: the relative RMS it adds in quadrature), and its samples per pixel are chosen from a pilot's measured floor so that the floor is
at most 1 / NOISE_RATIO = 1/3 of the smallest error it is compared with (an error inflated by at
most sqrt(1 + 1/9) - 1 = 5.4 % before the floor is taken out); the errors are reported with that floor removed (sqrt(e^2 - floor^2)).
References are cached in out/mitsuba-cache keyed by the scene's hash (mitsuba.scene_key), depth, spp.

Mitsuba at equal time: its error (against its own converged reference, floor removed) from an spp
sweep at max_depth 64, interpolated log-log at our bake time; at equal error: the time it needs to
reach our bake's error against it, from the same sweep (beyond it: extrapolated as 1 / sqrt(t),
marked "~").  Times are wall clock (and CPU time, which counts lavapipe's and Mitsuba's threads) of
the whole `wi.bake` (texels, xatlas from its disk cache, GPU casts, bounces, EXR writing) and of
`mi.render`, in one process, on whatever machine runs it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import wgpu_illum as wi
from wgpu_illum.bench import mitsuba as mb

ROOT = Path(__file__).resolve().parents[1]
#: max_depth of the converged comparisons
DEPTH_CONVERGE = 64
#: a reference's noise floor is at most the smallest error it is compared with over this
NOISE_RATIO = 3.0


def depth_of(bounces) -> int:
    """Mitsuba's max_depth for our bake with ``bounces`` (see the module docstring)."""
    return DEPTH_CONVERGE if bounces == "converge" else int(bounces) + 2


@dataclass
class Config:
    scene: Path = ROOT / "assets" / "scenes" / "cornell.toml"
    size: int = 64                          # comparison images, size^2
    display: int = 224                      # the README image's panels
    runs: int = 4                           # independent Mitsuba renders per reference
    pilot_spp: int = 64
    max_spp: int = 16384
    base: tuple = (8.0, 64)                 # (texels per unit, rays): the bounce rows and the README image
    bounces: tuple = (0, 1, 2, 4, 8, "converge")
    grid_res: tuple = (2.0, 4.0, 6.0, 8.0, 12.0)
    grid_rays: tuple = (16, 64, 256)
    ref_res: float = 16.0                   # our converged high-resolution bake
    ref_rays: int = 512
    ref_residual: float = 1e-5
    sweep_spp: tuple = tuple(2 ** k for k in range(13))
    display_spp: int = 512
    target: float = 0.01
    cache: Path | None = ROOT / "out" / "mitsuba-cache"
    plot: Path | None = None                # folder: speed_error.png, results.json, results.md
    docs: Path | None = ROOT / "docs"       # cornell-compare.png, cornell-speed-error.png, cornell-mitsuba.md
    prefer_llvm: bool = True
    log: object = field(default=sys.stdout)


def _say(cfg, *a):
    print(*a, file=cfg.log, flush=True)


def _render(folder: Path, size: int, r):
    frame = r.render_frame(wi.load_scene(folder / "baked.toml").with_overrides(width=size, height=size), visibility=True)
    return frame.color[..., :3].astype(np.float64), frame          # the frame: visibility and plan


def _bake(scene, folder, res, rays, bounces, size, r, residual=None):
    if residual is not None:
        scene.bake.residual, old = residual, scene.bake.residual
    t, c = time.perf_counter(), time.process_time()
    try:
        rep = wi.bake(scene, folder, resolution=res, rays=rays, bounces=bounces)
    finally:
        if residual is not None:
            scene.bake.residual = old
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    img, vis = _render(folder, size, r)
    return {"resolution": float(res), "rays": int(rays), "bounces": bounces, "bounces_done": rep.result.bounces,
            "texels": rep.texels, "bake_s": wall, "bake_cpu_s": cpu}, img, vis


def _interp_loglog(xs, ys, x):
    """y at x on the polyline through (xs, ys) in log-log; None outside."""
    lx, ly = np.log(xs), np.log(ys)
    if not (lx.min() <= math.log(x) <= lx.max()):
        return None
    o = np.argsort(lx)
    return float(np.exp(np.interp(math.log(x), lx[o], ly[o])))


def equal_time(sweep, t):
    """Mitsuba's error at time t (extrapolated as 1/sqrt(t) beyond the sweep): (error, extrapolated)."""
    ts, es = np.array([s["wall_s"] for s in sweep]), np.array([s["err_mi"] for s in sweep])
    v = _interp_loglog(ts, es, t)
    if v is not None:
        return v, False
    k = 0 if t < ts.min() else int(np.argmax(ts))
    return float(es[k] * math.sqrt(ts[k] / t)), True


def equal_error(sweep, e):
    """Mitsuba's time to reach error e (its error falls monotonically with spp; beyond the sweep
    extrapolated as 1/sqrt(t)): (seconds, extrapolated)."""
    ts, es = np.array([s["wall_s"] for s in sweep]), np.array([s["err_mi"] for s in sweep])
    mono = np.minimum.accumulate(es)                    # noise can make one point rise; keep the envelope
    if mono.min() <= e <= mono.max():
        i = int(np.argmax(mono <= e))
        if i == 0:
            return float(ts[0]), False
        a, b = i - 1, i
        f = (math.log(e) - math.log(mono[a])) / (math.log(mono[b]) - math.log(mono[a]))
        return float(math.exp(math.log(ts[a]) + f * (math.log(ts[b]) - math.log(ts[a])))), False
    k = 0 if e > mono.max() else int(np.argmin(mono))
    return float(ts[k] * (es[k] / e) ** 2), True


def run(cfg: Config) -> dict:
    import mitsuba  # noqa: F401  (ImportError to the caller)
    mi, variant, note = mb.import_mitsuba(cfg.prefer_llvm)
    _say(cfg, f"Mitsuba {mi.__version__}, {note}")
    t_start = time.perf_counter()
    scene = wi.load_scene(cfg.scene)
    r = wi.Renderer()
    out: dict = {"config": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(cfg).items() if k != "log"},
                 "mitsuba": {"version": mi.__version__, "variant": variant, "note": note},
                 "load_average": os.getloadavg()}
    out["load_average_start"] = out["load_average"]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        _bake(scene, tmp / "warm", 2.0, 16, 1, cfg.size, r)                 # shaders and xatlas, untimed
        ref_row, ref_img, vis = _bake(scene, tmp / "ref", cfg.ref_res, cfg.ref_rays, "converge", cfg.size, r,
                                      cfg.ref_residual)
        same = mb.interior(vis.visibility, mb.face_normals(vis))       # one object, one face
        _say(cfg, f"our reference: {cfg.ref_res:g} texels per unit, {cfg.ref_rays} rays, residual {cfg.ref_residual:g}, "
                  f"{ref_row['texels']} texels, {ref_row['bounces_done']} bounces, {ref_row['bake_s']:.1f} s; "
                  f"{same.mean() * 100:.0f} % of the {cfg.size}^2 pixels inside one face of one object")
        rows, imgs = [], []
        cases = [(cfg.base[0], cfg.base[1], b, "bounces") for b in cfg.bounces]
        cases += [(res, rays, "converge", "grid") for res in cfg.grid_res for rays in cfg.grid_rays
                  if (res, rays) != tuple(cfg.base) or "converge" not in cfg.bounces]

        def do(res, rays, b, kind):
            row, img, _ = _bake(scene, tmp / f"c{len(rows)}", res, rays, b, cfg.size, r)
            row["kind"], row["folder"] = kind, f"c{len(rows)}"
            row["err_ours"] = mb.compare(img, ref_img, same)
            rows.append(row)
            imgs.append(img)
            _say(cfg, f"  bake {res:4g} tpu {rays:4d} rays bounces {str(b):>8} ({row['bounces_done']:2d}): "
                      f"{row['bake_s']:6.2f} s, {100 * row['err_ours']:6.2f} % against our reference ({kind})")
            return row

        for res, rays, b, kind in cases:
            do(res, rays, b, kind)
        for res in cfg.grid_res:              # the fewest rays reaching the target: bisect between grid points
            at = {row["rays"]: row["err_ours"] for row in rows if row["resolution"] == res and row["bounces"] == "converge"}
            ok = [k for k, e in at.items() if e <= cfg.target]
            bad = [k for k, e in at.items() if e > cfg.target and (not ok or k < min(ok))]
            if not ok or not bad:
                continue
            lo, hi = max(bad), min(ok)
            for _ in range(2):
                mid = 16 * round((lo + hi) / 32)
                if mid in (lo, hi):
                    break
                if do(res, mid, "converge", "search")["err_ours"] <= cfg.target:
                    hi = mid
                else:
                    lo = mid
        # Mitsuba: a pilot per depth measures the noise, then the reference's spp follows from it
        refs = {}
        for depth in sorted({depth_of(row["bounces"]) for row in rows}):
            at = [k for k, row in enumerate(rows) if depth_of(row["bounces"]) == depth]
            sc = scene.with_overrides(width=cfg.size, height=cfg.size)
            ref = pilot = mb.reference(mi, sc, tmp, variant, depth, cfg.pilot_spp, cfg.runs, cfg.cache)
            while True:               # more samples until the floor is under the smallest error / NOISE_RATIO
                floor = mb.noise_floor(ref, same)
                e_min = min(mb.denoised(mb.compare(imgs[k], ref.mean, same), floor) for k in at)
                want = max(e_min, floor / 2) / NOISE_RATIO        # an error hidden in the noise: halve the floor
                if floor <= want or ref.spp >= cfg.max_spp or not math.isfinite(floor):
                    break
                spp = min(cfg.max_spp, mb.spp_for(floor, ref.spp, want, cfg.runs), 16 * ref.spp)
                ref = mb.reference(mi, sc, tmp, variant, depth, spp, cfg.runs, cfg.cache)
            fl = mb.noise_floor(ref, same)
            refs[depth] = {"spp": ref.spp, "floor": fl, "wall_s": ref.wall_s, "cached": ref.cached,
                           "pilot_spp": pilot.spp, "pilot_floor": mb.noise_floor(pilot, same), "smallest_error": e_min,
                           "capped": fl > want, "ref": ref}
            _say(cfg, f"  Mitsuba max_depth {depth:2d}: pilot {pilot.spp} spp floor {100 * refs[depth]['pilot_floor']:.2f} % "
                      f"-> {ref.spp} spp, floor {100 * fl:.3f} %, smallest error {100 * e_min:.2f} %"
                      f"{' (capped at max_spp)' if fl > want else ''} ({'cached' if ref.cached else f'{ref.wall_s:.1f} s'})")
            for k in at:
                raw = mb.compare(imgs[k], ref.mean, same)
                rows[k].update(mi_depth=depth, err_mi_raw=raw, floor_mi=fl, err_mi=mb.denoised(raw, fl))
        conv = refs[DEPTH_CONVERGE]["ref"] if DEPTH_CONVERGE in refs else None
        if conv is not None:                  # every row against the converged path tracer too
            for k, row in enumerate(rows):
                row["err_mi_conv"] = mb.denoised(mb.compare(imgs[k], conv.mean, same), refs[DEPTH_CONVERGE]["floor"])
        sweep = []
        if conv is not None:                  # Mitsuba's spp sweep at max_depth 64: its error against time
            d = mb.mitsuba_scene(mi, scene.with_overrides(width=cfg.size, height=cfg.size), tmp, 1, DEPTH_CONVERGE)
            mi.render(mi.load_dict(d), spp=1)                                     # warm-up
            best = min(row["err_mi"] for row in rows if row["bounces"] == "converge")
            t_max = max(row["bake_s"] for row in rows if row["bounces"] == "converge")
            t_base = min(row["bake_s"] for row in rows if row["bounces"] == "converge" and row["kind"] == "bounces") \
                if any(row["kind"] == "bounces" and row["bounces"] == "converge" for row in rows) else t_max
            for k, spp in enumerate(cfg.sweep_spp):
                one = mb.render_runs(mi, d, spp, 1, seed0=1_000_003 + 100_003 * k)
                raw = mb.compare(one.mean, conv.mean, same)
                s = {"spp": spp, "wall_s": one.wall_s, "cpu_s": one.cpu_s, "err_mi_raw": raw,
                     "err_mi": mb.denoised(raw, refs[DEPTH_CONVERGE]["floor"]),
                     "err_ours": mb.compare(one.mean, ref_img, same)}
                sweep.append(s)
                _say(cfg, f"  Mitsuba {spp:5d} spp: {one.wall_s:6.2f} s, {100 * s['err_mi']:6.2f} % against its reference")
                if one.wall_s >= t_max or (s["err_mi"] < best / 2 and one.wall_s >= t_base):
                    break                     # beyond: extrapolated as 1 / sqrt(t), marked "~"
            for row in rows:
                if row["bounces"] == "converge":
                    row["mi_equal_time_err"], row["mi_equal_time_extrapolated"] = equal_time(sweep, row["bake_s"])
                    row["mi_equal_err_s"], row["mi_equal_err_extrapolated"] = equal_error(sweep, max(row["err_mi"], 1e-6))
        obj = np.asarray(vis.visibility)[..., 0].astype(np.int64) - 1          # the visibility buffer: object id + 1
        names = [o.name or f"object {i}" for i, o in enumerate(scene.objects)]
        for k, row in enumerate(rows):          # where the difference to Mitsuba is, object by object
            if "mi_depth" in row:
                row["per_object"] = per_object(imgs[k], refs[row["mi_depth"]]["ref"].mean, same, obj, names)
        out.update(reference_bake=ref_row, rows=rows, sweep=sweep, size=cfg.size, interior=float(same.mean()),
                   mitsuba_refs={d_: {k: v for k, v in x.items() if k != "ref"} for d_, x in refs.items()})
        out["to_target"] = _to_target(rows, cfg.target)
        _say(cfg, "")
        _say(cfg, markdown(out))
        for line in _target_lines(out, cfg.target):
            _say(cfg, line)
        if cfg.docs is not None:
            out["readme_image"] = _readme_image(cfg, mi, variant, scene, tmp, rows, refs, r)
        table = (f"# The radiosity bake against Mitsuba 3 (generated)\n\nWritten by `python benchmarks/mitsuba_cornell.py "
                 f"--plot out/gi` (see its docstring for the units, the depths and the noise floors).\n\n"
                 + markdown(out) + "\n\n" + "\n".join(_target_lines(out, cfg.target)) + "\n")
        for folder, png, md in ((cfg.plot, "speed_error.png", "results.md"),
                                (cfg.docs, "cornell-speed-error.png", "cornell-mitsuba.md")):
            if folder is not None:
                folder.mkdir(parents=True, exist_ok=True)
                plot(out, folder / png, cfg.target)
                _write(folder / md, table)
                _say(cfg, f"wrote {folder / png}, {folder / md}")
        if cfg.plot is not None:
            _write(cfg.plot / "results.json", json.dumps(_jsonable(out), indent=1))
    out["total_s"] = time.perf_counter() - t_start
    out["load_average_end"] = os.getloadavg()
    _say(cfg, f"all in {out['total_s']:.0f} s (load average {os.getloadavg()[0]:.1f})")
    return out


def per_object(img, ref, same, obj, names) -> dict:
    """Per object (over ``same``): the mean relative difference (ours - ref) / ref of the luminance
    (None where the reference is 0 there: an unlit face, e.g. the short block's front in direct light),
    the mean difference and the object's share of the squared difference."""
    d2 = ((img - ref) ** 2).sum(-1)
    total = float(d2[same].sum()) or 1.0
    out = {}
    for i in np.unique(obj[same]):
        m = same & (obj == i)
        diff, base = float((img[m] - ref[m]).mean()), float(ref[m].mean())
        out[names[i]] = {"pixels": int(m.sum()), "mean_rel_diff": diff / base if base > 0 else None,
                         "mean_diff": diff, "share": float(d2[m].sum()) / total}
    return out


def _object_lines(out) -> list[str]:
    lines = []
    for r_ in out["rows"]:
        if r_["kind"] == "bounces" and r_["bounces"] in (0, "converge") and "per_object" in r_:
            parts = ", ".join((f"{n} {100 * v['mean_rel_diff']:+.1f} %" if v["mean_rel_diff"] is not None else
                               f"{n} unlit in Mitsuba, ours {v['mean_diff']:+.1e}") + f" ({100 * v['share']:.0f} %)"
                              for n, v in sorted(r_["per_object"].items(), key=lambda kv: -kv[1]["share"]))
            lines.append(f"by object, {r_['resolution']:g} texels per unit, {r_['rays']} rays, bounces {r_['bounces']} "
                         f"against Mitsuba max_depth {r_['mi_depth']}: mean difference (share of the squared "
                         f"difference): {parts}")
    return lines


def _to_target(rows, target) -> dict:
    """The fastest converged bake at or under ``target`` against each reference, and the smallest
    resolution and ray count that reach it."""
    res = {}
    for key in ("err_ours", "err_mi"):
        ok = [r_ for r_ in rows if r_["bounces"] == "converge" and r_.get(key, 1.0) <= target]
        if ok:
            f = min(ok, key=lambda r_: r_["bake_s"])
            res[key] = {"bake_s": f["bake_s"], "resolution": f["resolution"], "rays": f["rays"], "err": f[key],
                        "texels": f["texels"], "min_resolution": min(r_["resolution"] for r_ in ok),
                        "min_rays": min(r_["rays"] for r_ in ok)}
        else:
            best = min((r_ for r_ in rows if r_["bounces"] == "converge"), key=lambda r_: r_.get(key, 1.0))
            res[key] = {"reached": False, "best_err": best.get(key), "resolution": best["resolution"],
                        "rays": best["rays"], "bake_s": best["bake_s"]}
    return res


def _target_lines(out, target) -> list[str]:
    lines = []
    names = {"err_ours": f"our converged bake at {out['reference_bake']['resolution']:g} texels per unit, "
                         f"{out['reference_bake']['rays']} rays",
             "err_mi": f"Mitsuba's path tracer at max_depth {DEPTH_CONVERGE}"}
    for key, name in names.items():
        t = out["to_target"][key]
        if t.get("reached", True):
            lines.append(f"time to {100 * target:g} % RMS against {name}: {t['bake_s']:.2f} s "
                         f"({t['resolution']:g} texels per unit, {t['rays']} rays, {t['texels']} texels: {100 * t['err']:.2f} %; "
                         f"smallest resolution reaching it {t['min_resolution']:g}, fewest rays {t['min_rays']})")
        else:
            lines.append(f"time to {100 * target:g} % RMS against {name}: not reached by the grid (best "
                         f"{100 * t['best_err']:.2f} % at {t['resolution']:g} texels per unit, {t['rays']} rays, {t['bake_s']:.2f} s)")
    return lines


def markdown(out) -> str:
    m = out["mitsuba"]
    lines = [f"Cornell box, {out['size']}^2, relative RMS over the {100 * out['interior']:.0f} % of the pixels inside one face "
             f"of one object; Mitsuba {m['version']} {m['variant']}; load average {out['load_average'][0]:.1f}.", "",
             "| texels/unit | rays | bounces | texels | bake s (CPU s) | vs our ref | vs Mitsuba (depth, floor) "
             "| Mitsuba at equal time | Mitsuba time to equal error |", "|---|---|---|---|---|---|---|---|---|"]
    for r_ in out["rows"]:
        eq_t = eq_e = ""
        if "mi_equal_time_err" in r_:
            eq_t = f"{'~' if r_['mi_equal_time_extrapolated'] else ''}{100 * r_['mi_equal_time_err']:.2f} %"
            eq_e = f"{'~' if r_['mi_equal_err_extrapolated'] else ''}{r_['mi_equal_err_s']:.2f} s"
        b = r_["bounces"] if r_["bounces"] != "converge" else f"converge ({r_['bounces_done']})"
        lines.append(f"| {r_['resolution']:g} | {r_['rays']} | {b} | {r_['texels']} | {r_['bake_s']:.2f} ({r_['bake_cpu_s']:.2f}) "
                     f"| {100 * r_['err_ours']:.2f} % | {100 * r_['err_mi']:.2f} % ({r_['mi_depth']}, {100 * r_['floor_mi']:.2f} %) "
                     f"| {eq_t} | {eq_e} |")
    if out["sweep"]:
        lines += ["", "Mitsuba path, max_depth 64: " + ", ".join(
            f"{s['spp']} spp {s['wall_s']:.2f} s {100 * s['err_mi']:.1f} %" for s in out["sweep"])]
    if _object_lines(out):
        lines += [""] + _object_lines(out)
    lines += ["", "Mitsuba references: " + ", ".join(
        f"max_depth {d}: {x['spp']} spp (floor {100 * x['floor']:.3f} %)" for d, x in sorted(out["mitsuba_refs"].items()))]
    return "\n".join(lines)


def _srgb(img):
    from wgpu_illum.images.color import linear_to_srgb
    return linear_to_srgb(img)


def _readme_image(cfg, mi, variant, scene, tmp, rows, refs, r) -> dict:
    """direct only | baked (converged) | Mitsuba, at cfg.display^2, labelled, into cfg.docs/cornell-compare.png."""
    dst = cfg.docs / "cornell-compare.png"
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    pick = {row["bounces"]: row for row in rows if row["kind"] == "bounces"}
    direct, baked = pick.get(0), pick.get("converge")
    if direct is None or baked is None:
        return {}
    ims = [_render(tmp / row["folder"], cfg.display, r)[0] for row in (direct, baked)]
    ref = mb.reference(mi, scene.with_overrides(width=cfg.display, height=cfg.display), tmp, variant, DEPTH_CONVERGE,
                       cfg.display_spp, cfg.runs, cfg.cache)
    ims.append(ref.mean)
    titles = [f"ours, direct only (0 bounces), {direct['bake_s']:.1f} s bake\n{100 * direct['err_mi']:.1f} % vs Mitsuba max_depth 2\n"
              f"{100 * direct['err_mi_conv']:.0f} % vs Mitsuba converged",
              f"ours, baked: {baked['bounces_done']} bounces (converged), {baked['bake_s']:.1f} s bake\n"
              f"{100 * baked['err_mi']:.1f} % vs Mitsuba converged\n{100 * baked['err_ours']:.1f} % vs our converged bake",
              f"Mitsuba 3 path tracer, max_depth 64\n{ref.spp} spp, {variant}\n{ref.wall_s:.0f} s at {cfg.display}^2"]
    fig, axes = plt.subplots(1, 3, figsize=(3 * cfg.display / 80 + 0.6, cfg.display / 80 + 0.9), dpi=80)
    for ax, im, t in zip(axes, ims, titles):
        ax.imshow(_srgb(im), interpolation="nearest")
        ax.set_title(t, fontsize=8)
        ax.set_axis_off()
    fig.text(0.5, 0.01, f"Cornell box (assets/scenes/cornell.toml), {baked['resolution']:g} texels per unit, {baked['rays']} rays; "
             f"errors: relative RMS at {cfg.size}^2 over face interiors", ha="center", fontsize=7)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp_png = dst.with_name(dst.stem + f".tmp{os.getpid()}.png")
    fig.savefig(tmp_png, bbox_inches="tight", pad_inches=0.08)
    plt.close(fig)
    os.replace(tmp_png, dst)
    _say(cfg, f"wrote {dst} (Mitsuba {ref.spp} spp at {cfg.display}^2: "
              f"{'cached' if ref.cached else f'{ref.wall_s:.1f} s'})")
    return {"path": str(dst), "mitsuba_spp": ref.spp, "display": cfg.display, "mitsuba_wall_s": ref.wall_s,
            "mitsuba_cached": ref.cached}


def plot(out, path: Path, target: float) -> None:
    """Three panels: error against our converged bake vs bake time; error against Mitsuba vs time
    with Mitsuba's spp sweep; error against bounces."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows, sweep = out["rows"], out["sweep"]
    grid = [r_ for r_ in rows if r_["bounces"] == "converge"]
    res_all = sorted({r_["resolution"] for r_ in grid})
    rays_all = sorted({r_["rays"] for r_ in grid})
    cmap = plt.get_cmap("viridis")
    colour = {res: cmap(i / max(1, len(res_all) - 1)) for i, res in enumerate(res_all)}
    marks = dict(zip(rays_all, "os^Dvp*<>"))
    bnc = [r_ for r_ in rows if r_["kind"] == "bounces"]
    fig, axes = plt.subplots(1, 3, figsize=(17, 6.2))
    for ax, key, bkey, name in ((axes[0], "err_ours", "err_ours", "against our converged bake"),
                                (axes[1], "err_mi", "err_mi_conv", "against Mitsuba converged (max_depth 64)")):
        for res in res_all:
            pts = sorted((r_ for r_ in grid if r_["resolution"] == res), key=lambda r_: r_["rays"])
            ax.plot([p["bake_s"] for p in pts], [max(p[key], 1e-5) for p in pts], "-", color=colour[res], lw=0.8)
            for p in pts:
                ax.plot(p["bake_s"], max(p[key], 1e-5), marks[p["rays"]], color=colour[res], ms=6)
        ax.plot([p["bake_s"] for p in bnc], [max(p.get(bkey, np.nan), 1e-5) for p in bnc], ":", color="tab:red", lw=1)
        for p in bnc:
            if p["bounces"] != "converge":
                ax.plot(p["bake_s"], p.get(bkey, np.nan), "x", color="tab:red", ms=7)
                ax.annotate(f"{p['bounces']}b", (p["bake_s"], p.get(bkey, np.nan)), xytext=(4, 2), textcoords="offset points",
                            fontsize=7, color="tab:red")
        ax.axhline(target, color="grey", lw=0.8, ls="--")
        t = out["to_target"][key]
        if t.get("reached", True):
            ax.plot(t["bake_s"], t["err"], "*", color="gold", mec="k", ms=15, zorder=5)
            ax.annotate(f"{100 * target:g} %: {t['bake_s']:.1f} s\n({t['resolution']:g} tpu, {t['rays']} rays)",
                        (t["bake_s"], t["err"]), xytext=(8, -22), textcoords="offset points", fontsize=8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("bake time, s (wall)")
        ax.set_ylabel("relative RMS error")
        ax.set_title(f"bake time against error {name}", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    ax = axes[1]
    if sweep:
        ax.plot([s["wall_s"] for s in sweep], [max(s["err_mi"], 1e-5) for s in sweep], "k.-", lw=1.2,
                label="Mitsuba path (max_depth 64), spp sweep")
        for s in sweep:
            if s["spp"] in (1, 4, 16, 64, 256, 1024, 4096):
                ax.annotate(f"{s['spp']}", (s["wall_s"], s["err_mi"]), xytext=(3, 3), textcoords="offset points", fontsize=7)
        axes[0].plot([s["wall_s"] for s in sweep], [s["err_ours"] for s in sweep], "k.-", lw=1,
                     label="Mitsuba path (max_depth 64) against our converged bake")
        base = next((r_ for r_ in bnc if r_["bounces"] == "converge"), None)
        if base is not None:
            ax.annotate("", (base["bake_s"], base["mi_equal_time_err"]), (base["bake_s"], base["err_mi"]),
                        arrowprops={"arrowstyle": "->", "color": "tab:blue"})
            ax.annotate("", (base["mi_equal_err_s"], base["err_mi"]), (base["bake_s"], base["err_mi"]),
                        arrowprops={"arrowstyle": "->", "color": "tab:orange"})
            ax.plot([], [], color="tab:blue", label=f"equal time: Mitsuba {100 * base['mi_equal_time_err']:.1f} % at our "
                                                     f"{base['bake_s']:.1f} s")
            ax.plot([], [], color="tab:orange", label=f"equal error: Mitsuba {base['mi_equal_err_s']:.1f} s for our "
                                                       f"{100 * base['err_mi']:.1f} %")
    from matplotlib.lines import Line2D
    handles = [Line2D([], [], color=colour[res], lw=2, label=f"{res:g} texels/unit") for res in res_all]
    handles += [Line2D([], [], marker=marks[k], color="grey", ls="", label=f"{k} rays") for k in rays_all]
    handles += [Line2D([], [], marker="x", color="tab:red", ls=":", label="bounces (at %g tpu, %d rays)" %
                       (bnc[0]["resolution"], bnc[0]["rays"]) if bnc else "bounces")]
    fig.legend(handles=handles + axes[0].get_legend_handles_labels()[0], fontsize=7.5, loc="lower center",
               ncol=min(8, len(handles) + 1), frameon=False)
    ax.legend(fontsize=7, loc="lower left")
    ax = axes[2]
    if bnc:
        xs = list(range(len(bnc)))
        lab = [str(p["bounces"]) if p["bounces"] != "converge" else f"conv.\n({p['bounces_done']})" for p in bnc]
        ax.plot(xs, [p["err_ours"] for p in bnc], "o-", label="against our converged bake")
        ax.plot(xs, [p["err_mi"] for p in bnc], "s-", label="against Mitsuba at max_depth = bounces + 2")
        if "mitsuba_refs" in out and DEPTH_CONVERGE in out["mitsuba_refs"]:
            ax.plot(xs, [p.get("err_mi_conv", np.nan) for p in bnc], "^:", label="against Mitsuba converged (depth 64)")
        ax.set_xticks(xs, lab)
        ax.set_yscale("log")
        ax.set_xlabel(f"bounces ({bnc[0]['resolution']:g} texels/unit, {bnc[0]['rays']} rays)")
        ax.set_ylabel("relative RMS error")
        ax.set_title("error against bounces", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    m = out["mitsuba"]
    la = out["load_average_start"][0], os.getloadavg()[0]
    fig.suptitle(f"Radiosity bake of the Cornell box against Mitsuba {m['version']} ({m['variant']}), {out['size']}^2, "
                 f"same machine and run, load average {la[0]:.1f} -> {la[1]:.1f} (2 cores)", fontsize=11)
    fig.tight_layout(rect=(0, 0.09, 1, 1))
    tmp = path.with_name(path.stem + f".tmp{os.getpid()}.png")
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    os.replace(tmp, path)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", type=Path, default=Config.scene)
    ap.add_argument("--plot", type=Path, help="folder for speed_error.png, results.json and results.md")
    ap.add_argument("--size", type=int, default=Config.size)
    ap.add_argument("--docs", type=Path, default=Config.docs, help="folder for cornell-compare.png (the README's "
                    "image), cornell-speed-error.png and cornell-mitsuba.md (default: docs/)")
    ap.add_argument("--no-docs", action="store_true")
    ap.add_argument("--cache", type=Path, default=Config.cache)
    ap.add_argument("--scalar", action="store_true", help="Mitsuba's scalar_rgb without probing the LLVM variant")
    a = ap.parse_args(argv)
    try:
        import mitsuba  # noqa: F401
    except ImportError:
        print("mitsuba is not installed (pip install mitsuba, the bench extra): no outside reference", file=sys.stderr)
        return 0
    run(Config(scene=a.scene, size=a.size, plot=a.plot, cache=a.cache, prefer_llvm=not a.scalar,
               docs=None if a.no_docs else a.docs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
