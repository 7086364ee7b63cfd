"""Soft-shadow and ray-traced samples as bench axes (bench/gi_axes.py, issue 14): the converged
visibility reference against the twin's own sphere-light average, and a small run."""

from __future__ import annotations

import numpy as np
import pytest

from wgpu_illum.bench import gi_axes as ga
from wgpu_illum.core import enums
from wgpu_illum.reference.shadows import visibility_from


def _ground_points(n, seed=0):
    rng = np.random.default_rng(seed)
    xz = rng.uniform(-3.0, 0.5, (n, 2))
    return np.stack([xz[:, 0], np.full(n, -1.0 + 1e-6), xz[:, 1]], -1)


def test_the_reference_samples_the_gpus_disk_and_its_closed_forms_agree():
    """With the same sample count, the reference's sampling is the twin's sphere-light average over
    a closed-form sphere occluder (the same disk, basis and pattern); its closed-form V = 0 / 1 are
    what sampling everything gives."""
    light = (2.5, 3.0, 2.5)
    p = _ground_points(400)
    on = np.zeros(len(p), bool)
    rec = {"kind": enums.LIGHT_POINT, "shadow_samples": 64, "radius": ga.LIGHT_RADIUS}

    def occluded(o, d, t):
        return ga._segment_hits_sphere(o, o + d * np.asarray(t)[..., None], *ga.SPHERE)
    twin = visibility_from(rec, p, np.broadcast_to(np.asarray(light, float), p.shape), occluded)
    v, sampled = ga.converged_visibility(p, on, light, ga.LIGHT_RADIUS, n_ref=64)
    assert sampled.any() and (~sampled).any()
    assert 0 < ((v > 0) & (v < 1)).sum() and (v == 0).any() and (v == 1).any()
    np.testing.assert_array_equal(v, twin)
    # where the closed form decided, 4096 samples agree with it
    v2, _ = ga.converged_visibility(p[~sampled], on[~sampled], light, ga.LIGHT_RADIUS, n_ref=4096)
    dense = np.array([ga.converged_visibility(p[i:i + 1], on[i:i + 1], light, ga.LIGHT_RADIUS, n_ref=4096)[0][0]
                      for i in np.flatnonzero(~sampled)[:40]])
    np.testing.assert_array_equal(v2[:40], v[~sampled][:40])
    assert set(np.unique(dense)) <= {0.0, 1.0}


def test_points_on_the_sphere_see_what_is_above_their_tangent_plane():
    light = np.array([1.0, 5.0, 0.0])
    p = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    v, s = ga.converged_visibility(p, np.ones(3, bool), light, ga.LIGHT_RADIUS, n_ref=1024)
    # the light's centre in the tangent plane of (1, 0, 0): half its disk above
    assert v[0] == 1.0 and v[2] == 0.0 and 0.45 < v[1] < 0.55 and list(s) == [False, True, False]


@pytest.mark.slow
@pytest.mark.gpu
def test_soft_shadow_error_falls_with_samples(renderer):
    gi = ga.measure(renderer, None, size=(40, 40), rounds=1, warmup=0, soft=(1, 16), rt=(1,))
    soft = {p["samples"]: p for p in gi["points"] if p["kind"] == "soft"}
    assert gi["reference"]["penumbra_pixels"] > 10
    assert soft[16]["err"]["rms"] < 0.6 * soft[1]["err"]["rms"], soft
    rt1 = next(p for p in gi["points"] if p["kind"] == "raytrace")
    # the ray tracer's primary hits re-shaded in float64: rounding only (reshade's bound is ~1e-6 here)
    assert rt1["err_ref"]["rms"] < 1e-5
    assert any("soft" in line for line in ga.table_lines(gi))
