"""Light-map charts split where a wall stands on a surface, so that no texel serves both sides.

A wall thinner than a texel standing on a floor that is one chart (one object spanning both
rooms) leaks: bilinear filtering blends the texels on either side of the wall into every
fragment between their centres, so the dark side within a texel of the wall shows a share of the
lit side (up to 21% of it at 32 texels per unit, tests/radiosity/test_leaks.py), and no choice of
sample points removes that: one texel whose square holds the wall is read on both sides.  The
production remedy is to cut the chart where the surfaces touch (a floor that ends at the wall);
this module does it in the bake, for every baked object:

- a *contact* is an edge of another object's triangle that lies in the plane of one of this
  object's triangles (both ends within ``EPS`` of the object's size) while that triangle is not
  parallel to it (a side face of the wall standing on the floor);
- the surface is *cut* along the other triangle's plane when, for every one of its triangles in
  the contacts' plane whose vertices lie on both sides of it (by more than EPS), the contact
  edges cover the whole chord the plane makes across the triangle: a wall that crosses the
  surface from edge to edge.  A block standing on a floor, or a wall ending short of its edge,
  touches part of the surface's chord only and cuts nothing (a block's rim is
  radiosity/quality.py's push; past a wall's end the floor is open, no place for a cut);
- the cut pieces are re-triangulated (the triangle clipped by the plane, each side fanned) and
  the vertices of different sides are not shared, so xatlas charts the sides apart with its
  padding between them.

``split_mesh`` returns None where nothing is cut (the mesh, its uvs and the image stay as they
were); radiosity/run.py bakes a cut object on the cut mesh, unwrapped again, and writes that mesh
(with its light-map uvs) beside the maps for the baked scene to draw.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.mesh.data import MeshData

#: contact and side tolerance, as a share of the object's bounding-box diagonal
EPS = 1e-5
#: a contact's triangle is "not parallel" to the surface when |n_a . n_b| is below this
PARALLEL = 0.999


def world_triangles(positions, faces, model) -> np.ndarray:
    m = np.asarray(model, np.float64)
    p = np.asarray(positions, np.float64) @ m[:3, :3].T + m[:3, 3]
    return p[np.asarray(faces, np.int64)]


def _normals(tri) -> tuple[np.ndarray, np.ndarray]:
    c = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    a = np.linalg.norm(c, axis=1)
    return c / np.where(a > 0, a, 1.0)[:, None], a


def cut_planes(tri: np.ndarray, others: list[np.ndarray]) -> list[tuple[np.ndarray, float, set]]:
    """The planes (unit normal n, offset c: n . x = c, world space) that cut triangles of ``tri``
    (m, 3, 3) and, per plane, the set of triangle indices it cuts (see the module docstring)."""
    if not len(tri) or not others:
        return []
    scale = float(np.linalg.norm(tri.reshape(-1, 3).max(0) - tri.reshape(-1, 3).min(0))) or 1.0
    eps = EPS * scale
    na, aa = _normals(tri)
    ca = np.einsum("mc,mc->m", na, tri[:, 0])
    planes: dict = {}
    lo, hi = tri.reshape(-1, 3).min(0) - eps, tri.reshape(-1, 3).max(0) + eps
    for ob in others:
        if len(ob):                                   # only triangles that reach this object's box
            ob = ob[((ob.max(1) >= lo) & (ob.min(1) <= hi)).all(1)]
        if not len(ob):
            continue
        nb, ab = _normals(ob)
        for k in range(len(ob)):
            if ab[k] <= 0:
                continue
            for i, j in ((0, 1), (1, 2), (2, 0)):
                p, q = ob[k, i], ob[k, j]
                # surface triangles whose plane holds the edge, not parallel to the other triangle
                on = (np.abs(na @ p - ca) < eps) & (np.abs(na @ q - ca) < eps) & (np.abs(na @ nb[k]) < PARALLEL) & (aa > 0)
                if not on.any():
                    continue
                key = (tuple(np.round(nb[k], 6)), round(float(nb[k] @ p) / eps))
                planes.setdefault(key, (nb[k], float(nb[k] @ p), []))[2].append((p, q, on))
    out = []
    for n, c, edges in planes.values():
        d = tri @ n - c                                                  # (m, 3) signed distances
        surface = np.any([on for _, _, on in edges], axis=0)             # the triangles in the contacts' plane
        straddle = np.flatnonzero((d.max(1) > eps) & (d.min(1) < -eps) & surface)
        cut = set()
        for t in straddle:
            a, b = _chord(tri[t], d[t])
            u = b - a
            length = float(np.linalg.norm(u))
            if length <= eps:
                continue
            u /= length
            spans = []
            for p, q, on in edges:
                if not on[t] or np.linalg.norm(np.cross(q - p, u)) > eps * max(1.0, float(np.linalg.norm(q - p))):
                    continue
                if np.linalg.norm(np.cross(p - a, u)) > eps:                  # the edge off the chord's line
                    continue
                s = sorted(((p - a) @ u, (q - a) @ u))
                spans.append(s)
            if _covers(spans, 0.0, length, eps):
                cut.add(int(t))
        if cut and len(cut) == len(straddle):       # the wall crosses the whole surface, or no cut
            out.append((n, c, cut))
    return out


def _chord(t, d) -> tuple[np.ndarray, np.ndarray]:
    """The two points where the plane (signed distances d of the corners) crosses triangle t."""
    pts = []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        if (d[i] > 0) != (d[j] > 0) and d[i] != d[j]:
            s = d[i] / (d[i] - d[j])
            pts.append(t[i] + s * (t[j] - t[i]))
    return pts[0], pts[-1]


def _covers(spans, lo, hi, eps) -> bool:
    at = lo
    for a, b in sorted(spans):
        if a > at + eps:
            return False
        at = max(at, b)
    return at >= hi - eps


def split_mesh(mesh: MeshData, model, others: list[np.ndarray]):
    """``mesh`` cut along the planes where the world triangles ``others`` (each (k, 3, 3)) stand
    across it, the sides' vertices apart, without uvs2 (to be unwrapped again), and the cut
    planes in object space [(n, c): n . p = c] (their edges are walls, not seams to stitch);
    None where nothing is cut."""
    tri = world_triangles(mesh.positions, mesh.faces, model)
    planes = cut_planes(tri, others)
    if not planes:
        return None
    m = np.asarray(model, np.float64)
    obj_planes = []                                                       # n . x = c in object space
    for n, c, _ in planes:
        no = m[:3, :3].T @ n
        obj_planes.append((no, c - n @ m[:3, 3]))
    faces = np.asarray(mesh.faces, np.int64)
    attrs = [np.asarray(mesh.positions, np.float64), np.asarray(mesh.normals, np.float64)]
    if mesh.uvs is not None:
        attrs.append(np.asarray(mesh.uvs, np.float64))
    vert = np.concatenate(attrs, 1)                                        # (n, 3 + 3 [+ 2])
    cuts = [set() for _ in range(len(faces))]
    for pi, (_, _, hit) in enumerate(planes):
        for t in hit:
            cuts[t].add(pi)
    out_faces, out_vert = [], []
    for f in range(len(faces)):
        pieces = [vert[faces[f]]]
        for pi in sorted(cuts[f]):
            n, c = obj_planes[pi]
            pieces = [q for poly in pieces for q in (_clip(poly, n, c), _clip(poly, -n, -c)) if len(q) >= 3]
        for poly in pieces:
            for k in range(1, len(poly) - 1):
                out_faces.append(len(out_vert) + np.array([0, k, k + 1]))
            out_vert.extend(poly)
    corners = np.asarray(out_vert)
    tri_idx = np.asarray(out_faces, np.int64)
    # equal corners welded within one side: a corner's side is the signs of its face's centroid
    # against every cut plane
    cen = corners[tri_idx][:, :, :3].mean(1)
    signs = np.stack([cen @ n - c > 0 for n, c in obj_planes], 1)
    side = np.unique(signs, axis=0, return_inverse=True)[1].reshape(-1)
    label = np.zeros(len(corners), np.int64)
    label[tri_idx.reshape(-1)] = np.repeat(side, 3)
    key = np.concatenate([corners, label[:, None].astype(np.float64)], 1)
    uniq, inverse = np.unique(key, axis=0, return_inverse=True)
    faces_new = inverse.reshape(-1)[tri_idx].astype(np.uint32)
    keep = (faces_new[:, 0] != faces_new[:, 1]) & (faces_new[:, 1] != faces_new[:, 2]) & (faces_new[:, 2] != faces_new[:, 0])
    faces_new = faces_new[keep]
    v = uniq[:, :-1]
    pos = v[:, :3]
    nrm = v[:, 3:6]
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-30)
    uvs = v[:, 6:8] if mesh.uvs is not None else None
    return MeshData(pos.astype(np.float32), nrm.astype(np.float32), faces_new, None if uvs is None else uvs.astype(np.float32),
                    mesh.normals_from_file), obj_planes


def on_planes(points, planes, scale: float) -> np.ndarray:
    """Whether each point (k, 3) lies on one of the planes (n, c) (within EPS of ``scale``)."""
    p = np.asarray(points, np.float64)
    out = np.zeros(len(p), bool)
    for n, c in planes:
        out |= np.abs(p @ n - c) <= EPS * scale * max(1.0, float(np.linalg.norm(n)))
    return out


def _clip(poly, n, c) -> np.ndarray:
    """Sutherland-Hodgman: the part of the convex polygon (k, attrs) with n . position >= c."""
    d = poly[:, :3] @ n - c
    out = []
    k = len(poly)
    for i in range(k):
        j = (i + 1) % k
        if d[i] >= 0:
            out.append(poly[i])
        if (d[i] >= 0) != (d[j] >= 0):
            a, b = (i, j) if tuple(poly[i]) < tuple(poly[j]) else (j, i)   # the same point from either face
            s = d[a] / (d[a] - d[b])
            out.append(poly[a] + s * (poly[b] - poly[a]))
    return np.asarray(out) if out else np.zeros((0, poly.shape[1]))
