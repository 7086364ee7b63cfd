"""Soft-shadow samples and ray-traced samples as speed-vs-error axes of the bench (issue 14),
``wgpu-illum bench --gi-axes``.

Both on the bench scene (``configs.bench_scene``: the 80k sphere over the ground, its point light
and spotlight, Phong) at a smaller size than the bench image (default 128x128: one 256-sample
frame of a sphere light takes ~17 s there on lavapipe, ~70 s at 256x256), timed as the bench's
configurations are (render + readback into NumPy, float32, interleaved rounds, medians).

- **Soft shadows**: the point light made a sphere light (``radius`` :data:`LIGHT_RADIUS`,
  ``shadows = true``; the spotlight as in the bench), ``shadow_samples`` in
  :data:`SOFT_SAMPLES`.  The error is against a float64 reference of the converged visibility,
  not the twin: reference/shadows.py uses the same stratified pattern as the GPU, so at n
  samples it reproduces the n-sample estimate (it checks the arithmetic, not the sampling), and
  the 256-sample GPU frame would put the last point at an error of 0 by definition.  The
  reference: per pixel the fraction of the light's disk (the one the GPU samples: facing the
  point, radius R) seen past the bench sphere as the exact sphere (the 80k mesh is within
  r (1 - cos(pi/200)) = 1.2e-4 of it), in closed form where the disk lies wholly outside or
  inside the sphere's cone from the point, else from :data:`REF_SAMPLES` samples of the same
  Vogel pattern (stratified, error ~ n^-3/4: ~1e-3 at 16384 against ~2e-2 at 256);
  on lavapipe the 256-sample frame's error *rises* above the 64- and 128-sample frames': on a few
  penumbra pixels the samples x BVH traversal steps pass lavapipe's silent loop limit (65535 loop
  passes per 8-invocation group, docs/platform-notes.md) and samples are lost (darker, by up to
  0.03); the fragment shader's shadow loop does not detect it (SceneBVH.cast does);
  ``ref = A + V_ref (U - A)`` with the GPU's U (no shadows) and A (the light off), so that only
  the visibility differs.  RMS and max over the covered pixels of linear RGB clamped to [0, 1].
- **Ray tracing**: ``method = "raytrace"`` with ``[raytrace] samples`` in :data:`RT_SAMPLES`
  (stratified primary rays; ``max_depth`` 0: the bench's materials have no k_r or k_t), no
  shadows: the bench image, ray-traced.  Its error is against the bench's ground truth at this
  size (``accuracy.GroundTruth``: per-fragment Phong of the densest sphere, k x k supersampled):
  what the stratified samples converge to (the pixel's box average), so the points sit beside the
  raster Phong frame of the same size, drawn too.  Against the float64 twin: at 1 sample the
  primary hits are the frame's visibility, re-shaded in float64 (reference/image.py reshade, the
  bench's ``err_ref``, as conform --suite raytrace does at depth 0); the twin ray tracer
  (reference/raytrace.py trace) casts by brute force over every triangle and is not affordable on
  the 80k bench sphere (5e9 ray-triangle tests at 128x128), so it is not run here.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from wgpu_illum.bench.accuracy import clamp01, error_between, error_vs_gt, error_vs_reference
from wgpu_illum.bench.configs import Config, bench_scene
from wgpu_illum.bench.timing import head_to_head, summarize
from wgpu_illum.core.paths import save_figure

SOFT_SAMPLES = (1, 4, 16, 64, 128, 256)
RT_SAMPLES = (1, 4, 16)
LIGHT_RADIUS = 0.25
REF_SAMPLES = 16384
SIZE = (128, 128)
SPHERE = (np.zeros(3), 1.0)          # the bench sphere: centre, radius


def soft_scene(base, samples: int):
    lights = [dataclasses.replace(base.lights[0], shadows=True, radius=LIGHT_RADIUS, shadow_samples=samples)]
    return dataclasses.replace(base, lights=lights + list(base.lights[1:]))


def rt_scene(base, samples: int):
    from wgpu_illum.scene.model import Raytrace
    return dataclasses.replace(base, method="raytrace", raytrace=Raytrace(max_depth=0, samples=samples))


# ------------------------------------------------------------------------------------------------
# the converged visibility of a sphere light past the bench sphere, float64
# ------------------------------------------------------------------------------------------------

def _disk_points(o, c, radius, i, n):
    from wgpu_illum.reference.shadows import light_sample_point
    w = c - o
    w = w / np.linalg.norm(w, axis=-1, keepdims=True)
    return light_sample_point(np.broadcast_to(c, o.shape), np.full(o.shape[:-1], radius), w, i, n)


def _segment_hits_sphere(o, s, centre, r):
    """Whether the segments o -> s (..., 3) meet the sphere (centre, r) at t in (0, 1)."""
    d = s - o
    m = o - centre
    a = np.einsum("...i,...i", d, d)
    b = np.einsum("...i,...i", m, d)
    cc = np.einsum("...i,...i", m, m) - r * r
    disc = b * b - a * cc
    sq = np.sqrt(np.maximum(disc, 0.0))
    t0, t1 = (-b - sq) / a, (-b + sq) / a
    return (disc > 0) & (t1 > 0) & (t0 < 1)


def converged_visibility(points, on_sphere, light_pos, radius, n_ref: int = REF_SAMPLES, chunk: int = 256):
    """V of a sphere light (its disk facing each point, as the GPU samples it) at world ``points``
    (N, 3); the occluder is the exact bench sphere.  ``on_sphere``: points of the sphere itself,
    which only its own tangent plane can shadow (a convex surface).  Closed form where the disk is
    wholly outside (V = 1) or inside (V = 0) the sphere's cone (or wholly above or below the tangent
    plane), else the mean over ``n_ref`` samples of the GPU's pattern.  Returns (V, sampled mask)."""
    c = np.asarray(light_pos, np.float64)
    centre, r = SPHERE
    p = np.asarray(points, np.float64)
    to_l = c - p
    d_l = np.linalg.norm(to_l, axis=-1)
    beta = np.arctan2(radius, d_l)                 # the disk's angular radius from the point
    v = np.ones(len(p))
    sample = np.zeros(len(p), bool)
    # on the sphere: the disk's elevation above the tangent plane
    nrm = (p - centre) / np.linalg.norm(p - centre, axis=-1, keepdims=True)
    elev = np.arcsin(np.clip(np.einsum("ij,ij->i", nrm, to_l) / d_l, -1, 1))
    sph = np.asarray(on_sphere, bool)
    v[sph & (elev <= -beta)] = 0.0
    sample |= sph & (np.abs(elev) < beta)
    # elsewhere: the sphere's cone from the point against the disk's
    oth = ~sph
    to_c = centre - p
    d_o = np.linalg.norm(to_c, axis=-1)
    alpha = np.arcsin(np.clip(r / d_o, 0, 1))
    theta = np.arccos(np.clip(np.einsum("ij,ij->i", to_c, to_l) / (d_o * d_l), -1, 1))
    in_front = d_o + r < d_l - radius
    v[oth & in_front & (theta + beta <= alpha)] = 0.0
    sample |= oth & ~(theta >= alpha + beta) & ~(in_front & (theta + beta <= alpha))
    idx = np.flatnonzero(sample)
    for k in range(0, len(idx), chunk):
        sel = idx[k:k + chunk]
        o = p[sel]
        seen = np.zeros(len(sel))
        for j0 in range(0, n_ref, 1024):
            j = np.arange(j0, min(j0 + 1024, n_ref))
            s = _disk_points(o[:, None, :], c, radius, j[None, :], n_ref)   # (k, j, 3)
            if sph[sel].any():
                up = np.einsum("kjx,kx->kj", s - o[:, None, :], nrm[sel]) > 0
            else:
                up = np.ones(s.shape[:2], bool)
            blocked = _segment_hits_sphere(o[:, None, :], s, centre, r)
            vis = np.where(sph[sel][:, None], up, ~blocked)
            seen += vis.sum(1)
        v[sel] = seen / n_ref
    return v, sample


