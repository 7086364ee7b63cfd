"""The scene format's one declaration and what is made from it: the JSON Schema (wgpu-illum schema), the
doc's field tables, the reader's field sets; and the named bad inputs of the fuzzer, each rejected by the
schema, by the loader's cross-field checks, or at the file level (or later, by the mesh module).

CPU only; the snapshot test of the named inputs' messages renders the valid ones (lavapipe).
"""

from __future__ import annotations

import importlib.util
import json
import tomllib
from pathlib import Path

import jsonschema
import pytest

from wgpu_illum import cli
from wgpu_illum.core.errors import InputError
from wgpu_illum.scene import declaration, model
from wgpu_illum.scene.files import parse_scene_bytes
from wgpu_illum.scene.read import scene_from_dict
from wgpu_illum.scene.schema import DOC_TABLES, doc_blocks, json_schema, update_doc
from wgpu_illum.scene.validate import raster_reflectances
from wgpu_illum.testing.fuzz.named import named_cases

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "scene-format.md"
SCENES = sorted((ROOT / "assets" / "scenes").glob("*.toml"))
VALIDATOR = jsonschema.Draft202012Validator(json_schema())


def test_schema_is_valid_draft_2020_12():
    jsonschema.Draft202012Validator.check_schema(json_schema())


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.name)
def test_example_scenes_validate_against_the_schema(path):
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    assert [e.message for e in VALIDATOR.iter_errors(data)] == []


def test_schema_subcommand_prints_the_schema(capsys):
    assert cli.main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out) == json_schema()


def test_doc_tables_are_generated_from_the_declaration():
    text = DOC.read_text(encoding="utf-8")
    assert sorted(doc_blocks(text)) == sorted(DOC_TABLES)
    assert update_doc(text) == text, "run: python -m wgpu_illum.scene.schema --write-doc docs/scene-format.md"


@pytest.mark.parametrize("key", [k for k in declaration.SECTIONS if k != "light"])
def test_declared_fields_are_the_dataclass_fields(key):
    sec = declaration.SECTIONS[key]
    cls = getattr(model, sec.cls)
    assert set(declaration.field_names(sec.cls)) == set(model.file_fields(cls))


@pytest.mark.parametrize("data, fragment", [
    ({"camera": {"fov": 40}}, "Additional properties"),
    ({"lights": [{"type": "point", "cutoff": 30}]}, "is not valid under any of the given schemas"),
    ({"objects": [{"mesh": "a.obj", "primitive": "box"}]}, "valid under each of"),
    ({"objects": [{}]}, "is not valid under any of the given schemas"),
    ({"materials": {"m": {"env": {"faces": ["a"] * 6, "equirect": "b.hdr"}}}}, "valid under each of"),
    ({"output": {"samples": 2}}, "is not one of [1, 4]"),
    ({"lights": [{"type": "directional", "direction": [0, 0, 0]}]}, "should not be valid"),
    ({"objects": [{"primitive": "box", "transform": {"scale": 0}}]}, "is not valid under any of the given schemas"),
])
def test_schema_rejects(data, fragment):
    def messages(errors):
        for e in errors:
            yield e.message
            yield from messages(e.context)
    found = list(messages(VALIDATOR.iter_errors(data)))
    assert any(fragment in m for m in found), found


def test_schema_accepts_nulls_and_short_background():
    data = {"lights": [{"type": "point", "diffuse": None}], "output": {"background": [0, 0, 0]},
            "objects": [{"primitive": {"kind": "sphere", "radius": 2}, "mesh": None, "name": "s"}],
            "materials": {"m": {"env": {"faces": [], "equirect": "sky.hdr"}}}}
    assert [e.message for e in VALIDATOR.iter_errors(data)] == []


# ------------------------------------------------------------------------------------------------
# The fuzzer's named bad inputs: who rejects each
# ------------------------------------------------------------------------------------------------

