"""The built-in primitives (sphere, plane, box, cylinder, torus) with analytic normals, and the
range checks of their parameters.

Primitives never produce the malformed meshes of :mod:`wgpu_illum.mesh.loaders` ("Malformed
meshes"): their parameters are range-checked before any array is built.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from wgpu_illum.core.errors import InputError, did_you_mean
from wgpu_illum.core.text import fmt_value
from wgpu_illum.mesh.data import MAX_TRIANGLES, MeshData, check_mesh_size

#: The largest ``segments`` / ``rings`` / ``divisions`` value a primitive accepts.
MAX_DIVISIONS = 4096

#: Parameters of each primitive kind and their defaults (as in :class:`wgpu_illum.scene.model.Primitive`).
PRIMITIVE_DEFAULTS: dict[str, dict] = {
    "sphere": {"radius": 1.0, "segments": 64, "rings": 32},
    "plane": {"size": (2.0, 2.0), "divisions": (1, 1)},
    "box": {"size": (1.0, 1.0, 1.0), "divisions": 1},
    "cylinder": {"radius": 0.5, "height": 1.0, "segments": 64, "rings": 1, "caps": True},
    "torus": {"major_radius": 1.0, "minor_radius": 0.25, "major_segments": 64,
              "minor_segments": 32},
}


# --------------------------------------------------------------------------------------------
# Primitive parameters
# --------------------------------------------------------------------------------------------

def _name(prefix, key):
    return f"{prefix}.{key}" if prefix else key


def _as_int(v):
    if isinstance(v, bool):
        return None
    if isinstance(v, numbers.Integral):
        return int(v)
    if isinstance(v, numbers.Real) and math.isfinite(float(v)) and float(v).is_integer():
        return int(v)
    return None


def _as_float(v):
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        return None
    try:
        v = float(v)
    except OverflowError:                 # an integer beyond float range
        return None
    return v if math.isfinite(v) else None


class _Params:
    def __init__(self, kind, params, source, prefix):
        self.kind, self.source, self.prefix = kind, source, prefix
        self.values = dict(PRIMITIVE_DEFAULTS[kind])
        allowed = list(self.values)
        for key, value in params.items():
            if key not in self.values:
                raise InputError(source, _name(prefix, key),
                                 f"unknown parameter for a {kind}"
                                 f"{did_you_mean(str(key), allowed)}; "
                                 f"allowed: {', '.join(allowed)}")
            self.values[key] = value

    def fail(self, key, what):
        raise InputError(self.source, _name(self.prefix, key),
                         f"must be {what} (got {fmt_value(self.values[key])})")

    def int(self, key, lo, hi=MAX_DIVISIONS):
        v = _as_int(self.values[key])
        if v is None or not lo <= v <= hi:
            self.fail(key, f"an integer in [{lo}, {hi}]")
        return v

    def ints(self, key, count, lo, hi=MAX_DIVISIONS):
        """An integer or `count` integers, each in [lo, hi]."""
        raw = self.values[key]
        what = f"an integer in [{lo}, {hi}] or {count} such integers"
        if isinstance(raw, (list, tuple, np.ndarray)):
            vals = [_as_int(x) for x in raw]
            if len(vals) != count:
                self.fail(key, what)
        else:
            vals = [_as_int(raw)] * count
        if any(v is None or not lo <= v <= hi for v in vals):
            self.fail(key, what)
        return vals

    def positive(self, key):
        v = _as_float(self.values[key])
        if v is None or not v > 0:
            self.fail(key, "a finite number > 0")
        return v

    def positives(self, key, count):
        raw = self.values[key]
        what = f"a finite number > 0 or {count} such numbers"
        if isinstance(raw, (list, tuple, np.ndarray)):
            vals = [_as_float(x) for x in raw]
            if len(vals) != count:
                self.fail(key, what)
        else:
            vals = [_as_float(raw)] * count
        if any(v is None or not v > 0 for v in vals):
            self.fail(key, what)
        return vals

    def bool(self, key):
        v = self.values[key]
        if not isinstance(v, (bool, np.bool_)):
            self.fail(key, "true or false")
        return bool(v)

    def cap(self, triangles, what):
        if triangles > MAX_TRIANGLES:
            raise InputError(self.source, self.prefix,
                             f"a {self.kind} with these parameters has {triangles} triangles; "
                             f"at most {MAX_TRIANGLES} are allowed (lower {what})")


# --------------------------------------------------------------------------------------------
# Primitive geometry
# --------------------------------------------------------------------------------------------

def _grid_faces(nu, nv, offset=0, flip=False):
    """Triangles of an (nu+1) x (nv+1) vertex grid, vertex (i, j) at index offset + j*(nu+1) + i.

    Quad (i, j) -> (a, b, c), (a, c, d) with a=(i,j), b=(i+1,j), c=(i+1,j+1), d=(i,j+1): the
    geometric normal is along dP/du x dP/dv (reversed when flip).
    """
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="xy")
    a = (j * (nu + 1) + i).ravel() + offset
    b, c, d = a + 1, a + nu + 2, a + nu + 1
    faces = np.stack([np.stack([a, b, c], 1), np.stack([a, c, d], 1)], 1).reshape(-1, 3)
    return faces[:, ::-1] if flip else faces


def _circle(count):
    """cos, sin of 2*pi*i/count for i = 0..count, the last entry bit-identical to the first."""
    t = 2.0 * np.pi * np.arange(count) / count
    c, s = np.cos(t), np.sin(t)
    return np.append(c, c[0]), np.append(s, s[0])


def _sphere(p: _Params) -> MeshData:
    r = p.positive("radius")
    seg = p.int("segments", 3)
    rings = p.int("rings", 2)
    p.cap(2 * seg * (rings - 1), "segments/rings")
    cphi, sphi = _circle(seg)
    theta = np.pi * np.arange(1, rings) / rings              # the rings between the poles
    ct, st = np.cos(theta), np.sin(theta)
    # vertex (i around, ring j): (sin t cos p, cos t, -sin t sin p); u = i / seg, v = j / rings
    n_mid = np.stack([st[:, None] * cphi[None, :],
                      np.broadcast_to(ct[:, None], (rings - 1, seg + 1)),
                      -st[:, None] * sphi[None, :]], axis=-1).reshape(-1, 3)
    u = np.arange(seg + 1) / seg
    uv_mid = np.stack(np.meshgrid(u, np.arange(1, rings) / rings, indexing="xy"),
                      axis=-1).reshape(-1, 2)
    # one pole vertex per segment (u at the segment's middle), exactly on the axis
    pole_u = (np.arange(seg) + 0.5) / seg
    north = np.tile([0.0, 1.0, 0.0], (seg, 1))
    south = np.tile([0.0, -1.0, 0.0], (seg, 1))
    normals = np.concatenate([north, n_mid, south])
    uvs = np.concatenate([np.stack([pole_u, np.zeros(seg)], 1), uv_mid,
                          np.stack([pole_u, np.ones(seg)], 1)])
    i = np.arange(seg)
    first = seg                                               # first vertex of ring 1
    last = seg + (rings - 2) * (seg + 1)                      # first vertex of ring rings - 1
    south0 = seg + (rings - 1) * (seg + 1)
    faces = [np.stack([first + i, first + i + 1, i], 1),                  # north cap
             _grid_faces(seg, rings - 2, offset=first, flip=True),         # between the rings
             np.stack([south0 + i, last + i + 1, last + i], 1)]           # south cap
    return MeshData(normals * r, normals, np.concatenate(faces), uvs, True)


def _plane(p: _Params) -> MeshData:
    sx, sz = p.positives("size", 2)
    nx, nz = p.ints("divisions", 2, 1)
    p.cap(2 * nx * nz, "divisions")
    x = sx * (np.arange(nx + 1) / nx - 0.5)
    z = sz * (np.arange(nz + 1) / nz - 0.5)
    X, Z = np.meshgrid(x, z, indexing="xy")
    pos = np.stack([X, np.zeros_like(X), Z], axis=-1).reshape(-1, 3)
    normals = np.tile([0.0, 1.0, 0.0], (len(pos), 1))
    U, V = np.meshgrid(np.arange(nx + 1) / nx, np.arange(nz + 1) / nz, indexing="xy")
    uv = np.stack([U, V], axis=-1).reshape(-1, 2)
    # u along +x, v along +z: dP/du x dP/dv = x cross z = -y, so flip for +y
    return MeshData(pos, normals, _grid_faces(nx, nz, flip=True), uv, True)


# (normal axis, sign, tangent axis 1, tangent axis 2) with t1 x t2 = sign * normal axis
_BOX_SIDES = ((0, +1, 1, 2), (0, -1, 2, 1), (1, +1, 2, 0), (1, -1, 0, 2), (2, +1, 0, 1),
              (2, -1, 1, 0))


def _box(p: _Params) -> MeshData:
    size = p.positives("size", 3)
    div = p.ints("divisions", 3, 1)
    p.cap(4 * (div[1] * div[2] + div[0] * div[2] + div[0] * div[1]), "divisions")
    # per-axis coordinates shared by all sides, so edges of adjacent sides coincide exactly
    coords = [s * (np.arange(d + 1) / d - 0.5) for s, d in zip(size, div)]
    pos, nrm, uvs, faces = [], [], [], []
    offset = 0
    for axis, sign, t1, t2 in _BOX_SIDES:
        n1, n2 = div[t1], div[t2]
        A, B = np.meshgrid(coords[t1], coords[t2], indexing="xy")
        P = np.zeros(A.shape + (3,))
        P[..., t1], P[..., t2] = A, B
        P[..., axis] = coords[axis][-1] if sign > 0 else coords[axis][0]
        N = np.zeros(3)
        N[axis] = sign
        U, V = np.meshgrid(np.arange(n1 + 1) / n1, np.arange(n2 + 1) / n2, indexing="xy")
        pos.append(P.reshape(-1, 3))
        nrm.append(np.tile(N, ((n1 + 1) * (n2 + 1), 1)))
        uvs.append(np.stack([U, V], axis=-1).reshape(-1, 2))
        faces.append(_grid_faces(n1, n2, offset))
        offset += (n1 + 1) * (n2 + 1)
    return MeshData(np.concatenate(pos), np.concatenate(nrm), np.concatenate(faces),
                    np.concatenate(uvs), True)


def _cylinder(p: _Params) -> MeshData:
    r = p.positive("radius")
    h = p.positive("height")
    seg = p.int("segments", 3)
    rings = p.int("rings", 1)
    caps = p.bool("caps")
    p.cap(2 * seg * rings + (2 * seg if caps else 0), "segments/rings")
    c, s = _circle(seg)
    y = h * (np.arange(rings + 1) / rings - 0.5)
    y[0], y[-1] = -0.5 * h, 0.5 * h
    # vertex (i around, j bottom to top): (r cos, y, -r sin); dP/du x dP/dv is outward
    cc = np.broadcast_to(c[None, :], (rings + 1, seg + 1))
    ss = np.broadcast_to(s[None, :], (rings + 1, seg + 1))
    yy = np.broadcast_to(y[:, None], (rings + 1, seg + 1))
    pos = [np.stack([r * cc, yy, -r * ss], axis=-1).reshape(-1, 3)]
    nrm = [np.stack([cc, np.zeros_like(cc), -ss], axis=-1).reshape(-1, 3)]
    U, V = np.meshgrid(np.arange(seg + 1) / seg, np.arange(rings + 1) / rings, indexing="xy")
    uvs = [np.stack([U, V], axis=-1).reshape(-1, 2)]
    faces = [_grid_faces(seg, rings)]
    offset = len(pos[0])
    if caps:
        ring = np.stack([r * c[:seg], np.zeros(seg), -r * s[:seg]], axis=-1)
        for yc, sign in ((y[-1], 1.0), (y[0], -1.0)):
            P = np.concatenate([[[0.0, yc, 0.0]], ring + [0.0, yc, 0.0]])
            pos.append(P)
            nrm.append(np.tile([0.0, sign, 0.0], (seg + 1, 1)))
            uvs.append(np.stack([0.5 + P[:, 0] / (2 * r), 0.5 + P[:, 2] / (2 * r)], axis=1))
            k = np.arange(seg)
            fan = np.stack([np.zeros(seg, dtype=int), 1 + k, 1 + (k + 1) % seg], axis=1)
            faces.append((fan if sign > 0 else fan[:, ::-1]) + offset)   # +y fan is CCW from +y
            offset += seg + 1
    return MeshData(np.concatenate(pos), np.concatenate(nrm), np.concatenate(faces),
                    np.concatenate(uvs), True)


def _torus(p: _Params) -> MeshData:
    R = p.positive("major_radius")
    r = p.positive("minor_radius")
    if not r < R:
        raise InputError(p.source, _name(p.prefix, "minor_radius"),
                         f"must be < major_radius = {fmt_value(R)} (got {fmt_value(r)})")
    M = p.int("major_segments", 3)
    N = p.int("minor_segments", 3)
    p.cap(2 * M * N, "major_segments/minor_segments")
    cp, sp = _circle(M)          # around the y axis
    cq, sq = _circle(N)          # around the tube
    # vertex (i around y, j around the tube):
    #   n = (cos q cos p, sin q, -cos q sin p),  P = (R + r cos q)(cos p, 0, -sin p) + r sin q y
    n = np.stack([cq[:, None] * cp[None, :],
                  np.broadcast_to(sq[:, None], (N + 1, M + 1)),
                  -cq[:, None] * sp[None, :]], axis=-1)
    ring = np.stack([cp, np.zeros_like(cp), -sp], axis=-1)[None, :, :]       # (1, M+1, 3)
    pos = R * ring + r * n
    U, V = np.meshgrid(np.arange(M + 1) / M, np.arange(N + 1) / N, indexing="xy")
    uv = np.stack([U, V], axis=-1).reshape(-1, 2)
    return MeshData(pos.reshape(-1, 3), n.reshape(-1, 3), _grid_faces(M, N), uv, True)


_BUILDERS = {"sphere": _sphere, "plane": _plane, "box": _box, "cylinder": _cylinder,
             "torus": _torus}


def make_primitive(kind: str, params: dict | None = None, *, source=None, field=None) -> MeshData:
    """Build a primitive mesh with analytic normals.

    Parameters
    ----------
    kind : str
      ``"sphere"``: UV sphere at the origin; ``radius`` [1], ``segments`` [64] around (>= 3),
      ``rings`` [32] pole to pole (>= 2).  u runs around from +x (0) to the duplicated seam (1),
      v from the +y pole (0) to the -y pole (1); the seam column is duplicated and each pole
      has one vertex per segment (u at the segment's middle), so no triangle is degenerate.
      ``"plane"``: y = 0 facing +y; ``size`` [(2, 2)] (x, z extent), ``divisions`` [(1, 1)]
      (nx, nz >= 1; one integer means both).  u along +x, v along +z.
      ``"box"``: centred; ``size`` [(1, 1, 1)] (one number means a cube), ``divisions`` [1] per
      edge (one integer, or one per axis).  Every side has its own vertices (hard normals).
      ``"cylinder"``: along y, centred; ``radius`` [0.5], ``height`` [1], ``segments`` [64] (>= 3),
      ``rings`` [1] along the height (>= 1), ``caps`` [True].  Side normals are radial; the caps
      have their own vertices with +-y normals.
      ``"torus"``: around the y axis; ``major_radius`` [1], ``minor_radius`` [0.25] (< major),
      ``major_segments`` [64] (>= 3), ``minor_segments`` [32] (>= 3).
      Counts are limited to [lo, 4096] and the mesh to MAX_TRIANGLES (4194240) triangles and
      MAX_VERTICES vertices.
    params : dict or None
      Parameters as above; missing ones take their defaults.
    source, field : str or None
      The file and the field prefix (e.g. ``"objects[0].primitive"``) named in errors.

    Returns
    -------
    mesh : MeshData
      positions (n, 3) float32, normals (n, 3) float32 (analytic, unit), faces (m, 3) uint32
      CCW from outside, uvs (n, 2) float32, ``normals_from_file=True``.

    Raises
    ------
    InputError
      Unknown kind or parameter (with a "did you mean"), a value out of range (naming the field
      and the allowed range), or too many triangles.
    """
    if kind not in _BUILDERS:
        hint = did_you_mean(str(kind), _BUILDERS) if isinstance(kind, str) else ""
        raise InputError(source, _name(field, "kind"),
                         f"unknown primitive {fmt_value(kind)}{hint}; "
                         f"allowed: {', '.join(_BUILDERS)}")
    if params is None:
        params = {}
    if not isinstance(params, dict):
        raise InputError(source, field, f"primitive parameters must be a table (got {params!r})")
    mesh = _BUILDERS[kind](_Params(kind, params, source, field))
    check_mesh_size(mesh.vertex_count, mesh.face_count, source=source, field=field, what=f"a {kind}")
    return mesh


def icosphere(level: int, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A closed icosphere: the icosahedron's 20 faces each split into 4^level, every vertex shared
    by index (no seams), outward.  (positions (n, 3) float64, faces (20 4^level, 3) uint32): the
    ray-casting bench's mesh (level 6: 81,920 triangles) and a watertightness test's."""
    g = (1.0 + math.sqrt(5.0)) / 2.0
    v = np.array([(-1, g, 0), (1, g, 0), (-1, -g, 0), (1, -g, 0), (0, -1, g), (0, 1, g),
                  (0, -1, -g), (0, 1, -g), (g, 0, -1), (g, 0, 1), (-g, 0, -1), (-g, 0, 1)], np.float64)
    f = np.array([(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
                  (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
                  (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)], np.int64)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(level):
        e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), 1)
        edges, inv = np.unique(e, axis=0, return_inverse=True)
        mid = v[edges[:, 0]] + v[edges[:, 1]]
        v = np.concatenate([v, mid / np.linalg.norm(mid, axis=1, keepdims=True)])
        m = inv.reshape(3, -1).T + (len(v) - len(edges))        # midpoints of edges 01, 12, 20
        a, b, c = f.T
        f = np.concatenate([np.stack([a, m[:, 0], m[:, 2]], 1), np.stack([b, m[:, 1], m[:, 0]], 1),
                            np.stack([c, m[:, 2], m[:, 1]], 1), m])
    return v * radius, f.astype(np.uint32)