# ------------------------------------------------------------------------------------------------
# the measurement
# ------------------------------------------------------------------------------------------------

def _world_points(res):
    from wgpu_illum.bench.shadow_peer import world_points
    return world_points(res.depth, res.plan.view, res.plan.projection)


def soft_reference(renderer, base):
    """The converged soft-shadow frame of ``base`` (see the module docstring): (ref colour, covered, figures)."""
    t0 = time.perf_counter()
    U = renderer.render_frame(base, visibility=True, depth=True)
    off = dataclasses.replace(base, lights=[dataclasses.replace(base.lights[0], intensity=0.0)] + list(base.lights[1:]))
    A = np.asarray(renderer.render_frame(off).color, np.float64)
    ids = U.visibility[..., 0].astype(np.int64)
    covered = ids > 0
    world = _world_points(U)
    Uc = np.asarray(U.color, np.float64)
    lit = covered & np.any(Uc[..., :3] - A[..., :3] > 0, axis=-1)
    v = np.ones(ids.shape)
    vv, sampled = converged_visibility(world[lit], ids[lit] == 1, base.lights[0].position, LIGHT_RADIUS)
    v[lit] = vv
    ref = A + v[..., None] * (Uc - A)
    return ref, covered, {"seconds": time.perf_counter() - t0, "penumbra_pixels": int(sampled.sum()),
                          "lit_pixels": int(lit.sum()), "ref_samples": REF_SAMPLES}


