"""Tests of the scene model: loading TOML / JSON, type checks, range checks, round trips.

CPU only and fast.  The doc's example TOML and JSON blocks are loaded too, so docs/scene-format.md
cannot drift from the loader.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wgpu_illum.core.errors import InputError
from wgpu_illum.testing.fuzz.files import to_toml as fuzz_to_toml
from wgpu_illum.scene.model import (Camera, DirectionalLight, Material, Object, Output, PointLight, Primitive, Scene, SpotLight, Transform, scene_to_dict)
from wgpu_illum.scene.read import scene_from_dict
from wgpu_illum.scene.validate import validate_scene
from wgpu_illum.scene.files import load_scene

DOC = Path(__file__).resolve().parents[2] / "docs" / "scene-format.md"


# ------------------------------------------------------------------------------------------------
# Helpers
# ------------------------------------------------------------------------------------------------

def doc_block(lang: str) -> str:
    """The first ```lang block of docs/scene-format.md."""
    m = re.search(rf"```{lang}\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)
    assert m, f"no ```{lang} block in {DOC}"
    return m.group(1)


def to_toml(d: dict) -> str:
    """Plain scene data as TOML, inline tables only (the fuzzer's writer, wgpu_illum.testing.fuzz.to_toml)."""
    return fuzz_to_toml(d, tables=False)


def write(tmp_path: Path, data, fmt: str, name: str = "scene") -> Path:
    path = tmp_path / f"{name}.{fmt}"
    text = to_toml(data) if fmt == "toml" else json.dumps(data)
    path.write_text(text, encoding="utf-8")
    return path


def without_source(scene: Scene) -> Scene:
    return dataclasses.replace(scene, source=None, base_dir=None)


_STEP = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def _steps(path: str):
    return [m.group(1) if m.group(1) is not None else int(m.group(2)) for m in _STEP.finditer(path)]


def set_path(data: dict, path: str, value) -> dict:
    """A deep copy of ``data`` with the field at dotted ``path`` set (``DELETE`` removes it)."""
    data = copy.deepcopy(data)
    *head, last = _steps(path)
    node = data
    for s in head:
        node = node[s]
    if value is DELETE:
        del node[last]
    else:
        node[last] = value
    return data


DELETE = object()

BASE = {
    "ambient": [0.05, 0.05, 0.05],
    "viewer": "local",
    "output": {"width": 64, "height": 48, "background": [0.1, 0.1, 0.1], "samples": 1},
    "camera": {"type": "perspective", "eye": [0, 1, 5], "target": [0, 0, 0], "up": [0, 1, 0],
               "fov_y": 45, "near": 0.1, "far": 100},
    "lights": [
        {"type": "point", "position": [2, 3, 2], "color": [1, 1, 1], "intensity": 1.0},
        {"type": "point", "position": [-2, 3, 2], "attenuation": [1, 0.1, 0.01]},
        {"type": "spot", "position": [0, 5, 0], "direction": [0, -1, 0], "cutoff": 30, "exponent": 2},
        {"type": "directional", "direction": [0, -1, -1], "color": 0.3},
    ],
    "materials": {
        "red": {"k_a": 0.1, "k_d": [0.8, 0.1, 0.1], "k_s": 0.5, "n_s": 64, "specular_model": "phong"},
    },
    "objects": [
        {"name": "ball", "primitive": {"kind": "sphere", "radius": 1.0}, "material": "red",
         "transform": {"translate": [0, 0, 0], "rotate": [0, 0, 0], "scale": 1}},
        {"name": "bunny", "mesh": "meshes/bunny.obj", "shading": "gouraud", "normals": "angle"},
    ],
}


# ------------------------------------------------------------------------------------------------
# Loading
# ------------------------------------------------------------------------------------------------

def test_base_loads_and_validates(tmp_path):
    for fmt in ("toml", "json"):
        scene = load_scene(write(tmp_path, BASE, fmt))
        assert scene.source == str(tmp_path / f"scene.{fmt}")
        assert scene.base_dir == tmp_path
        assert isinstance(scene.lights[2], SpotLight)
        assert isinstance(scene.lights[3], DirectionalLight)
        assert scene.lights[3].color == (0.3, 0.3, 0.3)           # grey
        assert scene.materials["red"].k_a == (0.1, 0.1, 0.1)
        assert scene.objects[0].transform.scale == (1.0, 1.0, 1.0)  # uniform
        assert scene.output.background == (0.1, 0.1, 0.1, 1.0)     # alpha defaults to 1
        assert scene.objects[0].primitive == Primitive("sphere", {"radius": 1.0})
        assert scene.objects[1].mesh == "meshes/bunny.obj"
        assert "default" in scene.materials and scene.materials["default"] == Material()


