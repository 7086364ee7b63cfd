"""Float64 twin of ``wgsl/textures.wgsl`` and ``wgsl/cs_mipmap.wgsl``.

Same function names and argument order as the WGSL (a texture is a list of mip levels, each an
(H, W, 4) float array, instead of a texture_2d; the WGSL's second texture ``mips``, levels 1.., is
part of that list).  The levels hold decoded RGBA, so the texel format word ``fmt`` changes nothing
in the lookups; texel_value and texel_rgba, the decode itself, are twinned for the stored texels
(the tests check the GPU's decode with them).  Vectorised over the leading axes of ``uv``.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core.enums import WRAP_MODES  # noqa: F401 - part of the twin's texture API
from wgpu_illum.core.texels import level_size, mip_count  # noqa: F401 - part of the twin's texture API
from wgpu_illum.core.constants import (LOD_RHO_MIN, TEXEL_CHANNELS, TEXEL_CODES16, TEXEL_CODES_FLOAT,
                                       TEXEL_LINEAR_RGBA, TEXEL_LUT, UV_LIMIT)

LINEAR_RGBA = TEXEL_LINEAR_RGBA      # the format word of decoded float RGBA levels


def overlap(i, lo, hi, d):
    """Twin of ``overlap`` (wgsl/cs_mipmap.wgsl), in units of 1/d source texels."""
    return max(min((i + 1) * d, hi) - max(i * d, lo), 0)


def downsample(src: np.ndarray, dw: int, dh: int) -> np.ndarray:
    """Twin of ``cs_downsample``: exact box filter of each destination texel's footprint
    (integer overlaps; the sum divided once by the source area)."""
    src = np.asarray(src, np.float64)
    sh, sw = src.shape[:2]

    def weights(n_src, n_dst):
        m = np.zeros((n_dst, n_src))
        for x in range(n_dst):
            lo, hi = x * n_src, (x + 1) * n_src
            for i in range(lo // n_dst, -(-hi // n_dst)):
                m[x, i] = overlap(i, lo, hi, n_dst)
        return m
    wy, wx = weights(sh, dh), weights(sw, dw)
    return np.einsum("yj,jxc->yxc", wy, np.einsum("jic,xi->jxc", src, wx, optimize=True), optimize=True) / (sw * sh)


def round_f16(x):
    """Twin of ``round_f16`` (wgsl/cs_mipmap.wgsl): to the nearest f16 value, ties to even."""
    return np.asarray(x, np.float64).astype(np.float16).astype(np.float64)


def mip_chain(level0: np.ndarray, half: bool = False) -> list[np.ndarray]:
    """All levels, each from the previous (as the GPU builds them); with ``half`` (core/texels.py
    mip_half: a large texture) each level 1.. rounded to f16 as the GPU stores it."""
    h, w = level0.shape[:2]
    levels = [np.asarray(level0, np.float64)]
    for k in range(1, mip_count(w, h)):
        dw, dh = level_size(w, h, k)
        d = downsample(levels[-1], dw, dh)
        levels.append(round_f16(d) if half else d)
    return levels


def wrap_index(i, n, mode):
    """Twin of ``wrap_index``."""
    i = np.asarray(i, np.int64)
    if mode == WRAP_MODES["clamp"]:
        return np.clip(i, 0, n - 1)
    if mode == WRAP_MODES["mirror"]:
        k = np.mod(i, 2 * n)
        return np.where(k >= n, 2 * n - 1 - k, k)
    return np.mod(i, n)


def texel_value(v, fmt, lut):
    """Twin of ``texel_value``: stored texels v (..., 4) (unorm codes as code / (2^bits - 1), or
    codes held as floats) through ``lut`` (images.read.code_table, (2, n)) where fmt has TEXEL_LUT."""
    v = np.asarray(v, np.float64)
    if not fmt & TEXEL_LUT:
        return v
    n = 65536 if fmt & TEXEL_CODES16 else 256
    scale = 1.0 if fmt & TEXEL_CODES_FLOAT else n - 1.0
    c = np.minimum(np.round(np.clip(v, 0, 65535) * scale).astype(np.int64), n - 1)
    nc = (fmt & TEXEL_CHANNELS) + 1
    alpha = {2: 1, 4: 3}.get(nc)
    return np.stack([lut[1 if k == alpha else 0][c[..., k]] for k in range(4)], -1).astype(np.float64)


def texel_rgba(v, fmt):
    """Twin of ``texel_rgba``: grey to RGB, alpha 1 where the image has none."""
    v = np.asarray(v, np.float64)
    nc = (fmt & TEXEL_CHANNELS) + 1
    one = np.ones(v.shape[:-1] + (1,))
    if nc == 1:
        return np.concatenate([v[..., :1].repeat(3, -1), one], -1)
    if nc == 2:
        return np.concatenate([v[..., :1].repeat(3, -1), v[..., 1:2]], -1)
    if nc == 3:
        return np.concatenate([v[..., :3], one], -1)
    return v


def texel(levels, fmt, level, ij, wrap):
    """Twin of ``texel``: ij (..., 2) int (the levels hold decoded RGBA already)."""
    t = levels[level]
    h, w = t.shape[:2]
    return t[wrap_index(ij[..., 1], h, wrap[1]), wrap_index(ij[..., 0], w, wrap[0])]


def sample_nearest(levels, fmt, level, uv, wrap):
    """Twin of ``sample_nearest``."""
    h, w = levels[level].shape[:2]
    x = np.clip(np.asarray(uv, np.float64), -UV_LIMIT, UV_LIMIT) * np.array([w, h])
    return texel(levels, fmt, level, np.floor(x).astype(np.int64), wrap)


def sample_bilinear(levels, fmt, level, uv, wrap):
    """Twin of ``sample_bilinear``."""
    h, w = levels[level].shape[:2]
    x = np.clip(np.asarray(uv, np.float64), -UV_LIMIT, UV_LIMIT) * np.array([w, h]) - 0.5
    i = np.floor(x)
    f = (x - i)[..., None, :]
    ij = i.astype(np.int64)
    t00 = texel(levels, fmt, level, ij, wrap)
    t10 = texel(levels, fmt, level, ij + [1, 0], wrap)
    t01 = texel(levels, fmt, level, ij + [0, 1], wrap)
    t11 = texel(levels, fmt, level, ij + [1, 1], wrap)
    fx, fy = f[..., 0], f[..., 1]
    return (t00 * (1 - fx) + t10 * fx) * (1 - fy) + (t01 * (1 - fx) + t11 * fx) * fy


def last_level(levels):
    """Twin of ``last_level``."""
    return len(levels) - 1


def sample_level(levels, fmt, level, uv, wrap):
    """Twin of ``sample_level`` (the levels are one list)."""
    return sample_bilinear(levels, fmt, level, uv, wrap)


def sample_trilinear(levels, fmt, lod, uv, wrap):
    """Twin of ``sample_trilinear``."""
    last = last_level(levels)
    lod = np.clip(np.asarray(lod, np.float64), 0.0, last)
    l0 = np.floor(lod).astype(np.int64)
    l1 = np.minimum(l0 + 1, last)
    out = np.zeros(np.shape(uv)[:-1] + (levels[0].shape[2],))
    for k in np.unique(np.concatenate([l0.ravel(), l1.ravel()])):
        a = sample_level(levels, fmt, int(k), uv, wrap)
        w0 = np.where(l0 == k, 1.0 - (lod - l0), 0.0)
        w1 = np.where(l1 == k, lod - l0, 0.0)
        w1 = np.where((l1 == k) & (l0 == k), 0.0, w1)     # l0 == l1 at the last level: one weight 1
        w0 = np.where((l1 == k) & (l0 == k), 1.0, w0)
        out += (w0 + w1)[..., None] * a
    return out


def mip_lod(duv_dx, duv_dy, size):
    """Twin of ``mip_lod``: log2(max(|d(uv)/dx * size|, |d(uv)/dy * size|))."""
    size = np.asarray(size, np.float64)
    rho = np.maximum(np.linalg.norm(np.asarray(duv_dx) * size, axis=-1), np.linalg.norm(np.asarray(duv_dy) * size, axis=-1))
    return np.log2(np.maximum(rho, LOD_RHO_MIN))