def _time(contestants: dict, rounds: int, warmup: int, seed: int, log) -> dict:
    """Interleaved rounds, shuffled per round: the bench's head_to_head without the settle frame
    (a 256-sample frame is ~17 s): name -> wall ms."""
    return head_to_head(contestants, rounds, warmup, progress=lambda line: log("  gi axes" + line[1:]),
                        seed=seed, settle=0)


def measure(renderer, gt, size=SIZE, rounds: int = 3, warmup: int = 1, ref_budget: int = 1_000_000,
            soft=SOFT_SAMPLES, rt=RT_SAMPLES, seed: int = 0, density: str = "80k", log=None) -> dict:
    """The two axes' points: per point wall ms (summary) and RMS/max error; the JSON's "gi_axes"."""
    log = log or (lambda s: None)
    base = bench_scene("phong", density, tuple(size), lights=2)
    scenes = {("soft", n): soft_scene(base, n) for n in soft}
    scenes.update({("raytrace", n): rt_scene(base, n) for n in rt})
    scenes[("raster", 1)] = base
    log(f"gi axes at {size[0]}x{size[1]}: sphere light samples {list(soft)}, ray-traced samples {list(rt)}, raster")
    fns = {k: (lambda s=s: renderer.render_frame(s)) for k, s in scenes.items()}
    times = _time({f"{k[0]} {k[1]}": f for k, f in fns.items()}, rounds, warmup, seed, log)
    points = []
    ref, covered, ref_info = soft_reference(renderer, base) if soft else (None, None, {})
    g = gt.get(Config(width=size[0], height=size[1], lights=2)) if (rt and gt is not None) else None
    rng = np.random.default_rng(seed)
    for (kind, n), s in scenes.items():
        rec = {"kind": kind, "samples": n, "wall_ms": summarize(times[f"{kind} {n}"])}
        if kind == "soft":
            col = np.asarray(renderer.render_frame(s).color, np.float64)
            rec["err"] = error_between(clamp01(col[..., :3][covered]), clamp01(ref[..., :3][covered]))
            rec["against"] = f"float64 converged visibility ({REF_SAMPLES} samples in the penumbra, closed form elsewhere)"
        else:
            res = renderer.render_frame(s, visibility=(n == 1), depth=(kind == "raster"))
            if g is not None:
                cov = (res.depth < 1.0) if kind == "raster" else None
                if cov is None:
                    cov = g["covered"]
                rec["err"] = error_vs_gt(np.asarray(res.color), cov, g)
                rec["against"] = f"ground truth (phong {g['density']}, {g['ss']}x{g['ss']} supersampled)"
            if n == 1:
                rec["err_ref"] = error_vs_reference(res, Config(width=size[0], height=size[1]), ref_budget, rng)
        points.append(rec)
        e = (rec.get("err") or {}).get("rms")
        log(f"  {kind} {n}: {rec['wall_ms']['median']:.0f} ms, rms {e if e is None else format(e, '.2e')}")
    return {"size": list(size), "light_radius": LIGHT_RADIUS, "reference": ref_info, "points": points,
            "rounds": rounds}


