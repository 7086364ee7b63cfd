"""Notebooks (issue 16): a RenderResult and a Scene show themselves as PNG images, and the example
notebook examples/gltf_scene.ipynb runs from top to bottom (nbclient, a fresh kernel)."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _decode_png(data: bytes) -> np.ndarray:
    """(H, W, 4) uint8 of an unfiltered 8-bit RGBA PNG (what png_bytes writes)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, size = 8, b"", None
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        assert zlib.crc32(kind + body) == struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])[0]
        if kind == b"IHDR":
            size = struct.unpack(">II", body[:8])
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    w, h = size
    rows = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + 4 * w)
    assert (rows[:, 0] == 0).all()
    return rows[:, 1:].reshape(h, w, 4)


def test_png_bytes_are_the_png_writers_pixels(tmp_path):
    from wgpu_illum.images.write import png_bytes, read_image, write_image
    rgba = np.random.default_rng(3).uniform(0, 1, (5, 7, 4)).astype(np.float32)
    write_image(tmp_path / "a.png", rgba)
    via_file = np.round(read_image(tmp_path / "a.png") * 255).astype(np.uint8)
    assert np.array_equal(_decode_png(png_bytes(rgba)), via_file)


@pytest.mark.gpu
def test_render_result_and_scene_repr_png(renderer):
    import wgpu_illum as wi
    scene = wi.Scene(objects=[wi.Object(primitive="sphere")], lights=[wi.PointLight()],
                     output=wi.Output(width=24, height=16))
    res = renderer.render_frame(scene)
    img = _decode_png(res._repr_png_())
    assert img.shape == (16, 24, 4) and img[8, 12, :3].max() > 100 and img[0, 0, :3].max() == 0
    assert np.array_equal(_decode_png(scene._repr_png_()), img)


@pytest.mark.slow
@pytest.mark.gpu
def test_example_notebook_runs():
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(ROOT / "examples" / "gltf_scene.ipynb", as_version=4)
    nbclient.NotebookClient(nb, timeout=120, kernel_name="python3",
                            resources={"metadata": {"path": str(ROOT / "examples")}}).execute()
    pngs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if "image/png" in o.get("data", {})]
    assert len(pngs) == 3                              # the Scene, the RenderResult, the framed render
