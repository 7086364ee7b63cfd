"""Vertex normals: face geometry, the three weightings, welding, orientation, edge spread,
prepare_mesh.

Conventions
-----------
* Normals are unit length, or exactly zero for a *degenerate vertex* (one whose adjacent faces
  all have zero area, or whose adjacent face normals cancel).  The renderer shades a vertex with a
  zero normal with ambient + emission only (no diffuse or specular term).
* A face is treated as zero-area when ``|cross(p1 - p0, p2 - p0)| <= 1e-10 * L**2``, with ``L``
  its longest edge (it is collinear to far below float32 precision); it contributes nothing to
  vertex normals.
* Recomputing normals (:func:`prepare_mesh` with ``"uniform"``, ``"angle"`` or ``"area"``) welds
  vertices at bit-identical positions first, so seams that a file or a primitive splits for UVs
  or hard edges (the sphere's seam and poles, the faces of an STL file, the sides of a box) are
  smoothed over; pass ``weld=False`` to work on the index topology as it is.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core.enums import NORMAL_MODES, WEIGHTINGS
from wgpu_illum.core.errors import InputError, did_you_mean
from wgpu_illum.mesh.data import MeshData

# A face is zero-area when |cross| <= _DEGENERATE_REL * (longest edge)^2.
_DEGENERATE_REL = 1e-10


def _face_geometry(positions, faces):
    """Return (p0, p1, p2, cross, valid) for each face, float64; valid = non-zero-area & finite."""
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces).reshape(-1, 3).astype(np.intp, copy=False)
    p0, p1, p2 = p[f[:, 0]], p[f[:, 1]], p[f[:, 2]]
    e01, e02, e12 = p1 - p0, p2 - p0, p2 - p1
    cross = np.cross(e01, e02)
    with np.errstate(invalid="ignore", over="ignore"):
        mag = np.linalg.norm(cross, axis=1)
        longest2 = np.max(np.stack([np.einsum("ij,ij->i", e, e) for e in (e01, e02, e12)]),
                          axis=0)
        valid = np.isfinite(mag) & np.isfinite(longest2) & (mag > _DEGENERATE_REL * longest2)
    return p0, p1, p2, cross, mag, valid


def _corner_angles(p0, p1, p2):
    """Interior angles (m, 3) at the three corners, via atan2(|a x b|, a . b)."""
    def angle(a, b):
        return np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
    return np.stack([angle(p1 - p0, p2 - p0), angle(p2 - p1, p0 - p1), angle(p0 - p2, p1 - p2)],
                    axis=1)


def _check_weighting(weighting, source=None, field=None, allowed=WEIGHTINGS):
    if weighting not in allowed:
        hint = did_you_mean(str(weighting), allowed) if isinstance(weighting, str) else ""
        raise InputError(source, field or "normals",
                         f"must be one of {', '.join(repr(a) for a in allowed)} "
                         f"(got {weighting!r}){hint}")


def vertex_normals(positions, faces, weighting: str) -> np.ndarray:
    """Per-vertex normals from the faces around each vertex.

    Parameters
    ----------
    positions : (n, 3) float
      Vertex positions.
    faces : (m, 3) int
      Counter-clockwise triangles (indices into ``positions``).
    weighting : str
      ``"uniform"``: normalised sum of the unit normals of the adjacent faces;
      ``"area"``: normalised sum of the unnormalised cross products (area-weighted);
      ``"angle"``: normalised sum of the unit face normals, each weighted by the face's interior
      angle at the vertex.

    Returns
    -------
    normals : (n, 3) float64
      Unit normals.  Zero-area faces contribute nothing; a vertex whose sum is zero (no
      non-degenerate adjacent face, adjacent normals that cancel) or not finite gets the zero
      normal, which the renderer shades with ambient + emission only.
    """
    _check_weighting(weighting)
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces).reshape(-1, 3).astype(np.intp, copy=False)
    n = len(p)
    out = np.zeros((n, 3))
    if len(f) == 0 or n == 0:
        return out
    p0, p1, p2, cross, mag, valid = _face_geometry(p, f)
    unit = np.zeros_like(cross)
    unit[valid] = cross[valid] / mag[valid, None]
    if weighting == "uniform":
        vec = np.repeat(unit[:, None, :], 3, axis=1)                    # (m, 3 corners, 3)
        weight = np.repeat(valid.astype(np.float64)[:, None], 3, axis=1)
    elif weighting == "area":
        c = np.where(valid[:, None], cross, 0.0)
        vec = np.repeat(c[:, None, :], 3, axis=1)
        weight = np.repeat(np.where(valid, mag, 0.0)[:, None], 3, axis=1)
    else:  # angle
        with np.errstate(invalid="ignore"):
            ang = _corner_angles(p0, p1, p2)
        ang = np.where(valid[:, None] & np.isfinite(ang), ang, 0.0)    # (m, 3)
        vec = unit[:, None, :] * ang[:, :, None]
        weight = ang
    idx = f.ravel()
    vec = vec.reshape(-1, 3)
    for c in range(3):
        out[:, c] = np.bincount(idx, weights=vec[:, c], minlength=n)
    total = np.bincount(idx, weights=weight.ravel(), minlength=n)     # sum of |contributions|
    mag_v = np.linalg.norm(out, axis=1)
    with np.errstate(invalid="ignore"):
        good = np.isfinite(mag_v) & (mag_v > 1e-9 * total) & (mag_v > 0)
    out[good] /= mag_v[good, None]
    out[~good] = 0.0
    return out


def _weld_index(positions):
    """Map every vertex to a representative of its bit-identical position: (inverse, count)."""
    p = np.ascontiguousarray(np.asarray(positions, dtype=np.float32).reshape(-1, 3)
                             + np.float32(0.0))                     # -0 -> +0
    rows = p.view(np.dtype((np.void, 12))).reshape(-1)             # compare rows bitwise
    _, inverse = np.unique(rows, return_inverse=True)
    inverse = inverse.reshape(-1)
    return inverse, int(inverse.max()) + 1 if len(inverse) else 0


def closed_orientation(positions, faces) -> int:
    """+1 when the mesh bounds a solid with its faces counter-clockwise seen from outside, -1 when
    it bounds one with every face the other way, 0 otherwise.

    Closed means: on the position-welded mesh, with zero-area-by-index faces (two corners welded
    into one) dropped, every directed edge (a, b) occurs exactly once and so does (b, a).  That
    makes the surface a closed, consistently oriented 2-manifold-with-pinches; its signed volume
    then says which way it faces.  The renderer culls back faces only of a mesh for which this
    is +1 (or -1 under a mirroring transform): seen from outside the solid, every back face is
    then behind a front face of the same mesh (see ``plan.backface_cullable``).  UV and normal
    seams (vertices duplicated at one position) do not break closedness; cracks, holes, T-junctions
    and inconsistent winding do."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    positions = np.asarray(positions, dtype=np.float32).reshape(-1, 3)
    if len(faces) < 4 or len(positions) < 4:
        return 0
    inverse, k = _weld_index(positions)
    f = inverse[faces]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    f = f[keep]
    if len(f) < 4:
        return 0
    a = f.reshape(-1)
    b = f[:, [1, 2, 0]].reshape(-1)
    directed = np.sort(a * k + b)
    if (directed[1:] == directed[:-1]).any():
        return 0                                   # an edge used twice the same way: not consistent
    # every directed edge once and its reverse once <=> the sorted reversed edges are the same list
    if not np.array_equal(directed, np.sort(b * k + a)):
        return 0                                   # a boundary edge (hole, crack or T-junction)
    rep = np.zeros((k, 3), dtype=np.float64)
    rep[inverse] = positions
    p0, p1, p2 = rep[f[:, 0]], rep[f[:, 1]], rep[f[:, 2]]
    lo, hi = rep.min(0), rep.max(0)
    c = (lo + hi) / 2                              # volume about the box centre: less cancellation
    vol = float(np.einsum("ij,ij->i", p0 - c, np.cross(p1 - c, p2 - c)).sum()) / 6.0
    scale = float(np.prod(np.maximum(hi - lo, 1e-30)))
    if not np.isfinite(vol) or abs(vol) <= 1e-9 * scale:
        return 0                                   # flat or self-cancelling: no inside to speak of
    return 1 if vol > 0 else -1


