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

from wgpu_illum.reference import bounds as B
from wgpu_illum.reference import lighting as ref
from wgpu_illum.core.constants import LOD_RHO_MIN
from wgpu_illum.core.texels import gpu_channels, mip_half

EPS = B.EPS
INTERP_EPS = 2 * 9.5       # (3 + 4 + 2.5) eps, for the varying and for the barycentrics (see above)


def vertex_stage(obj, exact: bool = False):
    """Eye-space vertex positions and normals of an ObjectPlan, float64 from the float32 matrices
    the GPU used (``exact``: from the float64 matrices, i.e. the true answer), with the float32
    transform's error per vertex.  Twin of eye_position/eye_normal (wgsl/mesh_common.wgsl)."""
    if exact:
        from wgpu_illum.core.camera import normal_matrix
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


def phong_inputs(P, N, dP, dN, faces, fid, bary, grads, px, py):
    """Fragment inputs of Phong shading: interpolated P and N with their errors (dp absolute, dn
    relative to |N|): the vertex transform's, interpolated, plus the interpolation allowance."""
    p, _ = interpolate(P, faces, fid, bary)
    n, _ = interpolate(N, faces, fid, bary)
    dp_v, _ = interpolate(dP[:, None], faces, fid, bary)
    dn_v, _ = interpolate(dN[:, None], faces, fid, bary)
    nn = np.maximum(np.linalg.norm(n, axis=-1), 1e-300)
    dp = dp_v[:, 0] + interpolation_allowance(P, faces, fid, grads, px, py)
    dn = (dn_v[:, 0] + interpolation_allowance(N, faces, fid, grads, px, py)) / nn
    return p, n, dp, dn


def bumped(obj, n, dn, faces, fid, bary, grads, px, py):
    """The shading normal of a bump- or normal-mapped Phong pixel (twin of the HAS_BUMP lines of
    fs_phong) and its relative error: the interpolated frame's allowance, the lookups' arithmetic
    and the uv's interpolation error through the height gradient, by perturbation."""
    from wgpu_illum.core.geometry import surface_derivatives
    from wgpu_illum.reference import bump as BM
    from wgpu_illum.reference.texture import LINEAR_RGBA, sample_bilinear
    key = ("bumpchain",) + tuple(obj.bump.key)
    levels = _CHAINS.get(key)
    if levels is None:
        levels = _CHAINS[key] = [obj.bump.image.astype(np.float64)]
    dkey = ("derivs",) + tuple(obj.mesh_key)
    d = _CHAINS.get(dkey)
    if d is None:
        pu0, pv0 = surface_derivatives(obj.mesh)
        d = _CHAINS[dkey] = (pu0.astype(np.float32).astype(np.float64), pv0.astype(np.float32).astype(np.float64))
    mv = obj.mv32[:3, :3]
    PU, PV = d[0] @ mv.T, d[1] @ mv.T
    pu, _ = interpolate(PU, faces, fid, bary)
    pv, _ = interpolate(PV, faces, fid, bary)
    uv, _ = interpolate(obj.mesh.uvs.astype(np.float64), faces, fid, bary)
    scale = float(obj.record["bump_scale"])

    def normal_at(uvq, nq, puq, pvq):
        if obj.bump.kind == "normal":
            return BM.normal_map_normal(nq, puq, pvq, sample_bilinear(levels, LINEAR_RGBA, 0, uvq, BM.REPEAT)[..., :3], scale)
        return BM.bump_normal(nq, puq, pvq, BM.height_gradient(levels, LINEAR_RGBA, uvq), scale)
    nb = normal_at(uv, n, pu, pv)
    duv = interpolation_allowance(obj.mesh.uvs.astype(np.float64), faces, fid, grads, px, py) + 8 * EPS
    dpu = interpolation_allowance(PU, faces, fid, grads, px, py) + 16 * EPS * np.linalg.norm(pu, axis=-1)
    dpv = interpolation_allowance(PV, faces, fid, grads, px, py) + 16 * EPS * np.linalg.norm(pv, axis=-1)
    nbn = np.maximum(np.linalg.norm(nb, axis=-1), 1e-300)
    spread = np.zeros(len(nb))
    nn = np.linalg.norm(n, axis=-1, keepdims=True)
    for k in range(3):
        for sgn in (-1, 1):
            e3 = np.zeros(3)
            e3[k] = sgn
            e2 = np.zeros(2)
            e2[min(k, 1)] = sgn
            alts = (normal_at(uv + duv[:, None] * e2, n, pu, pv), normal_at(uv, n + (dn[:, None] * nn) * e3, pu, pv),
                    normal_at(uv, n, pu + dpu[:, None] * e3, pv), normal_at(uv, n, pu, pv + dpv[:, None] * e3))
            for a in alts:
                spread = np.maximum(spread, np.linalg.norm(a - nb, axis=-1))
    # the lookups' arithmetic (16 eps of the texel magnitude, through the gradient's size factor)
    h, w = levels[0].shape[:2]
    if obj.bump.kind == "normal":          # the texel enters once, as 2 rgb - 1
        arith = 16 * EPS * (2 * np.abs(levels[0]).max() + 1) * (abs(scale) + 1) * np.ones(len(nb))
    else:
        arith = 16 * EPS * np.abs(levels[0]).max() * max(w, h) * abs(scale) * (np.linalg.norm(pu, axis=-1) + np.linalg.norm(pv, axis=-1))
    return nb, (2 * spread + arith) / nbn + 16 * EPS


