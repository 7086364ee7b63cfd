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


def test_an_environment_background_and_maps(renderer, monkeypatch, pipelines_asked):
    # envmap.toml (an environment background, reflective and refractive environment maps) with
    # its light casting shadows: pass B draws the background into the depth-stencil pass first
    from pathlib import Path

    from wgpu_illum.scene.files import load_scene
    s = load_scene(Path(__file__).parents[2] / "assets" / "scenes" / "envmap.toml")
    s = dataclasses.replace(s, lights=[dataclasses.replace(x, shadows=True) for x in s.lights],
                            output=dataclasses.replace(s.output, width=96, height=72, samples=1))
    a, b = _both(renderer, s, monkeypatch)
    assert _deferred_used(pipelines_asked)
    _same(a, b)


def test_the_light_texels_follow_the_light_layout():
    # cs_shadow_pixels.wgsl texel_light reads a Light as six rgba32uint texels: a vec3 and a
    # scalar each, in core/layout.py's order
    from wgpu_illum.core import layout
    dt = layout.dtype("Light")
    assert dt.itemsize == 96
    order = ["position", "kind", "direction", "cos_cutoff", "diffuse", "spot_exponent", "specular", "radius",
             "ambient", "shadow_samples", "attenuation", "range"]
    assert sorted(dt.names, key=lambda n: dt.fields[n][1]) == order
    assert [dt.fields[n][1] for n in order] == [0, 12, 16, 28, 32, 44, 48, 60, 64, 76, 80, 92]


@pytest.mark.gpu
def test_pass_b_sees_the_varyings_pass_a_stored(monkeypatch):
    # the exactness argument's premise, checked directly: with every Phong pixel listed for every
    # light, cs_shadow_cast stores pass A's P (x, y, z for lights 0, 1, 2) instead of V, and pass B
    # writes its own interpolated eye-space position less those: 0 at every covered pixel, to the bit
    from wgpu_illum.gpu import shaders
    from wgpu_illum.gpu.context import Context
    from wgpu_illum.gpu.renderer import Renderer

    original = shaders.read_source
    swaps = {"cs_shadow_pixels.wgsl": [("return inside && dot(n, incident.direction) > -1e-3;", "return true;"),
                                       ("vec4f(v, 0.0, 0.0, 0.0)", "vec4f(pp[SHADOW_SLOT % 3u] + 0.0 * v, 0.0, 0.0, 0.0)")],
             "render_mesh.wgsl": [("return vec4f(phong_color(geometry, material, mesh_uv, uv2), 1.0);",
                                   "#if SHADOW_V_LOOKUP\n"
                                   "let px = vec2u(in.clip.xy);\n    return vec4f(in.position - vec3f("
                                   "textureLoad(shadow_v_in, px, 0u, 0).x, textureLoad(shadow_v_in, px, 1u, 0).x, "
                                   "textureLoad(shadow_v_in, px, 2u, 0).x), 1.0 + 0.0 * phong_color(geometry, material, "
                                   "mesh_uv, uv2).x);\n#else\n    return vec4f(phong_color(geometry, material, mesh_uv, uv2), 1.0);\n#endif")]}

    def read_source(name):
        text = original(name)
        for old, new in swaps.get(name, ()):
            assert old in text, (name, old)
            text = text.replace(old, new)
        return text
    monkeypatch.setattr(shaders, "read_source", read_source)
    monkeypatch.setattr(P, "DEFERRED_SHADOWS", True)
    s = sphere_scene(size=(57, 41))
    assert len(s.lights) == 3
    res = Renderer(Context()).render_frame(s, depth=True)       # its own context: patched shaders only there
    covered = res.depth < 1.0
    assert covered.sum() > 1000
    # (unpatched, or with pass A's values missing, these would be colours or positions, not 0)
    assert np.array_equal(res.color[..., :3][covered], np.zeros((int(covered.sum()), 3), np.float32))
