"""wgpu-illum export and glTF on the command line (issue 16): the inverse material conversion,
textures and lights in the written file, one-line errors.  CPU only (export loads meshes, no GPU)."""

from __future__ import annotations

import math

import pytest

from wgpu_illum.cli import main
from wgpu_illum.core.glb import glb_container
from wgpu_illum.plan.gltf_export import phong_to_pbr
from wgpu_illum.scene.files import load_scene
from wgpu_illum.scene.gltf_convert import pbr_to_phong


@pytest.mark.parametrize("k_d,k_s,n_s", [((0.5, 0.2, 0.1), (0.7, 0.7, 0.7), 60.0), ((0.1, 0.1, 0.1), (0, 0, 0), 0.0),
                                         ((1, 1, 1), (0.04, 0.5, 2.0), 10000.0)])
def test_inverse_material_conversion_gives_the_values_back(k_d, k_s, n_s):
    g = phong_to_pbr(k_d, k_s, n_s)
    pbr, spec = g["pbrMetallicRoughness"], g["extensions"]["KHR_materials_specular"]
    back = pbr_to_phong(pbr["baseColorFactor"], pbr["metallicFactor"], pbr["roughnessFactor"],
                        spec["specularFactor"], spec["specularColorFactor"])
    assert back["k_d"] == pytest.approx(k_d) and back["k_s"] == pytest.approx(k_s, abs=1e-12)
    assert back["n_s"] == pytest.approx(n_s, rel=1e-9, abs=1e-9)


def test_export_writes_lights_camera_textures_and_extras(tmp_path, capsys):
    import numpy as np

    from wgpu_illum.images.write import write_image
    (tmp_path / "tex").mkdir()
    write_image(tmp_path / "tex" / "a.png", np.full((4, 4, 3), 0.5, np.float32))
    scene = tmp_path / "s.toml"
    scene.write_text(
        'ambient = 0.1\n[camera]\neye = [0, 1, 4]\n'
        '[[lights]]\ntype = "spot"\nposition = [0, 3, 0]\ndirection = [0, -1, 0]\ncutoff = 30\nexponent = 8\n'
        '[materials.m]\nk_a = 0.3\nk_d = [0.5, 0.4, 0.3]\nk_s = 0.5\nn_s = 40\n'
        'texture = {path = "tex/a.png", filter = "nearest", wrap = ["clamp", "mirror"]}\n'
        '[[objects]]\nprimitive = "sphere"\nmaterial = "m"\nshading = "gouraud"\n')
    out = tmp_path / "out" / "x.glb"
    out.parent.mkdir()
    assert main(["export", str(scene), "-o", str(out)]) == 0
    _, js, blob = glb_container(out.read_bytes())
    assert len(blob) >= js["buffers"][0]["byteLength"]
    light = js["extensions"]["KHR_lights_punctual"]["lights"][0]
    assert light["type"] == "spot" and light["intensity"] == pytest.approx(math.pi)
    assert light["spot"]["outerConeAngle"] == pytest.approx(math.radians(30))
    assert light["extras"]["wgpu_illum"]["exponent"] == 8
    mat = js["materials"][0]
    assert mat["extras"]["wgpu_illum"]["k_a"] == [0.3, 0.3, 0.3]
    assert js["images"] == [{"uri": "../tex/a.png"}]
    assert js["samplers"][0] == {"magFilter": 9728, "minFilter": 9728, "wrapS": 33071, "wrapT": 33648}
    back = load_scene(out)                                    # read back: the original values from extras
    assert back.lights[0].exponent == 8 and back.lights[0].cutoff == pytest.approx(30)
    m = next(iter(v for k, v in back.materials.items() if k != "default"))
    assert (m.k_a, m.k_d, m.n_s) == ((0.3,) * 3, (0.5, 0.4, 0.3), 40.0)
    assert back.objects[0].shading == "gouraud" and back.ambient == (0.1, 0.1, 0.1)