def flat_inputs(P, dP, faces):
    """Per face: centroid, geometric normal (unnormalised, twin of cs_shade_faces) and their errors:
    the cross product of edges whose ends carry dP, plus its own rounding."""
    a, b, c = (P[faces[:, k]] for k in range(3))
    centroid = (a + b + c) / 3.0
    fn = np.cross(b - a, c - a)
    e1, e2 = np.linalg.norm(b - a, axis=-1), np.linalg.norm(c - a, axis=-1)
    dpv = np.max(dP[faces], axis=1)
    fnn = np.maximum(np.linalg.norm(fn, axis=-1), 1e-300)
    dn = (2 * dpv * (e1 + e2) + 6 * EPS * e1 * e2) / fnn
    dp = dpv + 3 * EPS * np.linalg.norm(centroid, axis=-1)
    return centroid, fn, dp, dn


def reshade(plan, visibility: np.ndarray, exact: bool = False, shadow=None):
    """Reference image of ``plan`` at the coverage of ``visibility``; ``shadow``: the lights'
    visibility term (reference/shadows.py shadow_term; None: no light is shadowed).

    Returns (color (H, W, 3) float64, bound (H, W, 3) float64, covered (H, W) bool).  Background
    pixels get the background colour and a zero bound.  ``exact=True`` shades from the float64
    model-view matrices (the true scene) instead of the float32 ones the GPU was given."""
    h, w = visibility.shape[:2]
    color = np.broadcast_to(np.asarray(plan.background[:3], dtype=np.float64), (h, w, 3)).copy()
    bound = np.zeros((h, w, 3))
    covered = visibility[..., 0] > 0
    if plan.background_env is not None:
        c, b = background(plan, ~covered)
        color[~covered] = c
        bound[~covered] = b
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
        material = shading_material(obj)
        if obj.texture is not None:
            c, b = _textured(plan, obj, fid, bary, P, N, dP, dN, grads, px, py, xs, ys, shadow)
            if obj.emission_map is not None:
                c, b = apply_emission_map(obj, fid, bary, grads, px, py, c, b)
            if obj.lightmap is not None:
                c, b = apply_lightmap(obj, fid, bary, grads, px, py, xs, ys, c, b, plan)
            color[sel] = c
            bound[sel] = b
            continue
        if obj.shading == "phong":
            p, n, dp, dn = phong_inputs(P, N, dP, dN, faces, fid, bary, grads, px, py)
            if obj.bump is not None:
                n, dn = bumped(obj, n, dn, faces, fid, bary, grads, px, py)
            g = ref.make_geometry(plan.frame["viewer"], p, n)
            c = ref.reflected_sum(ref.shade(g, material, plan.frame, plan.lights, shadow))
            b = B.shade_bounds(p, n, material, plan.frame, plan.lights, dp, dn)["total"]
            if obj.env is not None:
                c, b = apply_env(plan, obj, g, p, dp, dn, c, b)
        elif obj.shading == "gouraud":
            g = ref.make_geometry(plan.frame["viewer"], P, N)
            cv = ref.reflected_sum(ref.shade(g, material, plan.frame, plan.lights, shadow))
            nn = np.maximum(np.linalg.norm(N, axis=-1), 1e-300)
            bv = B.shade_bounds(P, N, material, plan.frame, plan.lights, dP, dN / nn)["total"]
            c, _ = interpolate(cv, faces, fid, bary)
            bi, _ = interpolate(bv, faces, fid, bary)
            b = bi + interpolation_allowance(cv, faces, fid, grads, px, py)[:, None]
        else:   # flat
            centroid, fn, dp, dn = flat_inputs(P, dP, faces)
            g = ref.make_geometry(plan.frame["viewer"], centroid, fn)
            cf = ref.reflected_sum(ref.shade(g, material, plan.frame, plan.lights, shadow))
            bf = B.shade_bounds(centroid, fn, material, plan.frame, plan.lights, dp, dn)["total"]
            c, b = cf[fid], bf[fid]
        if obj.emission_map is not None:
            c, b = apply_emission_map(obj, fid, bary, grads, px, py, c, b)
        if obj.lightmap is not None:
            c, b = apply_lightmap(obj, fid, bary, grads, px, py, xs, ys, c, b, plan)
        color[sel] = c
        bound[sel] = b
    return color, bound, covered


