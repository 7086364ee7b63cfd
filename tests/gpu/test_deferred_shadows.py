"""The deferred shadows (gpu/passes.py encode_deferred_shading; gpu/pipelines.py DEFERRED_SHADOWS):
the Phong objects' shadow rays cast in compute passes over the pixels instead of the fragment
stage give the image of the fragment stage's rays bit for bit (colour, depth, visibility), also
where two objects' fragments tie in depth (the stencil keeps the first drawn, as the "less" test
does), for every light kind and a sphere light; frames where the exactness argument does not hold
(MSAA, a Gouraud or flat object) keep the fragment stage's rays."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from wgpu_illum.gpu import pipelines as P
from wgpu_illum.scene import model as wi

from test_shadows import scene as sphere_scene


def _both(renderer, scene, monkeypatch, **kw):
    """The frame with the rays in the fragment stage, then deferred."""
    out = []
    for deferred in (False, True):
        monkeypatch.setattr(P, "DEFERRED_SHADOWS", deferred)
        out.append(renderer.render_frame(scene, depth=True, **kw))
    return out


def _same(a, b) -> None:
    assert np.array_equal(a.color.view(np.uint32), b.color.view(np.uint32)), \
        f"{int((a.color != b.color).any(-1).sum())} pixels differ"
    assert np.array_equal(a.depth.view(np.uint32), b.depth.view(np.uint32))
    if a.visibility is not None:
        assert np.array_equal(a.visibility, b.visibility)


def _deferred_used(asked) -> bool:
    keys = asked.take()
    return any(k[0] == "cs_shadow_cast" for k in keys) and any(k[0] == "render_phong" and "SHADOW_V_LOOKUP" in k[1]
                                                               for k in keys)


@pytest.mark.parametrize("visibility", [False, True])
def test_deferred_shadows_are_the_fragment_stage_image(renderer, monkeypatch, pipelines_asked, visibility):
    # point, spot and directional lights over a sphere and a plane; a sphere light of 16 rays
    s = sphere_scene(size=(61, 43))
    soft = dataclasses.replace(s, lights=[wi.PointLight(position=(0.8, 3.0, 0.5), radius=0.3, shadow_samples=16,
                                                        shadows=True), *s.lights[1:]])
    for scene in (s, soft):
        a, b = _both(renderer, scene, monkeypatch, visibility=visibility)
        assert _deferred_used(pipelines_asked)
        _same(a, b)
        # the shadows are there: the image is not the unshadowed one
        off = renderer.render(dataclasses.replace(scene, lights=[dataclasses.replace(x, shadows=False)
                                                                 for x in scene.lights]))
        assert (np.abs(off - b.color).max(-1) > 1e-3).sum() > 50


def test_a_depth_tie_keeps_the_first_drawn_fragment(renderer, monkeypatch, pipelines_asked):
    # two coincident squares of different colours: every fragment of the second ties with the
    # first's depth; "less" keeps the first drawn, and so must the deferred pass B's stencil
    # (depth "equal" alone would shade both, the last drawn winning)
    def square(mat):
        return wi.Object(primitive=wi.Primitive("plane", {"size": (2, 2)}), material=mat, shading="phong")
    scene = wi.Scene(camera=wi.Camera(eye=(0.3, 2.0, 1.5), target=(0, 0, 0), fov_y=50),
                     output=wi.Output(width=40, height=32),
                     materials={"red": wi.Material(k_d=(0.9, 0.1, 0.1)), "blue": wi.Material(k_d=(0.1, 0.1, 0.9)),
                                "default": wi.Material()},
                     lights=[wi.PointLight(position=(0.5, 2.0, 0.5), shadows=True)],
                     objects=[square("red"), square("blue"),
                              wi.Object(primitive=wi.Primitive("sphere", {"radius": 0.3}), shading="phong",
                                        transform=wi.Transform(translate=(0.0, 0.8, 0.0)))])
    a, b = _both(renderer, scene, monkeypatch)
    assert _deferred_used(pipelines_asked)
    _same(a, b)
    # the squares' lit pixels are all of one colour (the tie is decided one way everywhere)
    square = renderer.render_frame(scene, visibility=True).visibility[..., 0] <= 2
    rgb = b.color[..., :3][square & (b.color[..., 0] + b.color[..., 2] > 0.05)]
    assert len(rgb) > 100 and ((rgb[:, 0] > rgb[:, 2]).all() or (rgb[:, 2] > rgb[:, 0]).all())


@pytest.mark.parametrize("change", ["msaa", "gouraud"])
def test_frames_outside_the_argument_keep_the_fragment_rays(renderer, monkeypatch, pipelines_asked, change):
    s = sphere_scene()
    if change == "msaa":
        s = dataclasses.replace(s, output=dataclasses.replace(s.output, samples=4))
    else:
        s = dataclasses.replace(s, objects=[s.objects[0], dataclasses.replace(s.objects[1], shading="gouraud")])
    monkeypatch.setattr(P, "DEFERRED_SHADOWS", True)
    renderer.render(s)
    keys = pipelines_asked.take()
    assert not any(k[0].startswith("cs_shadow") for k in keys)
    assert any(k[0] == "render_phong" and "EARLY_DEPTH_TEST" in k[1] for k in keys)


def test_new_sizes_and_light_counts_remake_the_deferred_textures(renderer, monkeypatch):
    # the textures of a target are remade for another light count (one V_l layer a light) or
    # size; their bind groups with them (a cached group must never hold a destroyed texture)
    s = sphere_scene(size=(40, 30))
    frames = [s, dataclasses.replace(s, lights=s.lights[:2]), dataclasses.replace(s, lights=s.lights[:2]),
              sphere_scene(size=(33, 21)), s]
    for scene in frames:
        a, b = _both(renderer, scene, monkeypatch)
        _same(a, b)
