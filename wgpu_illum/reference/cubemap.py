"""Float64 twin of ``wgsl/cubemap.wgsl``: cube face selection, lookup, combine modes.

A cube map is a (6, n, n, 4) array (+X, -X, +Y, -Y, +Z, -Z).  Same names and argument order as
the WGSL, vectorised over leading axes."""

from __future__ import annotations

import numpy as np

from wgpu_illum.core.constants import CUBE_FACE_DIRECTIONS
from wgpu_illum.core.enums import ENV_COMBINES  # noqa: F401 - part of the twin's cube-map API


def cube_face_st(d):
    """Twin of ``cube_face_st``: (..., 3) -> (face, s, t); ties Z over Y over X; 0 -> +Z centre."""
    d = np.asarray(d, np.float64)
    a = np.abs(d)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    zmaj = (a[..., 2] >= a[..., 0]) & (a[..., 2] >= a[..., 1])
    ymaj = ~zmaj & (a[..., 1] >= a[..., 0])
    face = np.where(zmaj, np.where(z >= 0, 4, 5), np.where(ymaj, np.where(y >= 0, 2, 3), np.where(x >= 0, 0, 1)))
    sc = np.where(zmaj, np.where(z >= 0, x, -x), np.where(ymaj, x, np.where(x >= 0, -z, z)))
    tc = np.where(zmaj, -y, np.where(ymaj, np.where(y >= 0, z, -z), -y))
    ma = np.where(zmaj, a[..., 2], np.where(ymaj, a[..., 1], a[..., 0]))
    ok = ma > 0
    with np.errstate(all="ignore"):
        s = np.where(ok, 0.5 * (sc / np.where(ok, ma, 1) + 1), 0.5)
        t = np.where(ok, 0.5 * (tc / np.where(ok, ma, 1) + 1), 0.5)
    return np.stack([np.where(ok, face, 4).astype(np.float64), s, t], -1)


def cube_texel(c, face, ij):
    """Twin of ``cube_texel``: clamped to the face."""
    n = c.shape[1]
    i = np.clip(ij[..., 0], 0, n - 1)
    j = np.clip(ij[..., 1], 0, n - 1)
    return c[face, j, i]


def sample_cube(c, d):
    """Twin of ``sample_cube``: bilinear within the face, clamped at its edges."""
    c = np.asarray(c, np.float64)
    fst = cube_face_st(d)
    face = fst[..., 0].astype(np.int64)
    n = c.shape[1]
    x = fst[..., 1:] * n - 0.5
    i = np.floor(x)
    f = x - i
    ij = i.astype(np.int64)
    t00 = cube_texel(c, face, ij)
    t10 = cube_texel(c, face, ij + [1, 0])
    t01 = cube_texel(c, face, ij + [0, 1])
    t11 = cube_texel(c, face, ij + [1, 1])
    fx, fy = f[..., :1], f[..., 1:]
    return (t00 * (1 - fx) + t10 * fx) * (1 - fy) + (t01 * (1 - fx) + t11 * fx) * fy


def env_combine(local, env, mode, reflectivity):
    """Twin of ``env_combine``."""
    local, env = np.asarray(local, np.float64), np.asarray(env, np.float64)
    r = float(reflectivity)
    if mode == ENV_COMBINES["mix"]:
        return local * (1 - r) + env * r
    if mode == ENV_COMBINES["add"]:
        return local + env * r
    return local * (1 - r) + local * env * r


def env_direction(v, n, eta, eye_to_world):
    """Twin of ``env_direction``: reflect(-V, N) (or refract with eta > 0), to world space."""
    v, n = np.asarray(v, np.float64), np.asarray(n, np.float64)
    i = -v
    nd = np.sum(n * i, -1, keepdims=True)
    d = i - 2 * nd * n
    if eta > 0:
        k = 1 - eta * eta * (1 - nd * nd)
        t = np.where(k >= 0, eta * i - (eta * nd + np.sqrt(np.maximum(k, 0))) * n, 0.0)
        d = np.where(np.sum(t * t, -1, keepdims=True) > 0, t, d)
    return d @ np.asarray(eye_to_world, np.float64).T


EPS = 2.0 ** -23


def _equirect_lookup(img, u, v):
    h, w = img.shape[:2]
    x = u * w - 0.5
    y = v * h - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]

    def tex(yy, xx):
        return img[np.clip(yy, 0, h - 1), np.mod(xx, w)]
    return (tex(y0, x0) * (1 - fx) + tex(y0, x0 + 1) * fx) * (1 - fy) + (tex(y0 + 1, x0) * (1 - fx) + tex(y0 + 1, x0 + 1) * fx) * fy


def equirect_to_cube(img, n, with_bound: bool = False):
    """Twin of ``cs_equirect_to_cube``: the (6, n, n, 4) cube of a lat-long image (u = longitude
    atan2(x, -z)/2pi + 1/2, v = latitude acos(y)/pi), bilinear, u wrapping, v clamped.

    with_bound: also the per-texel bound of the GPU's result: WGSL allows atan2 4096 ULP (of an
    angle <= pi: 2048 eps in u) and acos the worse of 6.77e-5 and 4096 ULP (over pi in v), and the
    normalised direction 10 eps; the bound is the lookup's spread over u +- du, v +- dv, doubled,
    plus the bilinear arithmetic (8 eps of the largest texel)."""
    img = np.asarray(img, np.float64)
    j, i = np.mgrid[0:n, 0:n]
    s, t = (i + 0.5) / n * 2 - 1, (j + 0.5) / n * 2 - 1
    out = np.zeros((6, n, n, img.shape[2]))
    bound = np.zeros((6, n, n, 1))
    du = 2048 * EPS + 10 * EPS / (2 * np.pi)
    dv = max(6.77e-5, 4096 * EPS * np.pi) / np.pi + 10 * EPS
    for face in range(6):
        d = face_direction(face, s, t)
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        u = np.arctan2(d[..., 0], -d[..., 2]) / (2 * np.pi) + 0.5
        v = np.arccos(np.clip(d[..., 1], -1, 1)) / np.pi
        out[face] = _equirect_lookup(img, u, v)
        if with_bound:
            spread = np.zeros(u.shape)
            for a, b in ((du, 0), (-du, 0), (0, dv), (0, -dv)):
                spread = np.maximum(spread, np.abs(_equirect_lookup(img, u + a, np.clip(v + b, 0, 1)) - out[face]).max(-1))
            bound[face, ..., 0] = 2 * spread + 8 * EPS * np.abs(img).max()
    return (out, bound) if with_bound else out


def face_direction(face, s, t):
    """Twin of ``face_direction`` (cube_faces.wgsl): the direction through face coordinates
    sc = s, tc = t in [-1, 1], from the one face table core/constants.py CUBE_FACE_DIRECTIONS."""
    one = np.ones_like(s)
    comps = {"1": one, "-1": -one, "s": s, "-s": -s, "t": t, "-t": -t}
    return np.stack([comps[c] for c in CUBE_FACE_DIRECTIONS[face]], -1)