# -- textured objects --------------------------------------------------------------------------------
#
# The texture modulates k_d (and k_a): the model is linear in both, so with A, D, S the ambient
# (without emission), diffuse and specular sums of the untextured material,
#     I = emission + t_a A + t D + S,   t = the texel colour, t_a = t or 1 (modulate "kd").
# That is what the GPU computes for Gouraud and flat (SPLIT_TERMS) and, up to rounding, for Phong
# (which shades with the modulated material).  The texel colour's own bound dt covers: the
# lookup's arithmetic (8 eps of the texel magnitude), the uv's error (the lookup evaluated at
# uv +- duv), and the level of detail: WGSL derivatives may be coarse or fine, so the lod is any of
# the four combinations of the 2x2 quad's differences, and the lookup may take any value between.

def bary_at(plan, obj, fid, P, qx, qy):
    """Perspective-correct barycentrics (q, 3) of triangles ``fid`` at window points (qx, qy),
    inside the triangle or not (the quad's helper pixels extrapolate the same way)."""
    tri = P[obj.mesh.faces[fid].astype(np.int64)]
    clip = tri @ plan.projection[:3, :3].T + plan.projection[:3, 3]
    w = tri @ plan.projection[3, :3] + plan.projection[3, 3]
    x = (clip[..., 0] / w + 1) * 0.5 * plan.width
    y = (1 - clip[..., 1] / w) * 0.5 * plan.height
    a = np.stack([x, y], -1)
    v0, v1, v2 = a[:, 0], a[:, 1], a[:, 2]
    area2 = (v1[:, 0] - v0[:, 0]) * (v2[:, 1] - v0[:, 1]) - (v1[:, 1] - v0[:, 1]) * (v2[:, 0] - v0[:, 0])
    area2 = np.where(np.abs(area2) > 1e-300, area2, 1e-300)

    def e(p, q):
        return ((q[:, 0] - p[:, 0]) * (qy - p[:, 1]) - (q[:, 1] - p[:, 1]) * (qx - p[:, 0])) / area2
    alpha = np.stack([e(v1, v2), e(v2, v0), e(v0, v1)], -1)
    qv = alpha / w
    with np.errstate(all="ignore"):
        return qv / qv.sum(-1, keepdims=True)


