"""Shadows on the GPU (issue 14, part 3): the shadowed image against the float64 twin with its
visibility term, closed forms on a sphere over a plane, and shadows off = the image of before.

The twin re-shades the GPU's own visibility buffer (reference/image.py) with V_l from the twin's
ray caster (reference/shadows.py scene_shadow, brute force over the world-space triangles).  A
pixel beyond the shading bound must lie in the ambiguity band: its colour changes when the twin's
shadow rays move by the GPU's rounding (reference/shadows.py shadow_ray_delta, shifted_shadows).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from wgpu_illum.reference.image import reshade
from wgpu_illum.reference.shadows import scene_shadow, shadow_ray_delta, shifted_shadows
from wgpu_illum.scene import model as wi

SPHERE_Y, SPHERE_R, LIGHT_Y = 0.8, 0.5, 3.0


def scene(shading="phong", lights=None, size=(48, 36), divisions=8, sphere=(0.0, SPHERE_Y, 0.0)):
    """A sphere over a plane (y = 0), seen from above and in front."""
    if lights is None:
        lights = [wi.PointLight(position=(0.8, LIGHT_Y, 0.5), shadows=True),
                  wi.SpotLight(position=(-1.5, 2.5, 1.0), direction=(1.5, -2.5, -1.0), cutoff=30, exponent=2,
                               color=(0.4, 0.5, 0.9), shadows=True),
                  wi.DirectionalLight(direction=(0.5, -1.0, -0.3), intensity=0.4, shadows=True)]
    return wi.Scene(
        camera=wi.Camera(eye=(0, 2.5, 3.5), target=(0, 0.3, 0), fov_y=45), ambient=(0.05, 0.05, 0.05),
        output=wi.Output(width=size[0], height=size[1]), lights=lights,
        materials={"default": wi.Material(k_s=(0.4, 0.4, 0.4), n_s=20)},
        objects=[wi.Object(primitive=wi.Primitive("plane", {"size": (4, 4), "divisions": (divisions, divisions)}),
                           shading=shading),
                 wi.Object(primitive=wi.Primitive("sphere", {"radius": SPHERE_R, "segments": 16, "rings": 8}),
                           shading=shading, transform=wi.Transform(translate=sphere))])


def compare(res, band_check=True):
    """(pixels beyond the bound, of which outside the band, band pixels, shadowed pixels); asserts
    that the twin's shadows are there at all."""
    plan = res.plan
    ref, bound, covered = reshade(plan, res.visibility, shadow=scene_shadow(plan.objects, plan.eye_to_world))
    unshadowed, _, _ = reshade(plan, res.visibility)
    shadowed = covered & (np.abs(unshadowed - ref).max(-1) > 1e-3)
    err = np.abs(res.color[..., :3].astype(np.float64) - ref)
    beyond = covered & (err > bound).any(-1)
    band = np.zeros_like(beyond)
    if band_check or beyond.any():
        delta = shadow_ray_delta(plan)
        for term in shifted_shadows(plan.objects, plan.eye_to_world, delta):
            moved, _, _ = reshade(plan, res.visibility, shadow=term)
            band |= covered & (np.abs(moved - ref) > 1e-9).any(-1)
    return int(beyond.sum()), int((beyond & ~band).sum()), int(band.sum()), int(shadowed.sum())


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_shadowed_image_matches_the_twin(renderer, shading):
    """Per fragment (Phong), per vertex (Gouraud), per face (flat): every pixel within the shading
    bound of the twin with V_l, or in the ambiguity band (counted)."""
    res = renderer.render_frame(scene(shading), visibility=True)
    beyond, outside_band, band, shadowed = compare(res, band_check=False)
    assert shadowed > 50                       # the lights' shadows are in the image
    assert outside_band == 0, (beyond, band)


@pytest.mark.slow
@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_ambiguity_band_is_counted(renderer, shading):
    """The band itself: the pixels whose twin colour changes when the shadow rays move by the
    GPU's rounding; a thin set along the shadows' edges, with every mismatch inside it."""
    res = renderer.render_frame(scene(shading), visibility=True)
    beyond, outside_band, band, shadowed = compare(res, band_check=True)
    print(f"{shading}: {beyond} beyond the bound, {band} in the band, {shadowed} shadowed pixels")
    assert outside_band == 0
    assert band < 0.1 * shadowed


