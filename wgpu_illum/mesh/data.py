"""Triangle meshes: the built-in primitives, loading mesh files, and vertex normals.

Every mesh the renderer draws is a :class:`MeshData`: indexed triangles in object space with one
normal per vertex.  It comes either from :func:`make_primitive` (a sphere, plane, box, cylinder or
torus with analytic normals) or from :func:`load_mesh` (OBJ, PLY, STL, OFF, glTF/GLB via trimesh),
and then goes through :func:`prepare_mesh`, which applies the object's ``normals`` choice
(``"file"``, ``"uniform"``, ``"angle"`` or ``"area"``).

Conventions
-----------
* Triangles are counter-clockwise seen from outside: the geometric normal
  ``cross(p1 - p0, p2 - p0)`` points out of the surface (right-hand rule).
* Normals are unit length, or exactly zero for a *degenerate vertex* (one whose adjacent faces
  all have zero area, or whose adjacent face normals cancel).  The renderer shades a vertex with a
  zero normal with ambient + emission only (no diffuse or specular term).
* A face is treated as zero-area when ``|cross(p1 - p0, p2 - p0)| <= 1e-10 * L**2``, with ``L``
  its longest edge (it is collinear to far below float32 precision); it gets a zero face normal and
  contributes nothing to vertex normals.
* Recomputing normals (:func:`prepare_mesh` with ``"uniform"``, ``"angle"`` or ``"area"``) welds
  vertices at bit-identical positions first, so seams that a file or a primitive splits for UVs
  or hard edges (the sphere's seam and poles, the faces of an STL file, the sides of a box) are
  smoothed over; pass ``weld=False`` to work on the index topology as it is.

Malformed meshes
----------------
Every mesh is checked on the CPU, before anything reaches the GPU.  What :func:`load_mesh` (and,
for counts, :func:`make_primitive`) does with each kind of bad input:

=================================  ===============================================================
input                              outcome
=================================  ===============================================================
file missing / a folder / a FIFO,  rejected: ``mesh file not found: P`` / ``mesh path is not a
device or socket / unreadable      file: P`` (``(a FIFO)``...) / ``cannot access mesh file P: REASON``
file larger than 1 GiB             rejected from its size, before reading: ``mesh file P is too
                                   large: N bytes (at most 1073741824)``
unknown extension                  rejected: ``unsupported mesh format '.x' for P``
unparsable (truncated, garbage,    rejected: ``cannot read mesh file P: ERROR`` (trimesh's error on
lying header counts)               one line); a file that parses to nothing is "no triangles"; a
                                   header declaring more faces than the file holds reads those
                                   that are there (nothing is allocated from the declared counts)
no faces (empty file, only         rejected: ``mesh file contains no triangles: P``
points or lines)
NaN / Inf vertex, or one beyond    rejected: ``mesh file P has N vertices with non-finite positions
float32 (> 3.4e38)                 (NaN, Inf or beyond float32), first: vertex K`` (PLY, OFF:
                                   also when no face uses it; trimesh's OBJ reader drops vertices
                                   that no face uses)
face index out of range or         rejected: ``... has a face index out of range: indices must be
negative                           in [0, n-1] (got K)`` (PLY, OFF); for OBJ trimesh's own error:
                                   ``cannot read mesh file P: IndexError: ...``
more vertices than a 32-bit index  rejected from the counts, before the arrays are concatenated:
can address (> 4294967295)         ``... has N vertices; a 32-bit index addresses at most
                                   4294967295``
more than MAX_VERTICES vertices    rejected from the counts: ``... has N vertices/triangles; at most
or MAX_TRIANGLES triangles         4194240 are allowed``.  4194240 = 65535 x 64: one compute
(4194240 each)                     workgroup of 64 per vertex or face within WebGPU's guaranteed
                                   65535 workgroups per dispatch, and every per-vertex or per-face
                                   buffer (16 bytes per item at most) within its guaranteed
                                   128 MiB storage binding
zero-area (degenerate, collinear   kept; zero face normal, contributes nothing to vertex normals;
or repeated-index) faces           a vertex with only such faces gets the zero normal (ambient +
                                   emission only); the rasteriser draws nothing for them
duplicate vertices                 kept as they are (``process=False``); recomputed normals weld
                                   bit-identical positions first, so they shade smoothly
duplicate faces                    kept (drawn twice, to the same depth and colour)
non-manifold edges, inconsistent   kept; faces are drawn two-sided (no culling); face normals
winding                            follow each face's own winding, and vertex normals that cancel
                                   become zero (ambient + emission only)
polygons (quads, n-gons)           triangulated by trimesh (fans)
no normals in the file             vertex normals recomputed (``"uniform"`` weighting over the
                                   position-welded mesh), ``normals_from_file`` False
zero / NaN / Inf file normals      recomputed for those vertices only; the others are normalised
unreferenced vertices              kept (and must be finite); zero normal if no face uses them
no UVs (or non-finite UVs)         ``uvs`` is None (no shading model here needs them)
=================================  ===============================================================

Primitives never produce any of these; their parameters are range-checked (``[lo, 4096]``
segments, at most MAX_TRIANGLES triangles) before any array is built.
"""

