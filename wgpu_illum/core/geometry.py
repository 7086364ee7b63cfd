"""Geometry definitions shared by the GPU path and the float64 twin.

``subdivision_pattern`` is the numbering of the points and triangles of one subdivided face: the
GPU's displacement pass (gpu/displace.py, wgsl/cs_displace.wgsl) writes its vertices in this order
and the twin (reference/displace.py) builds its mesh in it, so their outputs can be compared
vertex by vertex.  It is the shared convention, not the computation the two sides check each
other on (positions, normals and uvs are computed separately by each).

``surface_derivatives`` is the tangent frame that bump and displacement mapping take as input,
computed once on the CPU for both sides; ``disk_sample`` the sphere light's shadow-ray pattern
(both sides compute it, from this one definition); ``bounding_sphere`` is what the plan's estimates (light
culling, shading = "auto", pixels per triangle) bound an object by.  Meshes are taken duck-typed
(``positions``, ``faces``, ``uvs``, ``bounds()``), so this module imports only core/constants.py.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core.constants import GOLDEN_FRACTION


def subdivision_pattern(n: int):
    """(points (k, 2) integer (i, j), triangles (n^2, 3) local indices) of one subdivided face:
    row j holds the points i = 0..n-j (barycentrics 1 - (i+j)/n, i/n, j/n), in the order the
    compute pass numbers them."""
    pts = [(i, j) for j in range(n + 1) for i in range(n + 1 - j)]
    index = {p: k for k, p in enumerate(pts)}
    tris = []
    for j in range(n):
        for i in range(n - j):
            tris.append((index[i, j], index[i + 1, j], index[i, j + 1]))
            if i + j < n - 1:
                tris.append((index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]))
    return np.asarray(pts, np.int64), np.asarray(tris, np.int64)


def surface_derivatives(mesh) -> tuple[np.ndarray, np.ndarray]:
    """Per-vertex dP/du and dP/dv (n, 3) float64 from uvs and positions: each triangle's exact
    Jacobian of position along its uvs, summed over the triangles around a vertex weighted by
    their uv area (the bump mapping frame; triangles with a degenerate uv map contribute nothing).
    Requires uvs."""
    p = mesh.positions.astype(np.float64)
    uv = mesh.uvs.astype(np.float64)
    f = mesh.faces.astype(np.int64)
    e1, e2 = p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]
    d1, d2 = uv[f[:, 1]] - uv[f[:, 0]], uv[f[:, 2]] - uv[f[:, 0]]
    det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    ok = np.abs(det) > 1e-20
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None]
    pu = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * inv
    pv = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * inv
    w = np.abs(det)[:, None] * ok[:, None]
    out_u = np.zeros_like(p)
    out_v = np.zeros_like(p)
    for k in range(3):
        np.add.at(out_u, f[:, k], pu * w)
        np.add.at(out_v, f[:, k], pv * w)
    wsum = np.zeros(len(p))
    for k in range(3):
        np.add.at(wsum, f[:, k], w[:, 0])
    wsum = np.where(wsum > 0, wsum, 1.0)[:, None]
    return out_u / wsum, out_v / wsum


def bounding_sphere(mesh, model_view: np.ndarray) -> tuple[np.ndarray, float]:
    """Eye-space centre and radius of a sphere around the mesh's bounding box."""
    lo, hi = mesh.bounds()
    c = (model_view @ np.append((lo + hi) / 2.0, 1.0))[:3]
    r = 0.5 * np.linalg.norm(hi - lo) * np.linalg.norm(model_view[:3, :3], 2)
    return c, float(r)


def disk_sample(i, n):
    """The sphere light's sample pattern, defined once: sample ``i`` of ``n`` on the unit disk, a
    Vogel (golden-angle) spiral stratified in area: radius sqrt((i + 1/2) / n), so that each
    sample owns an annulus of area pi/n, and angle 2 pi (fract(i g + 1/2) - 1/2), g = GOLDEN_FRACTION
    (i golden angles, reduced to [-pi, pi) where WGSL's sin and cos are accurate); ``n = 1`` is the
    centre (a point light's hard shadow).  Deterministic, the same at every shading point (no
    noise from frame to frame).  Its WGSL twin is ``disk_sample`` in wgsl/shadows.wgsl; float64
    here, (..., 2) for array ``i``."""
    i = np.asarray(i, dtype=np.float64)
    n = np.asarray(n, dtype=np.float64)
    rho = np.where(n > 1, np.sqrt((i + 0.5) / np.maximum(n, 1.0)), 0.0)
    t = i * GOLDEN_FRACTION + 0.5
    phi = 2.0 * np.pi * (t - np.floor(t) - 0.5)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi)], axis=-1)
