"""Twin of the Whitted ray tracer (wgsl/cs_raytrace.wgsl, wgpu_illum/gpu/raytrace.py), in float64.

The same waves as the GPU: primary rays from core/pixelrays.py; each wave's closest hits (the
``closest`` caster: reference/raycast.py ray_closest over the world-space triangles by default,
or Embree in the conformance tooling); at each hit the eye-space corners interpolated with the
hit's barycentrics (reference/image.py vertex_stage, the GPU's float32 matrices), the model of
reference/lighting.py shade() with the lights' visibility (reference/shadows.py shadow_term), the
reflected and refracted children; escaping rays take the background colour.  Textures, bump and
environment maps at hits are not twinned here (:func:`check_supported` refuses them); the depth-0
image with them is checked through reference/image.py reshade on the ray tracer's visibility.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core.constants import RAY_T_FAR
from wgpu_illum.core.errors import InputError
from wgpu_illum.core.pixelrays import primary_rays
from wgpu_illum.reference import bounds as B
from wgpu_illum.reference import lighting as ref
from wgpu_illum.reference.image import shading_material, vertex_stage
from wgpu_illum.reference.raycast import ray_closest, ray_occluded, ray_offset, world_triangles
from wgpu_illum.reference.shadows import shadow_band, shadow_term, to_world


def reflect_dir(d, n):
    """Twin of reflect_dir: r = d - 2 (d . n) n."""
    return d - 2.0 * np.sum(d * n, -1, keepdims=True) * n


def refract_dir(d, n_f, eta):
    """Twin of refract_dir: Snell's law, t = eta d + (eta c - sqrt(k)) n_f, c = -n_f . d,
    k = 1 - eta^2 (1 - c^2); zero where k < 0 (total internal reflection)."""
    eta = np.asarray(eta, np.float64)[..., None] if np.ndim(eta) else np.float64(eta)
    c = -np.sum(n_f * d, -1, keepdims=True)
    k = 1.0 - eta * eta * (1.0 - c * c)
    t = eta * d + (eta * c - np.sqrt(np.maximum(k, 0.0))) * n_f
    return np.where(k < 0.0, 0.0, t)


def check_supported(plan, background: bool = True) -> None:
    """The twin shades untextured objects (and, with ``background``, a constant background; see
    the module docstring)."""
    for o in plan.objects:
        if o.texture is not None or o.bump is not None or o.env is not None or o.lightmap is not None:
            raise InputError("<reference>", f"objects[{o.index}]", "the ray tracer's twin has no maps at hits "
                             "(texture, bump, env, lightmap): compare the depth-0 image through reshade instead")
    if background and plan.background_env is not None:
        raise InputError("<reference>", "background_env", "the ray tracer's twin has a constant background only")


def scene_casters(plan):
    """(closest, occluded) over the plan's world-space triangles: reference/raycast.py's brute force."""
    tris, ids = world_triangles([(o.mesh.positions, o.mesh.faces, o.model) for o in plan.objects])

    def closest(o, d, t):
        return ray_closest(o, d, t, tris, ids)

    def occluded(o, d, t):
        return ray_occluded(o.reshape(-1, 3), d.reshape(-1, 3), np.asarray(t).reshape(-1), tris).reshape(o.shape[:-1])
    return closest, occluded


def hit_surface(obj, tri, b1, b2):
    """Twin of rt_surface: eye-space P, N (interpolated, unnormalised) and the geometric normal."""
    P, N, _, _ = vertex_stage(obj)
    f = obj.mesh.faces.astype(np.int64)[tri]
    b = np.stack([1.0 - b1 - b2, b1, b2], -1)[..., None]
    p = (b * P[f]).sum(1)
    n = (b * N[f]).sum(1)
    ng = np.cross(P[f[:, 1]] - P[f[:, 0]], P[f[:, 2]] - P[f[:, 0]])
    return p, n, ng


def shade_hits(plan, obj, d_eye, tri, b1, b2, primary: bool, spawn: bool, shadow):
    """Twin of cs_rt_shade for one object's hits: (I_local (n, 3), the reflected child (origin_w,
    dir_w, weight factor), the refracted one) - the weight factors before the ray's own weight."""
    p, n, ng = hit_surface(obj, tri, b1, b2)
    d = ref.safe_normalize(d_eye)
    g = ref.make_geometry(plan.frame["viewer"], p, n)
    if not primary:
        g = g._replace(view=-d)
    local = ref.reflected_sum(ref.shade(g, shading_material(obj), plan.frame, plan.lights, shadow))
    m = len(p)
    f_r, f_t = np.zeros((m, 3)), np.zeros((m, 3))
    dir_r, dir_t = np.zeros((m, 3)), np.zeros((m, 3))
    k_r, k_t = obj.k_r.astype(np.float32).astype(np.float64), obj.k_t.astype(np.float32).astype(np.float64)
    if spawn and np.any(k_r + k_t > 0):
        d_ng = np.sum(d * ng, -1)
        entering = d_ng < 0
        n_f = np.where((np.sum(d * g.normal, -1) < 0)[:, None], g.normal, -g.normal)
        dir_r = reflect_dir(d, n_f)
        f_r = np.broadcast_to(k_r, (m, 3)).copy()
        if np.any(k_t > 0):
            ior = float(np.float32(obj.ior))
            dir_t = refract_dir(d, n_f, np.where(entering, 1.0 / ior, ior))
            tir = np.all(dir_t == 0.0, -1)
            f_r[tir] += k_t
            f_t[~tir] = k_t
    e2w = plan.eye_to_world
    p_w = to_world(e2w, p, 1.0)
    ng_w = ref.safe_normalize(to_world(e2w, ng, 0.0))
    out_side = np.where((np.sum(d * ng, -1) < 0)[:, None], ng_w, -ng_w)
    refl = (ray_offset(p_w, out_side), to_world(e2w, dir_r, 0.0), f_r)
    refr = (ray_offset(p_w, -out_side), to_world(e2w, dir_t, 0.0), f_t)
    return local, refl, refr


