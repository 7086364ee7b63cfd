"""Float64 twin of ``wgsl/cs_displace.wgsl``: uniform subdivision with canonical edge points,
displacement along the interpolated normal, normals from Blinn's perturbation."""

from __future__ import annotations

import numpy as np

from wgpu_illum.reference import bump as BM
from wgpu_illum.reference import texture as T
from wgpu_illum.core.geometry import subdivision_pattern
from wgpu_illum.reference.lighting import safe_normalize


def displace(positions, normals, uvs, pu, pv, faces, height_levels, scale: float, level: int):
    """The displaced mesh: (positions, normals, uvs, faces), float64, the GPU's vertex order."""
    n = 1 << level
    pts, tris = subdivision_pattern(n)
    m = len(faces)
    per = len(pts)
    attrs = [np.asarray(a, np.float64) for a in (positions, normals, uvs, pu, pv)]
    f = np.asarray(faces, np.int64)
    i, j = pts[:, 0], pts[:, 1]
    out = [np.zeros((m, per, a.shape[1])) for a in attrs]

    def edge(ia, ib, k):
        lo = ia < ib
        a_, b_ = np.where(lo, ia, ib), np.where(lo, ib, ia)
        t = np.where(lo[:, None], k[None, :] / n, (n - k[None, :]) / n)         # (m, p)
        out = []
        for A in attrs:
            v = A[a_][:, None, :] + t[..., None] * (A[b_][:, None, :] - A[a_][:, None, :])
            v = np.where((k == 0)[None, :, None], A[ia][:, None, :], v)       # the ends exactly
            v = np.where((k == n)[None, :, None], A[ib][:, None, :], v)
            out.append(v)
        return out
    wb, wd = i / n, j / n
    wa = 1.0 - wb - wd
    interior = [wa[None, :, None] * A[f[:, 0]][:, None] + wb[None, :, None] * A[f[:, 1]][:, None]
                + wd[None, :, None] * A[f[:, 2]][:, None] for A in attrs]
    e01 = edge(f[:, 0], f[:, 1], i)
    e02 = edge(f[:, 0], f[:, 2], j)
    e12 = edge(f[:, 1], f[:, 2], j)
    for q in range(len(attrs)):
        v = interior[q]
        v = np.where(((i + j) == n)[None, :, None], e12[q], v)
        v = np.where((i == 0)[None, :, None], e02[q], v)
        v = np.where((j == 0)[None, :, None], e01[q], v)
        out[q] = v
    P, N, UV, PU, PV = (o.reshape(m * per, -1) for o in out)
    h = T.sample_bilinear(height_levels, T.LINEAR_RGBA, 0, UV, BM.REPEAT)[:, 0]
    Pd = P + (scale * h)[:, None] * safe_normalize(N)
    Nd = BM.bump_normal(N, PU, PV, BM.height_gradient(height_levels, T.LINEAR_RGBA, UV), scale)
    F = (np.arange(m)[:, None, None] * per + tris[None]).reshape(-1, 3)
    return Pd, Nd, UV, F
