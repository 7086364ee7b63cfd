"""The GPU bake (radiosity/gather.py, radiosity/texels.py) against exact answers and its twin.

- The furnace on the GPU: in a closed box every gathering ray hits a texel (a leak or a miss
  would show), and the emitters' direct light (closed-form form factors) sums to E, so after k
  bounces C = E sum_{i <= k + 1} rho^i at every texel, to rounding.
- The twin (reference/radiosity.py, a dense solve on a coarse patch mesh) on a box room with a
  floating block, a point light and an emissive ceiling: per twin patch, the GPU's texel mean
  agrees within a bound from the discretisation (the twin's piecewise-constant patches converge
  O(h): its error at n patches is about 2 |T_n - T_2n|; we allow 3x that) plus the GPU's Monte
  Carlo noise (4 standard errors of the patch mean, from the rays' sample variance).
"""

import numpy as np
import pytest

from wgpu_illum.core import layout
from wgpu_illum.radiosity import checks as C
from wgpu_illum.radiosity import gather as G
from wgpu_illum.radiosity.checks import quad_objects, texels_of
from wgpu_illum.reference import radiosity as R


def test_furnace_on_the_gpu_is_exact(ctx):
    err, bound = C.furnace_gpu(ctx)                   # relative, every texel and channel
    assert err <= bound, err


@pytest.mark.slow
def test_gpu_bake_agrees_with_the_twin(ctx):
    g = C.gpu_against_twin(ctx)
    r = g["result"]
    assert r.stopped is None and r.residual <= 1e-7
    ratio = g["error"] / g["bound"]
    assert ratio.max() <= 1.0, (ratio.max(), np.unravel_index(ratio.argmax(), ratio.shape))
    # and the bound is not vacuous: well under the values themselves
    assert np.median(g["bound"] / np.abs(g["twin"])) < 0.2


def test_no_bounce_is_direct_light_only_and_casts_no_gathering_rays(ctx):
    tris, _ = R.box_inside([0, 0, 0], [1, 1, 1], 1)
    objs = quad_objects(tris, [[0.5, 0.5, 0.5]] * 6, [[0.25, 0.25, 0.25]] + [[0, 0, 0]] * 5)
    r = G.bake_texels(ctx, objs, texels_of(objs, 4), layout.zeros("Light", 0), rays=64, bounces=0)
    assert r.rays == 0 and r.bounces == 0
    np.testing.assert_array_equal(r.light, r.direct)
    # the emitter's light on the opposite face: its closed-form form factor to the whole face
    # (unit squares at distance 1: Howell's 0.1998) on average over the face's texels
    opposite = r.per_object(r.direct)[1]
    assert opposite.mean() == pytest.approx(0.25 * R.howell_parallel(1, 1, 1), rel=0.02)
