"""Float64 twin of ``wgsl/bump.wgsl``: bump (Blinn 1978) and tangent-space normal maps."""

from __future__ import annotations

import numpy as np

from wgpu_illum.reference import texture as T
from wgpu_illum.reference.lighting import safe_normalize

REPEAT = (T.WRAP_MODES["repeat"], T.WRAP_MODES["repeat"])


def height_gradient(levels, fmt, uv):
    """Twin of ``height_gradient``: (h_u, h_v) per unit uv, central differences one texel apart."""
    h, w = levels[0].shape[:2]
    uv = np.asarray(uv, np.float64)
    du, dv = np.array([1.0 / w, 0.0]), np.array([0.0, 1.0 / h])
    hu = T.sample_bilinear(levels, fmt, 0, uv + du, REPEAT)[..., 0] - T.sample_bilinear(levels, fmt, 0, uv - du, REPEAT)[..., 0]
    hv = T.sample_bilinear(levels, fmt, 0, uv + dv, REPEAT)[..., 0] - T.sample_bilinear(levels, fmt, 0, uv - dv, REPEAT)[..., 0]
    return np.stack([hu * w * 0.5, hv * h * 0.5], -1)


def bump_normal(n, pu, pv, grad, scale):
    """Twin of ``bump_normal``: N + s scale (h_u (N x P_v) - h_v (N x P_u)) / |N|."""
    n, pu, pv = (np.asarray(x, np.float64) for x in (n, pu, pv))
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    s = np.where(np.sum(np.cross(pu, pv) * n, -1, keepdims=True) >= 0, 1.0, -1.0)
    with np.errstate(all="ignore"):
        out = n + (s * scale) * (grad[..., :1] * np.cross(n, pv) - grad[..., 1:] * np.cross(n, pu)) / length
    return np.where(length > 0, out, n)


def normal_map_normal(n, pu, pv, rgb, scale):
    """Twin of ``normal_map_normal``."""
    nn = safe_normalize(n)
    pu = np.asarray(pu, np.float64)
    t = safe_normalize(pu - np.sum(pu * nn, -1, keepdims=True) * nn)
    s = np.where(np.sum(np.cross(pu, np.asarray(pv, np.float64)) * nn, -1, keepdims=True) >= 0, 1.0, -1.0)
    b = s * np.cross(nn, t)
    m = 2.0 * np.asarray(rgb, np.float64) - 1.0
    return t * (m[..., :1] * scale) + b * (m[..., 1:2] * scale) + nn * m[..., 2:3]