def test_export_refuses_other_suffixes_in_one_line(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text('[[objects]]\nprimitive = "box"\n')
    assert main(["export", str(scene), "-o", str(tmp_path / "x.gltf")]) == 2
    err = capsys.readouterr().err
    assert err == f"wgpu-illum: error: <command line>: -o: must name a .glb file (got '{tmp_path / 'x.gltf'}')\n"


def test_render_prints_one_warning_line_per_unused_property(tmp_path, capsys):
    from wgpu_illum.testing.gltf_files import lit_scene
    b = lit_scene()
    b.js["skins"] = [{"joints": [0]}]
    path = b.write(tmp_path / "a.glb")
    s = load_scene(path)
    assert [w for w in s.warnings if "skins" in w] == [f"glTF {path}: skins: not used"]


def test_export_embeds_again_an_image_embedded_in_a_gltf(tmp_path):
    import base64
    import numpy as np

    from wgpu_illum.images.write import png_bytes
    from wgpu_illum.testing.gltf_files import lit_scene
    png = png_bytes(np.full((2, 2, 3), 0.25, np.float32))
    b = lit_scene()
    b.js["images"] = [{"uri": "data:image/png;base64," + base64.b64encode(png).decode()}]
    b.js["textures"] = [{"source": 0}]
    b.js["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
    src = b.write(tmp_path / "in.glb")
    assert main(["export", str(src), "-o", str(tmp_path / "out.glb")]) == 0
    _, js, blob = glb_container((tmp_path / "out.glb").read_bytes())
    view = js["bufferViews"][js["images"][0]["bufferView"]]
    assert blob[view["byteOffset"]:view["byteOffset"] + view["byteLength"]] == png
    assert js["images"][0]["mimeType"] == "image/png"


def test_export_writes_a_lights_range_and_reads_it_back(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text('[[lights]]\ntype = "point"\nposition = [0, 3, 0]\nattenuation = [0, 0, 1]\nrange = 4.5\n'
                     '[[lights]]\ntype = "point"\nposition = [1, 3, 0]\n'
                     '[[objects]]\nprimitive = "sphere"\n')
    out = tmp_path / "x.glb"
    assert main(["export", str(scene), "-o", str(out)]) == 0
    _, js, _ = glb_container(out.read_bytes())
    a, b = js["extensions"]["KHR_lights_punctual"]["lights"]
    assert a["range"] == 4.5 and "range" not in b
    del a["extras"]                                  # as another tool would write it: range alone
    from wgpu_illum.core.glb import write_glb
    blob = glb_container(out.read_bytes())[2]
    out.write_bytes(write_glb(js, blob))
    assert [l.range for l in load_scene(out).lights] == [4.5, None]


def test_export_writes_the_emission_map_as_emissive_texture_and_reads_it_back(tmp_path):
    import numpy as np

    from wgpu_illum.images.write import write_image
    write_image(tmp_path / "e.png", np.full((4, 4, 3), 0.5, np.float32))
    scene = tmp_path / "s.toml"
    scene.write_text('[materials.m]\nemission = [2, 1, 0]\nemission_map = {path = "e.png", wrap = ["clamp", "mirror"]}\n'
                     '[[objects]]\nprimitive = "sphere"\nmaterial = "m"\n')
    out = tmp_path / "x.glb"
    assert main(["export", str(scene), "-o", str(out)]) == 0
    _, js, _ = glb_container(out.read_bytes())
    md = js["materials"][0]
    tex = js["textures"][md["emissiveTexture"]["index"]]
    assert js["images"][tex["source"]] == {"uri": "e.png"}
    assert js["samplers"][tex["sampler"]] == {"magFilter": 9729, "minFilter": 9729, "wrapS": 33071, "wrapT": 33648}
    back = load_scene(out)
    m = next(v for k, v in back.materials.items() if k != "default")
    assert m.emission == (2.0, 1.0, 0.0) and m.emission_map.path == "e.png"
    assert m.emission_map.wrap == ["clamp", "mirror"] and m.emission_map.colorspace == "srgb"
    assert not [w for w in back.warnings if "emissive" in w]


def _exported(tmp_path, toml: str):
    """(the .glb path, its JSON, its binary chunk) of ``wgpu-illum export`` on a TOML scene."""
    scene = tmp_path / "s.toml"
    scene.write_text(toml)
    out = tmp_path / "x.glb"
    assert main(["export", str(scene), "-o", str(out)]) == 0
    _, js, blob = glb_container(out.read_bytes())
    return out, js, blob


def test_export_keeps_a_lights_colour_in_gltfs_range(tmp_path):
    """KHR_lights_punctual's color is in [0, 1] (the glTF Validator's rule): a brighter colour is
    written as its hue in [0, 1] with the excess in the intensity, the same light to a viewer."""
    out, js, blob = _exported(tmp_path, '[[lights]]\ntype = "point"\nposition = [0, 3, 0]\ncolor = [2.0, 1.0, 0.5]\n'
                              'intensity = 1.5\n[[objects]]\nprimitive = "sphere"\n')
    (ld,) = js["extensions"]["KHR_lights_punctual"]["lights"]
    assert ld["color"] == pytest.approx([1.0, 0.5, 0.25]) and ld["intensity"] == pytest.approx(1.5 * math.pi * 2)
    del ld["extras"]                                 # as another tool would read it
    from wgpu_illum.core.glb import write_glb
    out.write_bytes(write_glb(js, blob))
    s = load_scene(out)
    (light,) = s.lights
    assert tuple(c * light.intensity for c in light.color) == pytest.approx((3.0, 1.5, 0.75))
    assert not any("color" in w for w in s.warnings)
