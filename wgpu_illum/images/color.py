"""The sRGB transfer curves (IEC 61966-2-1), in float64: PNG output encodes with them, 8-bit
texture input decodes with them.  PNG output takes the 8-bit code of a float32 from a table
(:func:`linear_to_srgb8`), the same byte as the float64 curve's for every float32."""

from __future__ import annotations

import numpy as np


def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB encoding of linear values, clipped to [0, 1]."""
    x = np.clip(np.nan_to_num(np.asarray(x, dtype=np.float64), nan=0.0), 0.0, 1.0)
    return np.clip(np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055), 0.0, 1.0)


def srgb_to_linear(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))


#: float32 bit patterns of 0.0 and 1.0: the clamped range, in order (positive floats sort as their bits)
_F32_ZERO, _F32_ONE = 0, 0x3F800000


def srgb8_code(x: np.ndarray) -> np.ndarray:
    """The 8-bit sRGB code of linear values, the float64 way: round(linear_to_srgb(x) * 255), as
    uint8 (round half to even)."""
    return np.round(linear_to_srgb(x) * 255.0).astype(np.uint8)


def _srgb8_thresholds() -> np.ndarray:
    """t[k-1] = the smallest float32 in [0, 1] whose :func:`srgb8_code` is at least k, k = 1..255:
    a bisection over the float32 bit patterns of [0, 1] (30 steps for all 255 codes at once)."""
    k = np.arange(1, 256)
    lo = np.full(255, _F32_ZERO, np.int64)                # code(lo) < k  (code(0) = 0)
    hi = np.full(255, _F32_ONE, np.int64)                 # code(hi) >= k (code(1) = 255)
    while np.any(hi - lo > 1):
        mid = (lo + hi) // 2
        up = srgb8_code(mid.astype(np.uint32).view(np.float32)) >= k
        hi, lo = np.where(up, mid, hi), np.where(up, lo, mid)
    return hi.astype(np.uint32).view(np.float32)


def _srgb8_table() -> np.ndarray:
    """The table of :func:`linear_to_srgb8`, indexed by the top 16 bits of a float32 (sign,
    exponent, 7 mantissa bits: a bucket of 2^16 consecutive floats), one uint32 per bucket:
    ``base << 17 | low``, with ``base`` the code at the bucket's first float and ``low`` the low 16
    bits of the one threshold of :func:`_srgb8_thresholds` after that float (0x10000, never
    reached, where there is none).  A bucket spans under 0.8 % of its value, under one code
    anywhere on the curve; the construction checks that no bucket holds two thresholds.  Buckets
    above 1.0 (to +inf) are 255, negative ones 0."""
    thr = _srgb8_thresholds().view(np.uint32).astype(np.int64)
    n = (_F32_ONE >> 16) + 1                              # buckets up to the one that starts at 1.0
    base = np.zeros(1 << 16, np.uint32)
    base[:n] = np.searchsorted(thr, np.arange(n) << 16, side="right")
    base[n:0x8000] = 255
    inner = thr[(thr & 0xFFFF) != 0]
    if np.any(np.diff(inner >> 16) == 0):               # thresholds ascend (np.unique: a 40 ms import)
        raise AssertionError("two sRGB code thresholds in one float32 bucket")
    low = np.full(1 << 16, 0x10000, np.uint32)
    low[inner >> 16] = inner & 0xFFFF
    return base << 17 | low


_TABLE: list = []


def linear_to_srgb8(x: np.ndarray) -> np.ndarray:
    """:func:`srgb8_code` of float32 values by table: with ``t`` the entry of the value's top 16
    bits (:func:`_srgb8_table`), ``(t >> 17) + (low 16 bits >= t & 0x1ffff)``, NaN as 0.  The
    same byte as srgb8_code for every float32 where the float64 code never decreases with the
    value: tools/srgb8_exhaustive.py checks every float32 in [0, 1] against it; below 0 (and
    -inf) is 0 and above 1 (and +inf) 255, as the clip makes them.  Other dtypes take
    srgb8_code."""
    x = np.asarray(x)
    if x.dtype != np.float32:
        return srgb8_code(x)
    if not _TABLE:
        _TABLE.append(_srgb8_table())
    bits = np.ascontiguousarray(x).view(np.uint32)
    t = _TABLE[0][bits >> 16]
    out = (t >> 17).astype(np.uint8)
    out += (bits & 0xFFFF) >= (t & 0x1FFFF)
    nan = np.isnan(x)
    if nan.any():
        out[nan] = 0
    return out
