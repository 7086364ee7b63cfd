"""The float64 radiosity twin: a dense solver on a coarse patch mesh, the reference the GPU bake
is checked against.

Units are the renderer's: a surface's outgoing colour is C = E + k_d L, where L is what a light
map in `mode = "add"` stores (mesh_common.wgsl: I' = I + k_d L).  For the direct part the note's
model gives L_dir = sum_l V_l f_rad f_ang I_l,diff max(N . L, 0) (diffuse_term with k_d = 1, the
renderer's lights carry no 1/pi); for a Lambertian surface the interreflected part is then
L_ind(x) = sum_j F_xj C_j with the form factor F_xj = int_j cos t_x cos t_y V / (pi r^2) dA_y.
So per patch i (rho = k_d):

    C_i = E_i + rho_i (D_i + sum_j F_ij C_j),   i.e.   (I - rho F) C = E + rho D,

the classic (I - rho F) B = E with E + rho D as the source.  The light map's value is
L_i = D_i + sum_j F_ij C_j (mode "all") or sum_j F_ij C_j (mode "indirect").

Form factors, F_ij = (1/A_i) int_i F_{x->j} dA_x:
- the outer integral: the mean over the centroids of the s^2 equal sub-triangles of each of
  patch i's triangles (``order`` s; midpoint rule, error O(h^2) where the integrand is smooth);
- the inner one in closed form: Lambert's contour integral from the point x to triangle j,
  clipped to x's upper hemisphere, F_{x->j} = |sum_k gamma_k n_x . u_k| / 2 pi (u_k the unit
  normal of the plane through x and edge k, gamma_k the edge's angle at x), 0 when x is behind
  or in j's plane; so without occluders a point inside a closed enclosure sees row sum 1 to
  rounding (the furnace);
- visibility: j is cut into s_v^2 equal sub-triangles j_k (``vis_order`` s_v), and
  F_{x->j} = sum_k F_{x->j_k} V_k, V_k in {0, 1} from one ray from x (moved off its surface by
  ray_offset) to j_k's centroid (moved off j the same way) that reference/raycast.py's
  ray_occluded finds unblocked, or not; exact where nothing blocks, its error where something
  does shows in the row sums of a closed enclosure (row_defect).

Patches are groups of triangles (a light-map texel is two): ``groups`` (m,) maps a triangle to its
patch, form factors aggregate as F_PQ = sum_{i in P, j in Q} A_i F_ij / A_P.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from wgpu_illum.core import enums
from wgpu_illum.reference import lighting as RL
from wgpu_illum.reference.raycast import ray_occluded, ray_offset

# t_max for a ray to a directional light (raycast.wgsl: a large finite f32)
FAR = 3.0e38


class PatchMesh(NamedTuple):
    """World-space triangles (m, 3, 3) and their patch index (m,); patches are 0..n-1."""
    tris: np.ndarray
    groups: np.ndarray

    @property
    def count(self) -> int:
        return int(self.groups.max()) + 1 if len(self.groups) else 0


def triangle_normals(tris) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (b - a) x (c - a) / |..| (the winding's side) and areas of triangles (m, 3, 3)."""
    tris = np.asarray(tris, np.float64)
    c = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n2 = np.linalg.norm(c, axis=1)
    return c / n2[:, None], 0.5 * n2


def grid_quad(corner, edge_u, edge_v, nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """The parallelogram corner + [0, 1] edge_u + [0, 1] edge_v as nu x nv quad patches, two
    triangles each, wound so that the normal is edge_u x edge_v: (2 nu nv, 3, 3) and patch ids."""
    o, eu, ev = (np.asarray(x, np.float64) for x in (corner, edge_u, edge_v))
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    i, j = i.ravel(), j.ravel()
    p = lambda a, b: o + (a[:, None] / nu) * eu + (b[:, None] / nv) * ev  # noqa: E731
    p00, p10, p11, p01 = p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1)
    tris = np.stack([np.stack([p00, p10, p11], 1), np.stack([p00, p11, p01], 1)], 1).reshape(-1, 3, 3)
    return tris, np.repeat(np.arange(nu * nv), 2)


def join(*parts) -> PatchMesh:
    """Patch meshes (tris, groups) side by side, the later ones' patch ids shifted past the earlier."""
    tris, groups, base = [], [], 0
    for t, g in parts:
        tris.append(np.asarray(t, np.float64))
        groups.append(np.asarray(g) + base)
        base += int(np.max(g)) + 1
    return PatchMesh(np.concatenate(tris), np.concatenate(groups))


