"""The texels a bake solves for: each covered texel of an object's light map as a point on its
surface (world position, geometric normal, the interpolated vertex normal the direct light is
shaded with, as the renderer's Phong shading does, triangle, world area), and the way back from a ray hit
(object, triangle, barycentrics) to the texel holding it.

A texel belongs to the triangle whose uv2 footprint holds its centre; a texel whose centre lies in
no triangle but whose square touches one (a chart's border: the centre within half a texel
diagonal of the triangle) takes the closest point of the nearest triangle, moved a little inside
it (``INSET`` of the way to the centroid), so that border texels - the ones bilinear filtering
blends into the chart - carry the chart's light, not the dilation's guess.  Texels are in image
order (row y holds v in [y/h, (y+1)/h), v down, as mesh/lightmap_uv.py's coverage).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: how far a border texel's sample point moves from the triangle's edge towards its centroid
INSET = 1e-3
#: a texel square touches a triangle when its centre is within this many texels of it
TOUCH = 0.5 * math.sqrt(2.0)
#: the smallest and largest light-map side
MIN_SIDE, MAX_SIDE = 4, 4096


@dataclass
class ObjectTexels:
    """One object's baked texels (k of them) in a w x h light map."""
    object: int                 # the scene object's index
    w: int
    h: int
    index: np.ndarray           # (k,) y * w + x
    triangle: np.ndarray        # (k,) the triangle the sample point lies on
    bary: np.ndarray            # (k, 3) its barycentrics there
    position: np.ndarray        # (k, 3) world space
    normal: np.ndarray          # (k, 3) the triangle's unit world normal
    area: np.ndarray            # (k,) the texel's world area (its uv area times the triangle's scale)
    lookup: np.ndarray          # (h * w,) texel -> position in this list, -1 where none
    shading: np.ndarray | None = None   # (k, 3) the interpolated vertex normal (unit), where the mesh has them

    @property
    def count(self) -> int:
        return len(self.index)


def world_geometry(positions, faces, model, normals=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World-space triangles (m, 3, 3), their unit normals (m, 3) (the winding's, turned to agree
    with the mean of the vertex normals where given) and world areas (m,)."""
    model = np.asarray(model, np.float64)
    p = np.asarray(positions, np.float64) @ model[:3, :3].T + model[:3, 3]
    tri = p[np.asarray(faces, np.int64)]
    c = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    a2 = np.linalg.norm(c, axis=1)
    n = c / np.where(a2 > 0, a2, 1.0)[:, None]
    if normals is not None:
        vn = np.asarray(normals, np.float64) @ np.linalg.inv(model[:3, :3])       # (M^-T n) as rows
        mean = vn[np.asarray(faces, np.int64)].sum(1)
        n = np.where((np.einsum("mc,mc->m", n, mean) < 0)[:, None], -n, n)
    return tri, n, 0.5 * a2


def map_size(uvs2, faces, world_area, resolution: float) -> int:
    """The light map's side: ``resolution`` texels per world unit along the surface, the charts
    covering the uv square's used fraction; between MIN_SIDE and MAX_SIDE."""
    t = np.asarray(uvs2, np.float64)[np.asarray(faces, np.int64)]
    uv_area = 0.5 * np.abs((t[:, 1, 0] - t[:, 0, 0]) * (t[:, 2, 1] - t[:, 0, 1])
                           - (t[:, 2, 0] - t[:, 0, 0]) * (t[:, 1, 1] - t[:, 0, 1])).sum()
    side = resolution * math.sqrt(float(np.sum(world_area)) / max(uv_area, 1e-12))
    return int(min(MAX_SIDE, max(MIN_SIDE, math.ceil(side))))


def object_texels(obj: int, positions, faces, uvs2, model, w: int, h: int, normals=None) -> ObjectTexels:
    """The texels of a w x h light map over the mesh's uv2 charts (see the module docstring)."""
    tri, nrm, area = world_geometry(positions, faces, model, normals)
    t = np.asarray(uvs2, np.float64)[np.asarray(faces, np.int64)] * np.array([w, h])   # texel units
    best = np.full(h * w, np.inf)
    owner = np.full(h * w, -1, np.int64)
    bary = np.zeros((h * w, 3))
    for k in range(len(t)):
        _claim(k, t[k], w, h, best, owner, bary)
    got = np.flatnonzero(owner >= 0)
    tk, b = owner[got], bary[got]
    pos = np.einsum("kj,kjc->kc", b, tri[tk])
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    uv_area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])                # in texels
    texel_area = area[tk] / np.maximum(uv_area[tk], 1e-300)
    lookup = np.full(h * w, -1, np.int64)
    lookup[got] = np.arange(len(got))
    shading = None
    if normals is not None:
        vn = np.asarray(normals, np.float64) @ np.linalg.inv(np.asarray(model, np.float64)[:3, :3])   # M^-T n, rows
        s = np.einsum("kj,kjc->kc", b, vn[np.asarray(faces, np.int64)[tk]])
        ln = np.linalg.norm(s, axis=1)
        ok = (ln > 0) & (np.einsum("kc,kc->k", s, nrm[tk]) > 0)
        shading = np.where(ok[:, None], s / np.where(ln > 0, ln, 1.0)[:, None], nrm[tk])
    return ObjectTexels(obj, w, h, got, tk, b, pos, nrm[tk], texel_area, lookup, shading)


