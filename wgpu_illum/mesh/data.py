"""The mesh record and its size limits.

Every mesh the renderer draws is a :class:`MeshData`: indexed triangles in object space with one
normal per vertex.  It comes either from :func:`wgpu_illum.mesh.primitives.make_primitive` (a
sphere, plane, box, cylinder or torus with analytic normals) or from
:func:`wgpu_illum.mesh.loaders.load_mesh` (OBJ, PLY, STL, OFF, glTF/GLB via trimesh), and then
goes through :func:`wgpu_illum.mesh.normals.prepare_mesh`, which applies the object's ``normals``
choice (``"file"``, ``"uniform"``, ``"angle"`` or ``"area"``).  What happens to malformed input
is listed in the docstring of :mod:`wgpu_illum.mesh.loaders` ("Malformed meshes").

Triangles are counter-clockwise seen from outside: the geometric normal ``cross(p1 - p0, p2 - p0)``
points out of the surface (right-hand rule).  No mesh may have more than ``MAX_VERTICES``
vertices or ``MAX_TRIANGLES`` triangles (:func:`check_mesh_size`, applied to the counts before
any array is built).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wgpu_illum.core.errors import InputError

#: The most triangles (and, MAX_VERTICES, vertices) one mesh may have: 65535 x 64, so that the
#: per-vertex / per-face compute dispatch (workgroups of 64) stays within WebGPU's guaranteed
#: 65535 workgroups per dimension, and every per-item buffer (at most 16 bytes per vertex or face)
#: within the guaranteed 128 MiB storage-buffer binding.
MAX_TRIANGLES = 65535 * 64
MAX_VERTICES = 65535 * 64
#: The largest vertex count a 32-bit index buffer can address.
MAX_INDEX = 2**32 - 1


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
