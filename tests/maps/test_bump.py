"""Bump (Blinn 1978) and tangent-space normal maps against the float64 twin, and their semantics."""

from pathlib import Path

import numpy as np
import pytest

from wgpu_illum.core.errors import InputError
from wgpu_illum.images.write import write_image
from wgpu_illum.reference.image import reshade
from wgpu_illum.scene.model import (BumpMap, Camera, Material, Object, Output, PointLight, Primitive, Scene)
from wgpu_illum.scene.files import load_scene

ROOT = Path(__file__).resolve().parents[2]


def _within(res):
    ref, bound, covered = reshade(res.plan, res.visibility)
    ratio = np.abs(res.color[..., :3] - ref) / np.maximum(bound, 1e-300)
    assert (ratio[covered] <= 1).all(), float(ratio[covered].max())
    return ratio[covered].max()


def test_bump_scene_matches_reference(renderer):
    s = load_scene(ROOT / "assets" / "scenes" / "bump.toml").with_overrides(width=160, height=90)
    assert _within(renderer.render_frame(s, visibility=True)) > 1e-4


def _sphere_scene(bump):
    return Scene(camera=Camera(eye=(0, 0.5, 3.5)), lights=[PointLight(position=(2, 3, 3))], ambient=(0.05,) * 3,
                 materials={"default": Material(k_d=(0.7, 0.5, 0.4), k_s=(0.5, 0.5, 0.5), n_s=40, bump=bump)},
                 objects=[Object(primitive=Primitive("sphere", {"segments": 48, "rings": 24}))],
                 output=Output(width=96, height=72))


def test_bump_changes_shading_not_silhouette(renderer):
    flat = renderer.render_frame(_sphere_scene(None), visibility=True)
    bumped = renderer.render_frame(_sphere_scene(BumpMap(path=str(ROOT / "assets" / "textures" / "studs.exr"), scale=0.004)),
                                   visibility=True)
    _within(bumped)
    assert (flat.visibility[..., :2] == bumped.visibility[..., :2]).all()        # same coverage
    assert np.abs(flat.color - bumped.color).max() > 0.05                           # different shading


def test_flat_normal_map_is_the_identity(renderer, tmp_path):
    # the tangent-space normal (0, 0, 1), stored as rgb (0.5, 0.5, 1): N' = N
    img = np.ones((4, 4, 4), np.float32)
    img[..., :2] = 0.5
    write_image(tmp_path / "n.exr", img)
    plain = renderer.render_frame(_sphere_scene(None), visibility=True)
    mapped = renderer.render_frame(_sphere_scene(BumpMap(path=str(tmp_path / "n.exr"), kind="normal")), visibility=True)
    _within(mapped)
    cov = plain.visibility[..., 0] > 0
    np.testing.assert_allclose(mapped.color[cov], plain.color[cov], atol=1e-5)


def test_bump_needs_phong_and_uvs(tmp_path):
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.plan.frame import make_plan
    b = BumpMap(path=str(ROOT / "assets" / "textures" / "studs.exr"))
    s = _sphere_scene(b)
    s.objects[0].shading = "flat"
    with pytest.raises(InputError, match="a bump or normal map needs shading = 'phong'"):
        make_plan(s, AssetCache())
    (tmp_path / "t.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    s = _sphere_scene(b)
    s.objects[0] = Object(mesh=str(tmp_path / "t.obj"))
    with pytest.raises(InputError, match="needs mesh uvs"):
        make_plan(s, AssetCache())
