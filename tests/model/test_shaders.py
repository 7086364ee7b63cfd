"""Shader assembly, specialisation to the scene's features, layouts, caching and GPU errors."""

import re

import numpy as np
import pytest

from wgpu_illum.core import layout
from wgpu_illum.core.errors import GPUError, NoAdapterError
from wgpu_illum.scene.model import (Camera, DirectionalLight, Material, Object, PointLight, Primitive, Scene, SpotLight)
from wgpu_illum.gpu.shaders import ShaderSource, assemble


def test_include_once_and_if_blocks():
    src = assemble("render_mesh.wgsl", {"SHADING_PHONG", "NEEDS_NORMALS", "HAS_LIGHTS", "SPECULAR_BLINN"})
    assert src.code.count("struct Light {") == 1            # layout.wgsl included once
    assert "fn vs_phong" in src.code and "fn vs_gouraud" not in src.code
    assert "#include" not in src.code and "#if" not in src.code


def test_specialised_to_the_scene():
    base = {"SHADING_PHONG", "NEEDS_NORMALS", "HAS_LIGHTS"}
    no_spot = assemble("render_mesh.wgsl", base | {"SPECULAR_BLINN"}).code
    spot = assemble("render_mesh.wgsl", base | {"SPECULAR_BLINN", "HAS_SPOT"}).code
    # no spotlight code without spotlights
    assert "get_spot_light(light, p)" not in no_spot.split("fn get_incident_light")[1].split("fn re_direct")[0]
    assert "get_spot_light(light, p)" in spot.split("fn get_incident_light")[1].split("fn re_direct")[0]
    # one specular model per pipeline
    blinn = no_spot.split("fn specular_term")[1].split("\n}\n")[0]
    phong = assemble("render_mesh.wgsl", base | {"SPECULAR_PHONG"}).code.split("fn specular_term")[1].split("\n}\n")[0]
    assert "specular_blinn(" in blinn and "specular_phong(" not in blinn
    assert "specular_phong(" in phong and "specular_blinn(" not in phong
    # no unused bindings: no light array without lights, no normals for flat, no indices for phong
    unlit = assemble("render_mesh.wgsl", {"SHADING_PHONG", "NEEDS_NORMALS", "SPECULAR_BLINN"}).code
    assert "var<storage, read> lights" not in unlit
    flat = assemble("render_mesh.wgsl", {"SHADING_FLAT", "NEEDS_INDICES"}).code
    assert "var<storage, read> normals" not in flat and "fn shade(" not in flat
    assert "var<storage, read> indices" not in no_spot


def test_line_map_points_at_source_files():
    src = assemble("cs_shade_points.wgsl", {"HAS_LIGHTS"})
    i = next(k for k, line in enumerate(src.code.splitlines()) if line.startswith("fn radial_attenuation"))
    loc = src.locate(i + 1)
    assert loc.startswith("wgsl/lighting.wgsl:")
    n = int(loc.split(":")[1])
    from wgpu_illum.gpu.shaders import read_source
    assert read_source("lighting.wgsl").splitlines()[n - 1].startswith("fn radial_attenuation")


def test_shader_error_names_wgsl_file_and_line(ctx):
    code = "fn f() -> f32 {\n    return 1.0;\n}\nfn g() -> f32 {\n    return undefined_thing;\n}\n"
    src = ShaderSource(code, [("lighting.wgsl", 100 + i) for i in range(7)], frozenset())
    with pytest.raises(GPUError) as e:
        ctx.checked("compiling a broken shader", lambda: ctx.device.create_shader_module(code=code), src)
    msg = str(e.value)
    assert "compiling a broken shader" in msg
    assert "wgsl/lighting.wgsl:104" in msg, msg


def test_layout_offsets_follow_wgsl_rules():
    dt = layout.dtype("Light")
    assert dt.itemsize == 96 and dt.fields["kind"][1] == 12 and dt.fields["direction"][1] == 16
    obj = layout.dtype("Object")
    assert obj.fields["material"][1] == 128 and obj.itemsize % 16 == 0
    # the struct text is made from the same table
    text = layout.wgsl_structs()
    for name, fields in layout.STRUCTS.items():
        body = re.search(r"struct %s \{(.*?)\}" % name, text, re.S).group(1)
        assert [l.strip().rstrip(",") for l in body.strip().splitlines()] == [f"{a}: {b}" for a, b in fields]


