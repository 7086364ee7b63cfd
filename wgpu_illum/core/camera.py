"""Camera and transform matrices, in float64 (the GPU only ever sees the composed, camera-relative
matrices, rounded to float32 once)."""

from __future__ import annotations

import numpy as np


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def look_at(eye, target, up) -> np.ndarray:
    """World -> eye (camera at the origin, looking down -z, y up), right-handed.  (4, 4) float64."""
    eye = np.asarray(eye, dtype=np.float64)
    z = _unit(eye - np.asarray(target, dtype=np.float64))
    x = _unit(np.cross(np.asarray(up, dtype=np.float64), z))
    y = np.cross(z, x)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = x, y, z
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """Eye -> clip with WebGPU's depth range z_ndc in [0, 1]."""
    f = 1.0 / np.tan(np.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = far / (near - far)
    m[2, 3] = near * far / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic(height: float, aspect: float, near: float, far: float) -> np.ndarray:
    """Eye -> clip for a view ``height`` units tall, z_ndc in [0, 1]."""
    m = np.eye(4)
    m[0, 0] = 2.0 / (height * aspect)
    m[1, 1] = 2.0 / height
    m[2, 2] = 1.0 / (near - far)
    m[2, 3] = near / (near - far)
    return m


def rotation_xyz(deg) -> np.ndarray:
    """R = Rz Ry Rx: about x first, then y, then z (fixed axes).  (3, 3) float64."""
    ax, ay, az = np.radians(np.asarray(deg, dtype=np.float64))
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def model_matrix(translate, rotate, scale) -> np.ndarray:
    """M = T R S.  (4, 4) float64."""
    s = np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,))
    m = np.eye(4)
    m[:3, :3] = rotation_xyz(rotate) @ np.diag(s)
    m[:3, 3] = np.asarray(translate, dtype=np.float64)
    return m


def transform_matrix(t) -> np.ndarray:
    """A scene Transform's (4, 4) float64 matrix: its ``matrix`` (row by row) when given, else
    :func:`model_matrix` of translate, rotate and scale."""
    if getattr(t, "matrix", None) is not None:
        return np.asarray(t.matrix, dtype=np.float64).reshape(4, 4)
    return model_matrix(t.translate, t.rotate, t.scale)


def normal_matrix3(m3: np.ndarray) -> np.ndarray:
    """The matrix taking normals through the linear map ``m3``: its inverse transpose (normals of
    non-uniformly scaled and mirrored objects stay perpendicular and outward); for a singular
    ``m3``, the cofactor matrix (the inverse transpose up to the vanishing determinant)."""
    det = np.linalg.det(m3)
    if abs(det) > 1e-300:
        return np.linalg.inv(m3).T
    return np.array([np.cross(m3[1], m3[2]), np.cross(m3[2], m3[0]), np.cross(m3[0], m3[1])])


def normal_matrix(model_view: np.ndarray) -> np.ndarray:
    """:func:`normal_matrix3` of the upper 3x3 of a 4x4 model-view matrix."""
    return normal_matrix3(np.asarray(model_view)[:3, :3])