def test_doc_examples_toml_and_json_are_equal(tmp_path):
    (tmp_path / "example.toml").write_text(doc_block("toml"), encoding="utf-8")
    (tmp_path / "example.json").write_text(doc_block("json"), encoding="utf-8")
    a = load_scene(tmp_path / "example.toml")
    b = load_scene(tmp_path / "example.json")
    assert a.source != b.source
    assert without_source(a) == without_source(b)
    assert a.base_dir == b.base_dir == tmp_path
    assert len(a.lights) == 3 and len(a.objects) == 4
    assert set(a.materials) == {"red", "floor", "lamp", "default"}
    assert a.output.samples == 4 and a.output.background == (0.02, 0.02, 0.03, 1.0)


def test_toml_and_json_of_base_are_equal(tmp_path):
    a = load_scene(write(tmp_path, BASE, "toml"))
    b = load_scene(write(tmp_path, BASE, "json"))
    assert without_source(a) == without_source(b)
    assert all(isinstance(x, float) for x in a.camera.eye)        # 1 and 1.0 are the same


def test_empty_file_is_a_valid_scene(tmp_path):
    p = tmp_path / "empty.toml"
    p.write_text("", encoding="utf-8")
    s = load_scene(p)
    assert s.lights == [] and s.objects == [] and s.materials == {"default": Material()}
    assert without_source(s) == Scene()


def test_defaults_match_dataclasses():
    s = scene_from_dict({"lights": [{"type": "spot"}], "objects": [{"primitive": "torus"}]})
    assert s.lights[0] == SpotLight()
    assert s.objects[0] == Object(primitive=Primitive("torus"))
    assert s.source == "<scene>" and s.base_dir is None


def test_user_default_material_is_kept():
    s = scene_from_dict({"materials": {"default": {"k_d": 0.25}}})
    assert s.materials == {"default": Material(k_d=(0.25, 0.25, 0.25))}


def test_json_null_for_optional_fields():
    s = scene_from_dict({"lights": [{"type": "point", "diffuse": None, "specular": [1, 0, 0]}]})
    assert s.lights[0].diffuse is None and s.lights[0].specular == (1.0, 0.0, 0.0)


def test_integral_float_is_an_integer():
    s = scene_from_dict({"output": {"width": 320.0}})
    assert s.output.width == 320 and isinstance(s.output.width, int)


def test_utf8_bom_is_accepted(tmp_path):
    p = tmp_path / "bom.json"
    p.write_bytes(b"\xef\xbb\xbf" + json.dumps({"viewer": "infinite"}).encode())
    assert load_scene(p).viewer == "infinite"


def test_material_names_with_spaces(tmp_path):
    data = {"materials": {"red glass": {"n_s": -1}}}
    with pytest.raises(InputError) as e:
        load_scene(write(tmp_path, data, "toml"))
    assert e.value.field == 'materials."red glass".n_s'


# ------------------------------------------------------------------------------------------------
# File-level errors
# ------------------------------------------------------------------------------------------------

def _err(path) -> InputError:
    with pytest.raises(InputError) as e:
        load_scene(path)
    assert "\n" not in str(e.value)
    assert str(e.value).startswith(str(path) + ": ")
    assert e.value.source == str(path)
    return e.value


def test_unsupported_extension(tmp_path):
    p = tmp_path / "scene.yaml"
    p.write_text("a: 1")
    e = _err(p)
    assert str(e) == f"{p}: unsupported scene format '.yaml' (use .toml, .json, .gltf or .glb)"
    assert e.field is None
    assert "no extension" in str(_err(tmp_path / "scene"))


def test_missing_file(tmp_path):
    e = _err(tmp_path / "nope.toml")
    assert str(e) == f"{tmp_path / 'nope.toml'}: file not found"


def test_directory(tmp_path):
    d = tmp_path / "dir.toml"
    d.mkdir()
    assert "directory" in str(_err(d))