def _uv_of(obj, fid, lam):
    """uv (q, 2) and object-space position (q, 3) at barycentrics ``lam`` (twin of vertex_uv /
    fragment_uv in wgsl/render_mesh.wgsl)."""
    from wgpu_illum.reference import uvmap
    faces = obj.mesh.faces[fid].astype(np.int64)
    p = np.einsum("qi,qik->qk", lam, obj.mesh.positions.astype(np.float64)[faces])
    if obj.texture.uv == "mesh":
        return np.einsum("qi,qik->qk", lam, obj.mesh.uvs.astype(np.float64)[faces]), p
    n = np.einsum("qi,qik->qk", lam, obj.mesh.normals.astype(np.float64)[faces])
    return uvmap.intermediate_uv(obj.record["uvmap"], p, n), p


def _lods(obj, fid, P, plan, xs, ys, size):
    """The four lod candidates (q, 4) of each pixel's 2x2 quad (twin of texture_lod)."""
    from wgpu_illum.reference import uvmap
    x0, y0 = (xs // 2) * 2 + 0.5, (ys // 2) * 2 + 0.5
    corner = {}
    for dx in (0, 1):
        for dy in (0, 1):
            corner[dx, dy] = _uv_of(obj, fid, bary_at(plan, obj, fid, P, x0 + dx, y0 + dy))
    own_x = (xs % 2).astype(int)
    own_y = (ys % 2).astype(int)
    m = obj.record["uvmap"]
    wrapmap = obj.texture.uv == "intermediate" and int(m["surface"]) in (uvmap.SURFACES["cylinder"], uvmap.SURFACES["sphere"])
    boxmap = obj.texture.uv == "intermediate" and int(m["surface"]) == uvmap.SURFACES["box"]

    cands = []                    # (fine x, fine y), (fine x, coarse y), (coarse x, fine y), (coarse x, coarse y)
    for xrow in ("own", "top"):
        for ycol in ("own", "left"):
            ry = np.where(xrow == "own", own_y, 0)
            cx = np.where(ycol == "own", own_x, 0)
            uv = {k: np.where((ry == 1)[:, None], corner[(k, 1)][0], corner[(k, 0)][0]) for k in (0, 1)}
            pxo = {k: np.where((ry == 1)[:, None], corner[(k, 1)][1], corner[(k, 0)][1]) for k in (0, 1)}
            uvy = {k: np.where((cx == 1)[:, None], corner[(1, k)][0], corner[(0, k)][0]) for k in (0, 1)}
            pyo = {k: np.where((cx == 1)[:, None], corner[(1, k)][1], corner[(0, k)][1]) for k in (0, 1)}
            ddx = uv[1] - uv[0]
            ddy = uvy[1] - uvy[0]
            if wrapmap:
                f = lambda u: np.mod(u + 0.5, 1.0)
                dx2 = f(uv[1][:, 0]) - f(uv[0][:, 0])
                dy2 = f(uvy[1][:, 0]) - f(uvy[0][:, 0])
                ddx[:, 0] = np.where(np.abs(dx2) < np.abs(ddx[:, 0]), dx2, ddx[:, 0])
                ddy[:, 0] = np.where(np.abs(dy2) < np.abs(ddy[:, 0]), dy2, ddy[:, 0])
            if boxmap:
                k = np.asarray(size, np.float64) / float(m["size"])
                rho = np.maximum(np.linalg.norm(pxo[1] - pxo[0], axis=-1), np.linalg.norm(pyo[1] - pyo[0], axis=-1)) * k.max()
                cands.append(np.log2(np.maximum(rho, LOD_RHO_MIN)))
            else:
                from wgpu_illum.reference.texture import mip_lod
                cands.append(mip_lod(ddx, ddy, size))
    return np.stack(cands, -1)


def _texel(obj, fid, bary, P, plan, xs, ys, px, py, grads):
    """(t (q, 3), dt (q,)): the reference texel colour of each pixel and its bound."""
    from wgpu_illum.reference import texture as T
    from wgpu_illum.reference.texture import mip_chain
    tex = obj.texture
    key = ("chain",) + tuple(tex.key)
    chain = _CHAINS.get(key)
    h, w = tex.image.shape[:2]
    # f16 mip levels for a large texture (core/texels.py mip_half), as the GPU builds them
    half = mip_half(w, h, gpu_channels(tex.image.shape[2] if len(tex.image.shape) == 3 else 4))
    if chain is None:
        chain = _CHAINS[key] = mip_chain(tex.image.astype(np.float64), half)
    wrap = tex.wrap
    uv, pobj = _uv_of(obj, fid, bary)
    # uv's error: interpolation of the mesh uvs (or of position and normal for intermediate
    # mappings, propagated by finite differences), plus atan2/acos's allowance for cylinder/sphere
    faces = obj.mesh.faces.astype(np.int64)
    if tex.uv == "mesh":
        duv = interpolation_allowance(obj.mesh.uvs.astype(np.float64), faces, fid, grads, px, py) + 4 * EPS * np.abs(uv).max(-1)
    else:
        from wgpu_illum.reference import uvmap
        dp = interpolation_allowance(obj.mesh.positions.astype(np.float64), faces, fid, grads, px, py)
        n = np.einsum("qi,qik->qk", bary, obj.mesh.normals.astype(np.float64)[faces[fid]])
        dn = interpolation_allowance(obj.mesh.normals.astype(np.float64), faces, fid, grads, px, py)
        duv = np.zeros(len(uv))
        m = obj.record["uvmap"]
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1.0
            for sgn in (-1, 1):
                dd = np.abs(uvmap.intermediate_uv(m, pobj + sgn * (dp + 8 * EPS * np.abs(pobj).max(-1))[:, None] * e, n) - uv)
                dd2 = np.abs(uvmap.intermediate_uv(m, pobj, n + sgn * (dn + 8 * EPS)[:, None] * e) - uv)
                dd = np.minimum(dd, np.abs(1 - dd))
                dd2 = np.minimum(dd2, np.abs(1 - dd2))
                duv = np.maximum(duv, np.maximum(dd, dd2).max(-1) * 4)
        if int(m["surface"]) in (uvmap.SURFACES["cylinder"], uvmap.SURFACES["sphere"]):
            duv += 4096 * EPS            # atan2 (2048 eps in u) and acos (4096 ULP / pi in v)
        duv += 64 * EPS * (1 + np.abs(uv).max(-1))

    def look(uvq, lod):
        if tex.filter == "nearest":
            return T.sample_nearest(chain, T.LINEAR_RGBA, 0, uvq, wrap)
        if tex.filter == "linear":
            return T.sample_bilinear(chain, T.LINEAR_RGBA, 0, uvq, wrap)
        return T.sample_trilinear(chain, T.LINEAR_RGBA, lod, uvq, wrap)

    lod = np.zeros(len(uv))
    lods = None
    if tex.filter == "trilinear":
        lods = _lods(obj, fid, P, plan, xs, ys, (w, h))
        # the reference value at fine derivatives (candidate 0: what lavapipe computes, measured:
        # max error 2e-5 against 0.02 for the coarse ones); the bound spans all four
        lod = np.nan_to_num(lods[..., 0], nan=0.0)
    t = look(uv, lod)[:, :3]
    dt = np.zeros(len(uv))
    for du in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (-1, -1), (1, -1), (-1, 1)):
        dt = np.maximum(dt, np.abs(look(uv + duv[:, None] * np.array(du, float), lod)[:, :3] - t).max(-1))
    if lods is not None:
        lo, hi = np.nan_to_num(lods.min(-1), nan=0.0), np.nan_to_num(lods.max(-1), nan=len(chain))
        lo -= 64 * EPS * (1 + np.abs(lo))
        hi += 64 * EPS * (1 + np.abs(hi))
        probes = [lo, hi] + [np.clip(np.full_like(lo, k), lo, hi) for k in range(len(chain))]
        for l in probes:
            dt = np.maximum(dt, np.abs(look(uv, l)[:, :3] - t).max(-1))
    dt += 8 * EPS * np.abs(chain[0]).max() + 1e-30
    if half and tex.filter == "trilinear":
        # the GPU's level k and the twin's are each rounded to the nearest f16 (2^-11 of the
        # value each) from values a box filter (a convex combination) keeps as close as the level
        # below: k 2^-10 of the largest texel, at most the last level's
        dt += (len(chain) - 1) * 2.0 ** -10 * np.abs(chain[0]).max()
    return t, dt


