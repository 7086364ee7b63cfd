"""The fuzzer's named bad inputs: one case per documented rejection (and a few that must render),
each with the fragment its one-line error must hold; tests/testing/test_fuzz.py runs every one and
tools/named_messages.py snapshots their messages."""

from __future__ import annotations

import json
import math
import re
import struct

from wgpu_illum.testing.fuzz.files import TETRA_F, TETRA_V, Case, write_mesh
from wgpu_illum.testing.fuzz.runner import run_case


_OBJ = write_mesh("obj", TETRA_V, TETRA_F)
_LIGHT = '[[lights]]\ntype = "point"\n'


def _toml(text: str, **kw) -> Case:
    return Case("named", "toml", text.encode("utf-8", "surrogatepass"), **kw)


def _json(text: str, **kw) -> Case:
    return Case("named", "json", text.encode("utf-8", "surrogatepass"), **kw)


def _mesh_scene(path: str, data: bytes | None = None, special: str | None = None, extra: str = "") -> Case:
    files = {path: data} if data is not None else {}
    return _toml(f'[[objects]]\nmesh = {json.dumps(path)}\n{extra}', files=files,
                 special={path: special} if special else {})


def _glb_padded(chunks: int) -> bytes:
    """A GLB of a JSON chunk followed by ``chunks - 1`` empty ones."""
    js = json.dumps({"asset": {"version": "2.0"}}).encode().ljust(28)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + bytes(8) * (chunks - 1)
    return b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body


def _file_cases() -> list[tuple[str, Case, str]]:
    """The file itself: syntax, encodings, nesting depth, size and what kind of file it is."""
    return [
        ("empty file (all defaults)", _toml(""), "rendered"),
        ("TOML syntax error", _toml("[camera\nfov_y = 40\n"), "TOML syntax error at line 1"),
        ("JSON syntax error", _json('{"camera": {"fov_y": 40,}}'), "JSON syntax error at line 1"),
        ("truncated JSON", _json('{"lights": [{"type": "po'), "JSON syntax error"),
        ("JSON duplicate key", _json('{"ambient": 1, "ambient": 2}'), "duplicate key 'ambient'"),
        ("top level is an array", _json("[1, 2]"), "expected a table at the top level"),
        ("invalid UTF-8", Case("named", "toml", b"ambient = 0.1\n# caf\xe9\n"), "not valid UTF-8: byte 0xe9 at line 2"),
        ("UTF-16 file", Case("named", "toml", 'ambient = 0.1\n'.encode("utf-16")), "not valid UTF-8: byte 0xff at line 1"),
        ("NUL byte", Case("named", "toml", b"ambient = 0.1\x00\n"), "TOML syntax error"),
        ("lone surrogate (CESU-8)", Case("named", "json", b'{"a": "\xed\xa0\x80"}'), "not valid UTF-8: byte 0xed"),
        ("arrays nested 100000 deep (TOML)", _toml("x = " + "[" * 100000 + "]" * 100000), "nested too deeply"),
        ("arrays nested 100000 deep (JSON)", _json('{"x": ' + "[" * 100000 + "]" * 100000 + "}"), "nested too deeply"),
        ("tables nested 40 deep", _json('{"camera": ' + '{"a": ' * 40 + "0" + "}" * 41), "camera.a.a"),
        ("17 MiB file", Case("named", "toml", b"", scene_special="sparse"), "file too large: 17825792 bytes"),
        ("scene is a FIFO", Case("named", "toml", b"", scene_special="fifo"), "not a regular file (a FIFO)"),
        ("scene links to /dev/zero", Case("named", "json", b"", scene_special="zero"), "not a regular file (a device)"),
        ("scene is a folder", Case("named", "toml", b"", scene_special="dir"), "is a directory, not a scene file"),
    ]


