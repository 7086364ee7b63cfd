"""Twin of raycast.wgsl: the watertight ray-triangle test (Woop, Benthin and Wald 2013), the
robust origin offset (Waechter and Binder, Ray Tracing Gems ch. 6), closest-hit and any-hit
queries, vectorised over rays in float64.

The twin tests every ray against every world-space triangle (a brute-force loop, in blocks that
bound the memory): it is the definition the GPU's traversal is checked against, not a fast path.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core import layout
from wgpu_illum.core.constants import RAY_BOX_SLACK, RAY_OFFSET_FLOAT_SCALE, RAY_OFFSET_INT_SCALE, RAY_OFFSET_ORIGIN
from wgpu_illum.core.rays import check_rays

_BLOCK = 1 << 21   # ray x triangle pairs per block


def ray_offset(p, n) -> np.ndarray:
    """Twin of ray_offset: p moved off its surface along n (per component: RAY_OFFSET_INT_SCALE n
    units in the last place of p's float32 value, or RAY_OFFSET_FLOAT_SCALE n within
    RAY_OFFSET_ORIGIN of 0).  The ulp steps are float32's, as on the GPU."""
    p32 = np.asarray(p, np.float32)
    n = np.asarray(n, np.float64)
    of_i = np.trunc(RAY_OFFSET_INT_SCALE * n.astype(np.float32)).astype(np.int32)
    p_i = (p32.view(np.int32) + np.where(p32 < 0, -of_i, of_i)).view(np.float32)
    return np.where(np.abs(p32) < RAY_OFFSET_ORIGIN, p32 + RAY_OFFSET_FLOAT_SCALE * n, p_i.astype(np.float64))


def ray_shear(d: np.ndarray):
    """Twin of ray_shear: (kx, ky, kz) per ray and the shear (d_kx / d_kz, d_ky / d_kz, 1 / d_kz)."""
    a = np.abs(d)
    kz = np.where((a[:, 0] >= a[:, 1]) & (a[:, 0] >= a[:, 2]), 0, np.where(a[:, 1] >= a[:, 2], 1, 2))
    kx, ky = (kz + 1) % 3, (kz + 2) % 3
    r = np.arange(len(d))
    neg = d[r, kz] < 0
    kx, ky = np.where(neg, ky, kx), np.where(neg, kx, ky)
    dz = d[r, kz]
    return kx, ky, kz, np.stack([d[r, kx] / dz, d[r, ky] / dz, 1.0 / dz], -1)


def shear_vertex(v: np.ndarray, o: np.ndarray, shear) -> np.ndarray:
    """Twin of shear_vertex: v (rays, tris, 3) in the frame of rays o (rays, 3) with ``shear``."""
    kx, ky, kz, s = shear
    p = v - o[:, None, :]
    pz = np.take_along_axis(p, kz[:, None, None], 2)[..., 0]
    px = np.take_along_axis(p, kx[:, None, None], 2)[..., 0]
    py = np.take_along_axis(p, ky[:, None, None], 2)[..., 0]
    return np.stack([px - s[:, None, 0] * pz, py - s[:, None, 1] * pz, s[:, None, 2] * pz], -1)


