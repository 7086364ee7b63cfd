"""Security: no pickle, eval or exec anywhere in the package; hostile scene files (FIFOs, devices,
huge or deeply nested files) are refused without blocking; and restricted mode
(``load_scene(..., restrict_paths=True)``) refuses every path that resolves outside the scene's
folder.  CPU only.
"""

from __future__ import annotations

import io
import os
import re
import threading
import time
from pathlib import Path

import pytest

from wgpu_illum.core.errors import InputError
from wgpu_illum.scene.model import (Object, Primitive, Scene, scene_to_dict)
from wgpu_illum.scene.read import MAX_NESTING, scene_from_dict
from wgpu_illum.scene.files import MAX_SCENE_BYTES, load_scene
from wgpu_illum.scene.declaration import MAX_LIGHTS, MAX_OBJECTS

PACKAGE = Path(__file__).resolve().parents[2] / "wgpu_illum"
SOURCES = sorted(PACKAGE.rglob("*.py"))

TETRA_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


def _code(path: Path) -> str:
    """The file with comments and string literals blanked out (so that docs may say "no pickle"),
    everything else in place."""
    import tokenize
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    chars = [list(line) for line in lines]
    with open(path, "rb") as f:
        for tok in tokenize.tokenize(f.readline):
            if tok.type in (tokenize.COMMENT, tokenize.STRING):
                (r0, c0), (r1, c1) = tok.start, tok.end
                for r in range(r0, r1 + 1):
                    row = chars[r - 1]
                    lo = c0 if r == r0 else 0
                    hi = c1 if r == r1 else len(row)
                    for c in range(lo, hi):
                        if row[c] != "\n":
                            row[c] = " "
    return "".join("".join(row) for row in chars)


# --------------------------------------------------------------------------------------------
# no code from data
# --------------------------------------------------------------------------------------------

FORBIDDEN = {
    "pickle and friends": re.compile(r"\b(c?[Pp]ickle|dill|shelve|marshal|joblib|cloudpickle)\b"),
    "allow_pickle=True": re.compile(r"allow_pickle\s*=\s*True"),
    "eval/exec": re.compile(r"(?<![\w.])(eval|exec)\s*\("),
    "compile() of text": re.compile(r"(?<![\w.])compile\s*\("),
    "__import__ / import_module": re.compile(r"__import__\s*\(|import_module\s*\("),
    "yaml.load": re.compile(r"yaml\s*\.\s*(load|unsafe_load)\s*\("),
    "shell=True / os.system": re.compile(r"shell\s*=\s*True|os\s*\.\s*system\s*\(|os\s*\.\s*popen\s*\("),
}


def test_package_sources_are_found():
    folders = {p.parent.name for p in SOURCES}
    assert {"core", "scene", "mesh", "images", "plan", "gpu", "reference", "conform", "bench"} <= folders
    assert "cli.py" in {p.name for p in SOURCES}


@pytest.mark.parametrize("what", list(FORBIDDEN))
def test_no_pickle_eval_or_exec_in_the_package(what):
    rx = FORBIDDEN[what]
    hits = [f"{p.relative_to(PACKAGE.parent)}: {m.group(0)}" for p in SOURCES for m in rx.finditer(_code(p))]
    assert not hits, hits


def test_every_numpy_load_refuses_pickles():
    """np.load is allowed only with allow_pickle=False spelled out."""
    calls = []
    for p in SOURCES:
        code = _code(p)
        for m in re.finditer(r"\b(np|numpy)\s*\.\s*load\s*\(", code):
            calls.append((p.name, code[m.start(): m.start() + 300]))
    assert all("allow_pickle = False" in c or "allow_pickle=False" in c for _, c in calls), calls


def test_the_grep_would_catch_it():
    bad = "import pickle\nx = eval(text)\nnp.load(f, allow_pickle=True)\n"
    assert FORBIDDEN["pickle and friends"].search(bad) and FORBIDDEN["eval/exec"].search(bad)
    assert FORBIDDEN["allow_pickle=True"].search(bad)
    assert not FORBIDDEN["eval/exec"].search("ast.literal_eval(x); self.exec_count(); re.compile('x')")


