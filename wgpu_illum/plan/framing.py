"""camera.frame = true: a camera that frames the scene's bounds, from the loaded meshes.

The view direction (target - eye) and ``up`` of the given camera are kept.  The bounds are the
smallest sphere around the box of all world-space vertices (centre c: the box's centre; radius r:
the farthest vertex from c).  Perspective: the eye moves back along the view direction to
distance D = MARGIN r / sin(h), h the smaller of the vertical and horizontal half-angles of the
field of view, so the sphere fits inside both; orthographic: ``height`` = 2 MARGIN r / min(1,
aspect) and D = 2 r.  near = max(D - 1.01 r, D / 1000) (perspective) and far = D + 1.01 r enclose
the sphere (the 1 % covers float32 depth rounding).  An empty or point-sized scene (r = 0) is framed
as a sphere of radius 1.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

#: Slack around the bounding sphere (5 % of its radius).
MARGIN = 1.05


def scene_bounds(items) -> tuple[np.ndarray, float]:
    """(centre, radius) of the world-space vertices of ``items``: (mesh, model matrix) pairs."""
    pts = [m.positions.astype(np.float64) @ model[:3, :3].T + model[:3, 3] for m, model in items]
    if not pts:
        return np.zeros(3), 0.0
    pts = np.concatenate(pts)
    c = (pts.min(axis=0) + pts.max(axis=0)) / 2.0
    return c, float(np.sqrt(((pts - c) ** 2).sum(axis=1).max()))


def framed_camera(camera, aspect: float, items):
    """A copy of ``camera`` (scene.model.Camera) framing ``items`` (see the module's text)."""
    c, r = scene_bounds(items)
    r = r if r > 0 else 1.0
    view = np.subtract(camera.target, camera.eye).astype(np.float64)
    view /= np.linalg.norm(view)
    if camera.type == "orthographic":
        dist = 2.0 * r
        height = 2.0 * MARGIN * r / min(1.0, aspect)
        near = dist - 1.01 * r
    else:
        half_v = math.radians(camera.fov_y) / 2.0
        half = min(half_v, math.atan(math.tan(half_v) * aspect))
        dist = MARGIN * r / math.sin(half)
        height = camera.height
        near = max(dist - 1.01 * r, dist / 1000.0)
    eye = c - view * dist
    return dataclasses.replace(camera, eye=tuple(float(x) for x in eye), target=tuple(float(x) for x in c),
                               near=float(near), far=float(dist + 1.01 * r), height=float(height), frame=False)
