"""What an object's own triangles can block of a ray that leaves its surface (issue 14, the shadow
overhead): the instance flags RC_CONVEX and RC_PLANAR (core/constants.py) that let a shadow ray
skip its own object's bottom level (wgsl/raycast.wgsl RcSkip, wgsl/shadows.wgsl shadow_skip).

Why the skips are exact (for the f32 triangles the GPU traverses, in exact arithmetic):

* RC_PLANAR: every vertex lies on one plane Pi (within PLANE_TOL of the object's size).  A ray
  o + t d whose origin lies strictly on one side of Pi and whose direction leaves to that side
  (n.(o - p) and n.d of one strict sign, n normal to Pi, p on Pi) has n.(o + t d - p) away from 0
  for every t > 0: it never meets Pi, so none of the object's triangles.
* RC_CONVEX: the welded mesh is closed (every directed edge once, its reverse once: a consistently
  oriented 2-manifold), every face has the vertex centroid c strictly on its inner side, the solid
  angles of the faces seen from c add up to 4 pi once (the central projection from c covers the
  sphere once, so the surface is embedded and star-shaped about c), and every edge is convex (the
  neighbour's far vertex not above the face's plane by more than PLANE_TOL).  An embedded closed
  surface convex at every edge is the boundary of a convex body K (its vertex cones are simple
  spherical polygons with convex angles, hence convex; then Tietze's theorem).  So K lies in
  {x: n_F.(x - p) <= 0} for the outward normal n_F of the face F through the ray's start p, and a
  ray with n_F.d > 0 from an origin with n_F.(o - p) > 0 stays outside K for all t > 0: it hits
  none of the object's triangles.  The shader needs n_F's *outward* sign, which it takes from the
  interpolated vertex normal (Phong), so RC_CONVEX also needs
  every vertex normal to make a positive angle cosine (at least ``cos_min``) with the outward
  normal of each face it belongs to (any positive mix of them, which interpolation makes, then
  keeps that sign); gpu/raycast.py drops the flag under a transform whose condition number kappa
  could turn that sign ((kappa^2 - 1) / (kappa^2 + 1) >= cos_min, the bound on how far a linear
  map can turn two unit vectors' cosine).  Flat shading's per-face rays take it from the face's
  winding instead ((b - a) x (c - a), as the flat pass shades): RC_WOUND_OUT, set where the
  certified winding is outward in world space.  Gouraud's per-vertex rays use the vertex normal
  itself: RC_VERTEX_OUT where every welded neighbour of every vertex lies strictly below the plane
  through it normal to its normal (the edges from a vertex span the convex body's tangent cone
  there, so the body lies in that half-space; the test's sign is the same under any model).

Where the skip and a full traversal can differ: only in the ambiguity band of a full traversal
itself.  (1) grazing rays, |n.d| within the rounding of n (a shader estimates n_F from the
fragment's position derivatives or the face's corners: relative error some 1e-4 at 256 px) and
within PLANE_TOL's concavity: a nearly coplanar neighbour (the two halves of a UV sphere's quad
are coplanar before rounding) can be hit by a ray leaving within about PLANE_TOL / edge of the
face's plane; (2) origins within rounding of the plane (|n.(o - p)| near 0: the ray offset moves
o some 256 ulps off the surface, the interpolated p is a few ulps off it); (3) a light inside the
convex object does not matter (the skip claims no hit, which holds for any t_max).  Outside those
bands both give V = 1 for the object's own triangles; tests/raycast/test_occlusion.py checks the
skip against full traversal on random points and at the terminator.

A displaced mesh is not certified convex (the shader's normals are the displaced ones, made on
the GPU); RC_PLANAR is about positions only.
"""

from __future__ import annotations

import numpy as np

from dataclasses import dataclass

from wgpu_illum.core.constants import RC_CONVEX, RC_PLANAR, RC_VERTEX_OUT, RC_WOUND_OUT
from wgpu_illum.mesh.bvh import WORLD_BOX_PAD

PLANE_TOL = 2.0 ** -20      # of the object's extent: a vertex this close to a plane counts as on it
COS_MIN = 1e-3              # the least cosine between a vertex normal and its faces' outward normals
# Larger meshes get no certificate (only their balls): it costs some 1.5-2x the bottom level's
# build (80k triangles: 0.3 s against 0.2 s on the shared machine) and grows faster than it
# (1.3M: 10 s against 1.7 s), so the shadowed frame's first build stays within the targets.
CERTIFY_MAX = 1 << 18


@dataclass
class _Welded:
    p: np.ndarray         # (n, 3) float64: the distinct f32 positions
    f: np.ndarray         # (m, 3) int64: the faces that are not degenerate, on p
    keep: np.ndarray      # (faces,) bool: which of the given faces those are
    used: np.ndarray      # (k, 3) the positions the faces use
    n: np.ndarray         # (m, 3) the faces' (b - a) x (c - a)
    inv: np.ndarray       # (vertices,) each given vertex's index in p