_CHAINS: dict = {}


def _textured(plan, obj, fid, bary, P, N, dP, dN, grads, px, py, xs, ys, shadow=None):
    """Colour and bound of a textured object's pixels (see the section comment)."""
    faces = obj.mesh.faces.astype(np.int64)
    material = shading_material(obj).copy()
    emission = material["emission"].astype(np.float64).copy()
    material["emission"] = 0.0
    t, dt = _texel(obj, fid, bary, P, plan, xs, ys, px, py, grads)
    ka_mod = obj.texture.modulate == "kd+ka"
    if obj.shading == "phong":
        p, n, dp, dn = phong_inputs(P, N, dP, dN, faces, fid, bary, grads, px, py)
        if obj.bump is not None:
            n, dn = bumped(obj, n, dn, faces, fid, bary, grads, px, py)
        g = ref.make_geometry(plan.frame["viewer"], p, n)
        r = ref.shade(g, material, plan.frame, plan.lights, shadow)
        A, D, S = r.ambient, r.diffuse, r.specular
        bb = B.shade_bounds(p, n, material, plan.frame, plan.lights, dp, dn)
        bA, bD, bS = bb["ambient"], bb["diffuse"], bb["specular"]
    else:
        if obj.shading == "gouraud":
            g = ref.make_geometry(plan.frame["viewer"], P, N)
            nn = np.maximum(np.linalg.norm(N, axis=-1), 1e-300)
            bb = B.shade_bounds(P, N, material, plan.frame, plan.lights, dP, dN / nn)
            r = ref.shade(g, material, plan.frame, plan.lights, shadow)
            terms = []
            for val, bnd in ((r.ambient, bb["ambient"]), (r.diffuse, bb["diffuse"]), (r.specular, bb["specular"])):
                v, _ = interpolate(val, faces, fid, bary)
                bv, _ = interpolate(bnd, faces, fid, bary)
                terms.append((v, bv + interpolation_allowance(val, faces, fid, grads, px, py)[:, None]))
        else:
            centroid, fn, dp, dn = flat_inputs(P, dP, faces)
            g = ref.make_geometry(plan.frame["viewer"], centroid, fn)
            r = ref.shade(g, material, plan.frame, plan.lights, shadow)
            bb = B.shade_bounds(centroid, fn, material, plan.frame, plan.lights, dp, dn)
            terms = [(r.ambient[fid], bb["ambient"][fid]), (r.diffuse[fid], bb["diffuse"][fid]),
                     (r.specular[fid], bb["specular"][fid])]
        (A, bA), (D, bD), (S, bS) = terms
    ta = t if ka_mod else 1.0
    color = emission + ta * A + t * D + S
    env_geometry = g if obj.shading == "phong" else None
    mag = np.abs(emission) + np.abs(A) + np.abs(D) + np.abs(S)
    # the terms' bounds scaled by the texel (<= max texel), its own error times what it multiplies,
    # and the fragment's 3 products and 3 sums
    tmax = np.maximum(t, 0) + dt[:, None]
    bound = (tmax if ka_mod else 1.0) * bA + tmax * bD + bS + dt[:, None] * ((np.abs(A) if ka_mod else 0.0) + np.abs(D)) \
        + 8 * EPS * mag * (1 + tmax)
    if obj.env is not None and env_geometry is not None:
        color, bound = apply_env(plan, obj, env_geometry, p, dp, dn, color, bound)
    return color, bound


