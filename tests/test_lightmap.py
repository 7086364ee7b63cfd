"""Light maps: xatlas light-map uvs, dilation, both modes in every shading mode against the twin."""

from pathlib import Path

import numpy as np
import pytest

from wgpu_illum.mesh import dilate, lightmap_coverage, make_primitive, with_lightmap_uvs
from wgpu_illum.reference.image import reshade
from wgpu_illum.scene import (Camera, LightMap, Material, Object, Output, PointLight, Primitive, Scene, Texture,
                              Transform, load_scene)

ROOT = Path(__file__).resolve().parents[1]
LM = str(ROOT / "assets" / "textures" / "lightmap.exr")


def test_generated_lightmap_uvs():
    m = make_primitive("box")
    u = with_lightmap_uvs(m)
    assert u.uvs2 is not None and u.uvs2.min() >= 0 and u.uvs2.max() <= 1
    assert u.faces.shape == m.faces.shape
    # the same surface: positions are re-indexed, not moved
    np.testing.assert_array_equal(np.sort(u.positions[u.faces].reshape(-1, 9), 0), np.sort(m.positions[m.faces].reshape(-1, 9), 0))
    assert with_lightmap_uvs(u) is u                     # kept when present


def test_dilation_fills_the_margin():
    m = with_lightmap_uvs(make_primitive("box"))
    cov = lightmap_coverage(m.uvs2, m.faces, 64, 64)
    img = np.zeros((64, 64, 4), np.float32)
    img[cov] = 1.0
    out = dilate(img, cov, 2)
    grown = ~cov & (out[..., 0] > 0)
    assert grown.sum() > 0 and np.allclose(out[grown, 0], 1.0)     # the charts' value, not black
    assert (out[cov] == img[cov]).all()                            # charts untouched


@pytest.mark.parametrize("mode", ["multiply", "add"])
@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_lightmap_matches_reference(renderer, mode, shading):
    tex = Texture(path=str(ROOT / "assets" / "textures" / "checker.png")) if shading == "gouraud" else None
    s = Scene(camera=Camera(eye=(0, 1.0, 3.5)), lights=[PointLight(position=(2, 3, 3))], ambient=(0.1,) * 3,
              materials={"default": Material(k_d=(0.7, 0.6, 0.5), k_s=(0.3,) * 3, n_s=20, texture=tex,
                                             lightmap=LightMap(path=LM, mode=mode, intensity=0.8))},
              objects=[Object(primitive=Primitive("box"), shading=shading, transform=Transform(rotate=(20, 30, 0)))],
              output=Output(width=96, height=72))
    res = renderer.render_frame(s, visibility=True)
    ref, bound, covered = reshade(res.plan, res.visibility)
    assert (np.abs(res.color[..., :3] - ref)[covered] <= bound[covered]).all()


def test_lightmap_scene(renderer):
    s = load_scene(ROOT / "assets" / "scenes" / "lightmap.toml").with_overrides(width=160, height=90)
    res = renderer.render_frame(s, visibility=True)
    ref, bound, covered = reshade(res.plan, res.visibility)
    assert (np.abs(res.color[..., :3] - ref)[covered] <= bound[covered]).all()
    floor = res.visibility[..., 0] == 1
    assert res.color[floor][:, :3].std(0).max() > 0.05              # the baked pools show
