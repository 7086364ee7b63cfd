"""Image-level reference: re-shade the GPU's own visibility buffer in float64.

The GPU's visibility pass (``vs_visibility``/``fs_visibility`` in wgsl/render_mesh.wgsl) stores,
per pixel, the object, the face and the perspective-correct barycentrics of the pixel centre.
Here the stages of the GPU frame are repeated on the CPU, stage for stage (tinyrenderer style):

    vertex     P_i = MV p_i, N_i = NM n_i               (vertex_stage; twin of eye_position/eye_normal)
    interpolate  sum_i b_i (.) with the GPU's barycentrics (interpolate)
    fragment   shade() of reference/lighting.py          (phong: per pixel; gouraud: per vertex, then
                                                          interpolated; flat: per face centroid)

so shading is compared pixel for pixel at the GPU's own coverage, independently of rasterisation.

Error allowance beyond the model's bounds (``bounds.py``), stated once here:
- vertex transform in float32: a 4-term dot product per component, 4 eps * sum|M_ij x_j| (+ the
  translation), per component;
- attribute interpolation: Vulkan specifies no precision for it.  We allow INTERP_EPS eps times the
  largest magnitude among the triangle's three values, for the GPU's varying and again for the
  barycentrics it hands us (the same interpolator).
- ``edge_mask``: pixels whose 3x3 neighbourhood holds another face or object (where the
  visibility and shading passes could, in principle, round a shared edge differently); counted and
  reported, not compared to the tight bound.
"""

from __future__ import annotations

import numpy as np

from . import bounds as B
from . import lighting as ref

EPS = B.EPS
INTERP_EPS = 64.0          # 16 eps for the varying + 3 x 16 eps for the barycentrics (see above)


def vertex_stage(obj):
    """Eye-space vertex positions and normals of an ObjectPlan, float64 from the float32 matrices
    the GPU used, with the float32 transform's error per vertex.  Twin of eye_position/eye_normal
    (wgsl/mesh_common.wgsl)."""
    mv = obj.mv32
    nm = obj.nm32
    p = obj.mesh.positions.astype(np.float64)
    n = obj.mesh.normals.astype(np.float64)
    P = p @ mv[:3, :3].T + mv[:3, 3]
    N = n @ nm.T
    dP = 4 * EPS * np.linalg.norm(np.abs(p) @ np.abs(mv[:3, :3]).T + np.abs(mv[:3, 3]), axis=-1)
    dN = 3 * EPS * np.linalg.norm(np.abs(n) @ np.abs(nm).T, axis=-1)
    return P, N, dP, dN


def interpolate(values, faces, face_ids, bary):
    """sum_i b_i v_i for each pixel: values (n, k), faces (m, 3), face_ids (q,), bary (q, 3)."""
    tri = values[faces[face_ids]]                       # (q, 3, k)
    return np.einsum("qi,qik->qk", bary, tri), np.max(np.abs(tri), axis=1)


def edge_mask(visibility: np.ndarray) -> np.ndarray:
    """(H, W) bool: True where the 3x3 neighbourhood has another (object, face)."""
    key = visibility[..., 0].astype(np.uint64) << np.uint64(32) | visibility[..., 1].astype(np.uint64)
    pad = np.pad(key, 1, mode="edge")
    h, w = key.shape
    m = np.zeros((h, w), bool)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            m |= pad[dy:dy + h, dx:dx + w] != key
    return m


def reshade(plan, visibility: np.ndarray):
    """Reference image of ``plan`` at the coverage of ``visibility``.

    Returns (color (H, W, 3) float64, bound (H, W, 3) float64, covered (H, W) bool).  Background
    pixels get the background colour and a zero bound."""
    h, w = visibility.shape[:2]
    color = np.broadcast_to(np.asarray(plan.background[:3], dtype=np.float64), (h, w, 3)).copy()
    bound = np.zeros((h, w, 3))
    covered = visibility[..., 0] > 0
    bary_all = visibility[..., 2:4].copy().view(np.float32).astype(np.float64)
    for obj in plan.objects:
        sel = visibility[..., 0] == obj.index + 1
        if not sel.any():
            continue
        fid = visibility[..., 1][sel].astype(np.int64)
        b12 = bary_all[sel]
        bary = np.concatenate([1.0 - b12.sum(-1, keepdims=True), b12], axis=-1)
        faces = obj.mesh.faces.astype(np.int64)
        P, N, dP, dN = vertex_stage(obj)
        material = obj.record["material"]
        if obj.shading == "phong":
            p, pmax = interpolate(P, faces, fid, bary)
            n, nmax = interpolate(N, faces, fid, bary)
            dp_v, _ = interpolate(dP[:, None], faces, fid, bary)
            dn_v, _ = interpolate(dN[:, None], faces, fid, bary)
            nn = np.maximum(np.linalg.norm(n, axis=-1), 1e-300)
            dp = dp_v[:, 0] + INTERP_EPS * EPS * np.linalg.norm(pmax, axis=-1)
            dn = (dn_v[:, 0] + INTERP_EPS * EPS * np.linalg.norm(nmax, axis=-1)) / nn
            g = ref.make_geometry(plan.frame["viewer"], p, n)
            c = ref.reflected_sum(ref.shade(g, material, plan.frame, plan.lights))
            b = B.shade_bounds(p, n, material, plan.frame, plan.lights, dp, dn)["total"]
        elif obj.shading == "gouraud":
            g = ref.make_geometry(plan.frame["viewer"], P, N)
            cv = ref.reflected_sum(ref.shade(g, material, plan.frame, plan.lights))
            nn = np.maximum(np.linalg.norm(N, axis=-1), 1e-300)
            bv = B.shade_bounds(P, N, material, plan.frame, plan.lights, dP, dN / nn)["total"]
            c, cmax = interpolate(cv, faces, fid, bary)
            bi, _ = interpolate(bv, faces, fid, bary)
            b = bi + INTERP_EPS * EPS * cmax
        else:   # flat
            a, bb, cc = (P[faces[:, k]] for k in range(3))
            centroid = (a + bb + cc) / 3.0
            fn = np.cross(bb - a, cc - a)
            e1, e2 = np.linalg.norm(bb - a, axis=-1), np.linalg.norm(cc - a, axis=-1)
            dpv = np.max(dP[faces], axis=1)
            fnn = np.maximum(np.linalg.norm(fn, axis=-1), 1e-300)
            dn = (2 * dpv * (e1 + e2) + 6 * EPS * e1 * e2) / fnn
            dp = dpv + 3 * EPS * np.linalg.norm(centroid, axis=-1)
            g = ref.make_geometry(plan.frame["viewer"], centroid, fn)
            cf = ref.reflected_sum(ref.shade(g, material, plan.frame, plan.lights))
            bf = B.shade_bounds(centroid, fn, material, plan.frame, plan.lights, dp, dn)["total"]
            c, b = cf[fid], bf[fid]
        color[sel] = c
        bound[sel] = b
    return color, bound, covered
