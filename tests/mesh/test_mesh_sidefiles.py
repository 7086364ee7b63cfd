"""The files a mesh pulls in (glTF buffers, an OBJ's mtllib and its maps) under the scene's path
policy, and the format checks made before trimesh parses (GLB chunks, binary STL size, OBJ face
indices, a name without extension): issue 13, rows 2, 3, 10, 16-19.  CPU only."""

from __future__ import annotations

import base64
import json
import os
import struct
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from wgpu_illum.core.errors import InputError
from wgpu_illum.core.paths import PathPolicy
from wgpu_illum.mesh import gltf as gltf_mod
from wgpu_illum.mesh import loaders, sidefiles
from wgpu_illum.mesh.loaders import load_mesh
from wgpu_illum.testing.fuzz.files import write_mesh
from test_robust_mesh import error  # noqa: E402 - the one-line mesh error check both mesh suites use

V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], np.uint16)
UV_IN, UV_OUT = np.full((4, 2), 0.25, np.float32), np.full((4, 2), 0.75, np.float32)
OBJ = write_mesh("obj", [tuple(map(float, v)) for v in V], [tuple(map(int, f)) for f in F]).decode()


def in_time(fn, seconds=10):
    """fn() run in a thread: its result, failing the test when it blocks."""
    out = {}
    t = threading.Thread(target=lambda: out.setdefault("r", fn()), daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), "blocked"
    return out.get("r")


