"""The generated WGSL: shared constants, bind-group declarations and unrolled light slots agree
with the Python declarations they are made from, and no hand-written WGSL repeats them."""

import importlib.resources
import itertools
import re

import numpy as np
import pytest

from wgpu_illum.core import constants as C
from wgpu_illum.core import enums
from wgpu_illum.gpu import bindings, unrolled
from wgpu_illum.gpu.shaders import FEATURES, assemble, read_source

_CONST = re.compile(r"^const (\w+): (u32|f32) = ([^;]+);", re.M)
_BINDING = re.compile(r"@group\((\d+)\) @binding\((\d+)\) var(<[^>]*>)? (\w+): ([^;]+);")


def _hand_written():
    root = importlib.resources.files("wgpu_illum.wgsl")
    return {p.name: p.read_text() for p in root.iterdir() if p.name.endswith(".wgsl")}


def test_constants_in_the_assembled_wgsl_equal_the_python_values():
    # every shared value, as it reaches a shader (cs_shade_points includes constants.wgsl)
    code = assemble("cs_shade_points.wgsl", {"HAS_LIGHTS"}).code
    got = {name: (t, v) for name, t, v in _CONST.findall(code)}
    want = {f"{p}_{k.upper()}": ("u32", v) for p, table in enums.WGSL_ENUMS for k, v in table.items()}
    want |= {name: (t, v) for name, t, v in C.WGSL_VALUES}
    for name, (t, v) in want.items():
        assert name in got, name
        assert got[name][0] == t, name
        text = got[name][1]
        if t == "u32":
            assert text == f"{v}u", name
        else:
            assert float(text) == v and np.float32(float(text)) == np.float32(v), name
    assert enums.LIGHT_SPOT == enums.LIGHT_KINDS["spot"] and C.INV_PI == 1 / np.pi


def test_no_hand_written_wgsl_repeats_a_generated_value():
    names = {f"{p}_{k.upper()}" for p, table in enums.WGSL_ENUMS for k in table} | {n for n, _, _ in C.WGSL_VALUES}
    for file, text in _hand_written().items():
        assert not (set(re.findall(r"^\s*const (\w+)", text, re.M)) & names), file
        assert "@group(" not in text and "@binding(" not in text, f"{file} declares a binding by hand"
        assert not re.search(r"@workgroup_size\(\d", text), f"{file}: a literal workgroup size"
        assert not re.search(r"override LIGHT_KIND_\d", text), file


def test_cube_face_table_inverts_the_face_selection():
    """cubemap.wgsl's cube_face_st (its twin) takes face_direction(face, s, t) of the one table
    back to (face, s, t); the generated WGSL face_direction spells the same table."""
    from wgpu_illum.reference.cubemap import cube_face_st, face_direction
    s, t = np.meshgrid(np.linspace(-0.9, 0.9, 7), np.linspace(-0.9, 0.9, 7))
    for face in range(len(C.CUBE_FACE_DIRECTIONS)):
        fst = cube_face_st(face_direction(face, s, t))
        assert (fst[..., 0] == face).all()
        np.testing.assert_allclose(fst[..., 1:], np.stack([(s + 1) / 2, (t + 1) / 2], -1), atol=1e-12)
    text = read_source("cube_faces.wgsl")
    cases = re.findall(r"(?:case (\d)u|default): \{ return vec3f\(([^)]*)\); \}", text)
    assert len(cases) == 6
    for k, (_, args) in enumerate(cases):
        assert [a.replace(".0", "") for a in args.split(", ")] == list(C.CUBE_FACE_DIRECTIONS[k])


