"""Keyframe animation of one field: the value at each frame from keyframes ``[frame, value]``.

A value is a number or a vector (every keyframe the same length); keyframe frames are numbers,
strictly increasing.  Before the first keyframe and after the last the value is held.  Between
keyframes k and k+1 (frames t_k < t_{k+1}), with s = (t - t_k) / (t_{k+1} - t_k):

- ``linear``:       p(t) = (1 - s) p_k + s p_{k+1}
- ``catmull-rom``:  the cubic Hermite curve through p_k and p_{k+1} with the Catmull-Rom tangents
  (non-uniform keyframe spacing, in units of value per frame)

      m_k = (p_{k+1} - p_{k-1}) / (t_{k+1} - t_{k-1})        (one-sided at the first and last key)
      p(t) = h00 p_k + h10 dt m_k + h01 p_{k+1} + h11 dt m_{k+1},   dt = t_{k+1} - t_k
      h00 = 2s^3 - 3s^2 + 1,  h10 = s^3 - 2s^2 + s,  h01 = -2s^3 + 3s^2,  h11 = s^3 - s^2

  It passes through every keyframe, and its first derivative is continuous at each.

All arithmetic is float64; the values are handed to the scene reader as Python floats.
"""

from __future__ import annotations

import numpy as np

INTERPOLATIONS = ("linear", "catmull-rom")


def tangents(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Catmull-Rom tangents m_k (value per frame) at keyframe times ``t`` (n,) of values ``p`` (n, c)."""
    m = np.empty_like(p)
    if len(t) == 1:
        m[:] = 0.0
        return m
    m[1:-1] = (p[2:] - p[:-2]) / (t[2:] - t[:-2])[:, None]
    m[0] = (p[1] - p[0]) / (t[1] - t[0])
    m[-1] = (p[-1] - p[-2]) / (t[-1] - t[-2])
    return m


def interpolate(times, values, frames: int, method: str = "linear") -> list:
    """The value at frames 0 .. frames-1: numbers, or lists of numbers when the keyframes are vectors."""
    t = np.asarray(times, dtype=np.float64)
    scalar = np.ndim(values[0]) == 0
    p = np.asarray(values, dtype=np.float64).reshape(len(t), -1)
    f = np.arange(frames, dtype=np.float64)
    k = np.clip(np.searchsorted(t, f, side="right") - 1, 0, max(len(t) - 2, 0))
    if len(t) == 1:
        out = np.repeat(p, frames, axis=0)
    else:
        dt = t[k + 1] - t[k]
        s = np.clip((f - t[k]) / dt, 0.0, 1.0)[:, None]
        if method == "linear":
            out = (1.0 - s) * p[k] + s * p[k + 1]
        else:
            m = tangents(t, p)
            s2, s3 = s * s, s * s * s
            out = ((2 * s3 - 3 * s2 + 1) * p[k] + (s3 - 2 * s2 + s) * dt[:, None] * m[k]
                   + (-2 * s3 + 3 * s2) * p[k + 1] + (s3 - s2) * dt[:, None] * m[k + 1])
    return [float(row[0]) for row in out] if scalar else [[float(x) for x in row] for row in out]
