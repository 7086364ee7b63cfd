"""Cube environment maps: GPU equirect -> cube against its twin, a mirror sphere reflecting a known
cube map (closed form), the image reference on the example scene, and Phong-only."""

from pathlib import Path

import numpy as np
import pytest

from wgpu_illum.core.errors import InputError
from wgpu_illum.images.write import write_image
from wgpu_illum.reference import cubemap as CM
from wgpu_illum.reference.image import reshade
from wgpu_illum.scene.model import (Camera, EnvMap, Material, Object, Output, Primitive, Scene)
from wgpu_illum.scene.files import load_scene
from wgpu_illum.gpu.textures import GpuCube

ROOT = Path(__file__).resolve().parents[2]
COLOURS = [(1, 0, 0), (0, 1, 1), (0, 1, 0), (1, 0, 1), (0, 0, 1), (1, 1, 0)]   # +X -X +Y -Y +Z -Z


def test_equirect_to_cube_on_gpu_within_bound(ctx):
    rng = np.random.default_rng(0)
    eq = rng.uniform(0, 1, (64, 128, 4)).astype(np.float32)
    g = GpuCube(ctx, equirect=eq, size=32).read()
    r, b = CM.equirect_to_cube(eq.astype(np.float64), 32, with_bound=True)
    assert (np.abs(g - r) <= b).all()
    assert np.abs(g - r).max() > 0            # the bound is exercised (atan2/acos differ)


@pytest.fixture(scope="module")
def face_paths(tmp_path_factory):
    d = tmp_path_factory.mktemp("cube")
    paths = []
    for k, c in enumerate(COLOURS):
        img = np.ones((8, 8, 4), np.float32)
        img[..., :3] = c
        write_image(d / f"f{k}.exr", img)
        paths.append(str(d / f"f{k}.exr"))
    return paths


def test_mirror_sphere_reflects_the_cube(renderer, face_paths, within_reference):
    # orthographic camera, infinite viewer: V = +z, N = the sphere's normal, R = 2 (N.V) N - V;
    # each pixel shows the face R points at (away from face edges)
    s = Scene(camera=Camera(type="orthographic", eye=(0, 0, 4), height=2.4), viewer="infinite",
              materials={"default": Material(k_a=(0, 0, 0), k_d=(0, 0, 0), env=EnvMap(faces=face_paths, combine="mix"))},
              objects=[Object(primitive=Primitive("sphere", {"segments": 192, "rings": 96}))],
              output=Output(width=120, height=120))
    res = renderer.render_frame(s, visibility=True)
    ys, xs = np.nonzero(res.visibility[..., 0] > 0)
    x = (xs + 0.5) / 120 * 2.4 - 1.2
    y = 1.2 - (ys + 0.5) / 120 * 2.4
    z = np.sqrt(np.maximum(1 - x * x - y * y, 0))
    n = np.stack([x, y, z], -1)
    r = 2 * n[:, 2:3] * n - np.array([0, 0, 1.0])
    fst = CM.cube_face_st(r)
    a = np.sort(np.abs(r), -1)
    clear = (a[:, 2] - a[:, 1] > 0.1) & (x * x + y * y < 0.9)        # far from face edges and the rim
    expect = np.asarray(COLOURS, np.float32)[fst[:, 0].astype(int)]
    got = res.color[ys, xs, :3]
    assert clear.sum() > 3000
    np.testing.assert_array_equal(got[clear], expect[clear])
    within_reference(res)


@pytest.mark.parametrize("combine,refraction", [("multiply", 0.0), ("add", 0.0), ("mix", 0.7)])
def test_combine_modes_and_refraction_match_reference(renderer, face_paths, combine, refraction,
                                                      within_reference):
    from wgpu_illum.scene.model import PointLight
    s = Scene(camera=Camera(eye=(0.3, 0.5, 4)), lights=[PointLight(position=(2, 2, 3))],
              materials={"default": Material(k_d=(0.6, 0.3, 0.2), k_s=(0.5, 0.5, 0.5), n_s=40,
                                             env=EnvMap(faces=face_paths, combine=combine, reflectivity=0.6,
                                                        refraction=refraction))},
              objects=[Object(primitive=Primitive("sphere", {"segments": 64, "rings": 32}))],
              output=Output(width=80, height=60))
    res = renderer.render_frame(s, visibility=True)
    within_reference(res)


def test_envmap_scene_matches_reference(renderer):
    s = load_scene(ROOT / "assets" / "scenes" / "envmap.toml").with_overrides(width=160, height=90)
    res = renderer.render_frame(s, visibility=True)
    ref, bound, covered = reshade(res.plan, res.visibility)
    ratio = np.abs(res.color[..., :3] - ref) / np.maximum(bound, 1e-300)
    assert (ratio[covered] <= 1).all()


def test_envmap_needs_phong(face_paths):
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.plan.frame import make_plan
    s = Scene(materials={"default": Material(env=EnvMap(faces=face_paths))},
              objects=[Object(primitive=Primitive("sphere"), shading="gouraud")])
    with pytest.raises(InputError, match=r"objects\[0\]\.shading: an environment map needs shading = 'phong'"):
        make_plan(s, AssetCache())


