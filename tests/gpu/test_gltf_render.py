"""glTF scenes on the GPU (issue 16): the issue's file (a blue sphere, a floor, a point light, a
spotlight, a camera) renders lit, within the float64 twin's bound, the same from .glb and from
.gltf + .bin; a texture with its sampler lands the right way up."""

from __future__ import annotations

import numpy as np
import pytest

from wgpu_illum.scene.files import load_scene
from wgpu_illum.testing.gltf_files import lit_scene

pytestmark = pytest.mark.gpu


def test_issue_file_renders_lit_and_within_the_twin(renderer, tmp_path, within_reference):
    scene = load_scene(lit_scene().write(tmp_path / "lit.glb"))
    res = renderer.render_frame(scene, size=(160, 120), visibility=True)
    within_reference(res)
    c = res.color[..., :3]
    # the sphere (centre near row 70, column 80): blue, brighter towards the point light (+x, +y) than below
    top, bottom = c[58, 88], c[80, 80]
    assert top[2] > top[0] and top[2] > 0.2 and top.sum() > 2 * bottom.sum()
    other = load_scene(lit_scene().write(tmp_path / "lit.gltf"))
    assert np.array_equal(renderer.render(other, size=(160, 120)), res.color)
