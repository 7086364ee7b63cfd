"""Light-map unwrapping: xatlas in a child process (a crash is an InputError), the chunked unwrap
of large meshes (no overlapping charts), the disk cache (a hit skips xatlas; a corrupt or foreign
file is recomputed), the time limit, progress on stderr and the vectorised texel coverage."""

import time

import numpy as np
import pytest

from wgpu_illum.core.errors import InputError
from wgpu_illum.mesh import lightmap_uv, unwrap_cache, unwrap_run
from wgpu_illum.mesh.lightmap_uv import lightmap_coverage, texel_hits, with_lightmap_uvs
from wgpu_illum.mesh.primitives import make_primitive
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.frame import load_object_assets
from wgpu_illum.scene.files import load_scene


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("WGPU_ILLUM_CACHE_DIR", str(tmp_path / "c"))
    return tmp_path / "c" / "lightmap-uvs"


def _sphere(seg, rings):
    return make_primitive("sphere", {"segments": seg, "rings": rings})


def _no_overlap(m, res=512):
    hits = texel_hits(m.uvs2, m.faces, res, res, strict=True)
    assert hits.max() <= 1                                 # no texel centre inside two charts
    return (hits > 0).mean()


def test_xatlas_crash_is_one_input_error(tmp_path, cache):
    # xatlas segfaults in its chart packing on this sphere; the child dies, this process does not
    lm = tmp_path / "lm.png"
    lm.write_bytes(b"")
    (tmp_path / "s.toml").write_text('[materials.m.lightmap]\npath = "lm.png"\n[[objects]]\nmaterial = "m"\n'
                                     '[objects.primitive]\nkind = "sphere"\nsegments = 8\nrings = 256\n')
    s = load_scene(tmp_path / "s.toml")
    with pytest.raises(InputError) as e:
        load_object_assets(s, 0, s.objects[0], AssetCache(), 4096)
    msg = str(e.value)
    assert msg.startswith(f"{tmp_path / 's.toml'}: objects[0]: light-map unwrapping failed for primitive sphere "
                          "(rings=256, segments=8) (4080 triangles): xatlas crashed (SIGSEGV)"), msg
    assert "\n" not in msg


def test_time_limit(cache, monkeypatch):
    monkeypatch.setattr(unwrap_run, "TIME_LIMIT_S", 0.0)
    with pytest.raises(InputError, match=r"light-map unwrapping failed for the mesh \(12 triangles\): "
                                         r"xatlas ran over 0 s \(stopped\)"):
        with_lightmap_uvs(make_primitive("box"))


def test_cache_hit_skips_xatlas(cache, monkeypatch):
    m = _sphere(24, 12)
    first = with_lightmap_uvs(m)
    assert len(list(cache.glob("*.npz"))) == 1

    def boom(*a, **k):
        raise AssertionError("xatlas ran on a cached mesh")
    monkeypatch.setattr(lightmap_uv, "run_worker", boom)
    again = with_lightmap_uvs(m)
    for a, b in [(first.uvs2, again.uvs2), (first.faces, again.faces), (first.positions, again.positions)]:
        np.testing.assert_array_equal(a, b)
    # another mesh is another key
    with pytest.raises(AssertionError, match="cached mesh"):
        with_lightmap_uvs(_sphere(24, 13))