def _claim(k, tri2, w, h, best, owner, bary) -> None:
    """Texels near triangle k (its texel-space corners tri2 (3, 2)) that it is the closest to."""
    lo = np.maximum(np.floor(tri2.min(0) - TOUCH).astype(int), 0)
    hi = np.minimum(np.ceil(tri2.max(0) + TOUCH).astype(int), [w - 1, h - 1])
    if (hi < lo).any():
        return
    xs, ys = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
    p = np.stack([xs.ravel() + 0.5, ys.ravel() + 0.5], 1)
    b, dist = _closest_barycentrics(p, tri2)
    idx = ys.ravel() * w + xs.ravel()
    take = (dist <= TOUCH) & (dist < best[idx])
    idx = idx[take]
    best[idx] = dist[take]
    owner[idx] = k
    bary[idx] = b[take]


def _closest_barycentrics(p, tri2) -> tuple[np.ndarray, np.ndarray]:
    """For points p (n, 2): barycentrics (n, 3) of the triangle's point closest to each (inside:
    the point's own; outside: the nearest edge point moved INSET towards the centroid) and the
    distance (0 inside)."""
    a, b, c = tri2
    det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
    if det == 0:
        return np.zeros((len(p), 3)), np.full(len(p), np.inf)
    d = p - a
    b1 = (d[:, 0] * (c[1] - a[1]) - (c[0] - a[0]) * d[:, 1]) / det
    b2 = ((b[0] - a[0]) * d[:, 1] - d[:, 0] * (b[1] - a[1])) / det
    bc = np.stack([1 - b1 - b2, b1, b2], 1)
    inside = (bc >= 0).all(1)
    best_d = np.full(len(p), np.inf)
    best_b = bc.copy()
    for i, j in ((0, 1), (1, 2), (2, 0)):
        e = tri2[j] - tri2[i]
        s = np.clip(((p - tri2[i]) @ e) / max(e @ e, 1e-300), 0.0, 1.0)
        q = tri2[i] + s[:, None] * e
        dist = np.linalg.norm(p - q, axis=1)
        nb = np.zeros((len(p), 3))
        nb[:, i], nb[:, j] = 1 - s, s
        closer = dist < best_d
        best_d = np.where(closer, dist, best_d)
        best_b = np.where(closer[:, None], nb, best_b)
    best_b = (1 - INSET) * best_b + INSET / 3
    return np.where(inside[:, None], bc, best_b), np.where(inside, 0.0, best_d)


def frames(n) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (k, 3) completing each unit normal n (k, 3) to an orthonormal frame
    (Duff et al. 2017, "Building an orthonormal basis, revisited")."""
    s = np.where(n[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (s + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t = np.stack([1 + s * n[:, 0] ** 2 * a, s * b, -s * n[:, 0]], 1)
    u = np.stack([b, s + n[:, 1] ** 2 * a, -n[:, 1]], 1)
    return t, u


def hit_texels(texels: list[ObjectTexels], uvs2: list[np.ndarray], faces: list[np.ndarray], offsets,
               hits) -> np.ndarray:
    """The global texel index (the objects' texels one after another, from ``offsets``) that each
    ray hit (a RayRecord array) lands in: the texel of its uv2 point; -1 for a miss or a texel the
    bake does not hold."""
    out = np.full(len(hits), -1, np.int64)
    hit = hits["hit"].astype(bool)
    for o, tx in enumerate(texels):
        sel = np.flatnonzero(hit & (hits["object"] == o))
        if not len(sel):
            continue
        f = np.asarray(faces[o], np.int64)[hits["triangle"][sel].astype(np.int64)]
        b1, b2 = hits["b1"][sel].astype(np.float64), hits["b2"][sel].astype(np.float64)
        uv = uvs2[o][f]
        p = (1 - b1 - b2)[:, None] * uv[:, 0] + b1[:, None] * uv[:, 1] + b2[:, None] * uv[:, 2]
        x = np.clip(np.floor(p[:, 0] * tx.w).astype(np.int64), 0, tx.w - 1)
        y = np.clip(np.floor(p[:, 1] * tx.h).astype(np.int64), 0, tx.h - 1)
        local = tx.lookup[y * tx.w + x]
        out[sel] = np.where(local >= 0, local + offsets[o], -1)
    return out