def trace(plan, closest=None, occluded=None):
    """The twin's image of a ray-traced plan: (RGB (H, W, 3) float64, the primary hits, and per
    pixel sample the sequence of hit objects of its first-found path (for tree agreement))."""
    check_supported(plan)
    if closest is None:
        closest, occluded = scene_casters(plan)
    shadow = shadow_term(plan.eye_to_world, occluded, ray_offset)
    o, d, pix = primary_rays(plan.view, plan.projection, plan.width, plan.height, plan.rt_samples)
    t_max = np.ones(len(o))
    w = np.full((len(o), 3), 1.0 / plan.rt_samples)
    total = np.zeros((plan.width * plan.height, 3))
    view3 = plan.view[:3, :3]
    first = None
    for depth in range(plan.max_depth + 1):
        if not len(o):
            break
        hits = closest(o, d, t_max)
        first = hits if depth == 0 else first
        hit = hits["hit"].astype(bool)
        np.add.at(total, pix[~hit], w[~hit] * np.asarray(plan.background[:3], np.float64))
        kids = []
        for obj in plan.objects:
            sel = np.nonzero(hit & (hits["object"] == obj.index))[0]
            if not len(sel):
                continue
            h = hits[sel]
            local, refl, refr = shade_hits(plan, obj, d[sel] @ view3.T, h["triangle"].astype(np.int64),
                                           h["b1"].astype(np.float64), h["b2"].astype(np.float64),
                                           depth == 0, depth < plan.max_depth, shadow)
            np.add.at(total, pix[sel], w[sel] * local)
            for co, cd, cf in (refl, refr):
                kids.append((co, cd, w[sel] * cf, pix[sel]))
        if not kids:
            break
        co, cd, cw, cp = (np.concatenate(k) for k in zip(*kids))
        keep = (cw.max(1) > 0) & (np.abs(cd).max(1) > 0)
        o, d, w, pix = co[keep], cd[keep], cw[keep], cp[keep]
        t_max = np.full(len(o), RAY_T_FAR)
    return total.reshape(plan.height, plan.width, 3), first


# -- re-shading the GPU's own hits ------------------------------------------------------------------
#
# Each cs_rt_shade dispatch (gpu/raytrace.py trace_frame(record=...)) is re-evaluated here at the
# very rays and hits the GPU had (its float32 inputs, read back), as reference/image.py re-shades
# the rasteriser's visibility buffer.  Error allowance, from WGSL's accuracy rules:
# - P = sum b_i P_i with b_0 = 1 - b_1 - b_2 in float32: sum |b_i| dP_i (the vertex transform's
#   bound, reference/image.py vertex_stage) + 4 eps sum |b_i| |P_i| + eps (1 + |b_1| + |b_2|) |P_0|;
#   the same for N (relative to |N|);
# - the model at (P, N, V) within B.shade_bounds (V = -d of the same float32 d for secondary rays);
# - w I: one more rounding, eps |w I|, and B.FLUSH absolute (deep rays' w I falls below f32's
#   normal range, 6e-44 at depth 14 in the glass case, where WGSL may flush to zero);
# - the lights with shadows: a ray within rounding of an occluder's edge may see the light on
#   either side - such hits (shadow_band, the origin moved by dp + 4 eps (|P| + |P_w|): the eye ->
#   world transform's rounding added) are counted, not compared.  Where that move exceeds the
#   origin offset (Waechter-Binder: 256 ulps, 1.5e-5 at |y| = 1) the band takes in the surface
#   itself: dp is a bound on the interpolation, far above its typical error;
# - the children's directions: d unit to 4 eps, N_f to dN = 10 eps + 2 dn; a reflected ray to
#   3 dd + 4 dN + 10 eps; a refracted one to 2 (eta + 2)(dd + dN) + dk / (2 sqrt k) + 10 eps, with
#   dk = 2 eta^2 |c| dc + 6 eps, dc = dd + dN + 3 eps, and ambiguous (refracted or totally
#   reflected) where k <= dk; + 4 eps for the rotation into world space.