#: file: a failure of the file itself that the schema cannot see (syntax, UTF-8, size, FIFO, ...);
#: schema: the JSON Schema rejects the parsed data; checks: the schema accepts it and the loader's
#: checks that a schema cannot express reject it (cross-field checks; and one-field checks beyond
#: JSON Schema: NaN / inf where no range is declared, a direction's length, a path the file system
#: cannot encode, finite primitive parameters);
#: mesh: the scene is valid, the mesh module rejects the primitive's parameters or the mesh file;
#: renders: a valid input.
REJECTED_BY = {
    'empty file (all defaults)': 'renders',
    'TOML syntax error': 'file',
    'JSON syntax error': 'file',
    'truncated JSON': 'file',
    'JSON duplicate key': 'file',
    'top level is an array': 'file',
    'invalid UTF-8': 'file',
    'UTF-16 file': 'file',
    'NUL byte': 'file',
    'lone surrogate (CESU-8)': 'file',
    'arrays nested 100000 deep (TOML)': 'file',
    'arrays nested 100000 deep (JSON)': 'file',
    'tables nested 40 deep': 'schema',
    '17 MiB file': 'file',
    'scene is a FIFO': 'file',
    'scene links to /dev/zero': 'file',
    'scene is a folder': 'file',
    'unknown field, near miss': 'schema',
    'unknown field of another light kind': 'schema',
    'loader field in the file': 'schema',
    'missing light type': 'schema',
    'wrong type: string for a vector': 'schema',
    'wrong type: string for an integer': 'schema',
    'wrong type: bool for samples': 'schema',
    'NaN (JSON)': 'checks',
    'Inf (TOML)': 'schema',
    '1e999 (JSON: inf)': 'checks',
    'mirror reflectance with the rasteriser': 'plan',
    'ray-tracing depth out of range': 'schema',
    'negative intensity': 'schema',
    'zero attenuation': 'checks',
    'spot cutoff 120': 'schema',
    'width 10**9': 'schema',
    'width 10**400': 'schema',
    'integer with 5000 digits': 'file',
    'segments 10**7': 'mesh',
    'divisions [10**7, 1]': 'mesh',
    'sphere 4096 x 4096 (33 M triangles)': 'mesh',
    'unknown primitive parameter': 'mesh',
    'radius 10**400': 'checks',
    'light direction 1e-300 (would normalise to NaN)': 'checks',
    'light position 1e300 (beyond float32)': 'schema',
    'scale 1e-300 (singular model matrix)': 'schema',
    'colour 1e308 (would overflow float32)': 'schema',
    'intensity 1e300': 'schema',
    'orthographic height 1e-300': 'checks',
    'eye = target': 'checks',
    'up parallel to the view': 'checks',
    '1025 lights': 'schema',
    '4097 objects': 'schema',
    'no such material': 'checks',
    'mesh and primitive': 'schema',
    'mesh file missing': 'mesh',
    'mesh with a NaN vertex': 'mesh',
    'mesh vertex 1e39 (beyond float32)': 'mesh',
    'mesh index out of range (PLY)': 'mesh',
    'mesh index out of range (OBJ)': 'mesh',
    'mesh OBJ face index 0': 'mesh',
    'mesh OBJ mtllib is a FIFO': 'mesh',
    'mesh glTF buffer /dev/zero': 'mesh',
    'mesh GLB of 17 empty chunks': 'mesh',
    'mesh binary STL claims 2**32-1 triangles': 'mesh',
    'mesh without extension': 'mesh',
    'mesh without faces': 'mesh',
    'empty mesh file': 'mesh',
    'garbage mesh file': 'mesh',
    'mesh header claims 10**9 vertices': 'mesh',
    'mesh with zero-area, duplicate and non-manifold faces': 'renders',
    'mesh with zero normals': 'renders',
    'mesh is a FIFO': 'mesh',
    'mesh links to /dev/zero': 'mesh',
    'mesh is a folder': 'mesh',
    'mesh link loop': 'mesh',
    'mesh /dev/zero': 'mesh',
    'mesh path with NUL': 'schema',
    'mesh path with a lone surrogate': 'checks',
    'mesh name 5000 characters': 'mesh',
    'mesh path ~nosuchuser/': 'mesh',
    'mesh unsupported format': 'mesh',
    'mesh outside the folder (not restricted)': 'renders',
}


def _rejected_by(case, expected: str, tmp_path: Path) -> str:
    if case.scene_special:
        return "file"
    try:
        data = parse_scene_bytes(case.text, f".{case.fmt}", "scene")
    except InputError:
        return "file"
    if any(True for _ in VALIDATOR.iter_errors(data)):
        return "schema"
    try:
        scene = scene_from_dict(data, base_dir=tmp_path, validate=True)
    except InputError:
        return "checks"
    try:
        raster_reflectances(scene)          # the method's check, run by make_plan after overrides
    except InputError:
        return "plan"
    return "renders" if expected == "rendered" else "mesh"


def test_every_named_bad_input_is_rejected_by_the_schema_the_checks_or_the_file_level(tmp_path):
    got = {what: _rejected_by(case, expected, tmp_path) for what, case, expected in named_cases()}
    assert len(got) == 80
    assert got == REJECTED_BY


def _load_tool(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.gpu
def test_named_messages_equal_the_committed_snapshot():
    want = json.loads((Path(__file__).parent / "named_messages.json").read_text(encoding="utf-8"))
    got = _load_tool("named_messages").collect()
    assert {k: (v["status"], v["message"]) for k, v in got.items()} == \
        {k: (v["status"], v["message"]) for k, v in want.items()}