def test_invalid_utf8(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_bytes(b'viewer = "local"\nambient = "\xff"\n')
    assert "not valid UTF-8: byte 0xff at line 2, column 12" in str(_err(p))


@pytest.mark.parametrize("text, line, col", [
    ('viewer = "local"\nambient = [1, 2,\n', 3, 1),
    ('[camera]\neye = [0, 0, 5]\nfov_y = \n', 3, 9),
    ("a = 1\n= 2\n", 2, 1),
])
def test_toml_syntax_error_has_line_and_column(tmp_path, text, line, col):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    assert f"TOML syntax error at line {line}, column {col}" in str(_err(p))


def test_toml_other_syntax_error(tmp_path):
    p = tmp_path / "dup.toml"
    p.write_text("viewer = 'local'\nviewer = 'infinite'\n")
    assert "TOML syntax error" in str(_err(p))


def test_json_syntax_error_has_line_and_column(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text('{\n  "viewer": "local"\n  "ambient": 1\n}')
    assert str(_err(p)) == f"{p}: JSON syntax error at line 3, column 3: Expecting ',' delimiter"


def test_json_duplicate_key(tmp_path):
    p = tmp_path / "dup.json"
    p.write_text('{"camera": {}, "camera": {}}')
    assert "duplicate key 'camera'" in str(_err(p))


@pytest.mark.parametrize("text", ["[1, 2]", '"scene"', "3", "null"])
def test_json_top_level_must_be_an_object(tmp_path, text):
    p = tmp_path / "top.json"
    p.write_text(text)
    assert "expected a table at the top level" in str(_err(p))


def test_json_huge_integer_literal(tmp_path):
    p = tmp_path / "huge.json"
    p.write_text('{"output": {"width": ' + "9" * 5000 + "}}")
    _err(p)


# ------------------------------------------------------------------------------------------------
# Type errors and unknown fields (scene_from_dict) and range errors (validate_scene)
# ------------------------------------------------------------------------------------------------

BAD = [
    # unknown fields, did-you-mean
    ("lights[0].atenuation", [1, 0, 0], "lights[0].atenuation", "unknown field (did you mean 'attenuation'?)"),
    ("camra", {}, "camra", "unknown field (did you mean 'camera'?)"),
    ("materials.red.n_ss", 3, "materials.red.n_ss", "did you mean 'n_s'?"),
    ("objects[0].transform.translat", [0, 0, 0], "objects[0].transform.translat", "did you mean 'translate'?"),
    ("output.widht", 3, "output.widht", "did you mean 'width'?"),
    ("camera.fovy", 3, "camera.fovy", "did you mean 'fov_y'?"),
    ("objects[0].materal", "red", "objects[0].materal", "did you mean 'material'?"),
    ("lights[0].cutoff", 30, "lights[0].cutoff", "unknown field ('cutoff' is a field of spot lights)"),
    ("lights[3].position", [0, 0, 0], "lights[3].position", "unknown field"),
    ("source", "x.toml", "source", "unknown field"),
    ("base_dir", "/tmp", "base_dir", "unknown field"),
    ("lights[0].type", "pont", "lights[0].type", "(got 'pont') (did you mean 'point'?)"),
    ("lights[0].type", DELETE, "lights[0].type", "missing (must be one of 'point', 'directional', 'spot')"),
    ("lights[0].type", 1, "lights[0].type", "expected one of"),
    ("objects[0].primitive.kind", "sphre", "objects[0].primitive.kind", "did you mean 'sphere'?"),
    ("objects[0].primitive.kind", DELETE, "objects[0].primitive.kind", "missing"),
    ("objects[0].primitive", "cube", "objects[0].primitive.kind", "must be one of"),
    ("objects[0].primitive", 3, "objects[0].primitive", "expected a table with kind"),
    ("objects[0].shading", "phnog", "objects[0].shading", "(got 'phnog') (did you mean 'phong'?)"),
    ("objects[1].normals", "smooth", "objects[1].normals", "must be one of 'file', 'uniform', 'angle', 'area'"),
    ("materials.red.specular_model", "blin", "materials.red.specular_model", "did you mean 'blinn'?"),
    ("viewer", "near", "viewer", "must be one of 'local', 'infinite'"),
    ("camera.type", "fisheye", "camera.type", "must be one of 'perspective', 'orthographic'"),
    ("objects[0].material", "rd", "objects[0].material", "no material named 'rd' (defined: 'red', 'default') (did you mean 'red'?)"),
    # types
    ("camera.eye", [0, 1], "camera.eye", "expected 3 numbers [x, y, z] (got [0, 1])"),
    ("camera.eye", [0, 1, 2, 3], "camera.eye", "expected 3 numbers"),
    ("camera.eye", 5, "camera.eye", "expected 3 numbers"),
    ("camera.eye", [0, "1", 2], "camera.eye", "expected 3 numbers"),
    ("camera.fov_y", "wide", "camera.fov_y", "expected a number (got 'wide')"),
    ("camera.fov_y", [45], "camera.fov_y", "expected a number"),
    ("lights[0].intensity", True, "lights[0].intensity", "expected a number (got true)"),
    ("lights[0].position", [True, 0, 0], "lights[0].position", "expected 3 numbers"),
    ("lights[1].attenuation", 1, "lights[1].attenuation", "expected 3 numbers"),
    ("materials.red.k_d", "red", "materials.red.k_d", "expected a colour: a number (grey) or 3 numbers [r, g, b]"),
    ("materials.red.k_d", [1, 2], "materials.red.k_d", "expected a colour"),
    ("materials.red.k_d", False, "materials.red.k_d", "expected a colour"),
    ("materials.red", 3, "materials.red", "expected a table"),
    ("materials", [], "materials", "expected a table"),
    ("output.width", 640.5, "output.width", "expected an integer (got 640.5)"),
    ("output.width", "640", "output.width", "expected an integer"),
    ("output.samples", True, "output.samples", "expected an integer"),
    ("output.background", [0, 0], "output.background", "expected 3 or 4 numbers"),
    ("output.background", [0, 0, 0, 0, 0], "output.background", "expected 3 or 4 numbers"),
    ("output", [1], "output", "expected a table"),
    ("lights", {}, "lights", "expected an array of tables"),
    ("lights[0]", 3, "lights[0]", "expected a table with type"),
    ("objects", {"a": 1}, "objects", "expected an array of tables"),
    ("objects[0].transform.scale", [1, 1], "objects[0].transform.scale", "expected a number or 3 numbers"),
    ("objects[0].transform", 2, "objects[0].transform", "expected a table"),
    ("objects[1].mesh", 3, "objects[1].mesh", "expected a string (a file path)"),
    ("objects[0].name", 3, "objects[0].name", "expected a string"),
    # ranges
    ("lights[1].attenuation", [0, 0, 0], "lights[1].attenuation",
     "a0, a1, a2 must be >= 0 with a0 + a1 + a2 > 0 (got [0, 0, 0])"),
    ("lights[1].attenuation", [-1, 2, 0], "lights[1].attenuation", "must be >= 0"),
    ("lights[0].color", [-1, 0, 0], "lights[0].color", "must be >= 0 (got [-1, 0, 0])"),
    ("lights[0].color", -0.5, "lights[0].color", "must be >= 0"),
    ("lights[0].intensity", -1, "lights[0].intensity", "must be >= 0 (got -1)"),
    ("lights[0].ambient", [0, -0.1, 0], "lights[0].ambient", "must be >= 0"),
    ("lights[0].diffuse", [0, -0.1, 0], "lights[0].diffuse", "must be >= 0"),
    ("lights[0].specular", -2, "lights[0].specular", "must be >= 0"),
    ("lights[2].cutoff", 120, "lights[2].cutoff", "must be in [0, 90] degrees or exactly 180 (no cone) (got 120)"),
    ("lights[2].cutoff", -1, "lights[2].cutoff", "must be in [0, 90]"),
    ("lights[2].cutoff", 90.5, "lights[2].cutoff", "must be in [0, 90]"),
    ("lights[2].cutoff", 179.999, "lights[2].cutoff", "must be in [0, 90]"),
    ("lights[2].exponent", -1, "lights[2].exponent", "must be in [0, 1000] (got -1)"),
    ("lights[2].exponent", 2000, "lights[2].exponent", "must be in [0, 1000]"),
    ("lights[2].direction", [0, 0, 0], "lights[2].direction", "must be non-zero (got [0, 0, 0])"),
    ("lights[3].direction", [0, 0, 0], "lights[3].direction", "must be non-zero"),
    ("lights[0].position", [math.nan, 0, 0], "lights[0].position", "must be finite (got [nan, 0, 0])"),
    ("lights[0].intensity", math.inf, "lights[0].intensity", "must be finite"),
    ("materials.red.n_s", -1, "materials.red.n_s", "must be in [0, 10000] (got -1)"),
    ("materials.red.n_s", 20000, "materials.red.n_s", "must be in [0, 10000] (got 20000)"),
    ("materials.red.n_s", math.nan, "materials.red.n_s", "must be finite"),
    ("materials.red.k_a", -0.1, "materials.red.k_a", "must be >= 0"),
    ("materials.red.k_d", [0, 0, -1], "materials.red.k_d", "must be >= 0"),
    ("materials.red.k_s", [-0.1, 0, 0], "materials.red.k_s", "must be >= 0 (got [-0.1, 0, 0])"),
    ("materials.red.emission", [0, math.inf, 0], "materials.red.emission", "must be finite"),
    ("ambient", [math.nan, 0, 0], "ambient", "must be finite (got [nan, 0, 0])"),
    ("ambient", -1, "ambient", "must be >= 0"),
    ("camera.eye", [0, 0, 0], "camera.target", "must differ from camera.eye (both are [0, 0, 0])"),
    ("camera.up", [0, -2, -10], "camera.up",
     "must not be parallel to target - eye (got up [0, -2, -10], target - eye [0, -1, -5])"),
    ("camera.up", [0, 0.1, 0.5], "camera.up", "must not be parallel"),
    ("camera.up", [0, 0, 0], "camera.up", "must be non-zero"),
    ("camera", {"eye": [1e308, 0, 0], "target": [-1e308, 0, 0]}, "camera.eye", "components must be in [-1e+30, 1e+30]"),
    ("camera.fov_y", 0, "camera.fov_y", "must be in (0, 180) degrees (got 0)"),
    ("camera.fov_y", 180, "camera.fov_y", "must be in (0, 180) degrees (got 180)"),
    ("camera.fov_y", -5, "camera.fov_y", "must be in (0, 180)"),
    ("camera.near", 0, "camera.near", "must be > 0 for a perspective camera (got 0)"),
    ("camera.near", -1, "camera.near", "must be > 0"),
    ("camera.far", 0.1, "camera.far", "must be > near (got far 0.1, near 0.1)"),
    ("camera.far", -1, "camera.far", "must be > near"),
    ("camera.height", math.inf, "camera.height", "must be finite"),
    ("output.width", 0, "output.width", "must be an integer in [1, 16384] (got 0)"),
    ("output.width", 16385, "output.width", "must be an integer in [1, 16384] (got 16385)"),
    ("output.height", -3, "output.height", "must be an integer in [1, 16384]"),
    ("output.width", 10 ** 40, "output.width", "must be an integer in [1, 16384]"),
    ("output.samples", 2, "output.samples", "must be 1 or 4 (got 2)"),
    ("output.samples", 8, "output.samples", "must be 1 or 4"),
    ("output.background", [0, 0, -1, 1], "output.background", "must be >= 0 (got [0, 0, -1, 1])"),
    ("output.background", [0, 0, 0, -1], "output.background", "must be >= 0"),
    ("output.background", [0, math.inf, 0], "output.background", "must be finite"),
    ("objects[0].mesh", "ball.obj", "objects[0]", "exactly one of mesh / primitive must be given (got both)"),
    ("objects[0].primitive", DELETE, "objects[0]", "exactly one of mesh / primitive must be given (got neither)"),
    ("objects[1].mesh", "", "objects[1].mesh", "expected a non-empty file path"),
    ("objects[0].transform.scale", [1, 0, 1], "objects[0].transform.scale", "components must be non-zero"),
    ("objects[0].transform.scale", 0, "objects[0].transform.scale", "components must be non-zero"),
    ("objects[0].transform.rotate", [0, math.inf, 0], "objects[0].transform.rotate", "must be finite"),
    ("objects[0].transform.translate", [0, math.nan, 0], "objects[0].transform.translate", "must be finite"),
    ("objects[0].primitive.radius", math.nan, "objects[0].primitive.radius", "must be finite"),
    # shadows (issue 14)
    ("lights[0].shadows", "yes", "lights[0].shadows", "expected true or false (got 'yes')"),
    ("lights[0].shadows", 1, "lights[0].shadows", "expected true or false"),
    ("lights[0].radius", 0, "lights[0].radius", "must be > 0 (got 0)"),
    ("lights[2].radius", -0.5, "lights[2].radius", "must be > 0 (got -0.5)"),
    ("lights[0].radius", 1e31, "lights[0].radius", "must be <= 1e+30"),
    ("lights[0].radius", math.inf, "lights[0].radius", "must be finite"),
    ("lights[3].radius", 0.1, "lights[3].radius", "unknown field ('radius' is a field of point and spot lights)"),
    ("lights[3].shadow_samples", 4, "lights[3].shadow_samples", "unknown field ('shadow_samples' is a field of"),
    ("lights[0].shadow_samples", 0, "lights[0].shadow_samples", "must be an integer in [1, 256] (got 0)"),
    ("lights[2].shadow_samples", 257, "lights[2].shadow_samples", "must be an integer in [1, 256] (got 257)"),
    ("lights[0].shadow_samples", 2.5, "lights[0].shadow_samples", "expected an integer"),
]


@pytest.mark.parametrize("fmt", ["toml", "json"])
@pytest.mark.parametrize("where, value, field, fragment", BAD, ids=[f"{b[0]}={b[1]!r}"[:60] for b in BAD])
def test_bad_input_names_file_and_field(tmp_path, fmt, where, value, field, fragment):
    path = write(tmp_path, set_path(BASE, where, value), fmt)
    with pytest.raises(InputError) as e:
        load_scene(path)
    err = e.value
    text = str(err)
    assert "\n" not in text
    assert text.startswith(f"{path}: {field}: "), text
    assert fragment in text, text
    assert err.source == str(path) and err.field == field


def test_exact_message_from_the_brief(tmp_path):
    p = tmp_path / "default.toml"
    p.write_text('[[lights]]\ntype = "point"\natenuation = [1, 0, 0]\n')
    with pytest.raises(InputError) as e:
        load_scene(p)
    assert str(e.value) == f"{p}: lights[0].atenuation: unknown field (did you mean 'attenuation'?)"
    with pytest.raises(InputError) as e:
        scene_from_dict({"lights": [{"type": "point", "atenuation": [1, 0, 0]}]}, "default.toml")
    assert str(e.value) == "default.toml: lights[0].atenuation: unknown field (did you mean 'attenuation'?)"


GOOD = [
    ("lights", []),
    ("objects", []),
    ("lights[2].cutoff", 0),
    ("lights[2].cutoff", 90),
    ("lights[2].cutoff", 180),
    ("lights[2].exponent", 0),
    ("lights[2].exponent", 1000),
    ("lights[1].attenuation", [0, 0, 1]),
    ("lights[0].color", 0),
    ("lights[0].intensity", 0),
    ("lights[0].color", [5, 5, 5]),                    # HDR
    ("materials.red.n_s", 0),
    ("materials.red.n_s", 10000),
    ("materials.red.k_d", [2, 2, 2]),
    ("output.samples", 4),
    ("output.width", 1),
    ("output.width", 16384),
    ("output.background", [0, 0, 0, 0]),
    ("output.background", [1, 1, 1, 2]),
    ("objects[0].transform.scale", [-1, 1, 1]),          # mirror
    ("objects[0].transform.scale", -2),
    ("camera.up", [0, 0, 1]),
    ("camera.fov_y", 179.9),
    ("camera", {"type": "orthographic", "height": 4, "near": -10, "far": 10}),
    ("camera", {"type": "orthographic", "fov_y": 0}),   # fov_y ignored for orthographic
    ("camera.height", 0),                                # height ignored for perspective
    ("objects[0].primitive", "box"),
    ("viewer", "infinite"),
    ("lights[0].shadows", True),
    ("lights[3].shadows", True),
    ("lights[0].radius", 1e-30),
    ("lights[2].shadow_samples", 1),
    ("lights[2].shadow_samples", 256),
]


@pytest.mark.parametrize("fmt", ["toml", "json"])
@pytest.mark.parametrize("where, value", GOOD, ids=[f"{g[0]}={g[1]!r}"[:60] for g in GOOD])
def test_boundary_values_are_accepted(tmp_path, fmt, where, value):
    load_scene(write(tmp_path, set_path(BASE, where, value), fmt))


def test_load_without_validation(tmp_path):
    path = write(tmp_path, set_path(BASE, "output.samples", 2), "json")
    scene = load_scene(path, validate=False)
    assert scene.output.samples == 2
    with pytest.raises(InputError, match=r"output\.samples: must be 1 or 4"):
        scene.validate()
    with pytest.raises(InputError):
        scene_from_dict(set_path(BASE, "output.samples", 2), validate=True)


# ------------------------------------------------------------------------------------------------
# Scenes built in code
# ------------------------------------------------------------------------------------------------

def test_default_scene_is_valid():
    Scene().validate()
    validate_scene(Scene(lights=[PointLight(), DirectionalLight(), SpotLight()],
                         objects=[Object(primitive=Primitive("sphere"))]))


def test_module_docstring_scene_is_valid():
    scene = Scene(camera=Camera(eye=(0, 1, 4)),
                  lights=[PointLight(position=(2, 3, 2))],
                  materials={"red": Material(k_d=(0.8, 0.1, 0.1))},
                  objects=[Object(primitive=Primitive("sphere"), material="red")])
    scene.validate()


def test_numpy_vectors_are_accepted():
    Scene(camera=Camera(eye=np.array([0.0, 1.0, 4.0]), fov_y=np.float32(30.0)),
          output=Output(width=np.int64(32), height=32)).validate()


@pytest.mark.parametrize("scene, field, fragment", [
    (Scene(camera=Camera(fov_y=200)), "camera.fov_y", "must be in (0, 180) degrees (got 200)"),
    (Scene(camera=Camera(type="fish")), "camera.type", "must be one of"),
    (Scene(camera=Camera(eye=(0, 0))), "camera.eye", "expected 3 numbers"),
    (Scene(camera="cam"), "camera", "expected a Camera"),
    (Scene(lights=[SpotLight(cutoff=100)]), "lights[0].cutoff", "exactly 180"),
    (Scene(lights=[PointLight(), PointLight(attenuation=(0, 0, 0))]), "lights[1].attenuation",
     "a0, a1, a2 must be >= 0 with a0 + a1 + a2 > 0 (got [0, 0, 0])"),
    (Scene(lights=[PointLight(type="spot")]), "lights[0].type", "must be 'point'"),
    (Scene(lights=[{"type": "point"}]), "lights[0]", "expected a PointLight or DirectionalLight or SpotLight"),
    (Scene(lights=[DirectionalLight(direction=(0, 0, 0))]), "lights[0].direction", "must be non-zero"),
    (Scene(materials={"m": Material(k_d=0.5)}), "materials.m.k_d", "expected 3 numbers [r, g, b]"),
    (Scene(materials={"m": Material(n_s=1e5)}), "materials.m.n_s", "must be in [0, 10000]"),
    (Scene(materials={"m": Material(specular_model="cook")}), "materials.m.specular_model", "must be one of"),
    (Scene(objects=[Object()]), "objects[0]", "got neither"),
    (Scene(objects=[Object(mesh="a.obj", primitive=Primitive())]), "objects[0]", "got both"),
    (Scene(objects=[Object(mesh="a.obj", material="defualt")]), "objects[0].material", "did you mean 'default'?"),
    (Scene(objects=[Object(mesh="a.obj", shading="smooth")]), "objects[0].shading", "must be one of"),
    (Scene(objects=[Object(primitive=Primitive("cone"))]), "objects[0].primitive.kind", "must be one of"),
    (Scene(objects=[Object(mesh="a.obj", transform=Transform(scale=(1, 1, 0)))]),
     "objects[0].transform.scale", "non-zero"),
    (Scene(output=Output(width=64.0)), "output.width", "must be an integer in [1, 16384] (got 64)"),
    (Scene(output=Output(width=True)), "output.width", "must be an integer"),
    (Scene(output=Output(background=(0, 0))), "output.background", "expected 4 numbers [r, g, b, a]"),
    (Scene(ambient=(0, 0, -1)), "ambient", "must be >= 0"),
    (Scene(viewer="far"), "viewer", "must be one of 'local', 'infinite'"),
    (Scene(materials=[]), "materials", "expected a dict of materials"),
])
def test_code_built_scene_errors(scene, field, fragment):
    with pytest.raises(InputError) as e:
        scene.validate()
    assert str(e.value).startswith(f"<scene>: {field}: "), str(e.value)
    assert fragment in str(e.value), str(e.value)
    assert e.value.source == "<scene>" and e.value.field == field


def test_code_built_scene_with_source_names_it():
    with pytest.raises(InputError, match=r"^my\.toml: output\.samples: "):
        Scene(output=Output(samples=3), source="my.toml").validate()


# ------------------------------------------------------------------------------------------------
# Round trip, overrides, paths
# ------------------------------------------------------------------------------------------------

def test_round_trip_of_doc_example(tmp_path):
    (tmp_path / "example.toml").write_text(doc_block("toml"), encoding="utf-8")
    a = load_scene(tmp_path / "example.toml")
    d = scene_to_dict(a)
    json.dumps(d, allow_nan=False)                           # plain, JSON-ready data
    b = scene_from_dict(d, source=a.source, base_dir=a.base_dir)
    assert a == b
    assert scene_from_dict(json.loads(json.dumps(d)), a.source, a.base_dir) == a
    p = tmp_path / "again.toml"
    p.write_text(to_toml(d), encoding="utf-8")
    assert without_source(load_scene(p)) == without_source(a)
    assert a.to_dict() == d


def test_round_trip_of_code_built_scene():
    s = Scene(camera=Camera(type="orthographic", eye=(1, 2, 3), near=-1.0),
              lights=[SpotLight(cutoff=180.0, diffuse=(0.5, 0.5, 0.5)), DirectionalLight()],
              materials={"default": Material(), "m": Material(k_s=(1.0, 1.0, 1.0), n_s=8.0)},
              objects=[Object(mesh=Path("x/y.obj"), material="m", name="y"),
                       Object(primitive=Primitive("cylinder", {"radius": 0.25, "caps": False}))],
              ambient=(0.1, 0.2, 0.3), viewer="infinite")
    d = scene_to_dict(s)
    assert d["objects"][0]["mesh"] == "x/y.obj"
    assert "primitive" not in d["objects"][0] and "diffuse" not in d["lights"][1]
    assert d["lights"][0]["type"] == "spot"
    t = scene_from_dict(d)
    t.objects[0].mesh = Path(t.objects[0].mesh)
    assert dataclasses.replace(t, source=None) == s


def test_with_overrides():
    s = scene_from_dict(BASE, "base.toml", "/somewhere")
    t = s.with_overrides(width=10, height=20, shading="flat", samples=4)
    assert (t.output.width, t.output.height, t.output.samples) == (10, 20, 4)
    assert all(o.shading == "flat" for o in t.objects)
    assert (s.output.width, s.output.height, s.output.samples) == (64, 48, 1)     # unchanged
    assert [o.shading for o in s.objects] == ["phong", "gouraud"]
    assert t.source == s.source and t.base_dir == s.base_dir
    u = s.with_overrides()
    assert u == s and u is not s and u.objects[0] is not s.objects[0]
    t.validate()
    with pytest.raises(InputError, match=r"output\.samples"):
        s.with_overrides(samples=2).validate()


def test_resolve_path(tmp_path, monkeypatch):
    s = load_scene(write(tmp_path, BASE, "toml"))
    assert s.resolve_path("meshes/bunny.obj") == tmp_path / "meshes" / "bunny.obj"
    assert s.resolve_path(Path("/abs/x.obj")) == Path("/abs/x.obj")
    monkeypatch.chdir(tmp_path)
    assert Scene().resolve_path("a.obj") == tmp_path / "a.obj"
    rel = load_scene(Path("scene.toml"))
    assert rel.base_dir == Path(".")
    assert rel.resolve_path("m.obj") == Path("m.obj")


# ------------------------------------------------------------------------------------------------
# Property tests: mutations never escape as anything but InputError
# ------------------------------------------------------------------------------------------------

def _slots(node, out):
    """Every (container, key) in a nested dict/list."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for k, v in items:
        out.append((node, k))
        if isinstance(v, (dict, list)):
            _slots(v, out)
    return out


_junk = st.recursive(
    st.one_of(
        st.none(), st.booleans(),
        st.integers(min_value=-20, max_value=20000),
        st.integers(),
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from(["", "point", "spot", "directional", "sphere", "box", "phong", "blinn",
                         "flat", "gouraud", "file", "angle", "local", "infinite", "default", "red",
                         "orthographic", "perspective", "a.obj"]),
        st.text(max_size=6),
    ),
    lambda inner: st.one_of(st.lists(inner, max_size=5),
                            st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=6,
)
_vectors = st.lists(st.one_of(st.floats(-10, 10), st.integers(-3, 3), st.just(0)), min_size=0, max_size=5)
_field_names = st.sampled_from(
    ["type", "kind", "eye", "up", "target", "cutoff", "exponent", "color", "k_d", "n_s", "scale",
     "mesh", "primitive", "material", "width", "samples", "background", "attenuation", "direction",
     "atenuation", "lights", "objects", "materials", "params", "source"])

_numbers = st.one_of(st.floats(-1e4, 1e4),
                     st.sampled_from([0, -1, -0.5, 0.5, 2, 4, 90.5, 180, 181, 1e5, 16385, -1e-300]))
# "number" is listed three times: most slots hold numbers, and this reaches the range checks.
_mutation = st.tuples(st.sampled_from(["replace", "vector", "delete", "add", "number", "number", "number"]),
                      st.integers(min_value=0, max_value=10 ** 6), _junk, _vectors, _field_names,
                      _numbers)


def _mutate(data: dict, mutations) -> dict:
    data = copy.deepcopy(data)
    for action, index, junk, vec, name, number in mutations:
        slots = _slots(data, [])
        if not slots:
            continue
        node, key = slots[index % len(slots)]
        if action == "replace":
            node[key] = junk
        elif action == "vector":
            node[key] = vec
        elif action == "number":
            node[key] = number
        elif action == "delete":
            del node[key]
        else:                                   # add a field next to key (in a table), or a junk item
            if isinstance(node, dict):
                node[name] = junk
            else:
                node.append(junk)
    return data


@settings(max_examples=200, derandomize=True, deadline=None)
@given(st.lists(_mutation, min_size=1, max_size=4))
def test_mutated_scene_dicts_raise_only_input_error(mutations):
    data = _mutate(BASE, mutations)
    try:
        scene = scene_from_dict(data, source="mutant.json")
        validate_scene(scene)
    except InputError as e:
        text = str(e)
        assert text.startswith("mutant.json: ") and "\n" not in text
        return
    # It loaded and validated: it must round-trip and survive JSON.
    d = scene_to_dict(scene)
    assert scene_from_dict(json.loads(json.dumps(d)), source="mutant.json") == scene


def _numeric_slots(data):
    return [(n, k) for n, k in _slots(data, []) if isinstance(n[k], (int, float)) and not isinstance(n[k], bool)]


@settings(max_examples=200, derandomize=True, deadline=None)
@given(st.lists(st.tuples(st.integers(min_value=0, max_value=10 ** 6), _numbers), min_size=1, max_size=3))
def test_numeric_mutations_reach_the_range_checks(edits):
    """Type-preserving mutations (a number for a number): the loader accepts every one, so any
    error must come from validate_scene and name a field."""
    data = copy.deepcopy(BASE)
    for index, number in edits:
        slots = _numeric_slots(data)
        node, key = slots[index % len(slots)]
        node[key] = int(number) if key in ("width", "height", "samples") else number
    scene = scene_from_dict(data, source="mutant.toml")
    try:
        validate_scene(scene)
    except InputError as e:
        assert str(e).startswith("mutant.toml: ") and e.field and "(got " in str(e), str(e)


_TOML_TEXT = doc_block("toml").encode()
_JSON_TEXT = doc_block("json").encode()


@settings(max_examples=200, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["toml", "json"]),
       st.lists(st.tuples(st.sampled_from(["insert", "delete", "replace"]),
                          st.integers(min_value=0, max_value=10 ** 6),
                          st.sampled_from(list(b'[]{}=,."\'#\n 0-9.e+-xtrufals\xff\xc3'))),
                min_size=1, max_size=4))
def test_mutated_scene_files_raise_only_input_error(fmt, edits):
    raw = bytearray(_TOML_TEXT if fmt == "toml" else _JSON_TEXT)
    for action, pos, byte in edits:
        pos %= len(raw) + 1
        if action == "insert":
            raw[pos:pos] = bytes([byte])
        elif action == "delete":
            del raw[pos:pos + 1]
        else:
            raw[pos:pos + 1] = bytes([byte])
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"mutant.{fmt}"
        path.write_bytes(bytes(raw))
        try:
            load_scene(path)
        except InputError as e:
            assert str(e).startswith(f"{path}: ") and "\n" not in str(e)