# -- environment maps ---------------------------------------------------------------------------------

_CUBES: dict = {}


def cube_of(obj) -> tuple[np.ndarray, np.ndarray | None]:
    """The (6, n, n, 4) cube map an object's environment uses and, for one converted from an
    equirectangular image (by the twin of cs_equirect_to_cube), the per-texel bound of the GPU's
    conversion (else None: the faces are uploaded exactly)."""
    from wgpu_illum.reference.cubemap import equirect_to_cube
    e = obj.env
    key = tuple(e.key)
    if key not in _CUBES:
        _CUBES[key] = (np.asarray(e.faces, np.float64), None) if e.faces is not None else \
            equirect_to_cube(e.equirect, e.size, with_bound=True)
    return _CUBES[key]


def apply_env(plan, obj, g, p, dp, dn, c, b):
    """Twin of the HAS_ENV lines of fs_phong: c combined with the environment along R, and the
    bound: the lookup's spread over the direction's error (reflection doubles N's error; V carries
    P's), evaluated by the twin at perturbed directions, through the combine mode."""
    from wgpu_illum.reference import cubemap as CM
    rec = obj.record
    cube, cube_bound = cube_of(obj)
    e2w = plan.frame["eye_to_world"].T[:3, :3].astype(np.float64)
    eta = float(rec["env_refraction"])
    d = CM.env_direction(g.view, g.normal, eta, e2w)
    env = CM.sample_cube(cube, d)[..., :3]
    pn = np.maximum(np.linalg.norm(p, axis=-1), 1e-300)
    dd = (2 * (10 * EPS + dn) + 2 * (11 * EPS + 2 * dp / pn)) * (1 + 4 * eta) + 16 * EPS
    spread = np.zeros(len(d))
    dn_ = np.linalg.norm(d, axis=-1, keepdims=True)
    for k in range(3):
        for sgn in (-1, 1):
            e = np.zeros(3)
            e[k] = sgn
            alt = CM.sample_cube(cube, d + (dd[:, None] * dn_) * e)[..., :3]
            spread = np.maximum(spread, np.abs(alt - env).max(-1))
    denv = (2 * spread + 8 * EPS * np.abs(cube).max())[:, None]
    if cube_bound is not None:            # the GPU's conversion from the equirectangular image
        denv = denv + CM.sample_cube(cube_bound, d)[..., :1]
    mode, r = int(rec["env_combine"]), float(rec["env_reflectivity"])
    out = CM.env_combine(c, env, mode, r)
    if mode == CM.ENV_COMBINES["mix"]:
        bound = b * (1 - r) + denv * r
    elif mode == CM.ENV_COMBINES["add"]:
        bound = b + denv * r
    else:
        bound = b * (1 - r + (np.abs(env) + denv) * r) + np.abs(c) * denv * r
    return out, bound + 4 * EPS * (np.abs(out) + np.abs(c) + np.abs(env))