def table_lines(gi: dict) -> list[str]:
    lines = [f"gi axes ({gi['size'][0]}x{gi['size'][1]}, bench scene): wall ms (median) and RMS error",
             f"  soft shadows: the point light a sphere light of radius {gi['light_radius']}, vs the converged "
             f"float64 visibility ({gi['reference'].get('penumbra_pixels', '-')} penumbra pixels sampled "
             f"{gi['reference'].get('ref_samples', '-')} times)",
             "  ray tracing: method = raytrace, max_depth 0, vs the bench's ground truth at this size"]
    prev = {}
    for p in gi["points"]:
        e = (p.get("err") or {})
        rises = e.get("rms") is not None and prev.get(p["kind"]) is not None and e["rms"] > prev[p["kind"]]
        prev[p["kind"]] = e.get("rms")
        er = (p.get("err_ref") or {}).get("rms")
        lines.append(f"  {p['kind']:9} samples {p['samples']:>4}: {p['wall_ms']['median']:9.1f} ms  rms "
                     f"{'-' if e.get('rms') is None else format(e['rms'], '.3e')}  max "
                     f"{'-' if e.get('max') is None else format(e['max'], '.3f')}"
                     + ("" if er is None else f"  vs float64 twin (primary hits re-shaded) {er:.2e}")
                     + ("  <- error rises with samples: on lavapipe, pixels whose samples x traversal steps "
                        "pass its loop limit (65535) lose samples silently" if rises else ""))
    return lines


def plot(gi: dict, path) -> str:
    """Speed against error of the two axes (and the raster frame of the same size), log-log, each
    point labelled with its samples."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8.5, 6.0), dpi=100)
    styles = {"soft": ("tab:green", "o", "sphere light, shadow_samples (vs converged float64 visibility)"),
              "raytrace": ("tab:purple", "s", "ray traced, [raytrace] samples (vs ground truth)"),
              "raster": ("tab:red", "D", "raster Phong, no shadows (vs ground truth)")}
    for kind, (col, mk, label) in styles.items():
        pts = [(p["err"]["rms"], p["wall_ms"]["median"], p["samples"]) for p in gi["points"]
               if p["kind"] == kind and (p.get("err") or {}).get("rms")]
        if not pts:
            continue
        ax.plot([x for x, _, _ in pts], [y for _, y, _ in pts], "-", color=col, alpha=0.5)
        ax.scatter([x for x, _, _ in pts], [y for _, y, _ in pts], c=col, marker=mk, s=50, label=label, zorder=3)
        for x, y, n in pts:
            if kind != "raster":
                ax.annotate(f"{n}", (x, y), xytext=(5, 4), textcoords="offset points", fontsize=8, color=col)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("RMS error, linear RGB clamped to [0, 1], covered pixels (log)")
    ax.set_ylabel("wall ms per frame: render + readback, median (log)")
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(f"bench scene {gi['size'][0]}x{gi['size'][1]}: soft-shadow samples and ray-traced samples, "
                 f"speed against error", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)