from __future__ import annotations

import errno
import logging
import math
import numbers
import os
import stat
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wgpu_illum.core.camera import normal_matrix3
from wgpu_illum.core.enums import NORMAL_MODES, WEIGHTINGS
from wgpu_illum.core.errors import InputError, did_you_mean
from wgpu_illum.core.text import fmt_value, one_line, show_path

__all__ = [
    "MeshData",
    "check_mesh_size",
    "MAX_VERTICES",
    "MAX_INDEX",
    "make_primitive",
    "load_mesh",
    "vertex_normals",
    "prepare_mesh",
    "face_normals",
    "PRIMITIVE_DEFAULTS",
    "WEIGHTINGS",
    "NORMAL_MODES",
    "MAX_TRIANGLES",
]

#: The most triangles (and, MAX_VERTICES, vertices) one mesh may have: 65535 x 64, so that the
#: per-vertex / per-face compute dispatch (workgroups of 64) stays within WebGPU's guaranteed
#: 65535 workgroups per dimension, and every per-item buffer (at most 16 bytes per vertex or face)
#: within the guaranteed 128 MiB storage-buffer binding.
MAX_TRIANGLES = 65535 * 64
MAX_VERTICES = 65535 * 64
#: The largest vertex count a 32-bit index buffer can address.
MAX_INDEX = 2**32 - 1
#: Mesh files larger than this are refused from their size, before reading.
MAX_MESH_FILE_BYTES = 2**30
#: The largest ``segments`` / ``rings`` / ``divisions`` value a primitive accepts.
MAX_DIVISIONS = 4096
#: Vertex-normal weightings of :func:`vertex_normals`.
#: The values of an object's ``normals`` field (see :func:`prepare_mesh`).

# A face is zero-area when |cross| <= _DEGENERATE_REL * (longest edge)^2.
_DEGENERATE_REL = 1e-10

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
# MeshData
# --------------------------------------------------------------------------------------------

