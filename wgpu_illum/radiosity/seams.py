"""Seam stitching: the texels on both sides of a chart seam adjusted so that the two charts'
bilinear lookups agree along the seam (least squares, the method of Unity's "stitch seams" and
of Sloan's seam optimisation; Liu, Ferguson and Jacobson 2017, "Seamless"), on smooth edges
only (across a hard edge, a box's, the light is rightly discontinuous).

Across a seam the surface is continuous but its two sides read different texels of the map (each
chart's border and its dilated gutter), so even with gutters (radiosity/run.py bake_layout) the
looked-up value steps there (benchmarks/bake_seams.py).  Per seam edge, SAMPLES_PER_TEXEL points
per texel of its length in uv are taken on both sides, and the map x minimises

    sum_s (B_a(x, s) - B_b(x, s))^2 + sum_t w_t (x_t - x0_t)^2

(B_a, B_b: the bilinear lookups of the two sides at sample s; x0 the baked map; w_t = COVERED
for a texel the bake solved, GUTTER for a dilated one, which only lookups at a chart's border
read), by conjugate gradients on its normal equations, per channel, then clamped at 0 (light is not
negative; the solution may dip below by ~1e-5 of the map's range).  Only texels that a seam
sample reads change.  A seam's texels that are shared by more than one seam are solved together.
"""

from __future__ import annotations

import numpy as np

#: seam samples per texel of the seam's length (in the longer side's texels)
SAMPLES_PER_TEXEL = 3
#: the weight keeping a texel near its baked value: solved texels, dilated texels
COVERED, GUTTER = 0.1, 1e-3
#: an edge is smooth (a seam to stitch) when its two sides' vertex normals agree to this cosine
SMOOTH = 0.999
#: conjugate-gradient steps (the system is well conditioned: each unknown has weight >= GUTTER)
CG_STEPS = 200


def seam_edges(positions, faces, uvs2, walls=None, normals=None) -> list[tuple[np.ndarray, np.ndarray]]:
    """The seams of a mesh: per edge whose two faces share its end positions but not their uv2,
    the pair ((2, 2) uv2 of its ends on side a, the same on side b), ends in the same order.
    ``walls``: a function of points (k, 3) -> bool (k,), true on a cut where a wall stands
    (radiosity/charts.py); an edge with both ends there is not a seam.  With ``normals`` (the
    vertex normals) only smooth edges are seams: a hard edge (a box's; its two sides' vertex
    normals differ by more than SMOOTH) has light that is rightly discontinuous across it."""
    p = np.asarray(positions, np.float64)
    uv = np.asarray(uvs2, np.float64)
    f = np.asarray(faces, np.int64)
    if normals is not None:
        nrm = np.asarray(normals, np.float64)
        nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    _, pid = np.unique(np.round(p, 9), axis=0, return_inverse=True)
    pid = pid.reshape(-1)
    edges: dict = {}
    for t in range(len(f)):
        for a, b in ((0, 1), (1, 2), (2, 0)):
            va, vb = f[t, a], f[t, b]
            if pid[va] > pid[vb]:
                va, vb = vb, va
            edges.setdefault((pid[va], pid[vb]), []).append((va, vb))
    out = []
    for ends in edges.values():
        if len(ends) != 2:
            continue
        (a0, a1), (b0, b1) = ends
        if walls is not None and walls(p[[a0, a1]]).all():
            continue
        if normals is not None and (np.einsum("kc,kc->k", nrm[[a0, a1]], nrm[[b0, b1]]) < SMOOTH).any():
            continue
        ua, ub = uv[[a0, a1]], uv[[b0, b1]]
        if np.abs(ua - ub).max() > 1e-7:
            out.append((ua, ub))
    return out


def _bilinear_rows(uv, w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
    """For points uv (k, 2): the flat indices (k, 4) and weights (k, 4) of sample_bilinear's
    four texels (clamped to the border)."""
    x = uv * np.array([w, h]) - 0.5
    i = np.floor(x).astype(np.int64)
    fx, fy = (x - i).T
    cols, wts = [], []
    for dx, dy, wt in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        xx = np.clip(i[:, 0] + dx, 0, w - 1)
        yy = np.clip(i[:, 1] + dy, 0, h - 1)
        cols.append(yy * w + xx)
        wts.append(wt)
    return np.stack(cols, 1), np.stack(wts, 1)


def stitch(img, covered, seams) -> np.ndarray:
    """The map ``img`` (h, w, c) float32 stitched along ``seams`` (seam_edges); ``covered``
    (h, w): the texels the bake solved (the others are dilation)."""
    h, w = img.shape[:2]
    if not seams:
        return img
    ua, ub = [], []
    for a, b in seams:
        n = max(2, int(np.ceil(SAMPLES_PER_TEXEL * max(np.abs((a[1] - a[0]) * [w, h]).max(),
                                                      np.abs((b[1] - b[0]) * [w, h]).max()))))
        s = (np.arange(n) + 0.5) / n
        ua.append(a[0] + s[:, None] * (a[1] - a[0]))
        ub.append(b[0] + s[:, None] * (b[1] - b[0]))
    ca, wa = _bilinear_rows(np.concatenate(ua), w, h)
    cb, wb = _bilinear_rows(np.concatenate(ub), w, h)
    cols = np.concatenate([ca, cb], 1)                       # (S, 8)
    wts = np.concatenate([wa, -wb], 1)
    unknown, local = np.unique(cols, return_inverse=True)
    local = local.reshape(cols.shape)
    lam = np.where(np.asarray(covered).reshape(-1)[unknown], COVERED, GUTTER)
    flat = np.asarray(img, np.float64).reshape(h * w, -1)
    x0 = flat[unknown]                                        # (U, c)

    def apply(x):                                            # (A^T A + diag lam) x
        r = np.einsum("sk,skc->sc", wts, x[local])
        out = lam[:, None] * x
        np.add.at(out, local.reshape(-1), (wts[..., None] * r[:, None, :]).reshape(-1, x.shape[1]))
        return out

    b = lam[:, None] * x0
    x = x0.copy()
    r = b - apply(x)
    p = r.copy()
    rr = (r * r).sum(0)
    for _ in range(CG_STEPS):
        if (rr <= 1e-24 * np.maximum((b * b).sum(0), 1e-300)).all():
            break
        ap = apply(p)
        alpha = rr / np.maximum((p * ap).sum(0), 1e-300)
        x += alpha * p
        r -= alpha * ap
        rr_new = (r * r).sum(0)
        p = r + (rr_new / np.maximum(rr, 1e-300)) * p
        rr = rr_new
    out = flat.copy()
    out[unknown] = np.maximum(x, 0.0)                         # light is >= 0: least squares may dip below
    return out.reshape(img.shape).astype(np.float32)
