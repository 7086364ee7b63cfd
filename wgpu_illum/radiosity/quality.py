"""Texel samples pushed out of geometry: a texel whose sample point lies under another object (a
floor texel straddling a block's base, a wall texel behind a thin wall's end) would gather the
inside of that object - dark, its shadow ray blocked - and bilinear filtering would draw that
darkness on the visible part of the texel (the dark halo, and across a thin wall the light leak).

From each texel's ray origin, TANGENT_RAYS rays along the surface (in its tangent plane, evenly
spread) are cast with ray_closest up to the texel's half diagonal.  When one of them hits the
back of a triangle (its world normal along the ray) the sample is behind that surface - inside
a closed object, whose far sides the short rays need not reach; it moves past the nearest such
hit, by PUSH of the texel's size, staying within the texel's square.  Measured
on tests/radiosity/test_quality.py's scene (a block on a floor, a thin wall between two rooms)."""

from __future__ import annotations

import math

import numpy as np

from wgpu_illum.radiosity.texels import frames, world_geometry

#: rays along the surface per texel
TANGENT_RAYS = 8
#: how far past the nearest back face a sample moves, in texel sizes
PUSH = 0.05


def tangent_directions(n, k: int = TANGENT_RAYS) -> np.ndarray:
    """k unit directions (m, k, 3) evenly spread in the tangent plane of each unit normal (m, 3)."""
    t, u = frames(n)
    a = 2 * np.pi * (np.arange(k) + 0.5) / k
    return np.cos(a)[None, :, None] * t[:, None] + np.sin(a)[None, :, None] * u[:, None]


def push_out(bvh, objects, x, n, origins, area) -> tuple[np.ndarray, np.ndarray]:
    """New sample points (m, 3) and whether each moved (m,) (see the module docstring)."""
    normals = [world_geometry(o.positions, o.faces, o.model, o.normals)[1] for o in objects]
    half = np.sqrt(np.maximum(area, 0.0)) * math.sqrt(0.5)            # the texel's half diagonal
    dirs = tangent_directions(n)
    k = dirs.shape[1]
    o = np.repeat(origins, k, axis=0)
    rec = bvh.cast(o, dirs.reshape(-1, 3), np.repeat(np.maximum(half, 1e-30), k), "closest")
    hit = rec["hit"].astype(bool)
    hn = np.zeros((len(rec), 3))
    for i, nrm in enumerate(normals):
        sel = hit & (rec["object"] == i)
        hn[sel] = nrm[rec["triangle"][sel].astype(np.int64)]
    back = (hit & (np.einsum("rc,rc->r", hn, dirs.reshape(-1, 3)) > 0)).reshape(-1, k)
    t = np.where(back, rec["t"].reshape(-1, k).astype(np.float64), np.inf)
    inside = back.any(1)
    j = np.argmin(t, 1)
    r = np.arange(len(x))
    step = np.minimum(t[r, j] + PUSH * 2 * half, half)
    moved = inside & np.isfinite(t[r, j])
    new = x.copy()
    new[moved] = x[moved] + dirs[r, j][moved] * step[moved, None]
    return new, moved
