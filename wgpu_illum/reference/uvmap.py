"""Float64 twin of ``wgsl/uvmap.wgsl``: two-part (intermediate-surface) texture mapping.

Same names, same argument order; vectorised over leading axes (``m`` is a UvMapping record).
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core.enums import OMAPS, SURFACES  # noqa: F401 - part of the twin's mapping API


def _f(x):
    return np.asarray(x, dtype=np.float64)


def to_local(m, v):
    """Twin of ``to_local``."""
    v = _f(v)
    return np.stack([v @ _f(m["axis_u"]), v @ _f(m["axis_v"]), v @ _f(m["axis_w"])], -1)


def ray_sphere(o, d, r):
    """Twin of ``ray_sphere``: the largest t >= 0 with |o + t d| = r, else -1 (any dimension)."""
    a = np.sum(d * d, -1)
    b = np.sum(o * d, -1)
    c = np.sum(o * o, -1) - r * r
    disc = b * b - a * c
    with np.errstate(all="ignore"):
        t = (-b + np.sqrt(np.maximum(disc, 0))) / a
    ok = (a > 0) & (disc >= 0) & (t >= 0)
    return np.where(ok, t, -1.0)


def ray_circle(o, d, r):
    """Twin of ``ray_circle``: ray_sphere in the plane."""
    return ray_sphere(o, d, r)


def box_face(q):
    """Twin of ``box_face``: 0..5 = +u, -u, +v, -v, +w, -w; ties w over v over u."""
    a = np.abs(q)
    zf = np.where(q[..., 2] >= 0, 4, 5)
    yf = np.where(q[..., 1] >= 0, 2, 3)
    xf = np.where(q[..., 0] >= 0, 0, 1)
    return np.where((a[..., 2] >= a[..., 0]) & (a[..., 2] >= a[..., 1]), zf, np.where(a[..., 1] >= a[..., 0], yf, xf))


def box_uv(face, q, size):
    """Twin of ``box_uv``."""
    x, y, z = q[..., 0], q[..., 1], q[..., 2]
    s = np.select([face == 0, face == 1, face == 2, face == 3, face == 4], [-y, y, x, -x, x], -x)
    t = np.select([face == 0, face == 1, face == 2, face == 3, face == 4], [-z, -z, -z, -z, -y], -y)
    return np.stack([s, t], -1) / size + 0.5


def surface_point(m, p, n):
    """Twin of ``surface_point``."""
    q = to_local(m, _f(p) - _f(m["center"]))
    d = to_local(m, n)
    surf, omap, R = int(m["surface"]), int(m["omap"]), float(m["radius"])
    with np.errstate(all="ignore"):
        if surf == SURFACES["plane"]:
            if omap == OMAPS["object_normal"]:
                hit = np.abs(d[..., 2]) > 0
                t = np.where(hit, q[..., 2] / np.where(hit, d[..., 2], 1.0), 0.0)
                on = q - t[..., None] * d
                return np.where(hit[..., None], on, np.concatenate([q[..., :2], np.zeros_like(q[..., :1])], -1))
            return np.concatenate([q[..., :2], np.zeros_like(q[..., :1])], -1)
        if surf == SURFACES["cylinder"]:
            if omap == OMAPS["object_normal"]:
                t = ray_circle(q[..., :2], d[..., :2], R)
                return np.where((t >= 0)[..., None], q + t[..., None] * d, q)
            if omap == OMAPS["centroid"]:
                r = np.linalg.norm(q[..., :2], axis=-1)
                return np.where((r > 0)[..., None], q * (R / np.where(r > 0, r, 1.0))[..., None], q)
            return q
        if surf == SURFACES["sphere"]:
            if omap == OMAPS["object_normal"]:
                t = ray_sphere(q, d, R)
                return np.where((t >= 0)[..., None], q + t[..., None] * d, q)
            return q
        if omap == OMAPS["object_normal"]:
            inv = 1.0 / d
            t1 = (R - q) * inv
            t2 = (-R - q) * inv
            tmax = np.min(np.maximum(t1, t2), axis=-1)
            ok = (tmax >= 0) & (tmax < 3.0e38)
            return np.where(ok[..., None], q + np.where(ok, tmax, 0)[..., None] * d, q)
        if omap == OMAPS["centroid"]:
            a = np.max(np.abs(q), axis=-1)
            return np.where((a > 0)[..., None], q * (R / np.where(a > 0, a, 1.0))[..., None], q)
        return q


def surface_uv(m, s):
    """Twin of ``surface_uv``."""
    surf, size = int(m["surface"]), float(m["size"])
    if surf == SURFACES["plane"]:
        return np.stack([s[..., 0], -s[..., 1]], -1) / size + 0.5
    if surf == SURFACES["cylinder"]:
        return np.stack([np.arctan2(s[..., 1], s[..., 0]) / (2 * np.pi) + 0.5, 0.5 - s[..., 2] / size], -1)
    if surf == SURFACES["sphere"]:
        r = np.linalg.norm(s, axis=-1)
        c = np.clip(np.where(r > 0, s[..., 2] / np.where(r > 0, r, 1.0), 0.0), -1, 1)
        return np.stack([np.arctan2(s[..., 1], s[..., 0]) / (2 * np.pi) + 0.5, np.arccos(c) / np.pi], -1)
    return box_uv(box_face(s), s, size)


def intermediate_uv(m, p, n):
    """Twin of ``intermediate_uv``."""
    return surface_uv(m, surface_point(m, p, n))