def _field_cases() -> list[tuple[str, Case, str]]:
    """Fields: unknown, missing, of the wrong type, not finite."""
    return [
        ("unknown field, near miss", _toml("[camera]\nfov = 40\n"), "camera.fov: unknown field (did you mean 'fov_y'?)"),
        ("unknown field of another light kind", _toml(_LIGHT + "cutoff = 30\n"),
         "lights[0].cutoff: unknown field ('cutoff' is a field of spot lights)"),
        ("loader field in the file", _toml("restrict_paths = false\n"), "restrict_paths: unknown field"),
        ("missing light type", _toml("[[lights]]\nposition = [0, 1, 0]\n"), "lights[0].type: missing"),
        ("wrong type: string for a vector", _toml('[camera]\neye = "far away"\n'),
         "camera.eye: expected 3 numbers [x, y, z] (got 'far away')"),
        ("wrong type: string for an integer", _toml('[output]\nwidth = "640"\n'), "output.width: expected an integer"),
        ("wrong type: bool for samples", _toml("[output]\nsamples = true\n"), "output.samples: expected an integer"),
        ("NaN (JSON)", _json('{"lights": [{"type": "point", "intensity": NaN}]}'), "lights[0].intensity: must be finite (got nan)"),
        ("Inf (TOML)", _toml("ambient = [inf, 0, 0]\n"), "ambient: must be finite (got [inf, 0, 0])"),
        ("1e999 (JSON: inf)", _json('{"camera": {"fov_y": 1e999}}'), "camera.fov_y: must be finite"),
        ("mirror reflectance with the rasteriser", _toml("[materials.default]\nk_r = 0.5\n[[objects]]\nprimitive = \"sphere\"\n"),
         'materials.default.k_r: must be 0 with method = "raster"'),
        ("ray-tracing depth out of range", _toml("[raytrace]\nmax_depth = 17\n"),
         "raytrace.max_depth: must be an integer in [0, 16] (got 17)"),
    ]


def _limit_cases() -> list[tuple[str, Case, str]]:
    """Values out of range: negative, zero, huge, beyond float32, degenerate cameras, too many."""
    return [
        ("negative intensity", _toml(_LIGHT + "intensity = -1\n"), "lights[0].intensity: must be >= 0 (got -1)"),
        ("zero attenuation", _toml(_LIGHT + "attenuation = [0, 0, 0]\n"), "a0, a1, a2 must be >= 0 with a0 + a1 + a2 > 0"),
        ("spot cutoff 120", _toml('[[lights]]\ntype = "spot"\ncutoff = 120\n'), "lights[0].cutoff: must be in [0, 90] degrees or exactly 180"),
        ("width 10**9", _toml("[output]\nwidth = 1000000000\n"), "output.width: must be an integer in [1, 16384] (got 1000000000)"),
        ("width 10**400", _toml("[output]\nwidth = 1" + "0" * 400 + "\n"), "(got a very large integer)"),
        ("integer with 5000 digits", _json('{"ambient": ' + "9" * 5000 + "}"), "JSON error: an integer literal has more than 4300 digits"),
        ("segments 10**7", _toml('[[objects]]\nprimitive = {kind = "sphere", segments = 10000000}\n'),
         "objects[0].primitive.segments: must be an integer in [3, 4096] (got 10000000)"),
        ("divisions [10**7, 1]", _toml('[[objects]]\nprimitive = {kind = "plane", divisions = [10000000, 1]}\n'),
         "objects[0].primitive.divisions: must be an integer in [1, 4096] or 2 such integers"),
        ("sphere 4096 x 4096 (33 M triangles)", _toml('[[objects]]\nprimitive = {kind = "sphere", segments = 4096, rings = 4096}\n'),
         "a sphere with these parameters has 33546240 triangles; at most 4194240 are allowed"),
        ("unknown primitive parameter", _toml('[[objects]]\nprimitive = {kind = "sphere", segmnets = 8}\n'),
         "objects[0].primitive.segmnets: unknown parameter for a sphere (did you mean 'segments'?)"),
        ("radius 10**400", _toml('[[objects]]\nprimitive = {kind = "sphere", radius = 1' + "0" * 400 + "}\n"),
         "objects[0].primitive.radius: must be finite"),
        ("light direction 1e-300 (would normalise to NaN)", _toml('[[lights]]\ntype = "directional"\ndirection = [1e-300, 0, 0]\n'),
         "lights[0].direction: length must be in [1e-30, 1e+30]"),
        ("light position 1e300 (beyond float32)", _toml(_LIGHT + "position = [1e300, 0, 0]\n"),
         "lights[0].position: components must be in [-1e+30, 1e+30]"),
        ("scale 1e-300 (singular model matrix)", _toml('[[objects]]\nprimitive = "box"\ntransform = {scale = 1e-300}\n'),
         "objects[0].transform.scale: components must have a magnitude in [1e-30, 1e+30]"),
        ("colour 1e308 (would overflow float32)", _toml("[materials.default]\nk_d = 1e308\n"),
         "materials.default.k_d: components must be <= 1000000000 (got [1e+308, 1e+308, 1e+308])"),
        ("intensity 1e300", _toml(_LIGHT + "intensity = 1e300\n"), "lights[0].intensity: must be <= 1000000000"),
        ("orthographic height 1e-300", _toml('[camera]\ntype = "orthographic"\nheight = 1e-300\n'),
         "camera.height: must be in [1e-30, 1e+30]"),
        ("eye = target", _toml("[camera]\neye = [1, 1, 1]\ntarget = [1, 1, 1]\n"), "camera.target: must differ from camera.eye"),
        ("up parallel to the view", _toml("[camera]\neye = [0, 5, 0]\ntarget = [0, 0, 0]\n"), "camera.up: must not be parallel"),
        ("1025 lights", _toml(_LIGHT * 1025), "lights: at most 1024 lights are allowed (got 1025)"),
        ("4097 objects", _toml('[[objects]]\nprimitive = "box"\n' * 4097), "objects: at most 4096 objects are allowed (got 4097)"),
        ("no such material", _toml('[[objects]]\nprimitive = "box"\nmaterial = "gld"\n[materials.gold]\n'),
         "objects[0].material: no material named 'gld' (defined: 'gold', 'default') (did you mean 'gold'?)"),
    ]