def _weld(positions: np.ndarray, triangles: np.ndarray) -> _Welded:
    """Positions made unique (exactly equal f32 points merged, by their bits: one lexsort) and the
    faces that are not degenerate after it (a face with two equal corners is never hit: det = 0 in
    triangle_hit)."""
    p32 = np.ascontiguousarray(positions, np.float32) + np.float32(0.0)     # -0 -> +0: one point, one key
    bits = p32.view(np.uint32)
    order = np.lexsort((bits[:, 2], bits[:, 1], bits[:, 0]))
    sb = bits[order]
    new = np.ones(len(sb), bool)
    new[1:] = (sb[1:] != sb[:-1]).any(1)
    inv = np.empty(len(sb), np.int64)
    inv[order] = np.cumsum(new) - 1
    uniq = p32[order[new]].astype(np.float64)
    f = inv[np.asarray(triangles, np.int64)]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    f = f[keep]
    hit = np.zeros(len(uniq), bool)
    hit[f.reshape(-1)] = True
    a = uniq[f[:, 0]]
    return _Welded(uniq, f, keep, uniq[hit], np.cross(uniq[f[:, 1]] - a, uniq[f[:, 2]] - a), inv)


def is_planar(w: _Welded) -> bool:
    """Every vertex of the object's (non-degenerate) triangles within PLANE_TOL of its extent of
    one plane (the plane of its largest triangle)."""
    p, f, used = w.p, w.f, w.used
    if len(f) == 0:
        return False
    n = w.n
    k = int(np.argmax(np.einsum("ij,ij->i", n, n)))
    nn = np.linalg.norm(n[k])
    if nn == 0.0:
        return False
    extent = float(np.max(used.max(0) - used.min(0)))
    return bool(np.abs((used - p[f[k, 0]]) @ (n[k] / nn)).max() <= PLANE_TOL * extent)


def balls(w: _Welded) -> tuple[np.ndarray, float]:
    """(c, R): the centroid of the triangles' vertices and the radius of the ball about it that
    holds them all (object space, float64)."""
    used = w.used
    if len(used) == 0:
        return np.zeros(3), 0.0
    c = used.mean(0)
    return c, float(np.sqrt(((used - c) ** 2).sum(1).max()))


def convex_certificate(w: _Welded, triangles: np.ndarray, normals: np.ndarray | None) -> tuple[int, float, float, bool]:
    """(winding, cos_min, r) when the mesh is certified closed and convex (see the module's
    docstring), winding +1 where its triangles (a, b, c) have the outward normal (b - a) x (c - a),
    -1 where the inward; cos_min the least cosine between a vertex normal and the outward normal of
    a face it belongs to (0.0 without normals or below COS_MIN); r the radius of the ball about the
    vertex centroid inside every face's plane (so inside the body); whether every vertex normal is
    an outward supporting normal at its vertex (:func:`_vertex_normals_support`).  (0, 0.0, 0.0,
    False): not certified."""
    p, f, keep, used = w.p, w.f, w.keep, w.used
    if len(f) < 4:
        return 0, 0.0, 0.0, False
    a, b, c = p[f[:, 0]], p[f[:, 1]], p[f[:, 2]]
    n = w.n
    area2 = np.sqrt(np.einsum("ij,ij->i", n, n))
    if (area2 == 0.0).any():
        return 0, 0.0, 0.0, False
    winding = 1 if np.einsum("ij,ij->", a, n) >= 0.0 else -1    # six times the signed volume's sign
    u = n * (winding / area2)[:, None]
    extent = float(np.max(used.max(0) - used.min(0)))
    tol = PLANE_TOL * extent
    centre = used.mean(0)
    inner = np.einsum("ij,ij->i", u, a - centre)
    if not (inner > tol).all():                                    # c strictly inside every face
        return 0, 0.0, 0.0, False
    r_in = float(inner.min()) - tol
    # closed and consistently oriented: each undirected edge twice, once each way
    e0 = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    e1 = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    ukey = np.minimum(e0, e1) * len(p) + np.maximum(e0, e1)
    order = np.argsort(ukey)
    ks = ukey[order]
    first, second = order[0::2], order[1::2]
    if len(ks) % 2 or (ks[0::2] != ks[1::2]).any() or (ks[1:-1:2] == ks[2::2]).any() or (e0[first] == e0[second]).any():
        return 0, 0.0, 0.0, False
    partner = np.empty(len(ks), np.int64)
    partner[first], partner[second] = second, first
    # the faces' solid angles from c (Van Oosterom and Strackee 1983) add up to 4 pi once
    ra, rb, rc = a - centre, b - centre, c - centre
    la, lb, lc = (np.sqrt(np.einsum("ij,ij->i", v, v)) for v in (ra, rb, rc))
    num = winding * np.einsum("ij,ij->i", ra, np.cross(rb, rc))
    den = (la * lb * lc + np.einsum("ij,ij->i", ra, rb) * lc + np.einsum("ij,ij->i", ra, rc) * lb
           + np.einsum("ij,ij->i", rb, rc) * la)
    if abs(2.0 * np.arctan2(num, den).sum() / (4.0 * np.pi) - 1.0) > 0.25:
        return 0, 0.0, 0.0, False
    # every edge convex: across edge e0 -> e1 of face i, the neighbour's far vertex is not above i's plane
    third = np.concatenate([f[:, 2], f[:, 0], f[:, 1]])            # the vertex opposite each directed edge
    m = len(f)
    for k in range(3):                                             # the edges e_k of every face
        sl = slice(k * m, (k + 1) * m)
        if (np.einsum("ij,ij->i", u, p[third[partner[sl]]] - p[e0[sl]]) > tol).any():
            return 0, 0.0, 0.0, False
    # the vertex normals against their faces' outward normals
    if normals is None:
        return winding, 0.0, r_in, False
    nrm = np.asarray(normals, np.float64)
    tri = np.asarray(triangles, np.int64)[keep]
    cos = np.inf
    for j in range(3):
        v = nrm[tri[:, j]]
        lv = np.sqrt(np.einsum("ij,ij->i", v, v))
        if (lv == 0.0).any():
            return winding, 0.0, r_in, False
        cos = min(cos, float((np.einsum("ij,ij->i", v, u) / lv).min()))
    return winding, (cos if cos >= COS_MIN else 0.0), r_in, _vertex_normals_support(w, nrm, tri, e0, e1, 1e-12 * extent)


