"""Float64 twin of ``wgsl/shadows.wgsl``: the visibility term V_l of a light with shadows.

    V_l = 1 - occluded(o, L_w, inf)                              directional light
    V_l = 1 - occluded(o, c - o, 1)                              point or spot light (a point)
    V_l = (1/n) sum_i (1 - occluded(o, s_i - o, 1))              sphere light of radius r, n samples
    s_i = c + r (d_i.x e1 + d_i.y e2),  d_i = disk_sample(i, n),  (e1, e2, w) = orthonormal_basis(w),
    w = (c - o) / |c - o|,  o = ray_offset(P_w, N_w)

in world space: P_w and N_w are the eye-space shading point and normal moved by the frame's
eye -> world affine (Frame.eye_to_world), c the light's eye-space position moved by it, L_w its
direction.  The sphere's samples lie on its disk facing the shaded point, stratified by the one
pattern of core/geometry.py (``disk_sample``), the same at every point (noise-free, no frame to
frame change).  The shading of a sphere light stays the point light's; only V is averaged.

The rays themselves are not cast here: ``occluded(origins, dirs, t_max) -> bool`` and
``ray_offset(p, n)`` are the ray caster's twins (reference/raycast.py, over the scene's world-space
triangles, or a closed-form occluder in the tests), passed in by the caller, so this module stays
on the core alone.  Vectorised over leading axes like reference/lighting.py; ``light`` is one
Light record.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core import enums
from wgpu_illum.core.constants import SHADOW_T_FAR
from wgpu_illum.core.geometry import disk_sample  # noqa: F401  (the pattern's one definition; the WGSL's twin)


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


def visibility_from(light, o, c, occluded):
    """V_l of rays from the world-space origins ``o`` to the light at ``c`` (a directional light:
    along the direction ``c``), as in :func:`shadow_visibility`."""
    shape = o.shape[:-1]
    if int(light["kind"]) == enums.LIGHT_DIRECTIONAL:
        return np.where(occluded(o, c, np.full(shape, SHADOW_T_FAR)), 0.0, 1.0)
    count = int(light["shadow_samples"])
    radius = float(light["radius"])
    if radius == 0.0 or count == 1:
        return np.where(occluded(o, c - o, np.ones(shape)), 0.0, 1.0)
    to_c = c - o
    w = to_c / np.linalg.norm(to_c, axis=-1, keepdims=True)
    visible = np.zeros(shape)
    for i in range(count):
        s = light_sample_point(c, np.full(shape, radius), w, i, count)
        visible += np.where(occluded(o, s - o, np.ones(shape)), 0.0, 1.0)
    return visible / count


def shadow_band(light, p, n, eye_to_world, occluded, ray_offset, delta):
    """The ambiguity band of V_l: True where moving the shadow rays by ``delta`` (..., world units:
    the GPU's rounding of the origin and of the light's position, derived by the caller) changes
    V_l.  Each ray is moved along the six axis directions twice: origin only (its end at the light
    fixed), and whole (origin and light together), which between them cover a ray whose origin and
    end are each off by up to ``delta``: such a ray passes within rounding of an occluder's edge."""
    o, c = world_ray_ends(light, p, n, eye_to_world, ray_offset)
    v = visibility_from(light, o, c, occluded)
    band = np.zeros(v.shape, bool)
    d = np.asarray(delta, np.float64)[..., None]
    moves_end = int(light["kind"]) != enums.LIGHT_DIRECTIONAL
    for axis in np.concatenate([np.eye(3), -np.eye(3)]):
        shift = d * axis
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
