"""pygfx's glTF loader against ours on the same file (issue 16): framing, lit side, spot cone and
brightness agree within the loose thresholds of wgpu_illum/bench/gltf_peer.py.  Needs the bench
extra (pygfx, gltflib); skips without it."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from wgpu_illum.bench.gltf_peer import THRESHOLDS, compare, pygfx_fov

ROOT = Path(__file__).resolve().parents[2]


def test_pygfx_fov_spans_the_mean_of_width_and_height():
    assert pygfx_fov(0.8, 1.0) == pytest.approx(math.degrees(0.8))
    # pygfx: height = 2 size / (1 + aspect), size = 2 tan(fov / 2): the vertical half-angle comes back
    fov = pygfx_fov(0.8, 4 / 3)
    assert math.tan(math.radians(fov) / 2) * 2 / (1 + 4 / 3) == pytest.approx(math.tan(0.4))


@pytest.mark.slow
@pytest.mark.gpu
def test_pygfx_renders_the_same_file_alike(renderer, tmp_path):
    pytest.importorskip("pygfx")
    pytest.importorskip("gltflib")
    from wgpu_illum.bench.gltf_peer import side_by_side
    img, figures, notes = side_by_side(ROOT / "assets" / "scenes" / "lit.glb", (160, 120), tmp_path, renderer)
    assert img.shape == (360, 320, 4)
    assert any("decay" in n for n in notes) and any("outer" in n for n in notes)
    assert figures["pass"] == {"framing": True, "lit_side": True, "floor": True, "spot": True}, figures


def test_compare_fails_a_shifted_image():
    import numpy as np
    img = np.zeros((40, 40, 4), np.uint8)
    img[10:30, 10:30] = (40, 60, 200, 255)            # a blue square, brighter at the top right
    img[10:20, 20:30] = (120, 160, 255, 255)
    shifted = np.roll(img, 8, axis=1)
    figures = compare({("ours", k): img for k in ("all", "spot", "point")}
                      | {("pygfx", k): shifted for k in ("all", "spot", "point")})
    assert figures["framing_iou"] < THRESHOLDS["framing_iou"] and not figures["pass"]["framing"]
    assert not figures["pass"]["spot"] and figures["pass"]["lit_side"]        # shifted, lit from the same side
