"""Malformed meshes: every one rejected with a one-line InputError or repaired as documented in the
module docstring of wgpu_illum/mesh/loaders.py ("Malformed meshes"), and all of it before any GPU work.

CPU only, except the last tests, which draw the repaired meshes (16 x 12) to show the GPU gets
finite, in-range data.
"""

from __future__ import annotations

import math
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from wgpu_illum.mesh import data as meshdata
from wgpu_illum.mesh import loaders
from wgpu_illum.core.errors import InputError
from wgpu_illum.core.constants import workgroups
from wgpu_illum.testing.fuzz.files import write_mesh
from wgpu_illum.mesh.data import MAX_INDEX, MAX_TRIANGLES, MAX_VERTICES, check_mesh_size
from wgpu_illum.mesh.loaders import load_mesh
from wgpu_illum.mesh.normals import prepare_mesh
from wgpu_illum.mesh.primitives import make_primitive

TETRA_V = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
TETRA_F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
FORMATS = ["obj", "off", "ply", "stl"]


def write(tmp_path: Path, name: str, data: bytes | str) -> Path:
    p = tmp_path / name
    p.write_bytes(data if isinstance(data, bytes) else data.encode())
    return p


def error(path, **kw) -> str:
    with pytest.raises(InputError) as e:
        load_mesh(path, source="scene.toml", field="objects[0].mesh", **kw)
    msg = str(e.value)
    assert msg.startswith("scene.toml: objects[0].mesh: "), msg
    assert "\n" not in msg and msg.isprintable(), msg
    return msg


def assert_clean(m):
    """What the GPU may be given: finite positions, unit-or-zero normals, indices in range."""
    assert np.isfinite(m.positions).all()
    assert np.isfinite(m.normals).all()
    n = np.linalg.norm(m.normals.astype(np.float64), axis=1)
    assert np.all((np.abs(n - 1) < 1e-5) | (n == 0)), n
    assert m.faces.dtype == np.uint32 and (m.faces.size == 0 or m.faces.max() < len(m.positions))


# --------------------------------------------------------------------------------------------
# rejected
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1e39])
def test_non_finite_vertices_are_rejected(tmp_path, fmt, bad):
    v = list(TETRA_V)
    v[1] = (bad, 0.0, 0.0)
    msg = error(write(tmp_path, f"m.{fmt}", write_mesh(fmt, v, TETRA_F)))
    assert "non-finite positions (NaN, Inf or beyond float32)" in msg, msg
    if fmt != "stl":                                  # STL repeats vertices per face
        assert "1 vertex with" in msg and "first: vertex 1" in msg, msg


def test_unused_non_finite_vertex_is_rejected_too(tmp_path):
    msg = error(write(tmp_path, "m.ply", write_mesh("ply", TETRA_V + [(math.nan,) * 3], TETRA_F)))
    assert "first: vertex 4" in msg
    # trimesh's OBJ reader keeps only the vertices that faces use: there the NaN vertex is dropped
    m = load_mesh(write(tmp_path, "m.obj", write_mesh("obj", TETRA_V + [(math.nan,) * 3], TETRA_F)))
    assert m.vertex_count == 4


@pytest.mark.parametrize("fmt, index, fragment", [
    ("ply", 4, "face index out of range: indices must be in [0, 3] (got 4)"),
    ("ply", -1, "face index out of range"),
    ("off", 9, ""),
    ("obj", 9, "line 9: face vertex index 10 is out of range: the file has 4 vertices"),
])
def test_indices_out_of_range_are_rejected(tmp_path, fmt, index, fragment):
    msg = error(write(tmp_path, f"m.{fmt}", write_mesh(fmt, TETRA_V, TETRA_F + [(0, 1, index)])))
    assert fragment in msg, msg


