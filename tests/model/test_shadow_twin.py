"""The shadow term's twin (reference/shadows.py) and the plan's shadow records, against closed forms.

No GPU: the rays go to a closed-form occluder (a sphere, segment against sphere), and each
expected V comes from a different formula (the shadow cone's circle on the plane, the concentric
overlap of the light's disk with the occluder's cone).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wgpu_illum.core import enums, layout
from wgpu_illum.core.geometry import disk_sample
from wgpu_illum.plan.frame import light_records, shadow_fields
from wgpu_illum.reference import lighting as ref
from wgpu_illum.reference.shadows import orthonormal_basis, shadow_band, shadow_term, shadow_visibility
from wgpu_illum.scene.model import Camera, DirectionalLight, PointLight, Scene, SpotLight

IDENTITY = np.eye(4)


def sphere_occluder(center, radius):
    """occluded(o, d, t_max): does o + t d, t in (0, t_max), meet the ball |x - center| <= radius."""
    c = np.asarray(center, np.float64)

    def occluded(o, d, t_max):
        oc = o - c
        a = np.sum(d * d, -1)
        b = np.sum(oc * d, -1)
        q = np.sum(oc * oc, -1) - radius * radius
        disc = b * b - a * q
        root = np.sqrt(np.maximum(disc, 0.0))
        t0, t1 = (-b - root) / a, (-b + root) / a
        return (disc >= 0) & (t1 > 0) & (t0 < t_max)
    return occluded


def no_offset(p, n):
    return p


def light(kind=enums.LIGHT_POINT, position=(0, 0, 0), direction=(0, 1, 0), radius=0.0, samples=1):
    rec = layout.zeros("Light")
    rec["kind"], rec["position"], rec["direction"] = kind, position, direction
    rec["radius"], rec["shadow_samples"] = radius, samples
    rec["diffuse"] = rec["specular"] = (1, 1, 1)
    rec["attenuation"] = (1, 0, 0)
    rec["cos_cutoff"] = -1.0
    return rec


def plane_points(radii):
    """Points on the plane y = 0 at these distances from the origin (along a fixed oblique ray)."""
    u = np.array([math.cos(0.7), 0.0, math.sin(0.7)])
    return np.asarray(radii, np.float64)[:, None] * u, np.tile([0.0, 1.0, 0.0], (len(radii), 1))


# -- the sample pattern ---------------------------------------------------------------------------

@pytest.mark.parametrize("n", [2, 7, 16, 256])
def test_disk_pattern_is_stratified_in_area(n):
    d = disk_sample(np.arange(n), n)
    r2 = np.sum(d * d, -1)
    assert np.allclose(r2, (np.arange(n) + 0.5) / n)          # one sample per equal-area annulus
    assert np.all(r2 < 1.0)
    assert np.linalg.norm(d.mean(0)) < 1.5 / math.sqrt(n)     # the golden angle spreads them round
    assert np.array_equal(d, disk_sample(np.arange(n), n))    # deterministic


def test_one_sample_is_the_centre():
    assert np.array_equal(disk_sample(0, 1), [0.0, 0.0])


def test_orthonormal_basis_including_the_poles():
    rng = np.random.default_rng(1)
    w = rng.normal(size=(200, 3))
    w = np.concatenate([w, [[0, 0, 1], [0, 0, -1], [1, 0, 0], [0, 0, -1 + 1e-12]]])
    w /= np.linalg.norm(w, axis=-1, keepdims=True)
    e1, e2 = orthonormal_basis(w)
    for a, b in ((e1, e1), (e2, e2)):
        assert np.allclose(np.sum(a * b, -1), 1.0, atol=1e-9)
    for a, b in ((e1, e2), (e1, w), (e2, w)):
        assert np.allclose(np.sum(a * b, -1), 0.0, atol=1e-9)


# -- hard shadows: the shadow cone's circle ------------------------------------------------------

# A point light at height H above a ball (centre height h, radius R) over the plane y = 0: the
# shadow is the disk of radius H tan(alpha), sin(alpha) = R / (H - h).
H, h, R = 4.0, 2.0, 0.5
SHADOW_RADIUS = H * R / math.sqrt((H - h) ** 2 - R * R)


def test_point_light_shadow_is_the_cone_circle():
    occ = sphere_occluder((0, h, 0), R)
    radii = SHADOW_RADIUS * np.array([0.0, 0.5, 0.98, 1.02, 1.5, 3.0])
    p, n = plane_points(radii)
    v = shadow_visibility(light(position=(0, H, 0)), p, n, IDENTITY, occ, no_offset)
    assert v.tolist() == [0, 0, 0, 1, 1, 1]


def test_the_ambiguity_band_is_the_edge_within_delta():
    """Rays moved by delta: only points whose ray passes within about delta of the occluder's
    silhouette are in the band (the shadow's edge on the plane, +- delta scaled by the cone)."""
    occ = sphere_occluder((0, h, 0), R)
    radii = SHADOW_RADIUS * np.array([0.5, 0.999, 1.001, 1.5])
    p, n = plane_points(radii)
    band = shadow_band(light(position=(0, H, 0)), p, n, IDENTITY, occ, no_offset, np.full(4, 1e-3))
    assert band.tolist() == [False, True, True, False]
    assert not shadow_band(light(position=(0, H, 0)), p, n, IDENTITY, occ, no_offset, np.full(4, 1e-9)).any()
    sun = light(enums.LIGHT_DIRECTIONAL, direction=(0, 1, 0))
    p, n = plane_points(R * np.array([0.5, 0.9995, 1.0005, 2.0]))
    assert shadow_band(sun, p, n, IDENTITY, occ, no_offset, np.full(4, 1e-3)).tolist() == [False, True, True, False]


def test_directional_light_shadow_is_the_cylinder():
    occ = sphere_occluder((0, h, 0), R)
    p, n = plane_points(R * np.array([0.0, 0.9, 1.1, 4.0]))
    v = shadow_visibility(light(enums.LIGHT_DIRECTIONAL, direction=(0, 1, 0)), p, n, IDENTITY, occ, no_offset)
    assert v.tolist() == [0, 0, 1, 1]
    # an occluder behind the light's direction casts nothing (rays go one way, to "infinity")
    below = sphere_occluder((0, -h, 0), R)
    assert shadow_visibility(light(enums.LIGHT_DIRECTIONAL), p, n, IDENTITY, below, no_offset).tolist() == [1] * 4


def test_occluder_beyond_the_light_casts_nothing():
    occ = sphere_occluder((0, H + 2, 0), R)
    p, n = plane_points([0.0, 0.1])
    assert shadow_visibility(light(position=(0, H, 0)), p, n, IDENTITY, occ, no_offset).tolist() == [1, 1]


def test_eye_space_inputs_through_eye_to_world():
    """The same shadow when p, n and the light are given in an eye space and moved back by the
    frame's eye -> world affine."""
    from wgpu_illum.core.camera import look_at
    view = look_at((3, 5, 7), (0, 0, 0), (0, 1, 0))
    e2w = np.linalg.inv(view)
    occ = sphere_occluder((0, h, 0), R)
    p, n = plane_points(SHADOW_RADIUS * np.array([0.5, 1.5]))
    pe, ne = p @ view[:3, :3].T + view[:3, 3], n @ view[:3, :3].T
    lt = light(position=view[:3, :3] @ np.array([0, H, 0]) + view[:3, 3])
    assert shadow_visibility(lt, pe, ne, e2w, occ, no_offset).tolist() == [0, 1]


# -- soft shadows: the sphere light --------------------------------------------------------------

@pytest.mark.parametrize("n", [16, 64, 256])
def test_sphere_light_on_the_axis_is_the_disk_overlap(n):
    """A point on the axis below the ball sees the occluder's cone cut the light's disk in a
    concentric circle of radius D tan(beta), sin(beta) = R / (h - y): V = 1 - (that / r)^2, and
    the equal-area annuli make the pattern's V exact to 1/n."""
    r_light = 2.0
    occ = sphere_occluder((0, h, 0), R)
    ys = np.array([0.0, 0.5, 1.0])
    p = np.stack([np.zeros(3), ys, np.zeros(3)], -1)
    nrm = np.tile([0.0, 1.0, 0.0], (3, 1))
    v = shadow_visibility(light(position=(0, H, 0), radius=r_light, samples=n), p, nrm, IDENTITY, occ, no_offset)
    beta = np.arcsin(R / (h - ys))
    expect = 1.0 - np.minimum((H - ys) * np.tan(beta) / r_light, 1.0) ** 2
    assert np.all(np.abs(v - expect) <= 1.0 / n + 1e-12), (v, expect)
    assert np.all((v > 0) & (v < 1))                          # a penumbra, not an umbra


def test_sphere_light_penumbra_is_monotonic_and_ends():
    occ = sphere_occluder((0, h, 0), R)
    radii = np.linspace(0.0, 4.0 * SHADOW_RADIUS, 60)
    p, n = plane_points(radii)
    v = shadow_visibility(light(position=(0, H, 0), radius=0.3, samples=64), p, n, IDENTITY, occ, no_offset)
    assert np.all(np.diff(v) >= -1.0 / 64), v
    assert v[0] < 0.05 and v[-1] == 1.0
    # the umbra and the full light lie on either side of the hard shadow's edge
    hard = shadow_visibility(light(position=(0, H, 0)), p, n, IDENTITY, occ, no_offset)
    assert np.all(v[hard == 0] < 1.0) or np.all(hard == 1)
    assert np.any((v > 0.1) & (v < 0.9))


# -- the visibility term in the model: V_l multiplies f_rad f_ang (I_diff + I_spec) only ----------

def _shade(lights, occ, ambient=0.1, emission=0.05):
    frame = layout.zeros("Frame")
    frame["ambient"] = ambient
    frame["num_lights"] = len(lights)
    frame["viewer"] = enums.VIEWER_LOCAL
    m = layout.zeros("Material")
    m["k_a"], m["k_d"], m["k_s"], m["n_s"], m["emission"] = 0.5, 0.8, 0.3, 8.0, emission
    p, n = plane_points([0.0, 3.0 * SHADOW_RADIUS])
    p = p + np.array([0.0, 0.0, 0.0])
    g = ref.make_geometry(frame["viewer"], p - np.array([0.0, 1.0, 6.0]), n)   # seen from (0, 1, 6)
    e2w = np.eye(4)
    e2w[:3, 3] = (0.0, 1.0, 6.0)
    shadow = shadow_term(e2w, occ, no_offset)
    return ref.shade(g, m, frame, lights, shadow), ref.shade(g, m, frame, lights), m, g


def test_point_light_irradiance_closed_form_with_and_without_occluder():
    """Lambert under a point light at height H, a2 = 1 (f_rad = 1/d^2): I_diff = k_d I cos/d^2 at
    the unshadowed point, 0 at the shadowed one; ambient (with the light's ambient) and emission
    stay."""
    lt = light(position=(0.0, H - 1.0, -6.0), samples=1)       # eye space of the camera at (0, 1, 6)
    lt["attenuation"] = (0, 0, 1)
    lt["specular"] = 0.0
    lt["ambient"] = 0.2
    shadowed, open_, m, g = _shade(np.array([lt]), sphere_occluder((0, h, 0), R))
    d2 = np.sum((lt["position"] - g.position) ** 2, -1)
    cos = (lt["position"][1] - g.position[:, 1]) / np.sqrt(d2)
    expect = 0.8 * cos / d2
    assert np.allclose(open_.diffuse[:, 0], expect, rtol=1e-6)
    assert shadowed.diffuse[0].tolist() == [0, 0, 0] and np.allclose(shadowed.diffuse[1], expect[1])
    assert np.array_equal(shadowed.ambient, open_.ambient)                # ambient and emission untouched
    assert np.allclose(open_.ambient[:, 0], 0.05 + 0.5 * 0.1 + 0.5 * 0.2 / d2)


def test_lights_without_shadows_ignore_the_occluder():
    lt = light(position=(0.0, H - 1.0, -6.0), samples=0)
    shadowed, open_, _, _ = _shade(np.array([lt]), sphere_occluder((0, h, 0), R))
    for a, b in zip(shadowed, open_):
        assert np.array_equal(a, b)


def test_no_rays_where_the_light_contributes_nothing():
    """A spot's outside of the cone, and a surface facing away: the visibility is never asked."""
    asked = []

    def occ(o, d, t):
        asked.append(len(o))
        return np.ones(len(o), bool)
    spot = light(enums.LIGHT_SPOT, position=(0.0, H - 1.0, -6.0), direction=(0, 1, 0), samples=1)
    spot["cos_cutoff"] = 0.9                       # the cone points up, away from the plane
    _shade(np.array([spot]), occ)
    behind = light(position=(0.0, -3.0, -6.0), samples=1)  # below the plane
    _shade(np.array([behind]), occ)
    assert asked == []


# -- the plan's records ---------------------------------------------------------------------------

def test_shadow_fields_of_the_records():
    lights = [PointLight(), PointLight(shadows=True), PointLight(shadows=True, radius=0.25, shadow_samples=9),
              DirectionalLight(shadows=True), SpotLight(shadows=True, radius=0.5), SpotLight(radius=0.5)]
    assert [shadow_fields(x) for x in lights] == [(0, 0), (0, 1), (0.25, 9), (0, 1), (0.5, 16), (0, 0)]
    scene = Scene(camera=Camera(eye=(1, 2, 3)), lights=lights)
    from wgpu_illum.core.camera import look_at
    recs = light_records(scene, look_at((1, 2, 3), (0, 0, 0), (0, 1, 0)))
    assert recs["shadow_samples"].tolist() == [0, 1, 9, 1, 16, 0]
    assert np.allclose(recs["radius"], [0, 0, 0.25, 0, 0.5, 0])


def test_plan_eye_to_world_inverts_the_view():
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.plan.frame import make_plan
    scene = Scene(camera=Camera(eye=(1, 2, 3), target=(0.5, 0, -1)),
                  lights=[PointLight(shadows=True), DirectionalLight(), SpotLight(shadows=True)])
    plan = make_plan(scene, AssetCache())
    assert np.allclose(plan.eye_to_world @ plan.view, np.eye(4), atol=1e-6)
    assert plan.shadow_lights == [0, 2]
    assert make_plan(Scene(lights=[PointLight()]), AssetCache()).shadow_lights == []


def test_sphere_light_centred_at_the_point_is_finite():
    """A sphere light whose centre is the ray origin itself (a light exactly on the surface): the
    direction to the centre is 0 by safe_normalize on both sides (wgsl/shadows.wgsl), the disk's
    basis finite, so V is a number in [0, 1] - not NaN, as plain normalising 0 gave."""
    p = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    nrm = np.tile([0.0, 1.0, 0.0], (2, 1))
    seen = []
    def occ(o, d, t):
        seen.append(d)
        return np.zeros(o.shape[:-1], bool)
    v = shadow_visibility(light(position=(0, 0, 0), radius=0.5, samples=4), p, nrm, IDENTITY, occ, no_offset)
    assert np.all(np.isfinite(v)) and np.all((v >= 0) & (v <= 1)), v
    assert all(np.isfinite(d).all() for d in seen)
    assert np.all(np.isfinite(orthonormal_basis(np.zeros((1, 3)))[0]))