@pytest.mark.slow
def test_sphere_light_soft_shadow_matches_the_twin(renderer):
    lights = [wi.PointLight(position=(0.8, LIGHT_Y, 0.5), shadows=True, radius=0.4, shadow_samples=6)]
    res = renderer.render_frame(scene("phong", lights), visibility=True)
    beyond, outside_band, band, shadowed = compare(res, band_check=False)
    assert shadowed > 50 and outside_band == 0, (beyond, band)


def _plane_points(res):
    """World positions (from the twin's re-shading inputs) of the plane's pixels, and the mask."""
    vis = res.visibility
    sel = vis[..., 0] == 1
    obj = res.plan.objects[0]
    faces = obj.mesh.faces.astype(np.int64)[vis[..., 1][sel].astype(np.int64)]
    b12 = vis[..., 2:4][sel].copy().view(np.float32).astype(np.float64)
    bary = np.concatenate([1 - b12.sum(-1, keepdims=True), b12], -1)
    p = np.einsum("ki,kij->kj", bary, obj.mesh.positions.astype(np.float64)[faces])
    return p @ obj.model[:3, :3].T + obj.model[:3, 3], sel


def test_sphere_over_plane_point_light_closed_form(renderer):
    """A point light straight above the sphere, f_rad = 1/d^2, no specular, no ambient: on the
    plane I = k_d cos(theta) / d^2 outside the shadow's circle, radius H R / sqrt((H - h)^2 - R^2),
    and exactly 0 inside it (3% margins either side of the edge)."""
    light = wi.PointLight(position=(0.0, LIGHT_Y, 0.0), attenuation=(0, 0, 1), shadows=True)
    s = scene("phong", [light])
    s.ambient = (0.0, 0.0, 0.0)
    s.materials = {"default": wi.Material(k_a=(0, 0, 0), k_d=(0.8, 0.8, 0.8), k_s=(0, 0, 0))}
    res = renderer.render_frame(s, visibility=True)
    p, sel = _plane_points(res)
    got = res.color[..., 0][sel].astype(np.float64)
    rho = np.hypot(p[:, 0], p[:, 2])
    r_shadow = LIGHT_Y * SPHERE_R / math.sqrt((LIGHT_Y - SPHERE_Y) ** 2 - SPHERE_R ** 2)
    d2 = rho ** 2 + LIGHT_Y ** 2
    lit = 0.8 * (LIGHT_Y / np.sqrt(d2)) / d2
    inside, outside = rho < 0.97 * r_shadow, rho > 1.03 * r_shadow
    assert inside.sum() > 20 and outside.sum() > 200
    assert np.all(got[inside] == 0.0)
    assert np.allclose(got[outside], lit[outside], rtol=1e-5)
    # without the sphere the same points are lit everywhere, by the same closed form
    res2 = renderer.render_frame(dataclasses.replace(s, objects=s.objects[:1]), visibility=True)
    p2, sel2 = _plane_points(res2)
    rho2 = np.hypot(p2[:, 0], p2[:, 2])
    d2b = rho2 ** 2 + LIGHT_Y ** 2
    assert np.allclose(res2.color[..., 0][sel2], 0.8 * (LIGHT_Y / np.sqrt(d2b)) / d2b, rtol=1e-5)