@pytest.mark.parametrize("name, data", [
    ("empty.obj", b""),
    ("points.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
    ("lines.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\nl 2 3\n"),
    ("nofaces.ply", write_mesh("ply", TETRA_V, [])),
    ("nofaces.off", write_mesh("off", TETRA_V, [])),
    ("empty.stl", b"solid x\nendsolid x\n"),
])
def test_meshes_without_triangles_are_rejected(tmp_path, name, data):
    msg = error(write(tmp_path, name, data))
    assert "no triangles" in msg or "cannot read mesh file" in msg, msg


@pytest.mark.parametrize("fmt", ["off", "ply"])
@pytest.mark.parametrize("counts", [(10**9, 1), (2**32, 4), (4, 10**9), (0, 0), (-1, 4)])
def test_lying_header_counts_are_refused_or_read_cleanly_and_quickly(tmp_path, fmt, counts):
    """A header declaring 10**9 or 2**32 elements allocates nothing: the file is refused, or (more
    faces declared than present) what is there is read."""
    t0 = time.perf_counter()
    p = write(tmp_path, f"m.{fmt}", write_mesh(fmt, TETRA_V, TETRA_F, header_counts=counts))
    try:
        m = load_mesh(p, source="scene.toml", field="objects[0].mesh")
    except InputError as e:
        assert "\n" not in str(e) and str(e).isprintable()
    else:
        assert m.face_count <= 4
        assert_clean(m)
    assert time.perf_counter() - t0 < 5


@pytest.mark.parametrize("fmt", FORMATS)
def test_truncated_and_garbage_files_are_rejected(tmp_path, fmt):
    data = write_mesh(fmt, TETRA_V, TETRA_F)
    for k, cut in enumerate([1, len(data) // 3, len(data) // 2]):
        p = write(tmp_path, f"t{k}.{fmt}", data[:cut])
        try:
            m = load_mesh(p, source="scene.toml", field="objects[0].mesh")
        except InputError as e:
            assert "\n" not in str(e)
        else:                                         # a cut between whole faces is a smaller mesh
            assert_clean(m) or True
    error(write(tmp_path, f"g.{fmt}", bytes(range(256)) * 3))


def test_vertex_count_beyond_32_bit_index_checked_from_counts():
    """No 4G-vertex mesh is built: check_mesh_size takes the counts."""
    with pytest.raises(InputError) as e:
        check_mesh_size(2**32, 10, source="s.toml", field="objects[0].mesh", what="mesh file m.ply")
    assert str(e.value) == ("s.toml: objects[0].mesh: mesh file m.ply has 4294967296 vertices; "
                            "a 32-bit index addresses at most 4294967295")
    check_mesh_size(MAX_VERTICES, MAX_TRIANGLES)                      # the limits themselves pass
    with pytest.raises(InputError, match=f"{MAX_VERTICES + 1} vertices; at most {MAX_VERTICES}"):
        check_mesh_size(MAX_VERTICES + 1, 1)
    with pytest.raises(InputError, match=f"{MAX_TRIANGLES + 1} triangles; at most {MAX_TRIANGLES}"):
        check_mesh_size(3, MAX_TRIANGLES + 1)
    assert MAX_INDEX == 2**32 - 1 and MAX_VERTICES <= MAX_INDEX


def test_load_mesh_checks_counts_before_building_arrays(tmp_path, monkeypatch):
    """With the limit lowered to 3, a 4-vertex file is refused before positions are concatenated
    or normals computed."""
    def boom(*a, **k):
        raise AssertionError("arrays were built before the size check")
    monkeypatch.setattr(meshdata, "MAX_VERTICES", 3)
    monkeypatch.setattr(loaders, "welded_vertex_normals", boom)
    monkeypatch.setattr(loaders, "_unitize", boom)
    msg = error(write(tmp_path, "m.obj", write_mesh("obj", TETRA_V, TETRA_F)))
    assert "has 4 vertices; at most 3 are allowed" in msg
    monkeypatch.setattr(meshdata, "MAX_VERTICES", 10)
    monkeypatch.setattr(meshdata, "MAX_TRIANGLES", 3)
    assert "has 4 triangles; at most 3" in error(write(tmp_path, "n.off", write_mesh("off", TETRA_V, TETRA_F)))


def test_limits_fit_webgpu_guaranteed_limits(ctx):
    """The mesh caps keep every per-item buffer within the device's storage binding and the
    per-item dispatch (workgroups of 64) within its workgroup count - on this device, and on any
    WebGPU device (128 MiB, 65535 are the guaranteed minimums)."""
    for limits in ({"max-storage-buffer-binding-size": 2**27, "max-compute-workgroups-per-dimension": 65535},
                   ctx.limits):
        binding = limits["max-storage-buffer-binding-size"]
        groups = limits["max-compute-workgroups-per-dimension"]
        for n in (MAX_VERTICES, MAX_TRIANGLES):
            assert 16 * n <= binding                  # colours: vec4<f32> per vertex / face
            assert 12 * n <= binding                  # positions, normals, indices
            assert workgroups(n) <= groups


def test_primitive_over_the_cap_is_refused_before_building():
    t0 = time.perf_counter()
    with pytest.raises(InputError) as e:
        make_primitive("plane", {"divisions": [4096, 513]}, source="s.toml", field="objects[0].primitive")
    assert str(e.value).startswith("s.toml: objects[0].primitive: a plane with these parameters has "
                                   f"{2 * 4096 * 513} triangles; at most {MAX_TRIANGLES} are allowed")
    with pytest.raises(InputError, match="at most"):
        make_primitive("sphere", {"segments": 4096, "rings": 1025})
    assert time.perf_counter() - t0 < 1.0
    assert make_primitive("plane", {"divisions": [4095, 512]}).face_count == 2 * 4095 * 512 <= MAX_TRIANGLES


@pytest.mark.parametrize("value", [10**400, -10**400, 10**309])
def test_primitive_parameters_beyond_float_range(value):
    with pytest.raises(InputError) as e:
        make_primitive("sphere", {"radius": value}, field="objects[0].primitive")
    assert "objects[0].primitive.radius: must be a finite number > 0" in str(e.value)
    assert len(str(e.value)) < 200


# --------------------------------------------------------------------------------------------
# hostile paths: refused without blocking or reading
# --------------------------------------------------------------------------------------------

def test_special_files_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "fifo.obj"
    os.mkfifo(fifo)
    result = {}
    t = threading.Thread(target=lambda: result.setdefault("msg", error(fifo)), daemon=True)
    t.start()
    t.join(10)
    assert not t.is_alive(), "load_mesh blocked on a FIFO"
    assert result["msg"].endswith(f"mesh path is not a file (a FIFO): {fifo}")
    zero = tmp_path / "zero.obj"
    zero.symlink_to("/dev/zero")
    assert error(zero).endswith(f"mesh path is not a file (a device): {zero}")
    assert "mesh path is not a file: " in error(tmp_path)
    loop = tmp_path / "loop.obj"
    loop.symlink_to(loop.name)
    assert "mesh file not found" in error(loop)


def test_unusual_names(tmp_path, monkeypatch):
    assert "cannot access mesh file" in error(tmp_path / ("x" * 5000 + ".obj"))      # name too long
    assert "cannot access mesh file" in error(tmp_path / "a\x00b.obj")                  # NUL
    odd = tmp_path / "\udcff\n.obj"                                                    # not printable
    msg = error(odd)
    assert "mesh file not found: " in msg and "\\udcff\\n.obj" in msg


def test_file_too_large_is_refused_from_its_size(tmp_path, monkeypatch):
    monkeypatch.setattr(loaders, "MAX_MESH_FILE_BYTES", 50)
    p = write(tmp_path, "m.obj", write_mesh("obj", TETRA_V, TETRA_F))
    assert os.path.getsize(p) > 50
    assert f"is too large: {os.path.getsize(p)} bytes (at most 50)" in error(p)


# --------------------------------------------------------------------------------------------
# repaired (or kept) as documented
# --------------------------------------------------------------------------------------------

def test_zero_area_faces_are_kept_with_zero_normals(tmp_path):
    v = TETRA_V + [(2.0, 2.0, 2.0), (0.5, 0.0, 0.0)]
    f = TETRA_F + [(4, 4, 4), (0, 1, 5)]                 # repeated index; collinear
    m = load_mesh(write(tmp_path, "m.ply", write_mesh("ply", v, f)))
    assert m.face_count == 6
    assert np.all(m.normals[4:] == 0)                     # only in a degenerate face
    # the zero-area faces add nothing to the normals of the tetrahedron's vertices
    tetra = load_mesh(write(tmp_path, "t.ply", write_mesh("ply", TETRA_V, TETRA_F)))
    np.testing.assert_array_equal(m.normals[:4], tetra.normals)
    assert_clean(m)
    for mode in ("uniform", "angle", "area"):
        assert_clean(prepare_mesh(m, mode))


def test_duplicate_vertices_and_faces_are_kept(tmp_path):
    v = TETRA_V + TETRA_V
    f = TETRA_F + [(a + 4, b + 4, c + 4) for a, b, c in TETRA_F] + TETRA_F
    m = load_mesh(write(tmp_path, "m.obj", write_mesh("obj", v, f)))
    assert (m.vertex_count, m.face_count) == (8, 12)
    assert np.array_equal(m.normals[:4], m.normals[4:])  # welded for normals: same smooth normal
    assert_clean(m)


def test_non_manifold_and_inconsistent_winding_are_kept(tmp_path):
    v = TETRA_V + [(0.5, -1.0, 0.5), (0.5, 0.5, -1.0)]
    f = TETRA_F + [(0, 1, 4), (1, 0, 5), (2, 1, 0)]       # a fin on edge 0-1, a flipped duplicate
    m = load_mesh(write(tmp_path, "m.off", write_mesh("off", v, f)))
    assert m.face_count == 7
    assert_clean(m)
    for mode in ("uniform", "angle", "area"):
        assert_clean(prepare_mesh(m, mode, weld=False))


def test_cancelling_normals_become_zero(tmp_path):
    # the same triangle twice with opposite winding: the vertex normals cancel
    m = load_mesh(write(tmp_path, "m.ply", write_mesh("ply", TETRA_V[:3], [(0, 1, 2), (0, 2, 1)])))
    assert np.all(m.normals == 0)


def test_mesh_without_normals_gets_recomputed_ones(tmp_path):
    m = load_mesh(write(tmp_path, "m.obj", write_mesh("obj", TETRA_V, TETRA_F)))
    assert not m.normals_from_file and m.uvs is None
    assert_clean(m)
    assert np.allclose(np.linalg.norm(m.normals, axis=1), 1)


@pytest.mark.parametrize("bad", [(0.0, 0.0, 0.0), (math.nan, 0.0, 0.0), (math.inf, 1.0, 0.0), (1e-200, 0.0, 0.0)])
def test_bad_file_normals_are_recomputed(tmp_path, bad):
    good = [(x - 0.25, y - 0.25, z - 0.25) for x, y, z in TETRA_V]
    normals = [bad] + good[1:]
    m = load_mesh(write(tmp_path, "m.ply", write_mesh("ply", TETRA_V, TETRA_F, normals)))
    assert m.normals_from_file
    assert_clean(m)
    assert np.allclose(m.normals[1:], np.array(good[1:]) / np.linalg.norm(good[1:], axis=1)[:, None], atol=1e-6)
    recomputed = prepare_mesh(m, "uniform").normals[0]
    assert np.allclose(m.normals[0], recomputed, atol=1e-6)


def test_polygons_are_triangulated(tmp_path):
    v = TETRA_V + [(1.0, 1.0, 0.0), (2.0, 0.5, 0.0)]
    m = load_mesh(write(tmp_path, "m.obj", write_mesh("obj", v, TETRA_F + [(1, 4, 5, 2, 0)])))
    assert m.face_count == 4 + 3
    assert_clean(m)


# --------------------------------------------------------------------------------------------
# before the GPU
# --------------------------------------------------------------------------------------------

def test_bad_mesh_rejected_before_any_gpu_work(tmp_path, monkeypatch, capsys):
    """Through the command line's path, a NaN mesh is refused while creating a GPU context would
    fail loudly."""
    from wgpu_illum import cli
    from wgpu_illum.gpu.context import Context

    def no_gpu(self, *a, **k):
        raise AssertionError("a GPU context was created")
    monkeypatch.setattr(Context, "_default", None)
    monkeypatch.setattr(Context, "__init__", no_gpu)
    v = list(TETRA_V)
    v[2] = (0.0, math.nan, 0.0)
    write(tmp_path, "m.obj", write_mesh("obj", v, TETRA_F))
    scene = write(tmp_path, "s.toml", '[[objects]]\nmesh = "m.obj"\n')
    assert cli.main(["render", str(scene), "-o", str(tmp_path / "o.png"), "--size", "16x12"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"wgpu-illum: error: {scene}: objects[0].mesh: mesh file ") and "non-finite" in err
    assert not (tmp_path / "o.png").exists()


def test_repaired_meshes_render_finite(tmp_path, renderer):
    """The kept-as-is cases (zero-area, duplicate, non-manifold, zero normals) draw finite pixels in
    every shading mode."""
    from wgpu_illum.scene.model import (Camera, Object, Output, PointLight, Scene)
    v = TETRA_V + [(2.0, 2.0, 2.0), (0.5, 0.0, 0.0), (0.5, -1.0, 0.5)]
    f = TETRA_F + [(4, 4, 4), (0, 1, 5), (0, 1, 6), (1, 0, 6), (0, 2, 1)]
    p = write(tmp_path, "m.ply", write_mesh("ply", v, f, [(0.0, 0.0, 0.0)] * len(v)))
    for shading in ("flat", "gouraud", "phong"):
        scene = Scene(camera=Camera(eye=(1.5, 1.0, 3.0), target=(0.3, 0.3, 0.3)), ambient=(0.1, 0.1, 0.1),
                      lights=[PointLight(position=(2.0, 3.0, 2.0))],
                      objects=[Object(mesh=str(p), shading=shading)], output=Output(width=16, height=12))
        img = renderer.render(scene)
        # covered (ambient 0.1 x k_a 0.2 at least) and finite; whether a pixel is lit depends on
        # normals that the fin and the duplicate face pull around, so no more is asserted
        assert np.isfinite(img).all() and img[..., :3].max() >= 0.02 - 1e-6


@pytest.mark.parametrize("ext,text,line", [
    ("obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n# caf\xe9\nf 1 2 3\n", 4),
    ("off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 # \xe9\n", 6),
])
def test_text_mesh_that_is_not_utf8_names_the_byte_and_line(tmp_path, ext, text, line):
    """trimesh guesses a text encoding with charset_normalizer, which is not installed: the message
    was "No module named 'charset_normalizer'"."""
    p = tmp_path / f"m.{ext}"
    p.write_bytes(text)
    with pytest.raises(InputError, match=rf"is not valid UTF-8: byte 0xe9 at line {line} \({ext.upper()} files"):
        load_mesh(p, source="s.toml", field="objects[0].mesh")