def edge_function(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Twin of edge_function: p_x q_y - p_y q_x, the lexicographically smaller end first."""
    first = (p[..., 0] < q[..., 0]) | ((p[..., 0] == q[..., 0]) & (p[..., 1] < q[..., 1]))
    return np.where(first, p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0],
                    -(q[..., 0] * p[..., 1] - q[..., 1] * p[..., 0]))


def triangle_hit(a, b, c):
    """Twin of triangle_hit on sheared vertices: (hit, t, b1, b2), arrays of a's leading shape."""
    u, v, w = edge_function(c, b), edge_function(a, c), edge_function(b, a)
    det = u + v + w
    outside = ((u < 0) | (v < 0) | (w < 0)) & ((u > 0) | (v > 0) | (w > 0))
    hit = ~outside & (det != 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(hit, 1.0 / np.where(hit, det, 1.0), 0.0)
    return hit, (u * a[..., 2] + v * b[..., 2] + w * c[..., 2]) * inv, v * inv, w * inv


def box_entry(lo, hi, o, d, t_max) -> np.ndarray:
    """Twin of rc_box: the robust slab test (Ize 2013) of rays (o, d) against boxes [lo, hi]
    (all (n, 3)): t_near = max(min(t0, t1), 0), t_far = min(max(t0, t1), t_max)
    RAY_BOX_SLACK with t0,1 = (lo, hi - o) / d; t_near where t_near <= t_far, else -1."""
    d = np.asarray(d, np.float64)
    inv = np.where(np.abs(d) < 1e-30, 1e30, 1.0 / np.where(d == 0, 1.0, d))
    t0 = (np.asarray(lo, np.float64) - o) * inv
    t1 = (np.asarray(hi, np.float64) - o) * inv
    t_near = np.maximum(np.minimum(t0, t1).max(1), 0.0)
    t_far = np.minimum(np.maximum(t0, t1).min(1), t_max) * RAY_BOX_SLACK
    return np.where(t_near <= t_far, t_near, -1.0)


def _blocks(n_rays: int, n_tris: int):
    step = max(1, _BLOCK // max(n_tris, 1))
    for s in range(0, n_rays, step):
        yield slice(s, min(n_rays, s + step))


def ray_closest(origins, dirs, t_max, tris, ids=None) -> np.ndarray:
    """Twin of ray_closest: for each ray the nearest hit with t in (0, t_max) on the world-space
    triangles ``tris`` (m, 3, 3); a RayRecord array (object, triangle from ``ids`` (m, 2), default
    (0, index)).  Ties in t go to the lower triangle index, as in the GPU's loop."""
    o, d, t_max = check_rays(origins, dirs, t_max)
    tris = np.asarray(tris, np.float64).reshape(-1, 3, 3)
    ids = np.stack([np.zeros(len(tris), np.int64), np.arange(len(tris))], 1) if ids is None else np.asarray(ids)
    out = layout.zeros("RayRecord", len(o))
    for sl in _blocks(len(o), len(tris)):
        if not len(tris):
            break
        hit, t, b1, b2 = _hits(o[sl], d[sl], tris)
        hit &= (t > 0) & (t < t_max[sl, None])
        tt = np.where(hit, t, np.inf)
        k = np.argmin(tt, 1)
        r = np.arange(len(k))
        got = hit[r, k]
        rec = out[sl]
        rec["hit"] = got
        rec["t"] = np.where(got, t[r, k], 0.0)
        rec["object"] = np.where(got, ids[k, 0], 0)
        rec["triangle"] = np.where(got, ids[k, 1], 0)
        rec["b1"] = np.where(got, b1[r, k], 0.0)
        rec["b2"] = np.where(got, b2[r, k], 0.0)
        out[sl] = rec
    return out


def ray_occluded(origins, dirs, t_max, tris) -> np.ndarray:
    """Twin of ray_occluded: whether any triangle of ``tris`` (m, 3, 3) is hit with t in (0, t_max)."""
    o, d, t_max = check_rays(origins, dirs, t_max)
    tris = np.asarray(tris, np.float64).reshape(-1, 3, 3)
    out = np.zeros(len(o), bool)
    for sl in _blocks(len(o), len(tris)):
        if not len(tris):
            break
        hit, t, _, _ = _hits(o[sl], d[sl], tris)
        out[sl] = (hit & (t > 0) & (t < t_max[sl, None])).any(1)
    return out


def _hits(o, d, tris):
    shear = ray_shear(d)
    v = [shear_vertex(np.broadcast_to(tris[None, :, j], (len(o), len(tris), 3)), o, shear) for j in range(3)]
    return triangle_hit(*v)


def world_triangles(objects) -> tuple[np.ndarray, np.ndarray]:
    """The objects' triangles in world space (m, 3, 3), float64, and their (object, triangle) ids."""
    tris, ids = [], []
    for i, (p, t, m) in enumerate(objects):
        p = np.asarray(p, np.float64)
        w = p @ np.asarray(m, np.float64)[:3, :3].T + np.asarray(m, np.float64)[:3, 3]
        tris.append(w[np.asarray(t, np.int64)])
        ids.append(np.stack([np.full(len(t), i), np.arange(len(t))], 1))
    if not tris:
        return np.zeros((0, 3, 3)), np.zeros((0, 2), np.int64)
    return np.concatenate(tris), np.concatenate(ids)


# f32's unit roundoff, and the multiple of it in each error bound below (derived in hit_bounds)
F32_U = 2.0 ** -24
HIT_ROUNDINGS = 192


def hit_bounds(origins, dirs, tris, moved=None) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on the f32 GPU's error in t and in the barycentrics of a hit of ray i on triangle
    tris[i] (both (n, 3) / (n, 3, 3)), from WGSL's accuracy rules (+, -, * correctly rounded:
    error <= u |x|, u = 2^-24; division within 2.5 ulp <= 5u).

    With P_j = v_j - o and M_j = |P_j|: a sheared coordinate x_j = P_kx - S_x P_kz (|S_x| <= 1, so
    |x_j| <= 2 M_j) carries u M (the subtraction v - o) + u M (that error times S_x) + 5u M (S_x's
    division) + u M (the product) + 2u M (the difference) <= 10 u M_j.  An edge function
    e(p, q) = x_p y_q - y_p x_q then errs by 2 (10u M_p 2 M_q + 2 M_p 10u M_q) from its inputs and
    16 u M_p M_q from its own two products and difference: |de| <= 96 u M_p M_q.  With
    E = M_0 M_1 + M_1 M_2 + M_2 M_0 and det = U + V + W, b = V / det moves by at most
    (|dV| + |b| |d det|) / |det| <= 2 96 u E / |det| (|b| <= 1 on a hit), and
    t = (U a_z + V b_z + W c_z) / det, |a_z| <= M / |d_kz|, by at most K u E (max_j M_j / |d_kz| + |t|) / |det|:
        |db| <= K u E / |det|,   |dt| <= K u E (max_j M_j / |d_kz| + |t|) / |det| + K u |t|,
    K = HIT_ROUNDINGS = 192 (the smaller terms - 1/det's division, the sums' roundings - are
    inside the factor 2 taken on 96).  ``moved`` (n,) bool: the hit object's model matrix is not
    the identity; the ray's move into object space (an f32 matrix of its own, rounded entries)
    then shifts it by a few u (|o| + |v|), so M_j + |o| + |v_j| replaces M_j.  A hit within |db|
    of an edge, or two hits within |dt|, are the ambiguity band where f32 and float64 may rightly
    disagree."""
    o = np.asarray(origins, np.float64)
    d = np.asarray(dirs, np.float64)
    tris = np.asarray(tris, np.float64)
    P = tris - o[:, None, :]
    L = np.linalg.norm(P, axis=2)
    if moved is not None:
        L = L + np.asarray(moved)[:, None] * (np.linalg.norm(o, axis=1)[:, None] + np.linalg.norm(tris, axis=2))
    E = L[:, 0] * L[:, 1] + L[:, 1] * L[:, 2] + L[:, 2] * L[:, 0]
    shear = ray_shear(d)
    s = [shear_vertex(tris[:, None, j], o, shear)[:, 0] for j in range(3)]
    det = np.abs(edge_function(s[2], s[1]) + edge_function(s[0], s[2]) + edge_function(s[1], s[0]))
    with np.errstate(divide="ignore"):
        db = HIT_ROUNDINGS * F32_U * E / det
        hit, t, _, _ = triangle_hit(*[x[:, None] for x in s])
    dz = np.take_along_axis(np.abs(d), shear[2][:, None], 1)[:, 0]
    dt = db * (L.max(1) / dz + np.abs(t[:, 0])) + HIT_ROUNDINGS * F32_U * np.abs(t[:, 0])
    return dt, db


def pair_hit(origins, dirs, tris):
    """Ray i against triangle tris[i] in float64, signed: (t, smallest barycentric) with the
    barycentrics U/det, V/det, W/det of the watertight test (negative: outside that edge), for the
    ambiguity bands of the conformance suite.  det = 0 (a degenerate triangle or a ray in its
    plane): t = inf, smallest barycentric 0 (always in the edge band)."""
    o = np.asarray(origins, np.float64)
    d = np.asarray(dirs, np.float64)
    tris = np.asarray(tris, np.float64)
    shear = ray_shear(d)
    a, b, c = [shear_vertex(tris[:, None, j], o, shear)[:, 0] for j in range(3)]
    u, v, w = edge_function(c, b), edge_function(a, c), edge_function(b, a)
    det = u + v + w
    ok = det != 0
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        t = np.where(ok, (u * a[:, 2] + v * b[:, 2] + w * c[:, 2]) * inv, np.inf)
    bmin = np.where(ok, np.minimum(np.minimum(u * inv, v * inv), w * inv), 0.0)
    return t, bmin
