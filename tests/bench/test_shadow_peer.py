"""pygfx's shadow maps against our exact shadows (bench/shadow_peer.py, issue 14): the per-pixel
classes on made-up masks, and a small run (skips without pygfx)."""

from __future__ import annotations

import numpy as np
import pytest

from wgpu_illum.bench import shadow_peer as sp


def _disc(n, cx, cy, r):
    y, x = np.mgrid[:n, :n]
    return (x - cx) ** 2 + (y - cy) ** 2 < r * r


def test_a_shifted_outline_reads_as_its_shift_and_a_far_blob_as_acne():
    n = 120
    valid = np.ones((n, n), bool)
    near = np.zeros((n, n), bool)
    ours = _disc(n, 40, 60, 20)
    shifted = _disc(n, 41, 60, 20)          # the outline moved by one pixel
    v = lambda m: np.where(m, 0.0, 1.0)
    c, _ = sp.classify(v(ours), v(shifted), valid, near)
    assert c["acne"] == 0 and c["leak"] == 0
    # a one-pixel shift changes ~2 x 2r pixels (one side gained, one lost) over an outline of ~2 pi r
    assert 0.4 < c["edge_px"] < 1.0, c
    blob = _disc(n, 100, 100, 5)
    c, m = sp.classify(v(ours), v(ours | blob), valid, near)
    assert c["acne"] == int(blob.sum()) and c["edge"] == 0 and c["leak"] == 0
    # the caster's shadow gone near the contact: a leak, counted as peter-panning where near the contact
    near = _disc(n, 40, 60, 8)
    c, _ = sp.classify(v(ours), v(ours & ~_disc(n, 40, 60, 10)), valid, near)
    assert c["leak"] == int((_disc(n, 40, 60, 10)).sum()) and c["peter_panning"] == int(near.sum())


def test_visibility_is_the_lights_share_left():
    U = np.array([[[0.5, 0.2, 0.1, 1.0]]])
    A = np.array([[[0.1, 0.1, 0.1, 1.0]]])
    S = np.array([[[0.2, 0.125, 0.1, 1.0]]])
    v, du, ch = sp.visibility(U, S, A)
    assert ch[0, 0] == 0 and du[0, 0] == pytest.approx(0.4) and v[0, 0] == pytest.approx(0.25)


@pytest.mark.slow
@pytest.mark.gpu
def test_pygfx_shadow_maps_small(renderer, tmp_path):
    """At 96x96 with one 512 map: pygfx's defaults (back faces into the map) agree with our exact
    shadows but for the outline; front faces into the map (cull back, bias 0) is acne, and the
    measure sees it."""
    pytest.importorskip("pygfx")
    pytest.importorskip("matplotlib")
    r = sp.run(renderer, size=(96, 96), map_sizes=(512,), timing=False, variants=(("back", 0.0),))
    by = {(c["light"], c["cull_mode"]): c for c in r["cases"]}
    for light in ("point", "spot"):
        d, b = by[(light, "front")], by[(light, "back")]
        assert d["shadowed_ours"] > 100 and d["judged"] > 1000
        assert d["acne"] == 0 and d["leak"] == 0 and d["edge_px"] < 1.0, d
        assert b["acne"] > 10 * max(d["acne"], 1) and b["acne_frac"] > 0.05, b
    path = sp.picture(r, tmp_path / "p.png")
    assert (tmp_path / "p.png").stat().st_size > 1000 and path.endswith("p.png")
    sp.write_json(r, tmp_path / "p.json")
    assert "_masks" not in (tmp_path / "p.json").read_text()