def _mesh_cases() -> list[tuple[str, Case, str]]:
    """Mesh files: missing, malformed, special files and hostile paths."""
    nan_v = list(TETRA_V)
    nan_v[1] = (math.nan, 0.0, 0.0)
    return [
        ("mesh and primitive", _toml('[[objects]]\nprimitive = "box"\nmesh = "a.obj"\n'), "exactly one of mesh / primitive must be given (got both)"),
        ("mesh file missing", _mesh_scene("nope.obj"), "objects[0].mesh: mesh file not found: "),
        ("mesh with a NaN vertex", _mesh_scene("m.obj", write_mesh("obj", nan_v, TETRA_F)),
         "has 1 vertex with non-finite positions (NaN, Inf or beyond float32), first: vertex 1"),
        ("mesh vertex 1e39 (beyond float32)", _mesh_scene("m.ply", write_mesh("ply", [(1e39, 0.0, 0.0)] + TETRA_V[1:], TETRA_F)),
         "non-finite positions"),
        ("mesh index out of range (PLY)", _mesh_scene("m.ply", write_mesh("ply", TETRA_V, TETRA_F + [(0, 1, 7)])),
         "has a face index out of range: indices must be in [0, 3] (got 7)"),
        ("mesh index out of range (OBJ)", _mesh_scene("m.obj", write_mesh("obj", TETRA_V, TETRA_F + [(0, 1, 7)])),
         "line 9: face vertex index 8 is out of range: the file has 4 vertices"),
        ("mesh OBJ face index 0", _mesh_scene("m.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),
         "line 4: face index 0 (vertex): OBJ indices count from 1"),
        ("mesh OBJ mtllib is a FIFO", Case("named", "toml", b'[[objects]]\nmesh = "m.obj"\n',
                                          files={"m.obj": b"mtllib m.mtl\n" + _OBJ}, special={"m.mtl": "fifo"}),
         "m.mtl): not a regular file (a FIFO)"),
        ("mesh glTF buffer /dev/zero", _mesh_scene("m.gltf", json.dumps({"asset": {"version": "2.0"}, "buffers": [
            {"uri": "/dev/zero", "byteLength": 8}]}).encode()),
         "buffers[0].uri '/dev/zero' (/dev/zero): not a regular file (a device)"),
        ("mesh GLB of 17 empty chunks", _mesh_scene("m.glb", _glb_padded(17)), "GLB has more than 16 chunks"),
        ("mesh binary STL claims 2**32-1 triangles", _mesh_scene("m.stl", bytes(80) + b"\xff" * 54),
         "is neither a binary STL (its header declares 4294967295 triangles"),
        ("mesh without extension", _mesh_scene("mesh", _OBJ), "has no extension: the format is named by it (one of: obj,"),
        ("mesh without faces", _mesh_scene("m.off", write_mesh("off", TETRA_V, [])), "mesh file contains no triangles"),
        ("empty mesh file", _mesh_scene("m.obj", b""), "mesh file contains no triangles"),
        ("garbage mesh file", _mesh_scene("m.ply", b"\x00\xffgarbage" * 10), "cannot read mesh file"),
        ("mesh header claims 10**9 vertices", _mesh_scene("m.off", write_mesh("off", TETRA_V, TETRA_F, header_counts=(10**9, 4))),
         "cannot read mesh file"),
        ("mesh with zero-area, duplicate and non-manifold faces",
         _mesh_scene("m.obj", write_mesh("obj", TETRA_V + [(0.5, 0.0, 0.0)], TETRA_F * 2 + [(0, 1, 4), (0, 0, 1), (0, 1, 2)])),
         "rendered"),
        ("mesh with zero normals", _mesh_scene("m.ply", write_mesh("ply", TETRA_V, TETRA_F, [(0.0, 0.0, 0.0)] * 4)), "rendered"),
        ("mesh is a FIFO", _mesh_scene("fifo.obj", special="fifo"), "mesh path is not a file (a FIFO)"),
        ("mesh links to /dev/zero", _mesh_scene("zero.obj", special="zero"), "mesh path is not a file (a device)"),
        ("mesh is a folder", _mesh_scene("dir.obj", special="dir"), "mesh path is not a file: "),
        ("mesh link loop", _mesh_scene("loop.obj", special="loop"), "mesh file not found: "),
        ("mesh /dev/zero", _mesh_scene("/dev/zero"), "mesh path is not a file (a device): /dev/zero"),
        ("mesh path with NUL", _json('{"objects": [{"mesh": "a\\u0000.obj"}]}'), "must not contain a NUL character"),
        ("mesh path with a lone surrogate", _json('{"objects": [{"mesh": "\\ud800.obj"}]}'), "not a valid file name"),
        ("mesh name 5000 characters", _mesh_scene("x" * 5000 + ".obj"), "cannot access mesh file"),
        ("mesh path ~nosuchuser/", _mesh_scene("~nosuchuser_wgpu_illum/x.obj"), "mesh file not found: "),
        ("mesh unsupported format", _mesh_scene("m.txt", b"hello"), "unsupported mesh format '.txt'"),
        ("mesh outside the folder (not restricted)", _mesh_scene("../outside.obj", _OBJ), "rendered"),
    ]


def named_cases() -> list[tuple[str, Case, str]]:
    """(what, case, expected): expected is "rendered" or a fragment the error line must hold."""
    return _file_cases() + _field_cases() + _limit_cases() + _mesh_cases()


def bad_input_table() -> list[tuple[str, str, str]]:
    """Run every named case: (what, status, the stderr line with the case folder shortened)."""
    rows = []
    for what, case, expected in named_cases():
        o = run_case(case)
        line = o.stderr.split("\n")[0] if o.status == "rejected" else o.status if o.ok else f"CRASH {o.kind}: {o.detail[:200]}"
        line = re.sub(r"/\S*?/wgpu-illum-fuzz-[^/]+/case/", "", line)
        rows.append((what, o.status, line))
    return rows

