"""Texture maps in whole frames: every shading mode and mapping against the float64 image reference
(reference/image.py re-shades the GPU's visibility buffer with the texture twin), closed forms, and
the scene file."""

from pathlib import Path

import numpy as np
import pytest

from wgpu_illum.reference.image import reshade
from wgpu_illum.reference.raster import compare_coverage, rasterize
from wgpu_illum.scene.model import (Camera, Material, Object, Output, Primitive, Scene, Texture, Transform)
from wgpu_illum.scene.files import load_scene

ROOT = Path(__file__).resolve().parents[2]


def _check(res):
    ref, bound, covered = reshade(res.plan, res.visibility)
    err = np.abs(res.color[..., :3] - ref)
    ratio = err / np.maximum(bound, 1e-300)
    assert (ratio[covered] <= 1).all(), float(ratio[covered].max())
    cmp = compare_coverage(rasterize(res.plan), res.visibility)
    assert cmp["full_mismatch"] == 0 and cmp["empty_mismatch"] == 0
    return ref, bound, covered


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_texture_scene_matches_reference(renderer, shading):
    s = load_scene(ROOT / "assets" / "scenes" / "textures.toml").with_overrides(width=160, height=90, shading=shading)
    res = renderer.render_frame(s, visibility=True)
    assert np.isfinite(res.color).all()
    _, bound, covered = _check(res)
    # the texture shows: textured objects are not uniform
    for o in res.plan.objects:
        sel = res.visibility[..., 0] == o.index + 1
        assert res.color[sel][:, :3].std(0).max() > 0.02


@pytest.mark.parametrize("filt", ["nearest", "linear", "trilinear"])
@pytest.mark.parametrize("wrap", [["repeat", "repeat"], ["clamp", "mirror"]])
def test_filters_and_wraps(renderer, filt, wrap):
    t = Texture(path=str(ROOT / "assets" / "textures" / "checker.png"), filter=filt, wrap=wrap, mapping="planar",
                axis=(0, 1, 0), up=(1, 0, 0), size=2.5)
    s = Scene(camera=Camera(eye=(0, 1.2, 3), target=(0, 0, -2)), ambient=(1, 1, 1),
              materials={"default": Material(k_a=(1, 1, 1), k_d=(0, 0, 0), texture=t)},
              objects=[Object(primitive=Primitive("plane", {"size": [12, 12]}), transform=Transform(translate=(0, -0.5, 0)))],
              output=Output(width=96, height=64))
    _check(renderer.render_frame(s, visibility=True))


def test_cylinder_mapped_cylinder_reproduces_its_texture(renderer, tmp_path):
    # I = t k_a I_a with k_a = I_a = 1 and no lights: each pixel is the texel the cylinder's own
    # parametrisation (angle, height) points at.  A 16 x 8 texture of distinct colours, nearest.
    from wgpu_illum.images.write import write_image
    rng = np.random.default_rng(0)
    img = np.ones((8, 16, 4), np.float32)
    img[..., :3] = rng.uniform(0.05, 0.95, (8, 16, 3))
    write_image(tmp_path / "t.exr", img)
    t = Texture(path=str(tmp_path / "t.exr"), filter="nearest", mapping="cylindrical", axis=(0, 1, 0),
                up=(0, 0, 1), size=1.6, radius=0.5, omap="surface_normal")
    s = Scene(camera=Camera(type="orthographic", eye=(0, 0, 5), height=2.2), ambient=(1, 1, 1),
              materials={"default": Material(k_a=(1, 1, 1), k_d=(0, 0, 0), texture=t)},
              objects=[Object(primitive=Primitive("cylinder", {"radius": 0.5, "height": 1.6, "segments": 96, "caps": False}))],
              output=Output(width=120, height=120))
    res = renderer.render_frame(s, visibility=True)
    ref, bound, covered = _check(res)
    # analytically: the pixel's object point on the front of the cylinder: x = screen x, z > 0
    ys, xs = np.nonzero(covered)
    x = (xs + 0.5) / 120 * 2.2 - 1.1
    y = 1.1 - (ys + 0.5) / 120 * 2.2
    z = np.sqrt(np.maximum(0.25 - x * x, 0))
    # frame: w = +y (axis), u = +z (up), v = w x u = +x
    phi = np.arctan2(x, z)
    u = phi / (2 * np.pi) + 0.5
    v = 0.5 - y / 1.6
    col = np.clip(np.floor(u * 16).astype(int), 0, 15)
    row = np.clip(np.floor(v * 8).astype(int), 0, 7)
    expect = img[row, col, :3]
    # away from texel edges (the faceted cylinder and rounding shift them slightly)
    fu, fv = (u * 16) % 1, (v * 8) % 1
    inner = (np.abs(x) < 0.45) & (fu > 0.15) & (fu < 0.85) & (fv > 0.05) & (fv < 0.95)
    got = res.color[ys, xs, :3]
    assert inner.sum() > 1500
    np.testing.assert_array_equal(got[inner], expect[inner])


def test_texture_errors_before_gpu_work(tmp_path):
    from wgpu_illum.core.errors import InputError
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.plan.frame import make_plan
    p = tmp_path / "s.toml"
    p.write_text('[materials.m.texture]\npath = "missing.png"\n[[objects]]\nmaterial = "m"\n[objects.primitive]\nkind = "sphere"\n')
    with pytest.raises(InputError) as e:
        make_plan(load_scene(p), AssetCache())
    assert "s.toml: materials.m.texture.path:" in str(e.value) and "not found" in str(e.value)


def test_untextured_scene_pays_nothing(renderer):
    # only what a scene uses is bound and compiled: no texture code in an untextured pipeline
    s = load_scene(ROOT / "assets" / "scenes" / "default.toml").with_overrides(width=32, height=18)
    renderer.render(s)
    for key in renderer.ctx._modules:
        if "HAS_TEXTURE" not in key[1]:
            assert "base_texture" not in renderer.ctx._modules[key][1].code