def edge_spread(mesh) -> tuple[float, float]:
    """(largest angle between the normals of an edge's two vertices, longest edge) in object space:
    how far Gouraud interpolation has to reach across one edge (see plan.auto)."""
    f = mesh.faces.astype(np.int64)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    n = mesh.normals.astype(np.float64)
    a, b = n[e[:, 0]], n[e[:, 1]]
    ok = (np.linalg.norm(a, axis=1) > 0) & (np.linalg.norm(b, axis=1) > 0)
    cos = np.clip(np.sum(a[ok] * b[ok], axis=1) / (np.linalg.norm(a[ok], axis=1) * np.linalg.norm(b[ok], axis=1)), -1, 1)
    ang = float(np.arccos(cos).max()) if cos.size else 0.0
    p = mesh.positions.astype(np.float64)
    length = float(np.linalg.norm(p[e[:, 0]] - p[e[:, 1]], axis=1).max()) if len(e) else 0.0
    return ang, length


def welded_vertex_normals(positions, faces, weighting):
    """vertex_normals on the position-welded mesh, scattered back to the original vertices."""
    positions = np.asarray(positions, dtype=np.float32).reshape(-1, 3)
    if len(positions) == 0:
        return np.zeros((0, 3))
    inverse, k = _weld_index(positions)
    rep = np.zeros((k, 3), dtype=np.float32)
    rep[inverse] = positions
    welded = vertex_normals(rep, inverse[np.asarray(faces, dtype=np.intp).reshape(-1, 3)],
                            weighting)
    return welded[inverse]


def prepare_mesh(mesh: MeshData, normals_mode: str, *, weld: bool = True,
                 source=None, field=None) -> MeshData:
    """Apply an object's ``normals`` choice and return a new mesh.

    Parameters
    ----------
    mesh : MeshData
    normals_mode : str
      ``"file"``: keep the file's (or primitive's analytic) normals when
      ``mesh.normals_from_file``, else compute ``"uniform"`` ones;
      ``"uniform"`` / ``"angle"`` / ``"area"``: recompute with that weighting
      (see :func:`vertex_normals`).
    weld : bool
      Recompute over vertices welded by bit-identical position (default), so split seams are
      smoothed; False uses the index topology as it is.
    source, field : str or None
      Named in the :class:`InputError` for an unknown mode (field defaults to ``"normals"``).

    Returns
    -------
    mesh : MeshData
      A copy with float32 ``normals`` (n, 3); ``normals_from_file`` is True only when the file
      normals were kept.
    """
    _check_weighting(normals_mode, source, field, allowed=NORMAL_MODES)
    if normals_mode == "file" and mesh.normals_from_file:
        return mesh.copy()
    weighting = "uniform" if normals_mode == "file" else normals_mode
    if weld:
        normals = welded_vertex_normals(mesh.positions, mesh.faces, weighting)
    else:
        normals = vertex_normals(mesh.positions, mesh.faces, weighting)
    return MeshData(mesh.positions.copy(), normals.astype(np.float32), mesh.faces.copy(),
                    None if mesh.uvs is None else mesh.uvs.copy(), False,
                    None if mesh.uvs2 is None else mesh.uvs2.copy())