@dataclass
class MeshData:
    """An indexed triangle mesh in object space.

    Attributes
    ----------
    positions : (n, 3) float32
      Vertex positions, object space.
    normals : (n, 3) float32
      Vertex normals, unit length or exactly zero (degenerate vertex).
    faces : (m, 3) uint32
      Vertex indices, counter-clockwise seen from outside (outward = right-hand rule).
    uvs : (n, 2) float32 or None
      Texture coordinates, when the file (or primitive) has them.
    normals_from_file : bool
      True when ``normals`` came from the file, or are the analytic normals of a primitive.

    The arrays are converted to the dtypes above (C-contiguous) on construction; a shape that
    does not match raises ``ValueError``.
    """

    positions: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    uvs: np.ndarray | None = None
    normals_from_file: bool = False
    uvs2: np.ndarray | None = None       # a second uv set (light maps), (n, 2) float32

    def __post_init__(self):
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float32).reshape(-1, 3)
        n = len(self.positions)
        self.normals = np.ascontiguousarray(self.normals, dtype=np.float32)
        if self.normals.shape != (n, 3):
            raise ValueError(f"normals must have shape ({n}, 3), got {self.normals.shape}")
        faces = np.asarray(self.faces)
        if faces.size == 0:
            faces = faces.reshape(0, 3)
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise ValueError(f"faces must have shape (m, 3), got {faces.shape}")
        if faces.size and (faces.min() < 0 or faces.max() >= n):
            raise ValueError(f"face indices must be in [0, {n - 1}]")
        self.faces = np.ascontiguousarray(faces, dtype=np.uint32)
        if self.uvs is not None:
            self.uvs = np.ascontiguousarray(self.uvs, dtype=np.float32)
            if self.uvs.shape != (n, 2):
                raise ValueError(f"uvs must have shape ({n}, 2), got {self.uvs.shape}")
        self.normals_from_file = bool(self.normals_from_file)
        if self.uvs2 is not None:
            self.uvs2 = np.ascontiguousarray(self.uvs2, dtype=np.float32)
            if self.uvs2.shape != (n, 2):
                raise ValueError(f"uvs2 must have shape ({n}, 2), got {self.uvs2.shape}")

    @property
    def vertex_count(self) -> int:
        return len(self.positions)

    @property
    def face_count(self) -> int:
        return len(self.faces)

    def face_normals(self) -> np.ndarray:
        """Unit geometric normals of the faces (right-hand rule).

        Returns
        -------
        normals : (m, 3) float64
          Unit normals; exactly zero for zero-area faces.
        """
        return face_normals(self.positions, self.faces)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box of the vertex positions.

        Returns
        -------
        lo, hi : (3,) float64
          Componentwise minimum and maximum (both zero for a mesh without vertices).

        Computed once per positions array (the renderer asks every frame, for culling): a mesh's
        arrays are not to be changed in place after it has been drawn.
        """
        p = self.positions
        key = (id(p), p.__array_interface__["data"][0], p.shape)
        cached = self.__dict__.get("_bounds")
        if cached is not None and cached[0] == key:
            return cached[1].copy(), cached[2].copy()
        if len(p) == 0:
            lo, hi = np.zeros(3), np.zeros(3)
        else:   # min/max of float32 values are exact; widen afterwards
            lo, hi = p.min(axis=0).astype(np.float64), p.max(axis=0).astype(np.float64)
        self.__dict__["_bounds"] = (key, lo, hi)
        return lo.copy(), hi.copy()

    def copy(self) -> "MeshData":
        return MeshData(self.positions.copy(), self.normals.copy(), self.faces.copy(),
                        None if self.uvs is None else self.uvs.copy(), self.normals_from_file,
                        None if self.uvs2 is None else self.uvs2.copy())


# --------------------------------------------------------------------------------------------
# Normals
# --------------------------------------------------------------------------------------------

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


def face_normals(positions, faces) -> np.ndarray:
    """Unit geometric normals ``cross(p1 - p0, p2 - p0) / |...|`` of triangles.

    Parameters
    ----------
    positions : (n, 3) float
    faces : (m, 3) int

    Returns
    -------
    normals : (m, 3) float64
      Unit normals; exactly zero for zero-area (or non-finite) faces.
    """
    _, _, _, cross, mag, valid = _face_geometry(positions, faces)
    out = np.zeros_like(cross)
    out[valid] = cross[valid] / mag[valid, None]
    return out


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


def _normals_welded(positions, faces, weighting):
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
        normals = _normals_welded(mesh.positions, mesh.faces, weighting)
    else:
        normals = vertex_normals(mesh.positions, mesh.faces, weighting)
    return MeshData(mesh.positions.copy(), normals.astype(np.float32), mesh.faces.copy(),
                    None if mesh.uvs is None else mesh.uvs.copy(), False,
                    None if mesh.uvs2 is None else mesh.uvs2.copy())


# --------------------------------------------------------------------------------------------
# Primitive parameters
# --------------------------------------------------------------------------------------------

def _name(prefix, key):
    return f"{prefix}.{key}" if prefix else key






def check_mesh_size(n_vertices: int, n_faces: int, *, source=None, field=None, what: str = "mesh") -> None:
    """Refuse a mesh by its counts, before its arrays are built.

    Raises
    ------
    InputError
      More vertices than a 32-bit index addresses (``MAX_INDEX``), or more than ``MAX_VERTICES``
      vertices or ``MAX_TRIANGLES`` triangles.
    """
    n_vertices, n_faces = int(n_vertices), int(n_faces)
    if n_vertices > MAX_INDEX:
        raise InputError(source, field, f"{what} has {n_vertices} vertices; a 32-bit index "
                         f"addresses at most {MAX_INDEX}")
    if n_vertices > MAX_VERTICES:
        raise InputError(source, field, f"{what} has {n_vertices} vertices; at most {MAX_VERTICES} "
                         f"are allowed")
    if n_faces > MAX_TRIANGLES:
        raise InputError(source, field, f"{what} has {n_faces} triangles; at most {MAX_TRIANGLES} "
                         f"are allowed")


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


# --------------------------------------------------------------------------------------------
# Mesh files
# --------------------------------------------------------------------------------------------

_COMMON_FORMATS = "obj, ply, stl, off, gltf, glb"






def _unitize(v):
    """Unit rows of v (n, 3) float64 and a mask of the rows that were finite and non-zero."""
    with np.errstate(invalid="ignore", over="ignore"):
        mag = np.linalg.norm(v, axis=1)
        ok = np.isfinite(mag) & (mag > 0) & np.all(np.isfinite(v), axis=1)
    out = np.zeros_like(v)
    out[ok] = v[ok] / mag[ok, None]
    return out, ok


def load_mesh(path, *, source=None, field=None) -> MeshData:
    """Load a triangle mesh file with trimesh (OBJ, PLY, STL, OFF, glTF/GLB, ...).

    A file holding a scene (glTF/GLB, a multi-object OBJ) is flattened: every mesh instance is
    transformed by its node's world matrix (normals by the inverse transpose, winding reversed for
    mirroring transforms) and all are concatenated.  Points and lines are ignored.

    Normals stored in the file (OBJ ``vn``, PLY ``nx ny nz``, glTF ``NORMAL``) are kept and
    normalised; ``normals_from_file`` is True when any part of the file had them.  Vertices whose
    file normal is zero, NaN or infinite, and the vertices of parts without normals, get
    recomputed normals (``"uniform"`` weighting over the position-welded mesh).  Without file
    normals the ``normals`` array holds ``"uniform"`` normals and ``normals_from_file`` is False.
    UVs are kept when every part has finite ones (else ``uvs`` is None).  Vertices are not
    merged (trimesh ``process=False``): an STL file gives three vertices per triangle.

    Parameters
    ----------
    path : str or os.PathLike
    source, field : str or None
      The scene file and the field (e.g. ``"objects[2].mesh"``) named in errors.

    Returns
    -------
    mesh : MeshData
      positions (n, 3) float32, normals (n, 3) float32, faces (m, 3) uint32, uvs (n, 2) float32
      or None.

    Raises
    ------
    InputError
      File not found, not a file, unsupported format, unreadable (the reason on one line), no
      triangles, non-finite vertex positions, or face indices out of range.
    """
    path = Path(os.fspath(path))
    shown = show_path(path)

    def fail(message):
        raise InputError(source, field, message)

    try:
        st = os.stat(path)
    except FileNotFoundError:
        fail(f"mesh file not found: {shown}")
    except (OSError, ValueError) as e:        # too long, a loop of links, no permission, a NUL
        reason = getattr(e, "strerror", None) or str(e)
        if getattr(e, "errno", None) in (errno.ENOTDIR, errno.ELOOP):
            fail(f"mesh file not found: {shown} ({one_line(reason)})")
        fail(f"cannot access mesh file {shown}: {one_line(reason)}")
    if not stat.S_ISREG(st.st_mode):
        kind = ("" if stat.S_ISDIR(st.st_mode) else " (a FIFO)" if stat.S_ISFIFO(st.st_mode)
                else " (a device)" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
                else " (a socket)" if stat.S_ISSOCK(st.st_mode) else "")
        fail(f"mesh path is not a file{kind}: {shown}")
    if st.st_size > MAX_MESH_FILE_BYTES:
        fail(f"mesh file {shown} is too large: {st.st_size} bytes (at most {MAX_MESH_FILE_BYTES})")

    import trimesh
    from trimesh.exchange.load import mesh_formats

    ext = path.name.lower().rsplit(".", 1)[-1] if "." in path.name else ""
    if ext not in mesh_formats():
        fail(f"unsupported mesh format {fmt_value('.' + ext)} for {shown} (supported: {_COMMON_FORMATS})")

    logger = logging.getLogger("trimesh")
    old_level = logger.level
    logger.setLevel(logging.ERROR)   # trimesh logs tracebacks (e.g. without scipy) as warnings
    n_vertices = n_faces = 0
    try:
        try:
            # trimesh's parsers cast and divide freely (e.g. float64 -> float32 overflow): their
            # warnings would break the one-line error contract; what matters is checked below
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                scene = trimesh.load_scene(str(path), process=False)
        except Exception as e:  # trimesh raises many kinds of errors for bad files
            fail(f"cannot read mesh file {shown}: {one_line(f'{type(e).__name__}: {e}')}")

        parts = []
        for node in scene.graph.nodes_geometry:
            matrix, name = scene.graph[node]
            geom = scene.geometry.get(name)
            if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
                continue
            n_vertices += len(geom.vertices)
            n_faces += len(geom.faces)
            check_mesh_size(n_vertices, n_faces, source=source, field=field, what=f"mesh file {shown}")
            v = np.asarray(geom.vertices, dtype=np.float64)
            f = np.asarray(geom.faces, dtype=np.int64)
            if f.ndim != 2 or f.shape[1] != 3:
                fail(f"mesh file {shown} has faces of shape {f.shape}, expected (m, 3)")
            if f.min() < 0 or f.max() >= len(v):
                fail(f"mesh file {shown} has a face index out of range: indices must be in "
                     f"[0, {len(v) - 1}] (got {int(f.min()) if f.min() < 0 else int(f.max())})")
            # 'vertex_normals' is in trimesh's cache only when the loader passed normals read
            # from the file (trimesh computes them lazily otherwise)
            vn = None
            if "vertex_normals" in geom._cache:
                vn = np.asarray(geom._cache["vertex_normals"], dtype=np.float64)
                if vn.shape != v.shape:
                    vn = None
            uv = None
            visual_uv = getattr(getattr(geom, "visual", None), "uv", None)
            if visual_uv is not None:
                uv = np.asarray(visual_uv, dtype=np.float64)
                if uv.shape != (len(v), 2):
                    uv = None
            matrix = np.asarray(matrix, dtype=np.float64)
            if not np.all(np.isfinite(matrix)):
                fail(f"mesh file {shown} has a node transform that is not finite")
            if not np.allclose(matrix, np.eye(4), rtol=0, atol=0):
                with np.errstate(all="ignore"):
                    v = v @ matrix[:3, :3].T + matrix[:3, 3]
                    if vn is not None:
                        vn = vn @ normal_matrix3(matrix[:3, :3]).T
                if np.linalg.det(matrix[:3, :3]) < 0:
                    f = f[:, ::-1]
            parts.append((v, f, vn, uv))
    finally:
        logger.setLevel(old_level)

    if not parts:
        fail(f"mesh file contains no triangles: {shown}")

    counts = np.cumsum([0] + [len(v) for v, _, _, _ in parts])
    positions = np.concatenate([v for v, _, _, _ in parts])
    faces = np.concatenate([f + counts[k] for k, (_, f, _, _) in enumerate(parts)])
    with np.errstate(over="ignore"):
        pos32 = positions.astype(np.float32)
    bad = ~np.all(np.isfinite(pos32), axis=1)
    if bad.any():
        count = int(bad.sum())
        fail(f"mesh file {shown} has {count} {'vertex' if count == 1 else 'vertices'} with "
             f"non-finite positions (NaN, Inf or beyond float32), first: vertex "
             f"{int(np.flatnonzero(bad)[0])}")

    have_normals = any(vn is not None for _, _, vn, _ in parts)
    with np.errstate(all="ignore"):
        normals = np.concatenate([vn if vn is not None else np.full_like(v, np.nan)
                                  for v, _, vn, _ in parts])
        normals, ok = _unitize(normals)
    if not ok.all():
        recomputed = _normals_welded(pos32, faces, "uniform")
        normals[~ok] = recomputed[~ok]

    uvs = None
    if all(uv is not None for _, _, _, uv in parts):
        uvs = np.concatenate([uv for _, _, _, uv in parts])
        with np.errstate(all="ignore"):
            finite_uvs = np.all(np.isfinite(uvs.astype(np.float32)))
        if not finite_uvs:
            uvs = None

    uvs2 = None
    if path.suffix.lower() in (".glb", ".gltf"):
        try:
            sets = gltf_texcoords(path)
        except (OSError, ValueError, KeyError, IndexError, TypeError):
            sets = None                       # the uv sets are optional: trimesh read the geometry
        if sets is not None and 1 in sets and len(sets[1]) == len(pos32):
            uvs2 = sets[1]
        if uvs is None and sets is not None and 0 in sets and len(sets[0]) == len(pos32):
            uvs = sets[0]                     # trimesh drops TEXCOORD_0 from primitives without a material
    return MeshData(pos32, normals.astype(np.float32), faces.astype(np.uint32), uvs,
                    have_normals, uvs2)


def with_lightmap_uvs(mesh: "MeshData") -> "MeshData":
    """The mesh with a second uv set for light maps: kept when present, else generated by xatlas
    (charts packed into [0, 1]^2; vertices are split along chart seams, so positions, normals and
    uvs are re-indexed)."""
    if mesh.uvs2 is not None:
        return mesh
    import xatlas
    # xatlas asserts (on the C stderr) on faces whose float32 normal does not normalise: chart only
    # faces that are not slivers (area > 1e-6 x longest edge^2), on positions scaled to a unit box
    # (uv2 is scale-invariant; huge coordinates would overflow its float32 cross products); the
    # others keep their vertices with uv2 = 0 (they cover no pixel)
    p64 = mesh.positions.astype(np.float64)
    lo, hi = p64.min(0), p64.max(0)
    unit = ((p64 - (lo + hi) / 2) / max(float(np.max(hi - lo)), 1e-300)).astype(np.float32)
    q = unit.astype(np.float64)[mesh.faces.astype(np.int64)]
    e = np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 1], q[:, 0] - q[:, 2]], 1)
    area = np.linalg.norm(np.cross(e[:, 0], -e[:, 2]), axis=1)
    longest = np.max(np.sum(e * e, -1), axis=1)
    good = np.isfinite(area) & (area > 1e-6 * longest) & (longest > 1e-12)
    if not good.any():
        return MeshData(mesh.positions, mesh.normals, mesh.faces, mesh.uvs, mesh.normals_from_file,
                        np.zeros((len(mesh.positions), 2), np.float32))
    vmap, faces, uv2 = xatlas.parametrize(unit, mesh.faces[good])
    bad_faces = mesh.faces[~good].astype(np.int64)
    extra = np.unique(bad_faces) if len(bad_faces) else np.zeros(0, np.int64)
    vmap = np.concatenate([vmap.astype(np.int64), extra])
    remap = {int(v): len(vmap) - len(extra) + k for k, v in enumerate(extra)}
    bad_new = np.vectorize(remap.get)(bad_faces) if len(bad_faces) else np.zeros((0, 3), np.int64)
    faces = np.concatenate([faces.astype(np.int64), bad_new.reshape(-1, 3)])
    uv2 = np.concatenate([uv2, np.zeros((len(extra), 2), np.float32)])
    return MeshData(mesh.positions[vmap], mesh.normals[vmap], faces.astype(np.uint32),
                    None if mesh.uvs is None else mesh.uvs[vmap], mesh.normals_from_file, uv2)


def lightmap_coverage(uvs2: np.ndarray, faces: np.ndarray, w: int, h: int) -> np.ndarray:
    """(h, w) bool: texels whose centre lies in a chart triangle of the uv2 layout (v down)."""
    cov = np.zeros((h, w), bool)
    t = uvs2.astype(np.float64)[faces.astype(np.int64)] * np.array([w, h])      # (m, 3, 2) texel units
    for tri in t:
        lo = np.maximum(np.floor(tri.min(0) - 0.5).astype(int), 0)
        hi = np.minimum(np.ceil(tri.max(0) + 0.5).astype(int), [w - 1, h - 1])
        if (hi < lo).any():
            continue
        ys, xs = np.mgrid[lo[1]:hi[1] + 1, lo[0]:hi[0] + 1]
        px, py = xs + 0.5, ys + 0.5
        a, b, c = tri
        def e(p, q):
            return (q[0] - p[0]) * (py - p[1]) - (q[1] - p[1]) * (px - p[0])
        e0, e1, e2 = e(b, c), e(c, a), e(a, b)
        inside = ((e0 >= 0) & (e1 >= 0) & (e2 >= 0)) | ((e0 <= 0) & (e1 <= 0) & (e2 <= 0))
        cov[ys[inside], xs[inside]] = True
    return cov


def dilate(img: np.ndarray, covered: np.ndarray, margin: int) -> np.ndarray:
    """Fill ``margin`` rings of texels around the charts with the mean of their covered
    neighbours, so bilinear lookups at chart edges do not bleed the background in."""
    out = img.astype(np.float64).copy()
    cov = covered.copy()
    h, w = cov.shape
    for _ in range(margin):
        acc = np.zeros_like(out)
        cnt = np.zeros((h, w))
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dx == dy == 0:
                    continue
                src = np.roll(np.roll(out * cov[..., None], dy, 0), dx, 1)
                c = np.roll(np.roll(cov, dy, 0), dx, 1)
                acc += src
                cnt += c
        grow = ~cov & (cnt > 0)
        out[grow] = acc[grow] / cnt[grow][:, None]
        cov = cov | grow
    return out.astype(np.float32)


_GLTF_COMPONENTS = {5126: ("<f4", 1.0), 5121: ("<u1", 255.0), 5123: ("<u2", 65535.0)}


def gltf_texcoords(path) -> dict | None:
    """{set: (n, 2) float32} of a glTF/GLB file's TEXCOORD_n, when it holds exactly one mesh
    primitive (trimesh keeps only the first uv set, and none without a material; with one
    primitive its vertex order is the file's).  None when the file has several primitives or the
    attribute is in a form not read here (sparse accessors)."""
    import base64
    import json
    import struct
    from pathlib import Path
    p = Path(path)
    data = p.read_bytes()
    bin_chunk = None
    if data[:4] == b"glTF":
        off = 12
        js = None
        while off + 8 <= len(data):
            length, kind = struct.unpack_from("<II", data, off)
            chunk = data[off + 8: off + 8 + length]
            if kind == 0x4E4F534A:
                js = json.loads(chunk)
            elif kind == 0x004E4942:
                bin_chunk = chunk
            off += 8 + length
    else:
        js = json.loads(data)
    if not js or len(js.get("meshes", [])) != 1 or len(js["meshes"][0].get("primitives", [])) != 1:
        return None

    def buffer(i):
        b = js["buffers"][i]
        uri = b.get("uri")
        if uri is None:
            return bin_chunk
        if uri.startswith("data:"):
            return base64.b64decode(uri.split(",", 1)[1])
        return (p.parent / uri).read_bytes()
    out = {}
    for name, acc_i in js["meshes"][0]["primitives"][0].get("attributes", {}).items():
        if not name.startswith("TEXCOORD_"):
            continue
        acc = js["accessors"][acc_i]
        if "sparse" in acc or acc.get("type") != "VEC2" or acc.get("componentType") not in _GLTF_COMPONENTS:
            continue
        dt, norm = _GLTF_COMPONENTS[acc["componentType"]]
        view = js["bufferViews"][acc["bufferView"]]
        raw = buffer(view["buffer"])
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        item = 2 * np.dtype(dt).itemsize
        stride = view.get("byteStride", item)
        n = acc["count"]
        a = np.ndarray((n, 2), dtype=dt, buffer=raw, offset=start, strides=(stride, np.dtype(dt).itemsize))
        out[int(name.split("_")[1])] = (a.astype(np.float64) / norm).astype(np.float32)
    return out