# -- light maps ---------------------------------------------------------------------------------------

def _bilinear_at_uvs(image, uvs, wrap, faces, fid, bary, grads, px, py):
    """(texel rgb, its bound) of ``image`` looked up bilinearly on level 0 at the interpolated
    ``uvs``: the uv's interpolation error by perturbation of the lookup (the spread over +-duv)
    and the bilinear arithmetic (8 eps of the largest texel)."""
    from wgpu_illum.reference.texture import LINEAR_RGBA, sample_bilinear
    levels = [image.astype(np.float64)]          # (Texels: linear RGBA, as the GPU's texel_rgba expands them)
    uv, _ = interpolate(uvs.astype(np.float64), faces, fid, bary)
    duv = interpolation_allowance(uvs.astype(np.float64), faces, fid, grads, px, py) + 8 * EPS
    L = sample_bilinear(levels, LINEAR_RGBA, 0, uv, wrap)[:, :3]
    spread = np.zeros(len(L))
    for d in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        spread = np.maximum(spread, np.abs(sample_bilinear(levels, LINEAR_RGBA, 0, uv + duv[:, None] * np.array(d, float), wrap)[:, :3] - L).max(-1))
    return L, (2 * spread + 8 * EPS * np.abs(levels[0]).max())[:, None]


def apply_emission_map(obj, fid, bary, grads, px, py, c, b):
    """Twin of apply_emission_map (wgsl/mesh_common.wgsl): I + e (E - 1), E the map at the
    interpolated mesh uv (bilinear, level 0, the map's wraps); the bound adds e dE and the
    rounding of the three operations."""
    faces = obj.mesh.faces.astype(np.int64)
    E, dE = _bilinear_at_uvs(obj.emission_map.image, obj.mesh.uvs, obj.emission_map.wrap, faces, fid, bary,
                             grads, px, py)
    e = obj.record["material"]["emission"].astype(np.float64)
    out = c + e * (E - 1.0)
    return out, b + e * dE + 4 * EPS * (np.abs(out) + np.abs(c) + e * (np.abs(E) + 1.0))