def test_cube_faces_must_match(tmp_path, face_paths):
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.plan.frame import make_plan
    write_image(tmp_path / "odd.exr", np.ones((8, 4, 4), np.float32))
    s = Scene(materials={"default": Material(env=EnvMap(faces=face_paths[:5] + [str(tmp_path / "odd.exr")]))},
              objects=[Object(primitive=Primitive("sphere"))])
    with pytest.raises(InputError, match="square and all the same size"):
        make_plan(s, AssetCache())


@pytest.mark.parametrize("vertical", [False, True])
def test_cross_layouts(renderer, tmp_path, vertical, within_reference):
    from wgpu_illum.images.read import cross_to_faces, faces_to_cross
    rng = np.random.default_rng(1)
    faces = rng.uniform(0, 1, (6, 8, 8, 4)).astype(np.float32)
    faces[..., 3] = 1
    cross = faces_to_cross(faces, vertical)
    np.testing.assert_array_equal(cross_to_faces(cross), faces)
    write_image(tmp_path / "cross.exr", cross)
    s = Scene(camera=Camera(eye=(0, 0, 4)), materials={"default": Material(k_a=(0, 0, 0), k_d=(0, 0, 0),
                                                                           env=EnvMap(cross=str(tmp_path / "cross.exr")))},
              objects=[Object(primitive=Primitive("sphere", {"segments": 48, "rings": 24}))], output=Output(width=64, height=64))
    res = renderer.render_frame(s, visibility=True)
    np.testing.assert_array_equal(res.plan.objects[0].env.faces, faces)
    within_reference(res)
    write_image(tmp_path / "bad.exr", np.ones((8, 10, 4), np.float32))
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.plan.frame import make_plan
    s.materials["default"].env = EnvMap(cross=str(tmp_path / "bad.exr"))
    with pytest.raises(InputError, match="a cube cross must be 4:3"):
        make_plan(s, AssetCache())


def test_environment_background(renderer):
    s = load_scene(ROOT / "assets" / "scenes" / "envmap.toml").with_overrides(width=120, height=68)
    assert s.background_env is not None
    res = renderer.render_frame(s, visibility=True)
    ref, bound, covered = reshade(res.plan, res.visibility)
    bg = ~covered
    assert bg.sum() > 1000
    assert (np.abs(res.color[..., :3] - ref)[bg] <= bound[bg]).all()
    assert res.color[bg][:, :3].std(0).max() > 0.05          # the sky and its horizon, not a flat colour
    # orthographic: every background pixel looks along -z of the eye
    s.camera.type, s.camera.height = "orthographic", 4.0
    res = renderer.render_frame(s, visibility=True)
    ref, bound, covered = reshade(res.plan, res.visibility)
    assert (np.abs(res.color[..., :3] - ref)[~covered] <= bound[~covered]).all()


def _three_envs(tmp_path, size):
    write_image(tmp_path / "e.exr", np.full((16, 32, 4), 0.5, np.float32))
    mats = "".join(f'[materials.m{k}]\n[materials.m{k}.env]\nequirect = "e.exr"\nsize = {size}\n' for k in range(3))
    objs = "".join(f'[[objects]]\nmaterial = "m{k}"\nshading = "phong"\nprimitive = {{ kind = "sphere" }}\n'
                   f'transform = {{ translate = [{2 * k - 2}, 0, 0] }}\n' for k in range(3))
    (tmp_path / "s.toml").write_text('[output]\nwidth = 16\nheight = 16\n[camera]\neye = [0, 0, 6]\n'
                                     f'target = [0, 0, 0]\n[background_env]\nequirect = "e.exr"\nsize = {size}\n'
                                     f'{mats}{objs}')
    return load_scene(tmp_path / "s.toml")


@pytest.mark.gpu
def test_materials_with_one_environment_share_its_conversion(tmp_path, monkeypatch, ctx):
    """Three materials and the background naming one equirect image and size: one decode, one
    conversion, one GPU cube (issue 13 row 8)."""
    from wgpu_illum.gpu.renderer import Renderer
    from wgpu_illum.images import read
    calls = []
    real = read.load_cube
    monkeypatch.setattr(read, "load_cube", lambda *a, **k: calls.append(a[2]) or real(*a, **k))
    r = Renderer(ctx)
    r.render_frame(_three_envs(tmp_path, 16))
    assert calls == ["materials.m0.env"]
    cubes = [t for t in r.resources.textures.values() if isinstance(t, GpuCube)]
    assert len(cubes) == 1


def test_the_image_budget_counts_the_cube(tmp_path, monkeypatch):
    """A 32x16 equirect image with size = 4096 becomes a 1536 MiB cube: the budget counts it."""
    from wgpu_illum.images.read import IMAGE_BUDGET_ENV
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.plan.frame import make_plan
    monkeypatch.setenv(IMAGE_BUDGET_ENV, "1024")
    with pytest.raises(InputError, match=r"materials.m0.env.equirect: image e.exr is 32x16: decoding needs 1537 MiB, "
                                         r"over the budget of 1024 MiB \(WGPU_ILLUM_IMAGE_BUDGET_MIB"):
        make_plan(_three_envs(tmp_path, 4096), AssetCache())
