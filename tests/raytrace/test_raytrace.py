"""The Whitted ray tracer (method = "raytrace"): its fields, its refusals, the depth-0 conformance
case against the raster Phong image, the GPU against the float64 twin, and the hard cases (ior 1,
total internal reflection at the critical angle, max_depth 0 and 16)."""

import copy

import numpy as np
import pytest

from wgpu_illum.conform.raytrace import MAP_SCENES, depth0_case, depth0_scenes, glass_scene, hits_case, map_scenes, twin_case
from wgpu_illum.core.errors import InputError
from wgpu_illum.core.pixelrays import pixel_offsets, primary_rays
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.frame import make_plan
from wgpu_illum.reference.raytrace import reflect_dir, refract_dir
from wgpu_illum.scene.model import Material
from wgpu_illum.scene.read import scene_from_dict


def _load(d):
    s = scene_from_dict(d, source="t.toml")
    s.validate()
    return s


def test_fields_defaults_and_ranges():
    s = _load({"objects": [{"primitive": "sphere"}]})
    assert (s.method, s.raytrace.max_depth, s.raytrace.samples) == ("raster", 4, 1)
    m = s.materials["default"]
    assert (tuple(m.k_r), tuple(m.k_t), m.ior) == ((0, 0, 0), (0, 0, 0), 1.5)
    s = _load({"method": "raytrace", "raytrace": {"max_depth": 16, "samples": 256},
               "materials": {"g": {"k_t": 0.5, "ior": 4}}})
    assert s.raytrace.max_depth == 16 and tuple(s.materials["g"].k_t) == (0.5,) * 3
    for bad, field in (({"raytrace": {"max_depth": 17}}, "raytrace.max_depth"),
                       ({"raytrace": {"samples": 0}}, "raytrace.samples"),
                       ({"materials": {"g": {"ior": 0.99}}}, "materials.g.ior"),
                       ({"materials": {"g": {"ior": 4.5}}}, "materials.g.ior"),
                       ({"method": "pathtrace"}, "method")):
        with pytest.raises(InputError) as e:
            _load(bad)
        assert field in str(e.value) and "\n" not in str(e.value)


def test_raster_refuses_k_r_and_k_t():
    s = _load({"materials": {"m": {"k_r": 0.5}}, "objects": [{"primitive": "sphere", "material": "m"}]})
    with pytest.raises(InputError, match=r"materials\.m\.k_r.*raytrace"):
        make_plan(s, AssetCache())
    plan = make_plan(s.with_overrides(method="raytrace"), AssetCache())
    assert plan.method == "raytrace" and plan.objects[0].k_r.tolist() == [0.5] * 3


def test_primary_rays_centre_and_stratified():
    from wgpu_illum.core import camera as cam
    v, p = cam.look_at((0, 0, 5), (0, 0, 0), (0, 1, 0)), cam.perspective(40, 4 / 3, 0.1, 50)
    o, d, pix = primary_rays(v, p, 4, 3, 1)
    assert len(o) == 12 and pix.tolist() == list(range(12))
    # the near-plane point of pixel (0, 0) projects to that pixel's centre
    h = p @ v @ np.append(o[0], 1.0)
    assert np.allclose(h[:2] / h[3], [2 * 0.5 / 4 - 1, 1 - 2 * 0.5 / 3]) and abs(h[2] / h[3]) < 1e-9
    offs = pixel_offsets(8)
    assert sorted(np.floor(offs[:, 0] * 8).astype(int)) == list(range(8))      # one per column
    assert sorted(np.floor(offs[:, 1] * 8).astype(int)) == list(range(8))      # and per row
    assert np.array_equal(offs, pixel_offsets(8))                               # fixed seed