def shading_material(obj):
    """Twin of lightmap_material (wgsl/mesh_common.wgsl): the object's Material record, k_d = 0
    where its light map holds the lights' diffuse light (lightmap_no_diffuse)."""
    m = obj.record["material"]
    if int(obj.record["lightmap_no_diffuse"]):
        m = m.copy()
        m["k_d"] = 0.0
    return m


def apply_lightmap(obj, fid, bary, grads, px, py, xs, ys, c, b, plan):
    """Twin of apply_lightmap (wgsl/mesh_common.wgsl): the light map at the interpolated uv2, and
    the bound through the mode: the uv2's interpolation error by perturbation of the lookup, and
    the bilinear arithmetic."""
    from wgpu_illum.reference.texture import WRAP_MODES
    faces = obj.mesh.faces.astype(np.int64)
    wrap = (WRAP_MODES["clamp"], WRAP_MODES["clamp"])
    inten = float(obj.record["lightmap_intensity"])
    L, dL = _bilinear_at_uvs(obj.lightmap.image, obj.mesh.uvs2, wrap, faces, fid, bary, grads, px, py)
    dL = dL * inten
    L = L * inten
    if obj.lightmap.mode == "multiply":
        out = c * L
        bnd = b * (np.abs(L) + dL) + np.abs(c) * dL
    else:
        base = obj.record["material"]["k_d"].astype(np.float64)
        out = c + base * L
        bnd = b + base * dL
    return out, bnd + 4 * EPS * (np.abs(out) + np.abs(c))


def background(plan, sel):
    """Twin of fs_background (wgsl/render_background.wgsl) at the pixels ``sel``: the cube map
    along each pixel centre's world ray; the bound from the ray's float32 rounding (perturbation)
    plus, for an equirect cube, the conversion's own bound."""
    from wgpu_illum.reference import cubemap as CM
    from wgpu_illum.reference.cubemap import equirect_to_cube
    e = plan.background_env
    key = ("bg",) + tuple(e.key)
    if key not in _CUBES:
        _CUBES[key] = (np.asarray(e.faces, np.float64), None) if e.faces is not None else \
            equirect_to_cube(e.equirect, e.size, with_bound=True)
    cube, cube_bound = _CUBES[key]
    ys, xs = np.nonzero(sel)
    ndc_x = (xs + 0.5) / plan.width * 2 - 1
    ndc_y = 1 - (ys + 0.5) / plan.height * 2
    p32 = plan.frame["projection"].T.astype(np.float64)
    if p32[3, 3] != 0:
        d = np.broadcast_to([0.0, 0.0, -1.0], (len(xs), 3)).copy()
    else:
        d = np.stack([ndc_x / p32[0, 0], ndc_y / p32[1, 1], -np.ones_like(ndc_x)], -1)
    e2w = plan.frame["eye_to_world"].T[:3, :3].astype(np.float64)
    dw = d @ e2w.T
    c = CM.sample_cube(cube, dw)[..., :3]
    spread = np.zeros(len(c))
    dd = 16 * EPS * (1 + np.abs(d).max(-1)) + 4 * EPS * (np.abs(ndc_x) + np.abs(ndc_y))   # the interpolated ndc too
    nrm = np.linalg.norm(dw, axis=-1, keepdims=True)
    for k in range(3):
        for sgn in (-1, 1):
            u = np.zeros(3)
            u[k] = sgn
            spread = np.maximum(spread, np.abs(CM.sample_cube(cube, dw + dd[:, None] * nrm * u)[..., :3] - c).max(-1))
    b = (2 * spread + 8 * EPS * np.abs(cube).max())[:, None] + 4 * EPS * np.abs(c)
    if cube_bound is not None:
        b = b + CM.sample_cube(cube_bound, dw)[..., :1]
    return c, b
