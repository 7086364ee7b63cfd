"""Float64 twin of ``wgsl/shadows.wgsl``: the visibility term V_l of a light with shadows.

    V_l = 1 - occluded(o, L_w, inf)                              directional light
    V_l = 1 - occluded(o, e(c) - o, 1)                           point or spot light (a point)
    V_l = (1/n) sum_i (1 - occluded(o, e(s_i) - o, 1))           sphere light of radius r, n samples
    e(s) = ray_offset(s, (o - s) / |o - s|)                      the far end moved off a surface through it
    s_i = c + r (d_i.x e1 + d_i.y e2),  d_i = disk_sample(i, n),  (e1, e2, w) = orthonormal_basis(w),
    w = (c - o) / |c - o|,  o = ray_offset(P_w, N_w)

in world space: P_w and N_w are the eye-space shading point and normal moved by the frame's
eye -> world affine (Frame.eye_to_world), c the light's eye-space position moved by it, L_w its
direction.  The sphere's samples lie on its disk facing the shaded point, stratified by the one
pattern of core/geometry.py (``disk_sample``), the same at every point (noise-free, no frame to
frame change).  The shading of a sphere light stays the point light's; only V is averaged.

The rays themselves are cast by what the caller passes in: ``occluded(origins, dirs, t_max) ->
bool`` and ``ray_offset(p, n)``, the ray caster's twins over the scene's world-space triangles
(:func:`scene_shadow`: reference/raycast.py), or a closed-form occluder in the tests.  Vectorised over leading axes like reference/lighting.py; ``light`` is one
Light record.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core import enums
from wgpu_illum.core.constants import RC_PLANAR, SHADOW_T_FAR
from wgpu_illum.core.geometry import disk_sample  # noqa: F401  (the pattern's one definition; the WGSL's twin)
from wgpu_illum.reference import raycast


def _f(x):
    return np.asarray(x, dtype=np.float64)


def orthonormal_basis(w):
    """Twin of ``orthonormal_basis``: (e1, e2) with (e1, e2, w) orthonormal for a unit w (Duff et
    al. 2017, "Building an orthonormal basis, revisited"; s = +1 for w.z >= 0, else -1)."""
    w = _f(w)
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    s = np.where(z >= 0.0, 1.0, -1.0)
    a = -1.0 / (s + z)
    b = x * y * a
    e1 = np.stack([1.0 + s * x * x * a, s * b, -s * x], axis=-1)
    e2 = np.stack([b, s + y * y * a, -y], axis=-1)
    return e1, e2


def light_sample_point(center, radius, w, i, n):
    """Twin of ``light_sample_point``: s_i = c + r (d.x e1 + d.y e2), d = disk_sample(i, n)."""
    e1, e2 = orthonormal_basis(w)
    d = disk_sample(i, n)
    return _f(center) + _f(radius)[..., None] * (d[..., 0:1] * e1 + d[..., 1:2] * e2)


def to_world(eye_to_world, v, w: float):
    """Eye -> world of points (w = 1) or directions (w = 0) by the (4, 4) affine."""
    m = _f(eye_to_world)
    out = _f(v) @ m[:3, :3].T
    return out + m[:3, 3] if w else out


def shadow_visibility(light, p, n, eye_to_world, occluded, ray_offset):
    """Twin of ``shadow_visibility``: V_l in [0, 1] at eye-space points ``p`` (..., 3) with normals
    ``n`` (see the module's docstring); ``occluded`` and ``ray_offset`` are the ray caster's
    twins."""
    o, c = world_ray_ends(light, p, n, eye_to_world, ray_offset)
    return visibility_from(light, o, c, occluded)


def world_ray_ends(light, p, n, eye_to_world, ray_offset):
    """(o, c): the shadow rays' world-space origin ray_offset(P_w, N_w) and the light's world
    position (its direction L_w for a directional light), broadcast to o's shape."""
    p_w, n_w = to_world(eye_to_world, p, 1.0), to_world(eye_to_world, n, 0.0)
    o = ray_offset(p_w, n_w)
    if int(light["kind"]) == enums.LIGHT_DIRECTIONAL:
        return o, np.broadcast_to(to_world(eye_to_world, light["direction"], 0.0), o.shape)
    return o, np.broadcast_to(to_world(eye_to_world, light["position"], 1.0), o.shape)


def _unit_or_zero(v):
    """The WGSL's safe_normalize on the shadow ray's ends: 0 for a zero vector."""
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(norm > 0, v / np.where(norm > 0, norm, 1.0), 0.0)


def end_offset(s, o):
    """Twin of the ray's far end e(s) = ray_offset(s, safe_normalize(o - s)): the light's point moved
    off any surface through it, towards the origin, as the origin is moved off its own surface (a
    light exactly on a surface is not shadowed by it)."""
    s = np.broadcast_to(_f(s), np.shape(o))
    return raycast.ray_offset(s, _unit_or_zero(_f(o) - s))


def set_shadow_face(g, outward_flag):
    """Twin of ``set_shadow_face``: the face state the WGSL keeps in two private variables (the
    geometric normal of the face the shadow rays leave, and the flag that says its sign is the
    outward one), returned as a pair for :func:`shadow_skip`."""
    return np.asarray(g, np.float64), int(outward_flag)


def shadow_skip(n, o, p, dir, object_id, face_flag):
    """Twin of ``shadow_skip``: which of the object's instance flags let the ray o + t dir from the
    surface point p (n: its face's geometric normal) pass over its own bottom level, as
    (object, mask); the WGSL reads ``object_id`` from its object binding and ``face_flag`` from
    set_shadow_face's state.  face_flag where the ray leaves outwards from an origin outside the
    face's plane (n.dir > 0 and n.(o - p) > 0), RC_PLANAR where dir and o lie on one side of it.
    The skip is exact (mesh/occlusion.py; tests/raycast/test_occlusion.py checks it against full
    traversal), so this twin's visibility (:func:`shadow_visibility`) traverses everything and
    needs no mask: this function keeps the WGSL's rule term by term for reading beside it."""
    a = np.einsum("...i,...i->...", _f(n), _f(dir))
    b = np.einsum("...i,...i->...", _f(n), _f(o) - _f(p))
    outwards = (a > 0.0) & (b > 0.0)
    one_side = outwards | ((a < 0.0) & (b < 0.0))
    mask = np.where(outwards, face_flag, 0) | np.where(one_side, RC_PLANAR, 0)
    return object_id, mask


def visibility_from(light, o, c, occluded):
    """V_l of rays from the world-space origins ``o`` to the light at ``c`` (a directional light:
    along the direction ``c``), as in :func:`shadow_visibility`."""
    shape = o.shape[:-1]
    if int(light["kind"]) == enums.LIGHT_DIRECTIONAL:
        return np.where(occluded(o, c, np.full(shape, SHADOW_T_FAR)), 0.0, 1.0)
    count = int(light["shadow_samples"])
    radius = float(light["radius"])
    if radius == 0.0 or count == 1:
        return np.where(occluded(o, end_offset(c, o) - o, np.ones(shape)), 0.0, 1.0)
    to_c = c - o                           # the WGSL's safe_normalize: 0 where the centre is the origin
    norm = np.linalg.norm(to_c, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(norm > 0, to_c / np.where(norm > 0, norm, 1.0), 0.0)
    visible = np.zeros(shape)
    for i in range(count):
        s = light_sample_point(c, np.full(shape, radius), w, i, count)
        visible += np.where(occluded(o, end_offset(s, o) - o, np.ones(shape)), 0.0, 1.0)
    return visible / count


def tangent_shifts(n_w, delta):
    """The four moves of the ambiguity band at points with world normals ``n_w``: ``delta`` along
    +-e1 and +-e2 of orthonormal_basis(N_w), the surface's tangent plane.  A move along the normal
    is the origin offset's business (ray_offset beats the rounding there), not the band's: moved
    into the surface, every ray would hit its own triangle."""
    nn = _f(n_w)
    nn = nn / np.maximum(np.linalg.norm(nn, axis=-1, keepdims=True), 1e-300)
    e1, e2 = orthonormal_basis(nn)
    d = _f(delta)[..., None]
    return [d * e1, -d * e1, d * e2, -d * e2]


def shadow_band(light, p, n, eye_to_world, occluded, ray_offset, delta):
    """The ambiguity band of V_l: True where moving the shadow rays by ``delta`` (..., world units:
    the GPU's rounding of the origin and of the light's position, :func:`shadow_ray_delta`)
    changes V_l.  Each ray is moved along the four tangent directions of :func:`tangent_shifts`
    twice: origin only (its end at the light fixed), and whole (origin and light together), which
    between them cover a ray whose origin and end are each off by up to ``delta``: such a ray
    passes within rounding of an occluder's edge."""
    o, c = world_ray_ends(light, p, n, eye_to_world, ray_offset)
    v = visibility_from(light, o, c, occluded)
    band = np.zeros(v.shape, bool)
    moves_end = int(light["kind"]) != enums.LIGHT_DIRECTIONAL
    for shift in tangent_shifts(to_world(eye_to_world, n, 0.0), delta):
        band |= visibility_from(light, o + shift, c, occluded) != v
        if moves_end:
            band |= visibility_from(light, o + shift, c + shift, occluded) != v
    return band


def apply_shadow(r, light, geometry, shadow):
    """Twin of ``apply_shadow``: a light's ReflectedLight ``r`` with its diffuse and specular terms
    (f_rad f_ang (I_diff + I_spec)) times V_l = ``shadow(light, geometry, lit)`` when the light
    casts shadows (shadow_samples > 0); V is asked only at the points ``lit`` where those terms are
    > 0, as the WGSL casts rays only there (nothing outside a spot's cone or facing away)."""
    if int(light["shadow_samples"]) == 0:
        return r
    lit = np.any(r.diffuse + r.specular > 0.0, axis=-1)
    if not lit.any():
        return r
    v = np.where(lit, shadow(light, geometry, lit), 1.0)[..., None]
    return r._replace(diffuse=r.diffuse * v, specular=r.specular * v)


def shadow_term(eye_to_world, occluded, ray_offset):
    """The ``shadow`` argument of reference/lighting.py's shade(): V_l at the lit points only."""
    def shadow(light, geometry, lit):
        v = np.ones(lit.shape)
        v[lit] = shadow_visibility(light, geometry.position[lit], geometry.normal[lit], eye_to_world,
                                   occluded, ray_offset)
        return v
    return shadow


def scene_triangles(objects):
    """World-space triangles (m, 3, 3) of a plan's objects (each with ``mesh`` and ``model``):
    every object of the scene, as the GPU's SceneBVH holds them (gpu/shadows.py)."""
    return raycast.world_triangles([(o.mesh.positions, o.mesh.faces, o.model) for o in objects])[0]


def scene_shadow(objects, eye_to_world):
    """The ``shadow`` term of shade() for a plan's objects (see :func:`scene_triangles`) and its
    eye -> world affine (FramePlan.eye_to_world): V_l by the twin's ray caster, brute force."""
    tris = scene_triangles(objects)
    return shadow_term(eye_to_world, lambda o, d, t: raycast.ray_occluded(o, d, t, tris), raycast.ray_offset)


# f32's unit roundoff; the roundings of a GPU shadow ray's ends (see shadow_ray_delta)
EPS = 2.0 ** -24
ORIGIN_ROUNDINGS = 4 + 19 + 4     # vertex transform, interpolation (reference/image.py INTERP_EPS), eye -> world
LIGHT_ROUNDINGS = 4               # the light's eye -> world


def shadow_ray_delta(plan) -> float:
    """How far, in world units, the GPU's shadow ray may lie from the twin's, bounded once per
    frame: its origin is the eye-space point (the f32 vertex transform, 4 eps of |P| and the
    translation; the varying's interpolation, INTERP_EPS = 19 eps; the gradient term of edge-on
    triangles aside) moved by eye_to_world in f32 (4 eps of |P_e| + |eye|), and its end the light's
    position moved the same way (4 eps of |c_e| + |eye|); both ends take the larger, with every
    magnitude the scene's largest.  Used as the ambiguity band's half width (:func:`shadow_band`)."""
    eye = float(np.abs(plan.eye_to_world[:3, 3]).max())
    p_max = 0.0
    for o in plan.objects:
        mv = o.mv32
        p = np.abs(o.mesh.positions.astype(np.float64)) @ np.abs(mv[:3, :3]).T + np.abs(mv[:3, 3])
        p_max = max(p_max, float(p.max()) if len(p) else 0.0)
    lights = plan.lights[plan.lights["kind"] != enums.LIGHT_DIRECTIONAL]
    c_max = float(np.abs(lights["position"]).max()) if len(lights) else 0.0
    return float(ORIGIN_ROUNDINGS * EPS * 2 * (p_max + eye) + LIGHT_ROUNDINGS * EPS * 2 * (c_max + eye))


def shifted_shadows(objects, eye_to_world, delta):
    """The shadow terms of the twin's rays moved as :func:`shadow_band` moves them (each tangent
    direction, origin only and whole: 8 terms), for re-shading a frame once per term: a pixel
    whose colour changes under any of them lies in the ambiguity band."""
    tris = scene_triangles(objects)

    def occluded(o, d, t):
        return raycast.ray_occluded(o, d, t, tris)

    def term(k, whole):
        def shadow(light, geometry, lit):
            p, n = geometry.position[lit], geometry.normal[lit]
            o, c = world_ray_ends(light, p, n, eye_to_world, raycast.ray_offset)
            s = tangent_shifts(to_world(eye_to_world, n, 0.0), np.full(len(p), delta))[k]
            moved_end = whole and int(light["kind"]) != enums.LIGHT_DIRECTIONAL
            v = np.ones(lit.shape)
            v[lit] = visibility_from(light, o + s, c + s if moved_end else c, occluded)
            return v
        return shadow
    return [term(k, whole) for k in range(4) for whole in (False, True)]