def _interp_error(V, dV, f, b):
    """The float32 interpolation's bound (see above) of per-vertex values V (n, 3) with errors dV."""
    ab = np.abs(b)
    mag = np.linalg.norm(V[f], axis=-1)                         # (q, 3)
    return (ab * dV[f]).sum(1) + 4 * B.EPS * (ab * mag).sum(1) + B.EPS * (1 + ab[:, 1] + ab[:, 2]) * mag[:, 0]


def reshade_hits(plan, entry: dict, occluded=None) -> dict:
    """One recorded dispatch (trace_frame(record=...)) re-evaluated in float64 at the GPU's own
    hits: the GPU's and the twin's w I_local, its bound, the children's direction errors and
    bounds (world space), and the rays in an ambiguity band (shadow edge, refraction/TIR)."""
    check_supported(plan, background=False)
    obj = plan.objects[entry["object"]]
    rin, out = entry["rt_in"].astype(np.float64), entry["rt_out"].astype(np.float64)
    tri = entry["rt_in"][:, 0, 3].view(np.uint32).astype(np.int64)
    b1, b2 = rin[:, 1, 3], rin[:, 2, 0]
    primary = (entry["rt_in"][:, 2, 1].view(np.uint32) & 1) != 0
    w = rin[:, 1, :3]
    if occluded is None:
        _, occluded = scene_casters(plan)
    shadow = shadow_term(plan.eye_to_world, occluded, ray_offset)
    P, N, dP, dN = vertex_stage(obj)
    f = obj.mesh.faces.astype(np.int64)[tri]
    b = np.stack([1.0 - b1 - b2, b1, b2], -1)
    p, n, _ = hit_surface(obj, tri, b1, b2)
    dp = _interp_error(P, dP, f, b)
    dn = _interp_error(N, dN, f, b) / np.maximum(np.linalg.norm(n, axis=-1), 1e-300)
    d = ref.safe_normalize(rin[:, 0, :3])
    view = np.where(primary[:, None], ref.make_geometry(plan.frame["viewer"], p, n).view, -d)
    mat = shading_material(obj)
    local, refl, refr = shade_hits(plan, obj, rin[:, 0, :3], tri, b1, b2, False, entry["spawn"], shadow)
    if primary.any():                                   # the primary rays' V is the viewer's
        lp, _, _ = shade_hits(plan, obj, rin[primary, 0, :3], tri[primary], b1[primary], b2[primary], True, False,
                              shadow)
        local[primary] = lp
    twin = w * local
    bound = w * B.shade_bounds(p, n, mat, plan.frame, plan.lights, dp, dn, view)["total"] + B.EPS * np.abs(twin) + B.FLUSH
    ambiguous = np.zeros(len(p), bool)
    e2w = plan.eye_to_world
    p_w = to_world(e2w, p, 1.0)
    delta = dp + 4 * B.EPS * (np.linalg.norm(p, axis=-1) + np.linalg.norm(p_w, axis=-1))   # + eye -> world
    for i in plan.shadow_lights:
        ambiguous |= shadow_band(plan.lights[i], p, ref.safe_normalize(n), e2w, occluded, ray_offset, delta)
    dN_ = 10 * B.EPS + 2 * dn
    dd = 4 * B.EPS
    dr = 3 * dd + 4 * dN_ + 14 * B.EPS
    ior = float(np.float32(obj.ior))
    entering = np.sum(d * hit_surface(obj, tri, b1, b2)[2], -1) < 0
    eta = np.where(entering, 1.0 / ior, ior)
    nf = ref.safe_normalize(n)
    c = np.abs(np.sum(nf * d, -1))
    k = 1.0 - eta ** 2 * (1.0 - c ** 2)
    dk = 2 * eta ** 2 * c * (dd + dN_ + 3 * B.EPS) + 6 * B.EPS
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = 2 * (eta + 2) * (dd + dN_) + dk / (2 * np.sqrt(np.maximum(k, 0.0))) + 14 * B.EPS
    if entry["spawn"] and np.any(obj.k_t > 0):
        ambiguous |= np.abs(k) <= dk
    dir_r = np.linalg.norm(out[:, 2, :3] - refl[1], axis=-1)
    dir_t = np.linalg.norm(out[:, 5, :3] - refr[1], axis=-1)
    return {"gpu": out[:, 0, :3], "twin": twin, "bound": bound, "ambiguous": ambiguous,
            "dir_r": dir_r, "dir_r_bound": np.where(refl[2].max(-1) > 0, dr, np.inf),
            "dir_t": dir_t, "dir_t_bound": np.where(refr[2].max(-1) > 0, dt, np.inf),
            "w_r": np.abs(out[:, 3, :3] - w * refl[2]), "w_t": np.abs(out[:, 6, :3] - w * refr[2]),
            "w_bound": B.EPS * (np.abs(w * refl[2]) + np.abs(w * refr[2])) + B.FLUSH}