def _vertex_normals_support(w: _Welded, nrm: np.ndarray, tri: np.ndarray, e0: np.ndarray, e1: np.ndarray,
                            tol: float) -> bool:
    """Whether every used vertex's normal n has every welded neighbour w of its vertex v strictly
    below its plane: n.(w - v) < -tol |n| (computed in float64 on the f32 positions, so tol is
    float64's rounding: a neighbour within PLANE_TOL of the plane, as near a fine UV sphere's pole,
    still counts; the body itself is convex only within PLANE_TOL, the band of the docstring).  On a convex body the edges from v span its tangent cone
    there, so n is then an outward supporting normal (the body lies in n.(x - v) <= 0); the sign of
    n.(w - v) is the same under any invertible model (normal matrix times n, model times w - v)."""
    order = np.argsort(e0, kind="stable")                      # the directed edges by their start
    starts = np.searchsorted(e0[order], np.arange(len(w.p) + 1))
    given = np.unique(tri)                                     # the given vertices the faces use
    vi = w.inv[given]
    count = starts[vi + 1] - starts[vi]
    rows = np.repeat(given, count)
    first = np.repeat(starts[vi] - np.concatenate([[0], np.cumsum(count)[:-1]]), count)
    edges = order[first + np.arange(len(rows))]
    vec = w.p[e1[edges]] - w.p[e0[edges]]
    n = nrm[rows]
    bound = -tol * np.sqrt(np.einsum("ij,ij->i", n, n))      # tol: float64's rounding, not PLANE_TOL's
    return bool(len(rows) and (np.einsum("ij,ij->i", n, vec) < bound).all())


@dataclass(frozen=True)
class Occlusion:
    """What one object's certificates found, in object space."""
    planar: bool
    winding: int          # convex_certificate's: 0 not certified convex
    cos_min: float        # > 0: its vertex normals tell outside from inside
    centre: np.ndarray    # (3,) the vertex centroid
    r_in: float           # > 0 (convex): a ball of this radius about centre lies inside the body
    r_out: float          # every vertex lies within this distance of centre
    vertex_out: bool = False   # convex, every vertex normal an outward supporting normal

    def flags(self, model: np.ndarray) -> int:
        """The instance flags under the object -> world ``model``: RC_PLANAR (any invertible map
        keeps a plane); RC_CONVEX where the normal matrix keeps the vertex normals' sign
        (:func:`transform_keeps_sign`); RC_WOUND_OUT where the triangles' winding is outward in
        world space (a mirroring model turns it)."""
        f = RC_PLANAR if self.planar else 0
        if self.winding and self.cos_min > 0.0 and transform_keeps_sign(model, self.cos_min):
            f |= RC_CONVEX
        if self.winding * np.linalg.det(np.asarray(model, np.float64)[:3, :3]) > 0.0:
            f |= RC_WOUND_OUT
        if self.winding and self.vertex_out:
            f |= RC_VERTEX_OUT
        return f

    def world_balls(self, model: np.ndarray) -> tuple[np.ndarray, float, float]:
        """(c, r_in, r_out) in world space under ``model``: the inscribed ball shrunk and the
        circumscribed one grown by the extreme singular values, then by WORLD_BOX_PAD of their
        size and distance from the origin (the GPU's f32 transform of the ray, as mesh/bvh.py
        world_box pads the top level's boxes)."""
        m = np.asarray(model, np.float64)
        s = np.linalg.svd(m[:3, :3], compute_uv=False)
        c = m[:3, :3] @ self.centre + m[:3, 3]
        r_out, r_in = self.r_out * s[0], self.r_in * s[-1]
        pad = WORLD_BOX_PAD * (float(np.abs(c).max()) + r_out) + 1e-30
        return c, max(r_in - pad, 0.0), r_out + pad


