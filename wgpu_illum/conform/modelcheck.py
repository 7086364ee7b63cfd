"""GPU-vs-float64 check of the illumination model on random shading points, term by term.

``wgpu-illum model-check --points 100000`` runs it and prints, per term, the max relative error,
the derived bound at that point, and the worst ratio error/bound (which must be <= 1).  The
points, materials and lights are drawn to cover the model's whole domain: shininess log-uniform in
[1, 1e4] plus exact 0, spot exponents 0..200, cutoffs 0..90 and 180, attenuation with a0 = 0,
lights from 1e-3 to 1e3 units away, zero normals, both specular models, both viewer modes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wgpu_illum.core import layout
from wgpu_illum.core import enums
from wgpu_illum.reference import bounds as B
from wgpu_illum.reference import lighting as ref

TERMS = ("total", "ambient", "diffuse", "specular_phong", "specular_blinn", "f_rad", "f_ang")


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_case(n: int, seed: int = 0, viewer: int = enums.VIEWER_LOCAL, n_lights: int = 16, n_materials: int = 32):
    """(points, materials, lights, frame): random, seeded; every point uses one light."""
    rng = np.random.default_rng(seed)
    mats = layout.zeros("Material", n_materials)
    mats["k_a"] = rng.uniform(0, 1, (n_materials, 3))
    mats["k_d"] = rng.uniform(0, 1, (n_materials, 3))
    mats["k_s"] = rng.uniform(0, 1, (n_materials, 3))
    mats["emission"] = rng.uniform(0, 0.2, (n_materials, 3))
    ns = 10.0 ** rng.uniform(0, 4, n_materials)
    ns[:2] = 0.0
    ns[2:4] = 1e4
    mats["n_s"] = ns
    mats["specular_model"] = np.arange(n_materials) % 2
    lights = layout.zeros("Light", n_lights)
    kind = np.arange(n_lights) % 3
    lights["kind"] = kind
    lights["position"] = rng.normal(0, 3, (n_lights, 3))
    lights["direction"] = _unit(rng.normal(size=(n_lights, 3)))
    cut = rng.uniform(0, 90, n_lights)
    cut[::5] = 90.0
    lights["cos_cutoff"] = np.where(kind == enums.LIGHT_SPOT, np.cos(np.radians(cut)), -1.0)
    expo = rng.uniform(0, 200, n_lights)
    expo[::4] = 0.0
    lights["spot_exponent"] = expo
    lights["diffuse"] = rng.uniform(0, 2, (n_lights, 3))
    lights["specular"] = rng.uniform(0, 2, (n_lights, 3))
    lights["ambient"] = rng.uniform(0, 0.3, (n_lights, 3))
    att = rng.uniform(0, 1, (n_lights, 3)) * np.array([1, 0.5, 0.2])
    att[::3, 0] = 0.0                     # a0 = 0 with a1, a2 > 0
    att[:, 2] += 1e-3
    lights["attenuation"] = att
    pts = layout.zeros("ShadePoint", n)
    li = rng.integers(0, n_lights, n)
    pts["light"] = li
    pts["material"] = rng.integers(0, n_materials, n)
    # points around their light, at distances 1e-3 .. 1e3, often inside spot cones
    dist = 10.0 ** rng.uniform(-3, 3, n)
    toward = np.where((kind[li] == enums.LIGHT_SPOT)[:, None] & (rng.uniform(size=(n, 1)) < 0.6),
                      _unit(lights["direction"][li] + rng.normal(0, 0.5, (n, 3))), _unit(rng.normal(size=(n, 3))))
    p = lights["position"][li].astype(np.float64) + dist[:, None] * toward
    p[:, 2] -= 4.0                         # mostly in front of the eye
    pts["position"] = p
    nrm = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-3, 3, (n, 1))
    nrm[::997] = 0.0                       # zero normals
    pts["normal"] = nrm
    frame = layout.zeros("Frame")
    frame["ambient"] = rng.uniform(0, 0.2, 3)
    frame["num_lights"] = n_lights
    frame["viewer"] = viewer
    return pts, mats, lights, frame


@dataclass
class TermStat:
    term: str
    n: int
    max_rel: float          # max |g - r| / |r| over points with |r| >= 1e-3 max|r|
    bound_rel_at_max: float # the derived bound / |r| at that point
    median_bound_rel: float
    worst_ratio: float      # max |g - r| / B over all points (<= 1 conforms)
    violations: int
    ambiguous: int


def compare(gpu, cpu, bnd, points, materials) -> list[TermStat]:
    model = np.asarray(materials)["specular_model"][points["material"]]
    amb = bnd["ambiguous"]
    out = []
    for term in TERMS:
        if term.startswith("specular"):
            sel = model == (enums.SPECULAR_PHONG if term.endswith("phong") else enums.SPECULAR_BLINN)
            g, r, b = gpu["specular"][sel, :3], cpu["specular"][sel, :3], bnd["specular"][sel]
            a = amb[sel]
        elif term in ("f_rad", "f_ang"):
            k = 0 if term == "f_rad" else 1
            g, r, b = gpu["factors"][:, k:k + 1], cpu["factors"][:, k:k + 1], bnd[term][:, None]
            a = amb
        else:
            g, r, b = gpu[term][:, :3], cpu[term][:, :3], bnd[term]
            a = amb
        g = g.astype(np.float64)
        err = np.abs(g - r)
        ratio = err / np.maximum(b, 1e-300)
        mag = np.abs(r)
        big = mag >= 1e-3 * max(mag.max(), 1e-300)
        rel = np.where(big, err / np.maximum(mag, 1e-300), 0.0)
        i = np.unravel_index(np.argmax(rel), rel.shape) if rel.size else None
        out.append(TermStat(term, int(r.shape[0]), float(rel.max()) if rel.size else 0.0,
                            float(b[i] / mag[i]) if i is not None and mag[i] > 0 else 0.0,
                            float(np.median(b[big] / mag[big])) if big.any() else 0.0,
                            float(ratio.max()) if ratio.size else 0.0, int((ratio > 1).any(-1).sum()),
                            int(a.sum())))
    return out


def run(n: int = 100_000, seed: int = 0, ctx=None):
    """Both viewer modes; returns (stats per viewer, non-finite count)."""
    from wgpu_illum.gpu.points import shade_points_gpu
    results = {}
    nonfinite = 0
    for viewer, name in ((enums.VIEWER_LOCAL, "local"), (enums.VIEWER_INFINITE, "infinite")):
        pts, mats, lights, frame = random_case(n, seed + viewer, viewer)
        g = shade_points_gpu(pts, mats, lights, frame, ctx)
        nonfinite += int((~np.isfinite(g["total"])).sum())
        r = ref.shade_points(pts, mats, lights, frame)
        b = B.shade_points_bounds(pts, mats, lights, frame)
        results[name] = compare(g, r, b, pts, mats)
    return results, nonfinite


def format_table(results) -> str:
    lines = [f"{'viewer':9} {'term':15} {'points':>7} {'max rel err':>12} {'bound there':>12} "
             f"{'median bound':>12} {'max err/bound':>13} {'over':>5} {'ambig':>6}"]
    for viewer, stats in results.items():
        for s in stats:
            lines.append(f"{viewer:9} {s.term:15} {s.n:7d} {s.max_rel:12.3e} {s.bound_rel_at_max:12.3e} "
                         f"{s.median_bound_rel:12.3e} {s.worst_ratio:13.3f} {s.violations:5d} {s.ambiguous:6d}")
    return "\n".join(lines)