def _feature_sets(entry):
    """Feature sets the renderer can ask for, for each kind of entry file."""
    if entry in ("cs_raycast.wgsl", "cs_ray_offset.wgsl"):
        return [frozenset({"RAYCAST"})]
    if entry not in ("render_mesh.wgsl", "cs_shade_mesh.wgsl"):
        return [frozenset(), frozenset({"HAS_LIGHTS", "HAS_SPOT", "HAS_DIRECTIONAL"})]
    modes = ["SHADING_PHONG", "SHADING_GOURAUD", "SHADING_FLAT"] + (["VISIBILITY"] if entry == "render_mesh.wgsl" else [])
    lights = [set(), {"HAS_LIGHTS"}, {"HAS_LIGHTS", "LIGHTS_UNIFORM"}]
    maps = [set(), {"HAS_TEXTURE", "UV_MESH"}, {"HAS_TEXTURE", "UV_INTERMEDIATE", "HAS_LIGHTMAP"},
            {"HAS_TEXTURE", "UV_MESH", "HAS_BUMP", "HAS_ENV", "HAS_LIGHTMAP"}]
    out = []
    for mode, light, mp in itertools.product(modes, lights, maps):
        arrays = {"VISIBILITY": {"NEEDS_INDICES"}, "SHADING_FLAT": {"NEEDS_INDICES"}}.get(mode, {"NEEDS_NORMALS"})
        if mode == "VISIBILITY":
            light, mp = set(), set()
        if mp:
            arrays = arrays | {"NEEDS_NORMALS"}
        out.append(frozenset({mode} | light | mp | arrays | {"SPECULAR_BLINN"}))
        out.append(frozenset({mode} | light | mp | arrays | {"RAYCAST"}))
    return sorted(set(out), key=sorted)


@pytest.mark.parametrize("entry", sorted(bindings.ENTRY_SETS))
def test_every_declared_binding_is_in_the_wgsl_and_back(entry):
    for feats in _feature_sets(entry):
        code = assemble(entry, feats).code
        got = sorted((int(g), int(b), name, (space or "").strip("<>"), t) for g, b, space, name, t in _BINDING.findall(code))
        want = sorted((b.group, b.binding, b.name, bindings._SPACES[b.space].strip("<>"), b.type)
                      for g in (0, 1, 2, 3) for b in bindings.declared(entry, g, feats))
        assert got == want, (entry, sorted(feats))
        slots = [(g, b) for g, b, *_ in got]
        assert len(slots) == len(set(slots)), (entry, sorted(feats))


def test_bindings_are_gated_by_declared_features():
    for name, decl in bindings.SETS.items():
        for b in decl:
            assert {f.lstrip("!") for f in b.when} <= FEATURES, (name, b)
    e = bindings.entries("render_mesh.wgsl", 1, {"SHADING_GOURAUD", "NEEDS_NORMALS"},
                         {"object": "u", "positions": "p", "normals": "n", "colors": {"buffer": "c", "size": 16}})
    assert e == [{"binding": 0, "resource": {"buffer": "u"}}, {"binding": 1, "resource": {"buffer": "p"}},
                 {"binding": 2, "resource": {"buffer": "n"}}, {"binding": 4, "resource": {"buffer": "c", "size": 16}}]
    assert [x["binding"] for x in bindings.entries("render_mesh.wgsl", 1, {"SHADING_PHONG"}, {"object": 0, "positions": 1})] == [0, 1]


def test_light_slots_follow_fixed_light_count_max(monkeypatch):
    slots = read_source("fixed_light_slots.wgsl")
    assert re.findall(r"if (\d+)u < LIGHT_COUNT \{ add_light\(&result, fixed_light\((\d+)u\)", slots) == \
        [(str(i), str(i)) for i in range(C.FIXED_LIGHT_COUNT_MAX)]
    monkeypatch.setattr(unrolled, "FIXED_LIGHT_COUNT_MAX", 3)
    kinds = unrolled.light_kinds_wgsl()
    assert re.findall(r"override (LIGHT_KIND_\d+): u32 = 0u;", kinds) == ["LIGHT_KIND_0", "LIGHT_KIND_1", "LIGHT_KIND_2"]
    assert "default: { return LIGHT_KIND_2; }" in kinds and "case 2u" not in kinds
    assert unrolled.light_slots_wgsl().count("add_light(") == 3