def test_layout_round_trips_through_the_gpu(ctx):
    # a record written by NumPy, read by WGSL and written back field by field through cs_shade_points
    from wgpu_illum.gpu.points import shade_points_gpu
    pts = layout.zeros("ShadePoint", 1)
    pts["position"] = (0, 0, -1)
    pts["normal"] = (0, 0, 1)
    pts["light"] = 0
    mats = layout.zeros("Material", 1)
    mats["emission"] = (0.125, 0.25, 0.5)
    lights = layout.zeros("Light", 1)
    lights["attenuation"] = (1, 0, 0)
    frame = layout.zeros("Frame")
    frame["ambient"] = (1, 2, 3)
    frame["num_lights"] = 1
    mats["k_a"] = (1, 10, 100)
    g = shade_points_gpu(pts, mats, lights, frame, ctx)
    np.testing.assert_array_equal(g["ambient"][0, :3], np.float32([0.125 + 1, 0.25 + 20, 0.5 + 300]))


def _scene(lights, shading="phong", model="blinn"):
    return Scene(camera=Camera(eye=(0, 0, 4)), lights=lights,
                 materials={"default": Material(k_s=(0.5, 0.5, 0.5), specular_model=model)},
                 objects=[Object(primitive=Primitive("sphere", {"segments": 16, "rings": 8}), shading=shading)],
                 output=__import__("wgpu_illum").Output(width=32, height=24))


def test_pipelines_and_buffers_reused_across_frames(ctx):
    from wgpu_illum.gpu.renderer import Renderer
    r = Renderer(ctx)
    scene = _scene([PointLight(position=(2, 2, 2))], shading="gouraud")
    r.render(scene)
    before = r.stats()
    for i in range(5):                       # move the light and the camera, change its colour
        scene.lights[0].position = (2 * np.cos(i), 2, 2 * np.sin(i))
        scene.lights[0].color = (1, 0.5 + 0.1 * i, 0.2)
        scene.camera.eye = (0, 0.2 * i, 4)
        img = r.render(scene)
        assert np.isfinite(img).all()
    after = r.stats()
    for k in ("shader_modules", "pipelines", "buffers", "textures", "bind_groups", "mesh_buffers"):
        assert after[k] == before[k], (k, before, after)


def test_gouraud_pass_only_when_needed(ctx):
    from wgpu_illum.gpu.renderer import Renderer
    r = Renderer(ctx)
    n0 = set(ctx._pipelines)
    r.render(_scene([DirectionalLight()], shading="phong", model="phong"))
    new = {k[0] for k in set(ctx._pipelines) - n0}
    assert "cs_shade_vertices" not in new and "cs_shade_faces" not in new
    # an untextured Gouraud object is lit in its render pass's vertex stage (VERTEX_LIGHTING) ...
    r.render(_scene([SpotLight()], shading="gouraud"))
    assert any(k[0] == "render_gouraud" and {"HAS_SPOT", "VERTEX_LIGHTING"} <= k[1] for k in ctx._pipelines)
    # ... and in the compute pass when the frame reads the vertex intensities back
    r.render_frame(_scene([SpotLight()], shading="gouraud"), vertex_colors=True)
    assert any(k[0] == "cs_shade_vertices" and "HAS_SPOT" in k[1] for k in ctx._pipelines)


@pytest.mark.gpu
def test_no_adapter_message_names_the_packages(monkeypatch):
    import wgpu
    from wgpu_illum.gpu import context as gpu
    monkeypatch.setattr(wgpu.gpu, "request_adapter_sync", lambda **kw: (_ for _ in ()).throw(RuntimeError("no adapter")))
    with pytest.raises(NoAdapterError) as e:
        gpu.Context()
    assert "mesa-vulkan-drivers" in str(e.value) and "libvulkan1" in str(e.value)
    with pytest.raises(NoAdapterError):
        gpu.Context(adapter_name="no-such-adapter-xyz")


# -- the strict preprocessor ---------------------------------------------------------------------

def _assemble_text(monkeypatch, text, features=()):
    """assemble() of a one-file source ``t.wgsl`` holding ``text``."""
    from wgpu_illum.gpu import shaders
    original = shaders.read_source
    monkeypatch.setattr(shaders, "read_source", lambda name: text if name == "t.wgsl" else original(name))
    return assemble("t.wgsl", features)