def test_refraction_hard_cases():
    d = np.array([[0.6, -0.8, 0.0]])
    n = np.array([[0.0, 1.0, 0.0]])
    assert np.allclose(refract_dir(d, n, 1.0), d, atol=1e-15)                   # ior 1: no bending
    # leaving glass (eta = 1.5): the critical angle sin(theta_c) = 1/1.5
    theta_c = np.arcsin(1 / 1.5)
    for dtheta, tir in ((-1e-9, False), (1e-9, True)):
        th = theta_c + dtheta
        dd = np.array([[np.sin(th), -np.cos(th), 0.0]])
        t = refract_dir(dd, n, 1.5)
        assert np.all(t == 0.0) == tir
        if not tir:                                                             # nearly grazing
            assert abs(t[0, 1]) < 1e-3 and abs(np.linalg.norm(t) - 1) < 1e-9
    assert np.allclose(reflect_dir(d, n), [[0.6, 0.8, 0.0]])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sphere-point", "torus-spot-directional"])
def test_depth0_equals_raster_phong(renderer, name):
    out = depth0_case(renderer, depth0_scenes((48, 36))[name])
    assert out["pixels"] > 800 and out["other_triangle"] == 0
    for k in ("raster_vs_twin", "raytrace_vs_twin", "raytrace_vs_raster", "background"):
        assert out[k].ok, (k, out[k])


@pytest.mark.slow
@pytest.mark.parametrize("name", MAP_SCENES)
def test_depth0_with_maps_equals_raster_phong(renderer, name):
    """Textures (level 0), bump maps, environment maps on objects and as the background."""
    out = depth0_case(renderer, map_scenes((48, 27))[name.removesuffix(".toml")])
    assert out["pixels"] > 400
    for k in ("raster_vs_twin", "raytrace_vs_twin", "raytrace_vs_raster", "background"):
        assert out[k].ok, (k, out[k])


def _glass_scene(max_depth=4, ior=1.5, size=(32, 24)):
    return glass_scene(max_depth, ior, size)


@pytest.mark.parametrize("depth", [1, 4])
def test_each_wave_within_bound_at_the_gpus_hits(renderer, depth):
    out = hits_case(renderer, _glass_scene(depth, size=(24, 18)))
    assert out["ok"] and out["hits"] > 300 and out["ambiguous"] < 0.05 * out["hits"], out


@pytest.mark.slow
@pytest.mark.parametrize("depth", [0, 4, 16])
def test_gpu_matches_twin(renderer, depth):
    out = twin_case(renderer, _glass_scene(depth))
    assert out["pixels"] >= 0.99 * 32 * 24
    waves = out["rays_per_wave"]
    assert len(waves) <= depth + 1 and (depth == 0 or len(waves) > 3) and out["max"] < 1e-4, out


def test_ior_one_does_not_bend(renderer):
    """A sphere of ior 1 with k_t = 1 and no local terms over a diffuse floor: the image is the
    image without it (the rays through it go on unbent)."""
    s = _glass_scene(max_depth=3, ior=1.0)
    s.lights[0].shadows = False
    s.materials["floor"].k_r = (0.0,) * 3
    s.materials["glass"] = Material(k_a=(0.0,) * 3, k_d=(0.0,) * 3, k_s=(0.0,) * 3, k_t=(1.0,) * 3, ior=1.0)
    without = copy.deepcopy(s)
    without.objects.pop()
    a, b = renderer.render(s), renderer.render(without)
    assert np.abs(a - b).max() < 1e-5


@pytest.mark.gpu
def test_render_frame_method_checked(renderer):
    s = depth0_scenes((8, 6))["sphere-point"]
    with pytest.raises(InputError, match="method"):
        renderer.render_frame(s, method="bogus")
    with pytest.raises(InputError, match="depth"):
        renderer.render_frame(s, method="raytrace", depth=True)
    u8 = renderer.render_frame(s, method="raytrace", color_format="rgba8unorm", dtype="uint8").color
    f = renderer.render_frame(s, method="raytrace").color
    assert u8.dtype == np.uint8 and np.abs(u8 / 255.0 - np.clip(f, 0, 1)).max() <= 0.5 / 255 + 1e-7