def write_gltf(path: Path, uvs_uri: str, extra: dict | None = None, n_buffers: int = 0):
    """A one-primitive tetrahedron: positions and indices in a data URI, TEXCOORD_0 in buffer 1
    (``uvs_uri``), no material (so trimesh drops the uvs and the TEXCOORD reader gives them)."""
    pos, idx = V.tobytes(), F.tobytes()
    js = {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
          "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 2}, "indices": 1}]}],
          "buffers": [{"uri": "data:application/octet-stream;base64," + base64.b64encode(pos + idx).decode(),
                       "byteLength": len(pos + idx)}, {"uri": uvs_uri, "byteLength": 32}]
          + [{"uri": f"b{k}.bin", "byteLength": 32} for k in range(n_buffers)],
          "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(pos)},
                          {"buffer": 0, "byteOffset": len(pos), "byteLength": len(idx)},
                          {"buffer": 1, "byteOffset": 0, "byteLength": 32}],
          "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                         "min": [0, 0, 0], "max": [1, 1, 1]},
                        {"bufferView": 1, "componentType": 5123, "count": 12, "type": "SCALAR"},
                        {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"}]}
    js.update(extra or {})
    path.write_text(json.dumps(js))
    return path


@pytest.fixture
def folders(tmp_path):
    """(scene folder, its policy in restricted mode): an outside folder beside it holds
    secret.bin (uvs 0.75), the scene folder a decoy of the same name (uvs 0.25)."""
    scene, outside = tmp_path / "scene", tmp_path / "outside"
    scene.mkdir()
    outside.mkdir()
    (outside / "secret.bin").write_bytes(UV_OUT.tobytes())
    (scene / "secret.bin").write_bytes(UV_IN.tobytes())
    return scene, PathPolicy(scene, True)


# ----- row 2: glTF buffers ---------------------------------------------------------------------

def test_gltf_buffer_outside_the_folder_is_refused_in_restricted_mode(folders):
    scene, strict = folders
    p = write_gltf(scene / "esc.gltf", "../outside/secret.bin")
    msg = error(p, policy=strict)
    assert "buffers[1].uri '../outside/secret.bin' resolves to " in msg and "outside" in msg, msg
    assert "restricted mode reads only files inside the scene folder" in msg, msg
    assert "move the file into the scene folder" in msg and "FilePathResolver" not in msg, msg
    # not restricted: the scene's own rule (any path), and the file named - never the decoy
    np.testing.assert_array_equal(load_mesh(p).uvs, UV_OUT)


def test_gltf_buffer_inside_the_folder_is_read_in_restricted_mode(folders):
    scene, strict = folders
    (scene / "sub").mkdir()
    p = write_gltf(scene / "sub" / "m.gltf", "../secret.bin")      # up from the mesh, still inside
    np.testing.assert_array_equal(load_mesh(p, policy=strict).uvs, UV_IN)


def test_gltf_buffer_device_is_refused_in_every_mode(folders):
    scene, strict = folders
    (scene / "zero").write_bytes(UV_IN.tobytes())                   # decoy of the base name
    p = write_gltf(scene / "z.gltf", "/dev/zero")
    assert "buffers[1].uri '/dev/zero' (/dev/zero): not a regular file (a device)" in error(p)
    assert "resolves to '/dev/zero', outside" in error(p, policy=strict)
    (scene / "link.bin").symlink_to("/dev/zero")                   # a link inside the folder
    p = write_gltf(scene / "l.gltf", "link.bin")
    assert "not a regular file (a device)" in error(p)
    assert "resolves to '/dev/zero', outside" in error(p, policy=strict)


def test_gltf_buffer_fifo_and_missing(folders):
    scene, strict = folders
    os.mkfifo(scene / "f.bin")
    assert "not a regular file (a FIFO)" in in_time(lambda: error(write_gltf(scene / "f.gltf", "f.bin"), policy=strict))
    assert "buffers[1].uri 'nope.bin' (" in error(write_gltf(scene / "n.gltf", "nope.bin"))
    assert "not found" in error(write_gltf(scene / "n.gltf", "nope.bin"))
    assert "only relative file paths" in error(write_gltf(scene / "h.gltf", "http://example.invalid/x.bin"))


def test_mesh_and_side_files_share_one_byte_cap(folders, monkeypatch):
    scene, _ = folders
    p = write_gltf(scene / "m.gltf", "big.bin")
    (scene / "big.bin").write_bytes(bytes(4000))
    monkeypatch.setattr(loaders, "MAX_MESH_FILE_BYTES", os.path.getsize(p) + 3000)
    msg = error(p)
    assert f"buffers[1].uri 'big.bin' is too large: the mesh file and the files it names may hold " \
           f"{os.path.getsize(p) + 3000} bytes together ({os.path.getsize(p)} before this one)" in msg, msg


def test_side_file_count_is_bounded(folders):
    scene, _ = folders
    for k in range(sidefiles.MAX_SIDE_FILES):
        (scene / f"b{k}.bin").write_bytes(bytes(32))
    p = write_gltf(scene / "m.gltf", "secret.bin", n_buffers=sidefiles.MAX_SIDE_FILES)
    assert f"more than {sidefiles.MAX_SIDE_FILES} files named" in error(p)


def test_resolver_returns_only_the_checked_files(folders):
    scene, _ = folders
    side = sidefiles.SideFiles(scene / "m.gltf", None, 10**6, 0, lambda m: pytest.fail(m))
    assert side.read("secret.bin", "buffers[0].uri", required=True) == UV_IN.tobytes()
    r = side.resolver()
    assert r["secret.bin"] == UV_IN.tobytes()
    for name in ("./secret.bin", "/x/secret.bin", "../outside/secret.bin"):   # no base-name fallback
        with pytest.raises(FileNotFoundError):
            r.get(name)


# ----- row 3: OBJ mtllib and its maps ----------------------------------------------------------

def test_obj_mtllib_fifo_is_refused_without_blocking(folders):
    scene, strict = folders
    os.mkfifo(scene / "m.mtl")
    p = scene / "m.obj"
    p.write_text("mtllib m.mtl\n" + OBJ)
    for policy in (None, strict):
        msg = in_time(lambda: error(p, policy=policy))
        assert msg.endswith(f"mtllib 'm.mtl' ({scene / 'm.mtl'}): not a regular file (a FIFO)"), msg


def test_obj_mtllib_outside_missing_and_present(folders):
    scene, strict = folders
    (scene.parent / "outside" / "o.mtl").write_text("newmtl a\nKd 1 0 0\n")
    p = scene / "o.obj"
    p.write_text("mtllib ../outside/o.mtl\n" + OBJ)
    assert "mtllib '../outside/o.mtl' resolves to " in error(p, policy=strict)
    assert len(load_mesh(p).faces) == 4
    p.write_text("mtllib missing.mtl\n" + OBJ)                      # as before: loads without it
    assert len(load_mesh(p, policy=strict).faces) == 4


def test_obj_material_maps_are_never_read(folders):
    scene, strict = folders
    os.mkfifo(scene / "tex.png")                                    # reading it would block
    (scene / "m.mtl").write_text("newmtl a\nKd 1 0 0\nmap_Kd tex.png\n")
    p = scene / "m.obj"
    p.write_text("mtllib m.mtl\nusemtl a\n" + OBJ)
    assert len(in_time(lambda: load_mesh(p, policy=strict)).faces) == 4


# ----- row 10: GLB chunks ----------------------------------------------------------------------

def _glb(extra_chunks: bytes = b"", length_delta: int = 0) -> bytes:
    import trimesh
    glb = trimesh.Trimesh(V, F, process=False).export(file_type="glb")
    body = glb[12:] + extra_chunks
    return b"glTF" + struct.pack("<II", 2, 12 + len(body) + length_delta) + body


def test_glb_chunk_count_is_bounded(tmp_path):
    p = tmp_path / "pad.glb"
    p.write_bytes(_glb(bytes(8) * 1_250_000))                      # 10 MB of empty chunks: 17 s before
    t0 = time.perf_counter()
    msg = error(p)
    assert time.perf_counter() - t0 < 2
    assert f"GLB has more than {gltf_mod.MAX_GLB_CHUNKS} chunks" in msg, msg
    p.write_bytes(_glb(bytes(8) * (gltf_mod.MAX_GLB_CHUNKS - 2)))  # JSON + BIN + 14 empty: allowed
    assert len(load_mesh(p).faces) == 4


def test_glb_header_length_and_chunk_overrun(tmp_path):
    p = tmp_path / "m.glb"
    p.write_bytes(_glb(length_delta=100))
    assert "GLB header declares " in error(p) and "the file has " in error(p)
    p.write_bytes(_glb(struct.pack("<II", 1000, 0x004E4942)))
    assert "declares 1000 bytes, past the end" in error(p)


# ----- row 16: binary STL ----------------------------------------------------------------------

def test_binary_stl_count_must_match_its_size(tmp_path):
    p = tmp_path / "big.stl"
    p.write_bytes(bytes(80) + struct.pack("<I", 2**32 - 1) + b"\xff" * 50)
    msg = error(p)
    assert "is neither a binary STL (its header declares 4294967295 triangles, which take 84 + 50 x " \
           "4294967295 = 214748364834 bytes, and the file has 134) nor ASCII STL text" in msg, msg
    assert "charset" not in msg
    p.write_bytes(write_mesh("stl", [tuple(map(float, v)) for v in V], [tuple(map(int, f)) for f in F]))
    assert len(load_mesh(p).faces) == 4


# ----- row 17: OBJ face indices ----------------------------------------------------------------

@pytest.mark.parametrize("face, fragment", [
    ("f 0 1 2", "line 6: face index 0 (vertex): OBJ indices count from 1"),
    ("f 1/0 2/1 3/1", "line 6: face index 0 (texture coordinate)"),
    ("f 1 2 5", "line 6: face vertex index 5 is out of range: the file has 4 vertices (indices 1..4, or -4..-1"),
    ("f -1 -2 -5", "line 6: face vertex index -5 is out of range"),
])
def test_obj_bad_face_index_is_refused_with_its_line(tmp_path, face, fragment):
    p = tmp_path / "m.obj"
    p.write_text("# tetra\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n" + face + "\nf 1 2 3\n")
    msg = error(p)
    assert fragment in msg, msg


def test_obj_negative_indices_still_load(tmp_path):
    p = tmp_path / "m.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf -4 -3 -2\nf -1 -2 -3\n")
    assert len(load_mesh(p).faces) == 2