@pytest.mark.parametrize("text, line", [
    ("a\n#if HAS_LIGHT\nb\n#endif\n", 2),                           # a typo of HAS_LIGHTS
    ("a\n#if HAS_LIGHTS\nb\n#elif !HAS_SPOTS\nc\n#endif\n", 4),      # in an #elif
    ("#if HAS_TEXTURE\n#if NO_SUCH_NAME\nb\n#endif\n#endif\n", 2),   # inside a block that is not kept
])
def test_unknown_if_name_fails_with_file_and_line(monkeypatch, text, line):
    from wgpu_illum.gpu.shaders import ShaderSourceError
    with pytest.raises(ShaderSourceError) as e:
        _assemble_text(monkeypatch, text)
    msg = str(e.value)
    assert msg.startswith(f"wgsl/t.wgsl:{line}: #"), msg
    assert "unknown feature" in msg and "FEATURES" in msg


def test_unknown_feature_asked_for_fails(monkeypatch):
    from wgpu_illum.gpu.shaders import ShaderSourceError
    with pytest.raises(ShaderSourceError, match=r"wgsl/t.wgsl: unknown feature 'HAS_SPOTS' \(did you mean 'HAS_SPOT'\?\)"):
        _assemble_text(monkeypatch, "a\n", {"HAS_SPOTS"})


@pytest.mark.parametrize("text, message", [
    ("#elif HAS_SPOT\n#endif\n", "wgsl/t.wgsl:1: #elif without #if"),
    ("#if HAS_SPOT\n#else\n#elif HAS_LIGHTS\n#endif\n", "wgsl/t.wgsl:3: #elif after #else"),
    ("#if HAS_SPOT\n#else\n#else\n#endif\n", "wgsl/t.wgsl:3: #else after #else"),
    ("a\n#endif\n", "wgsl/t.wgsl:2: #endif without #if"),
    ("#if HAS_SPOT\n#if HAS_LIGHTS\n#endif\n", "wgsl/t.wgsl:1: #if without #endif"),
    ("a\n#ifdef HAS_SPOT\n#endif\n", "wgsl/t.wgsl:2: unknown directive '#ifdef HAS_SPOT'"),
    ("#if HAS_SPOT\n#iff HAS_LIGHTS\n#endif\n", "wgsl/t.wgsl:2: unknown directive '#iff HAS_LIGHTS'"),
])
def test_malformed_directives_fail_with_file_and_line(monkeypatch, text, message):
    from wgpu_illum.gpu.shaders import ShaderSourceError
    with pytest.raises(ShaderSourceError) as e:
        _assemble_text(monkeypatch, text)
    assert str(e.value) == message


_ELIF = """top
#if HAS_SPOT
spot
#elif HAS_DIRECTIONAL
directional
#if HAS_TEXTURE
directional textured
#elif !HAS_ENV
directional plain
#else
directional env
#endif
#elif !HAS_LIGHTS
unlit
#else
point
#endif
bottom
"""


@pytest.mark.parametrize("features, kept", [
    ({"HAS_SPOT", "HAS_DIRECTIONAL"}, ["spot"]),                         # the first true branch only
    ({"HAS_DIRECTIONAL"}, ["directional", "directional plain"]),
    ({"HAS_DIRECTIONAL", "HAS_TEXTURE", "HAS_ENV"}, ["directional", "directional textured"]),
    ({"HAS_DIRECTIONAL", "HAS_ENV"}, ["directional", "directional env"]),
    ({"HAS_TEXTURE"}, ["unlit"]),                                         # a nested #elif of a branch not kept
    ({"HAS_LIGHTS"}, ["point"]),
])
def test_elif_chains_and_nesting(monkeypatch, features, kept):
    src = _assemble_text(monkeypatch, _ELIF, features)
    assert src.code.splitlines() == ["top", *kept, "bottom"]
    lines = _ELIF.splitlines()
    for k, text in enumerate(src.code.splitlines(), start=1):     # the line map points at the source
        f, n = src.line_map[k - 1]
        assert f == "t.wgsl" and lines[n - 1] == text
        assert src.locate(k) == f"wgsl/t.wgsl:{n}"