def occlusion(positions, triangles, normals=None, certify: bool = True) -> Occlusion:
    """The certificates of one object (object space): planar, and convex with its winding and
    normals' cosine.  ``certify=False``, or a mesh over CERTIFY_MAX triangles: none (every flag
    off), only the balls about the positions' mean (O(n), no weld)."""
    if not certify or len(triangles) > CERTIFY_MAX:
        p = np.asarray(positions, np.float32).astype(np.float64)
        c = p.mean(0) if len(p) else np.zeros(3)
        r = float(np.sqrt(((p - c) ** 2).sum(1).max())) if len(p) else 0.0
        return Occlusion(False, 0, 0.0, c, 0.0, r)
    w = _weld(positions, triangles)
    planar = is_planar(w)
    winding, cos, r_in, vertex_out = (0, 0.0, 0.0, False) if planar else convex_certificate(w, triangles, normals)
    c, r_out = balls(w)
    return Occlusion(planar, winding, cos, c, max(r_in, 0.0) if winding else 0.0, r_out, vertex_out)



def transform_keeps_sign(model: np.ndarray, cos_min: float) -> bool:
    """Whether every pair of unit vectors with cosine >= cos_min keeps a positive cosine under the
    normal matrix of ``model``: a linear map of condition number kappa lowers a cosine c to no less
    than (c - r) / (1 - r c), r = (kappa^2 - 1) / (kappa^2 + 1) (Wielandt's inequality), which is
    positive iff c > r."""
    s = np.linalg.svd(np.asarray(model, np.float64)[:3, :3], compute_uv=False)
    kappa2 = (s[0] / s[-1]) ** 2
    return cos_min > (kappa2 - 1.0) / (kappa2 + 1.0)


def skips_own(flags: int, face_flag: int, n, o, p, d) -> np.ndarray:
    """Twin of wgsl/shadows.wgsl shadow_skip with raycast.wgsl rc_passed's test of it: whether rays
    o + t d leaving the surface point p (face normal n, its sign outward where ``face_flag`` is
    among ``flags``) skip their own object, an object with instance ``flags``.  (..., 3) arrays."""
    a = np.einsum("...i,...i->...", n, d)
    b = np.einsum("...i,...i->...", n, np.asarray(o) - np.asarray(p))
    outwards = (a > 0) & (b > 0)
    one_side = outwards | ((a < 0) & (b < 0))
    return (outwards & bool(flags & face_flag)) | (one_side & bool(flags & RC_PLANAR))


def ball_answer(c, r_in: float, r_out: float, o, d, t_max) -> np.ndarray:
    """Twin of rc_passed's ball tests for the segments o + t d, t in [0, t_max], against an
    instance's world balls: -1 passed over (it misses the circumscribed ball), +1 a certain hit
    (any-hit only: through the inscribed ball with an end outside the circumscribed one), 0 the
    bottom level is traversed."""
    c, o, d = (np.asarray(v, np.float64) for v in (c, o, d))
    t_max = np.asarray(t_max, np.float64)
    oc = c - o
    t = np.clip(np.einsum("...i,...i->...", oc, d) / np.einsum("...i,...i->...", d, d), 0.0, t_max)
    q = oc - t[..., None] * d
    dist2 = np.einsum("...i,...i->...", q, q)
    s = 2.0 ** -16 * (np.linalg.norm(oc, axis=-1) + r_out)
    end = c - (o + t_max[..., None] * d)
    outside = np.maximum(np.einsum("...i,...i->...", oc, oc), np.einsum("...i,...i->...", end, end)) > (r_out + s) ** 2
    hit = (r_in > s) & (dist2 < (r_in - s) ** 2) & outside
    return np.where(dist2 > (r_out + s) ** 2, -1, np.where(hit, 1, 0))