def box_inside(lo, hi, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The six faces of the box [lo, hi] with normals pointing in, n x n patches each."""
    return _box(lo, hi, n, inward=True)


def box_outside(lo, hi, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The six faces of the box [lo, hi] with normals pointing out, n x n patches each."""
    return _box(lo, hi, n, inward=False)


def _box(lo, hi, n, inward):
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    s = hi - lo
    parts = []
    for ax in range(3):
        u, v = (ax + 1) % 3, (ax + 2) % 3
        eu, ev = np.eye(3)[u] * s[u], np.eye(3)[v] * s[v]
        for side in (0, 1):
            corner = lo + np.eye(3)[ax] * s[ax] * side
            # eu x ev points along +ax: inward on the low side, outward on the high side
            keep = (side == 0) == inward
            parts.append(grid_quad(corner, eu, ev, n, n) if keep else grid_quad(corner, ev, eu, n, n))
    return tuple(join(*parts))


def subdivide(tris, order: int) -> np.ndarray:
    """The order^2 equal sub-triangles of each triangle (m, 3, 3): (m, order^2, 3, 3), same winding."""
    s = int(order)
    corners = []
    for i in range(s):
        for j in range(s - i):
            corners.append(((i, j), (i + 1, j), (i, j + 1)))
            if i + j <= s - 2:
                corners.append(((i + 1, j), (i + 1, j + 1), (i, j + 1)))
    b = np.array(corners, np.float64) / s               # (s^2, 3 corners, weights of vertices 1, 2)
    w = np.concatenate([1.0 - b.sum(2, keepdims=True), b], 2)
    return np.einsum("qvk,mkc->mqvc", w, np.asarray(tris, np.float64))


def sample_points(tris, order: int) -> np.ndarray:
    """The centroids of the order^2 equal sub-triangles of each triangle: (m, order^2, 3)."""
    return subdivide(tris, order).mean(2)


def point_triangle_form_factor(x, n, tris, tri_normals) -> np.ndarray:
    """F from the differential area at x (..., 3) with unit normal n to triangles (..., 3, 3) with
    unit normals (..., 3), unoccluded, in closed form (Lambert's contour integral, the triangle
    clipped to n . (y - x) >= 0): |sum_k gamma_k n . u_k| / (2 pi); 0 when x is not in front of
    the triangle's plane."""
    x, n = np.asarray(x, np.float64), np.asarray(n, np.float64)
    r = np.asarray(tris, np.float64) - x[..., None, :]
    front = np.einsum("...c,...c->...", tri_normals, -r[..., 0, :]) > 0
    h = np.einsum("...kc,...c->...k", r, n)
    q, ok = _clip_hemisphere(r, h)
    total = np.zeros(q.shape[:-2])
    for k in range(q.shape[-2]):
        a, b = q[..., k, :], q[..., (k + 1) % q.shape[-2], :]
        c = np.cross(a, b)
        cn = np.linalg.norm(c, axis=-1)
        gamma = np.arctan2(cn, np.einsum("...c,...c->...", a, b))
        with np.errstate(invalid="ignore", divide="ignore"):
            term = gamma * np.einsum("...c,...c->...", c, n) / cn
        total += np.where(cn > 0, term, 0.0)
    return np.where(front & ok, np.abs(total) / (2.0 * np.pi), 0.0)


def _clip_hemisphere(r, h):
    """Sutherland-Hodgman of the triangle r (..., 3, 3) against h >= 0: six slots (each edge's
    start vertex if kept, its crossing if it crosses), an empty slot holding the previous kept
    point (a zero-length edge adds nothing to the contour integral).  Also: any point kept."""
    slots, valid = [], []
    for k in range(3):
        a, b, ha, hb = r[..., k, :], r[..., (k + 1) % 3, :], h[..., k], h[..., (k + 1) % 3]
        slots.append(a)
        valid.append(ha >= 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(ha != hb, ha / (ha - hb), 0.0)
        slots.append(a + (b - a) * t[..., None])
        valid.append((ha >= 0) != (hb >= 0))
    q = np.stack(slots, -2)
    v = np.stack(valid, -1)
    last = np.zeros(q.shape[:-2] + (3,))
    have = np.zeros(q.shape[:-2], bool)
    for i in range(12):                                  # twice round: leading empties too
        k = i % 6
        last = np.where(v[..., k, None], q[..., k, :], last)
        have |= v[..., k]
        q[..., k, :] = np.where((~v[..., k] & have)[..., None], last, q[..., k, :])
    return q, v.any(-1)


def visibility(x, n, targets, target_normals, occluders) -> np.ndarray:
    """Whether rays from x (p, 3) (normal n) to each of targets (p, k, 3) (on surfaces with
    normals (p, 3)), both ends moved off their surfaces by ray_offset, are unblocked: (p, k)."""
    p, k = targets.shape[:2]
    o = np.repeat(ray_offset(x, n), k, axis=0)
    y = ray_offset(targets.reshape(-1, 3), np.repeat(target_normals, k, axis=0))
    if not len(o) or not len(occluders):
        return np.ones((p, k))
    return ~ray_occluded(o, y - o, 1.0, occluders).reshape(p, k)


def form_factors(mesh: PatchMesh, order: int = 2, vis_order: int = 1, occluders=None) -> np.ndarray:
    """The patch-to-patch form factors F (n, n) with visibility (see the module docstring).
    ``occluders`` (k, 3, 3): the triangles rays test, default the mesh's own; an empty array skips
    visibility (a convex enclosure)."""
    tris = np.asarray(mesh.tris, np.float64)
    occ = tris if occluders is None else np.asarray(occluders, np.float64).reshape(-1, 3, 3)
    nrm, area = triangle_normals(tris)
    xs = sample_points(tris, order)                     # (m, q, 3)
    subs = subdivide(tris, vis_order)                   # (m, k, 3, 3)
    ys = subs.mean(2)
    m, q = xs.shape[:2]
    ff = np.zeros((m, m))
    for i in range(m):
        x = xs[i]                                        # (q, 3)
        f = point_triangle_form_factor(x[:, None, :], nrm[i][None, None, :], tris[None], nrm[None])  # (q, m)
        if len(occ):
            qi, j = np.nonzero(f > 0)
            # F_{x->j} = sum_k F_{x->j_k} V(x, centroid of j_k): exact where nothing blocks
            fk = point_triangle_form_factor(x[qi, None, :], nrm[i][None, None, :], subs[j], nrm[j][:, None, :])
            vis = visibility(x[qi], np.broadcast_to(nrm[i], (len(qi), 3)), ys[j], nrm[j], occ)
            f[qi, j] = (fk * vis).sum(1)
        ff[i] = f.mean(0)
    return aggregate(ff, area, mesh.groups)


def aggregate(ff, area, groups) -> np.ndarray:
    """Triangle form factors (m, m) to patches: F_PQ = sum_{i in P, j in Q} A_i F_ij / A_P."""
    g = np.asarray(groups)
    n = int(g.max()) + 1
    rows = np.zeros((n, len(g)))
    np.add.at(rows, g, ff * np.asarray(area)[:, None])
    out = np.zeros((n, n))
    np.add.at(out.T, g, rows.T)
    pa = np.bincount(g, weights=area, minlength=n)
    return out / pa[:, None]


def patch_areas(mesh: PatchMesh) -> np.ndarray:
    _, area = triangle_normals(mesh.tris)
    return np.bincount(mesh.groups, weights=area, minlength=mesh.count)


def row_defect(ff) -> np.ndarray:
    """1 - sum_j F_ij per patch: 0 for every patch of a closed enclosure in the exact solution."""
    return 1.0 - np.asarray(ff).sum(1)


def direct_at_points(x, n, lights, occluders) -> np.ndarray:
    """L_dir (p, 3) at points x (p, 3), unit normals n: sum over ``lights`` (a Light array) of
    V f_rad f_ang diffuse_term(1, I_l,diff, N . L) (lighting.py, the twin of lighting.wgsl's
    diffuse part), V by a shadow ray from ray_offset(x, n) to the light (t_max = 1 on the
    segment) or along a directional light's direction (t_max = FAR)."""
    x, n = np.asarray(x, np.float64), np.asarray(n, np.float64)
    out = np.zeros(x.shape)
    o = ray_offset(x, n)
    occ = np.asarray(occluders, np.float64).reshape(-1, 3, 3)
    for light in np.atleast_1d(lights):
        inc = RL.get_incident_light(light, x)
        lit = RL.diffuse_term(np.ones(3), inc.diffuse, np.einsum("pc,pc->p", n, inc.direction))
        lit = lit * (inc.f_rad * inc.f_ang)[:, None]
        if int(light["kind"]) == enums.LIGHT_DIRECTIONAL:
            d, t_max = np.broadcast_to(inc.direction, x.shape), FAR
        else:
            d, t_max = np.asarray(light["position"], np.float64) - o, 1.0
        act = np.nonzero(lit.max(1) > 0)[0]
        if len(act) and len(occ):
            shadow = ray_occluded(o[act], d[act], t_max, occ)
            lit[act[shadow]] = 0.0
        out += lit
    return out


def direct(mesh: PatchMesh, lights, order: int = 2, occluders=None) -> np.ndarray:
    """Patch means (n, 3) of direct_at_points over each triangle's order^2 sample points."""
    tris = np.asarray(mesh.tris, np.float64)
    occ = tris if occluders is None else occluders
    nrm, area = triangle_normals(tris)
    xs = sample_points(tris, order)
    m, q = xs.shape[:2]
    d = direct_at_points(xs.reshape(-1, 3), np.repeat(nrm, q, axis=0), lights, occ).reshape(m, q, 3).mean(1)
    return _patch_mean(d, area, mesh.groups)


def _patch_mean(values, area, groups):
    n = int(np.max(groups)) + 1
    s = np.zeros((n,) + values.shape[1:])
    np.add.at(s, groups, values * np.asarray(area).reshape((-1,) + (1,) * (values.ndim - 1)))
    return s / np.bincount(groups, weights=area, minlength=n).reshape((-1,) + (1,) * (values.ndim - 1))


def patch_values(mesh: PatchMesh, per_triangle) -> np.ndarray:
    """Per-triangle values (m, ...) to per-patch area means (n, ...)."""
    _, area = triangle_normals(mesh.tris)
    return _patch_mean(np.asarray(per_triangle, np.float64), area, mesh.groups)


class Solution(NamedTuple):
    """Per patch: the outgoing colour C = E + rho L_all, the light map values L_all (direct and
    interreflected) and L_indirect (interreflected only); the bounces done and the residual."""
    colour: np.ndarray
    light_all: np.ndarray
    light_indirect: np.ndarray
    bounces: int
    residual: float


def solve(ff, rho, emission, direct_light) -> Solution:
    """The dense solution of (I - rho F) C = E + rho D, one solve per colour channel; rho, E, D
    (n, 3)."""
    ff, rho, e, d = (np.asarray(a, np.float64) for a in (ff, rho, emission, direct_light))
    n = len(ff)
    c = np.stack([np.linalg.solve(np.eye(n) - rho[:, k, None] * ff, e[:, k] + rho[:, k] * d[:, k]) for k in range(3)], 1)
    ind = ff @ c
    return Solution(c, d + ind, ind, -1, 0.0)


def gather(ff, rho, emission, direct_light, bounces, residual: float = 0.0, area=None) -> Solution:
    """Jacobi gathering: C_0 = E + rho D (no bounce), C_k = E + rho (D + F C_{k-1}).  Stops after
    ``bounces`` steps or when the residual, the area-weighted energy the last step added over the
    area-weighted total, sum A |C_k - C_{k-1}| / sum A C_k (the unshot energy of shooting), falls
    below ``residual``."""
    ff, rho, e, d = (np.asarray(a, np.float64) for a in (ff, rho, emission, direct_light))
    a = np.ones(len(ff)) if area is None else np.asarray(area, np.float64)
    c, ind = e + rho * d, np.zeros_like(d)
    res, k = (1.0 if bounces else 0.0), 0
    while k < bounces:
        ind = ff @ c                                     # L_k = D + F C_{k-1}: C_k = E + rho L_k
        nxt = e + rho * (d + ind)
        tot = float((a[:, None] * nxt).sum())
        res = float((a[:, None] * np.abs(nxt - c)).sum()) / tot if tot > 0 else 0.0
        c, k = nxt, k + 1
        if res <= residual:
            break
    return Solution(c, d + ind, ind, k, res)


# Closed forms the solver is checked against (Howell, "A Catalog of Radiation Heat Transfer
# Configuration Factors"; Van Oosterom and Strackee 1983)

def howell_parallel(a, b, c) -> float:
    """F between two directly opposed, parallel a x b rectangles at distance c (Howell C-11)."""
    x, y = a / c, b / c
    sx, sy = np.sqrt(1 + x * x), np.sqrt(1 + y * y)
    return float(2 / (np.pi * x * y) * (np.log(sx * sy / np.sqrt(1 + x * x + y * y)) + x * sy * np.arctan(x / sy)
                                         + y * sx * np.arctan(y / sx) - x * np.arctan(x) - y * np.arctan(y)))


def howell_perpendicular(length, w, h) -> float:
    """F from a length x w rectangle to a length x h one, perpendicular, sharing the edge of
    ``length`` (Howell C-14): W = w / length, H = h / length."""
    W, H = w / length, h / length
    s = W * W + H * H
    log = (np.log((1 + W * W) * (1 + H * H) / (1 + s)) + W * W * np.log(W * W * (1 + s) / ((1 + W * W) * s))
           + H * H * np.log(H * H * (1 + s) / ((1 + H * H) * s)))
    return float((W * np.arctan(1 / W) + H * np.arctan(1 / H) - np.sqrt(s) * np.arctan(1 / np.sqrt(s)) + log / 4)
                 / (np.pi * W))


def solid_angle(x, tris) -> np.ndarray:
    """The solid angle of triangles (m, 3, 3) seen from the point x (3,) (Van Oosterom and
    Strackee): tan(omega / 2) = |a . (b x c)| / (abc + (a.b)c + (a.c)b + (b.c)a)."""
    r = np.asarray(tris, np.float64) - np.asarray(x, np.float64)
    a, b, c = r[:, 0], r[:, 1], r[:, 2]
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    dot = lambda u, v: np.einsum("mc,mc->m", u, v)  # noqa: E731
    num = np.abs(dot(a, np.cross(b, c)))
    den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la
    return 2.0 * np.arctan2(num, den)