def test_scene_loader_reads_only_toml_and_json(tmp_path):
    p = tmp_path / "scene.pkl"
    p.write_bytes(b"\x80\x04\x95")
    with pytest.raises(InputError, match="unsupported scene format '.pkl'"):
        load_scene(p)


@pytest.mark.parametrize("name", ["source", "base_dir", "restrict_paths"])
def test_a_file_cannot_set_loader_fields(tmp_path, name):
    """restrict_paths in particular: a file must not be able to switch restricted mode off."""
    p = tmp_path / "scene.toml"
    p.write_text(f"{name} = false\n")
    with pytest.raises(InputError) as e:
        load_scene(p, restrict_paths=True)
    assert str(e.value) == f"{p}: {name}: unknown field"


# --------------------------------------------------------------------------------------------
# hostile scene files
# --------------------------------------------------------------------------------------------

def _load_in_thread(path, timeout=10.0):
    result = {}

    def target():
        try:
            load_scene(path)
            result["ok"] = True
        except InputError as e:
            result["err"] = str(e)
    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(timeout)
    assert not t.is_alive(), f"load_scene({path}) blocked"
    return result


def test_fifo_scene_is_refused_without_blocking(tmp_path):
    p = tmp_path / "scene.toml"
    os.mkfifo(p)
    assert _load_in_thread(p)["err"] == f"{p}: not a regular file (a FIFO)"


def test_device_scene_is_refused_without_reading(tmp_path):
    p = tmp_path / "scene.json"
    p.symlink_to("/dev/zero")                 # reading it would never end
    assert _load_in_thread(p)["err"] == f"{p}: not a regular file (a device)"


def test_folder_and_link_loop(tmp_path):
    d = tmp_path / "dir.toml"
    d.mkdir()
    assert _load_in_thread(d)["err"] == f"{d}: is a directory, not a scene file"
    loop = tmp_path / "loop.toml"
    loop.symlink_to(loop.name)
    assert _load_in_thread(loop)["err"].startswith(f"{loop}: cannot read: ")


def test_huge_scene_file_is_refused_from_its_size(tmp_path):
    p = tmp_path / "scene.toml"
    with open(p, "wb") as f:                   # sparse: costs no disk and no time
        f.truncate(MAX_SCENE_BYTES + 1)
    t0 = time.perf_counter()
    with pytest.raises(InputError) as e:
        load_scene(p)
    assert str(e.value) == f"{p}: file too large: {MAX_SCENE_BYTES + 1} bytes (at most {MAX_SCENE_BYTES} bytes)"
    assert time.perf_counter() - t0 < 1


@pytest.mark.parametrize("fmt", ["toml", "json"])
@pytest.mark.parametrize("depth", [MAX_NESTING - 1, MAX_NESTING, 900, 100_000])
def test_deep_nesting(tmp_path, fmt, depth):
    inner = "[" * depth + "1" + "]" * depth
    p = tmp_path / f"scene.{fmt}"
    p.write_text(f"x = {inner}\n" if fmt == "toml" else f'{{"x": {inner}}}')
    with pytest.raises(InputError) as e:
        load_scene(p)
    msg = str(e.value)
    assert "\n" not in msg
    if depth < MAX_NESTING:                      # the top-level table is the first level
        assert msg == f"{p}: x: unknown field"     # within the limit: an ordinary error
    else:
        assert "nested too deeply" in msg, msg


def test_deep_nesting_in_code_built_dicts():
    data = {"objects": [{"primitive": {"kind": "sphere", "radius": 1}}]}
    node = data["objects"][0]["primitive"]
    for _ in range(5000):
        node["radius"] = {"radius": 1}
        node = node["radius"]
    with pytest.raises(InputError, match="nested too deeply"):
        scene_from_dict(data, source="api")