def test_camera_and_lights_move_rebuild_nothing(renderer):
    """The ray tracer casts against the renderer's SceneBVH (gpu/shadows.py ShadowScene): a new
    camera or light rebuilds nothing, a moved object rewrites the instances only."""
    s = glass_scene(1, size=(8, 6))
    renderer.render(s)
    scene = renderer.shadow_scene
    builds, updates = scene.builds, scene.transform_updates
    s.camera.eye = (0.5, 2.0, 5.0)
    s.lights[0].position = (2.0, 5.0, 3.0)
    renderer.render(s)
    assert (scene.builds, scene.transform_updates) == (builds, updates)
    s.objects[0].transform.translate = (0.0, 0.2, 0.0)
    renderer.render(s)
    assert (scene.builds, scene.transform_updates) == (builds, updates + 1)


def test_shading_pass_reads_lights_and_parameters_from_storage(renderer, pipelines_asked):
    """cs_rt_shade reads its lights from the storage array (not LIGHTS_UNIFORM) and its parameters
    (ray count, spawn, k_r, ior, k_t) from a storage buffer, with shadows or without: lavapipe
    inlines the uniform values a large shader branches on and compiles it again for each new
    camera, light or ray count (whitted.toml at 128^2, Mesa's shader cache off: 28 s a repeated
    frame, 1.5 s with no uniform branches), and with the lights in storage and rt_params uniform it
    crashed in that path (docs/raycast-profile.md "The ray tracer's pass")."""
    from wgpu_illum.gpu import bindings
    s = glass_scene(1, size=(8, 6))
    renderer.render(s)
    for light in s.lights:
        light.shadows = not light.shadows
    renderer.render(s)
    keys = [k for k in pipelines_asked.take() if k[0] == "cs_rt_shade"]
    assert keys and all("HAS_LIGHTS" in k[1] and "LIGHTS_UNIFORM" not in k[1] for k in keys)
    for k in keys:
        assert [b.space for b in bindings.declared("cs_raytrace.wgsl", 0, k[1]) if b.name == "lights"] == ["storage"]
        assert [b.name for b in bindings.declared("cs_raytrace.wgsl", 3, k[1]) if b.space == "uniform"] == []


def test_oversized_ray_tree_is_refused(renderer, monkeypatch):
    """A wave past MAX_WAVE_RAYS is a one-line error naming raytrace.max_depth, not a cut tree."""
    from wgpu_illum.gpu import raytrace as RT
    monkeypatch.setattr(RT, "MAX_WAVE_RAYS", 100)
    with pytest.raises(InputError, match=r"raytrace\.max_depth: wave 0 of the ray tree has 192 rays, more than 100"):
        renderer.render(glass_scene(4, size=(16, 12)).with_overrides(width=16, height=12))


def test_shading_in_chunks_is_the_same_image(renderer, monkeypatch):
    """Waves larger than one dispatch or binding go in several: the same image."""
    from wgpu_illum.gpu import raytrace as RT
    s = glass_scene(2, size=(16, 12))
    whole = renderer.render(s)
    monkeypatch.setattr(RT, "ray_chunks", lambda ctx, n, b: [slice(i, min(n, i + 7)) for i in range(0, n, 7)])
    assert np.array_equal(renderer.render(s), whole)


def test_twin_refuses_maps_it_does_not_model():
    from wgpu_illum.reference.raytrace import check_supported
    s = map_scenes((8, 6))["envmap"]
    with pytest.raises(InputError, match="twin has no maps"):
        check_supported(make_plan(s.with_overrides(method="raytrace"), AssetCache()))


def test_stratified_samples_match_the_twin(renderer):
    """4 samples per pixel: the same stratified rays on both sides, averaged."""
    s = glass_scene(2, size=(16, 12))
    s.raytrace.samples = 4
    out = twin_case(renderer, s)
    assert out["rays_per_wave"][0] == 4 * 16 * 12 and out["max"] < 1e-4, out
    one = renderer.render(glass_scene(2, size=(16, 12)))
    assert np.abs(renderer.render(s) - one).max() > 1e-3          # the samples are not all the centre
