"""Mitsuba 3 as the outside reference (wgpu_illum/bench/mitsuba.py): the Cornell box's direct light
(our bake with 0 bounces: the point light and the area light, ray-cast shadows) against Mitsuba's
path tracer at max_depth 2, pixel by pixel over the pixels inside one object.  The bound: three
times Mitsuba's own noise (two renders with different seeds: rms(m1 - m2) / sqrt(2) per render,
/ sqrt(2) again for their mean) plus our texel discretisation (first order in the texel size, so
about |ours_8 - ours_4| at 8 texels per unit).  Skips where Mitsuba cannot be installed."""

from pathlib import Path

import numpy as np
import pytest

import wgpu_illum as wi
from wgpu_illum.bench.mitsuba import compare, interior, mitsuba_scene

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.gpu
@pytest.mark.slow
def test_direct_light_matches_mitsuba(tmp_path):
    mi = pytest.importorskip("mitsuba", reason="Mitsuba 3 is not installed (pip install mitsuba, the bench "
                             "extra): no outside reference")
    mi.set_variant("scalar_rgb")
    scene = wi.load_scene(ROOT / "assets/scenes/cornell.toml").with_overrides(width=48, height=48)
    r = wi.Renderer()
    ours = {}
    for res in (4.0, 8.0):
        wi.bake(scene, tmp_path / f"r{res}", bounces=0, resolution=res)
        frame = r.render_frame(wi.load_scene(tmp_path / f"r{res}" / "baked.toml").with_overrides(width=48, height=48),
                               visibility=True)
        ours[res] = frame.color[..., :3].astype(np.float64)
    same = interior(frame.visibility)
    d = mitsuba_scene(mi, scene, tmp_path, 64, 2)
    m1, m2 = (np.asarray(mi.render(mi.load_dict(d), seed=s), np.float64)[..., :3] for s in (0, 1))
    ref = (m1 + m2) / 2
    noise = compare(m1, m2, same) / np.sqrt(2) / np.sqrt(2)
    disc = compare(ours[8.0], ours[4.0], same)
    err = compare(ours[8.0], ref, same)
    assert err <= 3 * (noise + disc), (err, noise, disc)
    assert err < 0.2                                      # and the bound is not vacuous