@pytest.mark.parametrize("damage", ["garbage", "truncated", "foreign", "out_of_range"])
def test_bad_cache_file_is_recomputed(cache, damage):
    m = _sphere(24, 12)
    good = with_lightmap_uvs(m)
    (path,) = cache.glob("*.npz")
    data = path.read_bytes()
    if damage == "garbage":
        path.write_bytes(b"not an npz")
    elif damage == "truncated":
        path.write_bytes(data[: len(data) // 2])
    else:
        with np.load(path) as z:
            d = dict(z)
        if damage == "foreign":
            d["key"] = np.array("0" * 64)
        else:
            d["faces"] = d["faces"] + np.uint32(10 ** 6)
        np.savez(path, **d)
    assert unwrap_cache.load(path.stem, len(m.positions), len(m.faces)) is None
    again = with_lightmap_uvs(m)
    np.testing.assert_array_equal(again.uvs2, good.uvs2)
    assert unwrap_cache.load(path.stem, len(m.positions), len(m.faces)) is not None   # rewritten


def test_chunked_unwrap_has_no_overlap(cache, monkeypatch):
    # the large-mesh path at a small size: chunks of 256 triangles in one atlas, faces in order
    monkeypatch.setattr(lightmap_uv, "SMALL_FACES", 100)
    monkeypatch.setattr(lightmap_uv, "CHUNK_FACES", 256)
    m = _sphere(48, 24)
    u = with_lightmap_uvs(m)
    assert u.faces.shape == m.faces.shape and u.uvs2.min() >= 0 and u.uvs2.max() <= 1
    np.testing.assert_array_equal(u.positions[u.faces], m.positions[m.faces])     # face order kept
    assert _no_overlap(u) > 0.4


def test_folded_chunks_are_split(cache, monkeypatch):
    monkeypatch.setattr(lightmap_uv, "SMALL_FACES", 100)
    monkeypatch.setattr(lightmap_uv, "CHUNK_FACES", 1024)
    real, calls = lightmap_uv.run_worker, []

    def fake(arrays, label):
        calls.append(int(arrays["n"]))
        r = real(arrays, label)
        if len(calls) == 1:
            r["folded"] = np.array([0])
        return r
    monkeypatch.setattr(lightmap_uv, "run_worker", fake)
    u = with_lightmap_uvs(_sphere(32, 16))                      # 960 triangles: one chunk, then 4
    assert calls == [1, lightmap_uv.FOLD_SPLIT]
    _no_overlap(u)


def test_progress_only_for_long_unwraps(cache, monkeypatch, capfd):
    with_lightmap_uvs(make_primitive("box"))
    assert capfd.readouterr().err == ""
    monkeypatch.setattr(unwrap_run, "PROGRESS_AFTER_S", 0.0)
    with_lightmap_uvs(_sphere(8, 8))
    err = capfd.readouterr().err
    assert "wgpu-illum: light-map uvs for the mesh (112 triangles): 0 s" in err and "done in" in err


def _coverage_loop(uvs2, faces, w, h):
    """The per-triangle coverage loop texel_hits replaced (its results must not change)."""
    cov = np.zeros((h, w), bool)
    for tri in uvs2.astype(np.float64)[faces.astype(np.int64)] * np.array([w, h]):
        lo = np.maximum(np.floor(tri.min(0) - 0.5).astype(int), 0)
        hi = np.minimum(np.ceil(tri.max(0) + 0.5).astype(int), [w - 1, h - 1])
        if (hi < lo).any():
            continue
        ys, xs = np.mgrid[lo[1]:hi[1] + 1, lo[0]:hi[0] + 1]
        px, py = xs + 0.5, ys + 0.5
        a, b, c = tri

        def e(p, q):
            return (q[0] - p[0]) * (py - p[1]) - (q[1] - p[1]) * (px - p[0])
        e0, e1, e2 = e(b, c), e(c, a), e(a, b)
        inside = ((e0 >= 0) & (e1 >= 0) & (e2 >= 0)) | ((e0 <= 0) & (e1 <= 0) & (e2 <= 0))
        cov[ys[inside], xs[inside]] = True
    return cov


def test_coverage_is_the_loop_s(cache):
    rng = np.random.default_rng(3)
    m = with_lightmap_uvs(_sphere(16, 8))
    uv = np.concatenate([m.uvs2, rng.uniform(-0.2, 1.2, (30, 2)).astype(np.float32)])
    faces = np.concatenate([m.faces, rng.integers(len(m.uvs2), len(uv), (10, 3))]).astype(np.uint32)
    for w, h in [(64, 64), (37, 91), (300, 20)]:
        np.testing.assert_array_equal(lightmap_coverage(uv, faces, w, h), _coverage_loop(uv, faces, w, h))


@pytest.mark.slow
def test_65k_triangles_within_the_bound(cache):
    m = _sphere(256, 128)                                      # 65024 triangles (2.4 s measured, 2 cores)
    t = time.perf_counter()
    u = with_lightmap_uvs(m)
    first = time.perf_counter() - t
    t = time.perf_counter()
    with_lightmap_uvs(m)
    cached = time.perf_counter() - t
    assert first < 12 and cached < 0.5, (first, cached)        # targets 5 s and ~0: margin for a shared machine
    assert _no_overlap(u, 1024) > 0.5                          # 0.575 of the atlas measured
