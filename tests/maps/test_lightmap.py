"""Light maps: xatlas light-map uvs, dilation, both modes in every shading mode against the twin."""

from pathlib import Path

import numpy as np
import pytest

from wgpu_illum.mesh.lightmap_uv import dilate, lightmap_coverage, with_lightmap_uvs
from wgpu_illum.mesh.primitives import make_primitive
from wgpu_illum.scene.model import (Camera, LightMap, Material, Object, Output, PointLight, Primitive, Scene, Texture, Transform)
from wgpu_illum.scene.files import load_scene

ROOT = Path(__file__).resolve().parents[2]
LM = str(ROOT / "assets" / "textures" / "lightmap.exr")


def test_generated_lightmap_uvs():
    m = make_primitive("box")
    u = with_lightmap_uvs(m)
    assert u.uvs2 is not None and u.uvs2.min() >= 0 and u.uvs2.max() <= 1
    assert u.faces.shape == m.faces.shape
    # the same surface: positions are re-indexed, not moved
    np.testing.assert_array_equal(np.sort(u.positions[u.faces].reshape(-1, 9), 0), np.sort(m.positions[m.faces].reshape(-1, 9), 0))
    assert with_lightmap_uvs(u) is u                     # kept when present


def test_dilation_fills_the_margin():
    m = with_lightmap_uvs(make_primitive("box"))
    cov = lightmap_coverage(m.uvs2, m.faces, 64, 64)
    img = np.zeros((64, 64, 4), np.float32)
    img[cov] = 1.0
    out = dilate(img, cov, 2)
    grown = ~cov & (out[..., 0] > 0)
    assert grown.sum() > 0 and np.allclose(out[grown, 0], 1.0)     # the charts' value, not black
    assert (out[cov] == img[cov]).all()                            # charts untouched


@pytest.mark.parametrize("mode", ["multiply", "add", "add, lights_diffuse = false"])
@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_lightmap_matches_reference(renderer, mode, shading, within_reference):
    """(lights_diffuse = false: the lights shade the object with k_d = 0, the map's term keeps k_d)"""
    tex = Texture(path=str(ROOT / "assets" / "textures" / "checker.png")) if shading == "gouraud" else None
    lm = LightMap(path=LM, mode=mode.split(",")[0], intensity=0.8, lights_diffuse="false" not in mode)
    s = Scene(camera=Camera(eye=(0, 1.0, 3.5)), lights=[PointLight(position=(2, 3, 3))], ambient=(0.1,) * 3,
              materials={"default": Material(k_d=(0.7, 0.6, 0.5), k_s=(0.3,) * 3, n_s=20, texture=tex,
                                             lightmap=lm)},
              objects=[Object(primitive=Primitive("box"), shading=shading, transform=Transform(rotate=(20, 30, 0)))],
              output=Output(width=96, height=72))
    res = renderer.render_frame(s, visibility=True)
    within_reference(res)


def test_lightmap_scene(renderer, within_reference):
    s = load_scene(ROOT / "assets" / "scenes" / "lightmap.toml").with_overrides(width=160, height=90)
    res = renderer.render_frame(s, visibility=True)
    within_reference(res)
    floor = res.visibility[..., 0] == 1
    assert res.color[floor][:, :3].std(0).max() > 0.05              # the baked pools show


def _glb_two_uvs(path):
    """A one-primitive GLB quad with TEXCOORD_0 and TEXCOORD_1 (written by hand: trimesh cannot)."""
    import json
    import struct
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], "<f4")
    nrm = np.tile(np.array([0, 0, 1], "<f4"), (4, 1))
    uv0 = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], "<f4")
    uv1 = uv0 * 0.5 + 0.25
    idx = np.array([0, 1, 2, 1, 3, 2], "<u4")
    blobs = [a.tobytes() for a in (pos, nrm, uv0, uv1, idx)]
    views, off = [], 0
    for b in blobs:
        views.append({"buffer": 0, "byteOffset": off, "byteLength": len(b)})
        off += len(b)
    acc = [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
           {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
           {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"},
           {"bufferView": 3, "componentType": 5126, "count": 4, "type": "VEC2"},
           {"bufferView": 4, "componentType": 5125, "count": 6, "type": "SCALAR"}]
    js = {"asset": {"version": "2.0"}, "buffers": [{"byteLength": off}], "bufferViews": views, "accessors": acc,
          "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2, "TEXCOORD_1": 3},
                                      "indices": 4}]}], "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}], "scene": 0}
    j = json.dumps(js).encode()
    j += b" " * (-len(j) % 4)
    b = b"".join(blobs)
    b += b"\0" * (-len(b) % 4)
    path.write_bytes(struct.pack("<III", 0x46546C67, 2, 28 + len(j) + len(b)) + struct.pack("<II", len(j), 0x4E4F534A)
                     + j + struct.pack("<II", len(b), 0x004E4942) + b)
    return uv1


def test_gltf_second_uv_set_is_used(renderer, tmp_path, within_reference):
    from wgpu_illum.mesh.loaders import load_mesh
    uv1 = _glb_two_uvs(tmp_path / "q.glb")
    m = load_mesh(tmp_path / "q.glb")
    np.testing.assert_array_equal(m.uvs2, uv1)
    assert with_lightmap_uvs(m) is m                              # TEXCOORD_1 kept, no xatlas
    s = Scene(camera=Camera(eye=(0.5, 0.5, 2)), ambient=(1, 1, 1),
              materials={"default": Material(k_a=(1, 1, 1), k_d=(0, 0, 0), lightmap=LightMap(path=LM))},
              objects=[Object(mesh=str(tmp_path / "q.glb"))], output=Output(width=48, height=48))
    res = renderer.render_frame(s, visibility=True)
    np.testing.assert_array_equal(res.plan.objects[0].mesh.uvs2, uv1)
    within_reference(res)


def _dilate_whole_images(img, covered, margin):
    """The dilation written plainly over whole float64 images (the definition dilate() keeps)."""
    out = img.astype(np.float64).copy()
    cov = covered.copy()
    h, w = cov.shape
    for _ in range(margin):
        acc = np.zeros_like(out)
        cnt = np.zeros((h, w))
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dx == dy == 0:
                    continue
                acc += np.roll(np.roll(out * cov[..., None], dy, 0), dx, 1)
                cnt += np.roll(np.roll(cov, dy, 0), dx, 1)
        grow = ~cov & (cnt > 0)
        out[grow] = acc[grow] / cnt[grow][:, None]
        cov = cov | grow
    return out.astype(np.float32)


@pytest.mark.parametrize("seed", range(6))
def test_ring_dilation_equals_the_whole_image_definition(seed):
    """dilate() computes only the ring texels (a 4096^2 light map: 0.6 s and 0.46 GB peak, where
    whole float64 images took 19 s and 2.9 GB): to the bit the same result, charts on the borders
    (the neighbourhood wraps) included."""
    rng = np.random.default_rng(seed)
    h, w = rng.integers(3, 70, 2)
    img = (rng.random((h, w, 4)) * (1e9 if seed % 2 else 1.0)).astype(np.float32)
    cov = rng.random((h, w)) < (0.05, 0.3, 0.7)[seed % 3]
    cov[0, :] |= rng.random(w) < 0.5
    for margin in (0, 1, 2, 5, 40):
        want = _dilate_whole_images(img, cov, margin)
        got = dilate(img, cov, margin)
        assert got.dtype == np.float32 and np.array_equal(got.view(np.uint32), want.view(np.uint32)), margin