def test_light_and_object_counts_are_capped():
    light = {"type": "point"}
    scene_from_dict({"lights": [light] * MAX_LIGHTS}, validate=True)
    with pytest.raises(InputError, match=f"lights: at most {MAX_LIGHTS} lights are allowed"):
        scene_from_dict({"lights": [light] * (MAX_LIGHTS + 1)}, validate=True)
    obj = {"primitive": "box"}
    with pytest.raises(InputError, match=f"objects: at most {MAX_OBJECTS} objects are allowed"):
        scene_from_dict({"objects": [obj] * (MAX_OBJECTS + 1)}, validate=True)


@pytest.mark.parametrize("mesh, fragment", [
    ("a\x00b.obj", "must not contain a NUL character"),
    ("\ud800.obj", "not a valid file name"),
    ("", "expected a non-empty file path"),
])
def test_mesh_paths_the_file_system_cannot_take(mesh, fragment):
    with pytest.raises(InputError) as e:
        scene_from_dict({"objects": [{"mesh": mesh}]}, source="s.json", validate=True)
    assert str(e.value).startswith("s.json: objects[0].mesh: ") and fragment in str(e.value)
    assert str(e.value).isprintable()


def test_unknown_home_is_not_an_error_of_its_own(tmp_path):
    s = scene_from_dict({}, base_dir=tmp_path)
    assert s.resolve_path("~nosuchuser_wgpu_illum/x.obj") == tmp_path / "~nosuchuser_wgpu_illum" / "x.obj"


# --------------------------------------------------------------------------------------------
# restricted mode
# --------------------------------------------------------------------------------------------

@pytest.fixture
def layout(tmp_path):
    """tmp/scenes/{scene folder, meshes/in.obj, link_in.obj -> meshes/in.obj, link_out.obj ->
    ../outside.obj}, tmp/outside.obj, tmp/scenes_link -> scenes."""
    scenes = tmp_path / "scenes"
    (scenes / "meshes").mkdir(parents=True)
    (scenes / "meshes" / "in.obj").write_text(TETRA_OBJ)
    (tmp_path / "outside.obj").write_text(TETRA_OBJ)
    (scenes / "link_in.obj").symlink_to("meshes/in.obj")
    (scenes / "link_out.obj").symlink_to(tmp_path / "outside.obj")
    (scenes / "dirlink").symlink_to(tmp_path)
    (tmp_path / "scenes_link").symlink_to(scenes)
    return tmp_path


def scene_file(folder: Path, mesh: str, name="scene.toml") -> Path:
    p = folder / name
    p.write_text(f"[[objects]]\nmesh = {mesh!r}\n".replace("'", '"') if '"' not in mesh and "\\" not in mesh
                 else f"[[objects]]\nmesh = '{mesh}'\n")
    return p


INSIDE = ["meshes/in.obj", "./meshes/in.obj", "meshes/../meshes/in.obj", "link_in.obj", "missing.obj"]
OUTSIDE = ["../outside.obj", "meshes/../../outside.obj", "link_out.obj", "dirlink/outside.obj",
           "/etc/passwd", "~/x.obj", "..", "/"]


@pytest.mark.parametrize("mesh", INSIDE)
def test_restricted_mode_allows_paths_inside(layout, mesh):
    p = scene_file(layout / "scenes", mesh)
    s = load_scene(p, restrict_paths=True)
    assert s.restrict_paths
    resolved = s.resolve_path(s.objects[0].mesh, field="objects[0].mesh")
    assert resolved.is_relative_to(os.path.realpath(layout / "scenes"))


@pytest.mark.parametrize("mesh", OUTSIDE)
def test_restricted_mode_refuses_paths_outside(layout, mesh):
    p = scene_file(layout / "scenes", mesh)
    with pytest.raises(InputError) as e:
        load_scene(p, restrict_paths=True)
    msg = str(e.value)
    assert msg.startswith(f"{p}: objects[0].mesh: path outside the scene folder not allowed in "
                          f"restricted mode: "), msg
    assert "\n" not in msg and e.value.field == "objects[0].mesh"
    load_scene(p)                                        # without the mode: accepted


