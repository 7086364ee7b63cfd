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
- attribute interpolation: Vulkan specifies no precision for it.  llvmpipe evaluates one plane
  per attribute, a(x, y) = a0 + x da/dx + y da/dy, from the framebuffer origin, in float32, then
  divides by the 1/w plane (perspective correction).  The rounding of that evaluation is bounded
  by INTERP_EPS eps (|a| + (|x| + |y|) |grad a|), with |grad a| = sum_i |a_i - a_0| |grad lambda_i|
  (the plane is set up from vertex differences) and grad lambda_i the perspective-correct
  barycentrics' screen-space gradient, computed here analytically from the projected triangle
  (``barycentric_gradients``); INTERP_EPS
  counts the plane set-up (3), the evaluation (4) and the division (2.5), for the GPU's varying
  and again for the barycentrics the visibility pass hands us (the same interpolator).  Triangles
  seen edge-on have huge gradients, and so, honestly, a loose bound.
- ``edge_mask``: pixels whose 3x3 neighbourhood holds another face or object (where the
  visibility and shading passes could, in principle, round a shared edge differently); counted and
  reported, not compared to the tight bound.
"""

from __future__ import annotations

import numpy as np

from . import bounds as B
from . import lighting as ref

EPS = B.EPS
INTERP_EPS = 2 * 9.5       # (3 + 4 + 2.5) eps, for the varying and for the barycentrics (see above)


def vertex_stage(obj, exact: bool = False):
    """Eye-space vertex positions and normals of an ObjectPlan, float64 from the float32 matrices
    the GPU used (``exact``: from the float64 matrices, i.e. the true answer), with the float32
    transform's error per vertex.  Twin of eye_position/eye_normal (wgsl/mesh_common.wgsl)."""
    if exact:
        from ..camera import normal_matrix
        mv, nm = obj.model_view, normal_matrix(obj.model_view)
    else:
        mv, nm = obj.mv32, obj.nm32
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


def barycentric_gradients(plan, obj, face_ids, bary, P):
    """Screen-space gradients (q, 3, 2) of the perspective-correct barycentrics of each pixel's
    triangle, in window pixels, from the float64 projection of the eye-space vertices ``P``."""
    tri = P[obj.mesh.faces[face_ids].astype(np.int64)]             # (q, 3, 3)
    clip = tri @ plan.projection[:3, :3].T + plan.projection[:3, 3]
    w = tri @ plan.projection[3, :3] + plan.projection[3, 3]        # (q, 3) clip w
    wx = (clip[..., 0] / w + 1) * 0.5 * plan.width
    wy = (1 - clip[..., 1] / w) * 0.5 * plan.height
    v = np.stack([wx, wy], -1)                                       # (q, 3, 2)
    a, b, c = v[:, 0], v[:, 1], v[:, 2]
    area2 = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    area2 = np.where(np.abs(area2) > 1e-300, area2, 1e-300)
    # d(alpha_i)/d(x, y) of the screen-space (affine) barycentrics
    def edge_grad(p, q):
        return np.stack([-(q[:, 1] - p[:, 1]), q[:, 0] - p[:, 0]], -1) / area2[:, None]
    dalpha = np.stack([edge_grad(b, c), edge_grad(c, a), edge_grad(a, b)], 1)    # (q, 3, 2)
    # alpha from the GPU's perspective-correct lambda: alpha_i ~ lambda_i w_i
    aw = bary * w
    alpha = aw / np.where(np.abs(aw.sum(-1, keepdims=True)) > 0, aw.sum(-1, keepdims=True), 1.0)
    qv = alpha / w
    dq = dalpha / w[..., None]
    S = qv.sum(-1)[:, None, None]
    dS = dq.sum(1)[:, None, :]
    with np.errstate(all="ignore"):
        g = (dq * S - qv[..., None] * dS) / S ** 2
    return np.nan_to_num(g, nan=np.inf)


def interpolation_allowance(values, faces, face_ids, grads, px, py):
    """Allowed float32 interpolation error (q,) of an attribute (n, k) (see the module docstring)."""
    tri = values[faces[face_ids]]                                    # (q, 3, k)
    mag = np.linalg.norm(np.abs(tri).max(axis=1), axis=-1)
    diff = np.abs(tri[:, 1:] - tri[:, :1])                           # plane set-up from vertex differences
    grad = np.linalg.norm(np.einsum("qik,qid->qkd", diff, np.abs(grads[:, 1:])), axis=(1, 2))
    return INTERP_EPS * EPS * (mag + (np.abs(px) + np.abs(py)) * grad)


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


def reshade(plan, visibility: np.ndarray, exact: bool = False):
    """Reference image of ``plan`` at the coverage of ``visibility``.

    Returns (color (H, W, 3) float64, bound (H, W, 3) float64, covered (H, W) bool).  Background
    pixels get the background colour and a zero bound.  ``exact=True`` shades from the float64
    model-view matrices (the true scene) instead of the float32 ones the GPU was given."""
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
        P, N, dP, dN = vertex_stage(obj, exact)
        ys, xs = np.nonzero(sel)
        px, py = xs + 0.5, ys + 0.5
        grads = barycentric_gradients(plan, obj, fid, bary, P)
        material = obj.record["material"]
        if obj.shading == "phong":
            p, pmax = interpolate(P, faces, fid, bary)
            n, nmax = interpolate(N, faces, fid, bary)
            dp_v, _ = interpolate(dP[:, None], faces, fid, bary)
            dn_v, _ = interpolate(dN[:, None], faces, fid, bary)
            nn = np.maximum(np.linalg.norm(n, axis=-1), 1e-300)
            dp = dp_v[:, 0] + interpolation_allowance(P, faces, fid, grads, px, py)
            dn = (dn_v[:, 0] + interpolation_allowance(N, faces, fid, grads, px, py)) / nn
            g = ref.make_geometry(plan.frame["viewer"], p, n)
            c = ref.reflected_sum(ref.shade(g, material, plan.frame, plan.lights))
            b = B.shade_bounds(p, n, material, plan.frame, plan.lights, dp, dn)["total"]
        elif obj.shading == "gouraud":
            g = ref.make_geometry(plan.frame["viewer"], P, N)
            cv = ref.reflected_sum(ref.shade(g, material, plan.frame, plan.lights))
            nn = np.maximum(np.linalg.norm(N, axis=-1), 1e-300)
            bv = B.shade_bounds(P, N, material, plan.frame, plan.lights, dP, dN / nn)["total"]
            c, _ = interpolate(cv, faces, fid, bary)
            bi, _ = interpolate(bv, faces, fid, bary)
            b = bi + interpolation_allowance(cv, faces, fid, grads, px, py)[:, None]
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