# ----- row 18: names without an extension ------------------------------------------------------

def test_mesh_without_extension_names_the_formats(tmp_path):
    p = tmp_path / "mesh"
    p.write_text(OBJ)
    msg = error(p)
    assert msg.endswith(f"mesh file {p} has no extension: the format is named by it (one of: obj, ply, "
                        f"stl, off, gltf, glb)"), msg
    assert "has no extension" in error("/etc/passwd")


# ----- the plan passes the scene's policy ------------------------------------------------------

def test_plan_loads_meshes_under_the_scenes_policy(folders):
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.scene.files import load_scene

    scene, _ = folders
    write_gltf(scene / "esc.gltf", "../outside/secret.bin")
    (scene / "s.toml").write_text('[[objects]]\nmesh = "esc.gltf"\n[[lights]]\ntype = "point"\n')
    s = load_scene(scene / "s.toml", restrict_paths=True)
    with pytest.raises(InputError, match=r"objects\[0\]\.mesh: .*buffers\[1\]\.uri '\.\./outside/secret\.bin' resolves"):
        AssetCache().mesh(s, 0, s.objects[0], False)
    s = load_scene(scene / "s.toml")
    mesh, _ = AssetCache().mesh(s, 0, s.objects[0], False)
    np.testing.assert_array_equal(mesh.uvs, UV_OUT)