def test_shadows_off_is_the_image_of_before(renderer, pipelines_asked):
    """Lights without shadows: no RAYCAST pipeline, no ray-casting scene, and the image bit for bit
    that of a scene that never names the field; a shadowing light with nothing to block it gives
    the unshadowed image within rounding."""
    off = scene("phong", [wi.PointLight(position=(0.8, LIGHT_Y, 0.5))])
    named = scene("phong", [wi.PointLight(position=(0.8, LIGHT_Y, 0.5), shadows=False, radius=0.3)])
    a = renderer.render(off)
    assert not any("RAYCAST" in str(k) for k in pipelines_asked.take())
    assert renderer.shadow_scene.for_plan(renderer.render_frame(off).plan) is None
    assert np.array_equal(a, renderer.render(named))
    for shading in ("gouraud", "flat"):
        base = renderer.render(scene(shading, off.lights))
        assert not any("RAYCAST" in str(k) for k in pipelines_asked.take())
        assert np.array_equal(base, renderer.render(scene(shading, named.lights)))


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_shadowed_passes_read_the_storage_lights(renderer, pipelines_asked, shading):
    """A shadowed pass (the Phong render pass, the Gouraud and flat compute passes) reads its
    lights from the storage array, not the uniform one (LIGHTS_UNIFORM): from a uniform array
    lavapipe inlines light values into the shadowed shader and compiles it again for each new
    camera or light position (gpu/pipelines.py fix_light_count); unshadowed passes keep it."""
    renderer.render(scene(shading))
    shadowed = [k for k in pipelines_asked.take() if "HAS_LIGHTS" in k[1]]
    renderer.render(scene(shading, [dataclasses.replace(l, shadows=False) for l in scene().lights]))
    plain = [k for k in pipelines_asked.take() if "HAS_LIGHTS" in k[1]]
    assert shadowed and all("RAYCAST" in k[1] and "LIGHTS_UNIFORM" not in k[1] for k in shadowed)
    assert plain and all("RAYCAST" not in k[1] and "LIGHTS_UNIFORM" in k[1] for k in plain)


def test_bvh_is_built_once_per_scene(ctx):
    """Moving the camera or a light rebuilds nothing; moving an object rewrites its transform only,
    and its shadow moves with it (the image still matches the twin)."""
    from wgpu_illum.gpu.renderer import Renderer
    r = Renderer(ctx)
    s = scene("phong", size=(32, 24), divisions=4)
    r.render(s)
    assert (r.shadow_scene.builds, r.shadow_scene.transform_updates) == (1, 0)
    s.camera = dataclasses.replace(s.camera, eye=(0.5, 2.0, 3.8))
    s.lights = [dataclasses.replace(s.lights[0], position=(0.5, 3.2, 0.2)), *s.lights[1:]]
    r.render(s)
    assert (r.shadow_scene.builds, r.shadow_scene.transform_updates) == (1, 0)
    moved = scene("phong", s.lights, size=(32, 24), divisions=4, sphere=(0.4, 0.9, 0.1))
    moved.camera = s.camera
    res = r.render_frame(moved, visibility=True)
    assert (r.shadow_scene.builds, r.shadow_scene.transform_updates) == (1, 1)
    assert compare(res, band_check=False)[1] == 0
    r.render_frame(scene("phong", s.lights, size=(32, 24), divisions=6))      # other meshes: a new BVH
    assert r.shadow_scene.builds == 2


@pytest.mark.parametrize("options", [{"specialise": False}, {"light_cull": 1e-6}, {"flat_varyings": False},
                                     {"flat_varyings": True}])
def test_every_pipeline_variant_shadows(ctx, options):
    """The all-features pipeline, per-object light lists (light culling), and the Phong pass with
    and without flat varyings (whose lights take the shadow fields from the buffer) all shadow."""
    from wgpu_illum.gpu.renderer import Renderer
    cull = options.pop("light_cull", None)
    r = Renderer(ctx, **options)
    res = r.render_frame(scene("phong", size=(32, 24), divisions=4), visibility=True, light_cull=cull)
    beyond, outside_band, band, shadowed = compare(res, band_check=False)
    assert shadowed > 20 and outside_band == 0, (beyond, band)


def test_displaced_meshes_cast_their_displaced_shadows(ctx):
    """The shadow rays' scene holds a displaced object's subdivided, displaced mesh: the triangles
    drawn, not the mesh file's."""
    from pathlib import Path

    from wgpu_illum.gpu.renderer import Renderer
    from wgpu_illum.scene.files import load_scene
    s = load_scene(Path(__file__).parents[2] / "assets" / "scenes" / "displacement.toml")
    s.lights = [dataclasses.replace(x, shadows=True) for x in s.lights]
    r = Renderer(ctx)
    res = r.render_frame(s, size=(40, 24), visibility=True)
    drawn = sum(o.mesh.faces.shape[0] for o in res.plan.objects)
    displaced = [o for o in res.plan.objects if o.displace is not None]
    assert displaced and all(o.mesh_key[-4] == "displaced" for o in displaced)
    assert r.shadow_scene.bvh.num_triangles == drawn