def test_restricted_mode_allows_absolute_paths_inside(layout):
    inside = layout / "scenes" / "meshes" / "in.obj"
    load_scene(scene_file(layout / "scenes", str(inside)), restrict_paths=True)


def test_restricted_mode_through_a_linked_scene_folder(layout):
    """The folder is the scene file's folder as named (here a link): what resolves inside its
    target is inside."""
    p = scene_file(layout / "scenes_link", "meshes/in.obj")
    load_scene(p, restrict_paths=True)
    with pytest.raises(InputError, match="outside the scene folder"):
        load_scene(scene_file(layout / "scenes_link", "../outside.obj", "s2.toml"), restrict_paths=True)


def test_restricted_mode_message_exact(layout):
    p = scene_file(layout / "scenes", "../outside.obj")
    with pytest.raises(InputError) as e:
        load_scene(p, restrict_paths=True)
    real_out = os.path.realpath(layout / "outside.obj")
    real_dir = os.path.realpath(layout / "scenes")
    assert str(e.value) == (f"{p}: objects[0].mesh: path outside the scene folder not allowed in restricted "
                            f"mode: '../outside.obj' resolves to '{real_out}', outside '{real_dir}'")


def test_restricted_mode_applies_at_validation_and_resolve(layout):
    """load_scene(validate=False) defers the check to validation (make_plan validates first) and to
    Scene.resolve_path; with_overrides keeps the mode; the file layout never shows it."""
    p = scene_file(layout / "scenes", "../outside.obj")
    s = load_scene(p, validate=False, restrict_paths=True)
    with pytest.raises(InputError, match=r"objects\[0\]\.mesh: path outside"):
        s.validate()
    with pytest.raises(InputError, match=r"objects\[0\]\.mesh: path outside"):
        s.resolve_path("../outside.obj", field="objects[0].mesh")
    t = s.with_overrides(width=16, height=12)
    assert t.restrict_paths
    with pytest.raises(InputError, match="path outside"):
        t.validate()
    assert "restrict_paths" not in scene_to_dict(s)


def test_restricted_mode_stops_make_plan_before_any_mesh_is_read(layout, monkeypatch):
    from wgpu_illum.plan import assets
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.plan.frame import make_plan

    def no_read(*a, **k):
        raise AssertionError("a mesh was read")
    monkeypatch.setattr(assets, "load_mesh", no_read)
    s = load_scene(scene_file(layout / "scenes", "link_out.obj"), validate=False, restrict_paths=True)
    with pytest.raises(InputError, match=r"objects\[0\]\.mesh: path outside the scene folder"):
        make_plan(s, AssetCache())


def test_restricted_mode_for_code_built_scenes(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    s = Scene(objects=[Object(mesh="../x.obj")], restrict_paths=True)
    with pytest.raises(InputError, match=r"<scene>: objects\[0\]\.mesh: path outside"):
        s.validate()
    Scene(objects=[Object(mesh="x.obj")], restrict_paths=True).validate()
    Scene(objects=[Object(primitive=Primitive("box"))], restrict_paths=True).validate()


def _has_restrict_flag() -> bool:
    from wgpu_illum.cli import build_parser
    buf = io.StringIO()
    build_parser()._subparsers._group_actions[0].choices["render"].print_help(buf)
    return "--restrict-paths" in buf.getvalue()


@pytest.mark.skipif(not _has_restrict_flag(), reason="cli.py has no --restrict-paths flag yet")
def test_cli_restrict_paths_flag(layout, capsys):
    from wgpu_illum.cli import main
    p = scene_file(layout / "scenes", "../outside.obj")
    out = layout / "o.png"
    assert main(["render", str(p), "-o", str(out), "--size", "16x12", "--restrict-paths"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"wgpu-illum: error: {p}: objects[0].mesh: path outside the scene folder")
    assert len(err.splitlines()) == 1 and not out.exists()
