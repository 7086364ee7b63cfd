"""The ray tracer's primary rays (method = "raytrace"), in float64, for the GPU and the twin alike.

Pixel (x, y) (row 0 at the top) with ``samples`` s: s = 1 is the pixel centre (where the rasteriser
samples, so max_depth = 0 reproduces the raster image); s > 1 is stratified in both axes (N-rooks:
sample k in column k and in row perm(k) of an s x s grid of the pixel, each jittered inside its
cell, one fixed-seed generator so every frame is the same).  Each sample's ray runs from the near
plane to the far plane through the inverse of projection x view (perspective and orthographic
alike): origin = the near-plane point, direction = far point - origin, t in (0, 1), so the ray
tracer clips where the rasteriser clips.
"""

from __future__ import annotations

import numpy as np

RAY_SEED = 20141


def pixel_offsets(samples: int) -> np.ndarray:
    """(samples, 2) sub-pixel positions in [0, 1)^2 (see the module docstring)."""
    if samples <= 1:
        return np.full((1, 2), 0.5)
    rng = np.random.default_rng(RAY_SEED)
    k = np.arange(samples)
    perm = rng.permutation(samples)
    jitter = rng.random((samples, 2))
    return np.stack([(k + jitter[:, 0]) / samples, (perm + jitter[:, 1]) / samples], axis=1)


def primary_rays(view: np.ndarray, projection: np.ndarray, width: int, height: int, samples: int = 1):
    """(origins (n, 3), directions (n, 3)) in world space, float64, and the pixel index
    (y * width + x) of each, n = width * height * samples, sample-major within a pixel."""
    offs = pixel_offsets(samples)
    ys, xs = np.mgrid[0:height, 0:width]
    px = (xs.reshape(-1, 1) + offs[None, :, 0]).reshape(-1)
    py = (ys.reshape(-1, 1) + offs[None, :, 1]).reshape(-1)
    ndc_x = 2.0 * px / width - 1.0
    ndc_y = 1.0 - 2.0 * py / height
    inv = np.linalg.inv(projection @ view)
    ends = []
    for z in (0.0, 1.0):
        h = np.stack([ndc_x, ndc_y, np.full_like(ndc_x, z), np.ones_like(ndc_x)], axis=1) @ inv.T
        ends.append(h[:, :3] / h[:, 3:4])
    pixel = np.repeat(np.arange(width * height), len(offs))
    return ends[0], ends[1] - ends[0], pixel
