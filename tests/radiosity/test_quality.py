"""Light-map quality (radiosity/quality.py): floor texels that straddle the base of a block have their
centre under it; without the push they are dark (the shadow ray starts inside the block) and
bilinear filtering spreads that darkness outside the block (the dark halo).  With it, each such
sample moves out past the block's side, inside its own texel, and is lit; texels wholly under the
block and texels in the open stay where they were."""

import numpy as np

from wgpu_illum.radiosity import gather as G
from wgpu_illum.radiosity.checks import quad_objects, texels_of
from wgpu_illum.core import enums, layout
from wgpu_illum.reference import radiosity as R


HALF = 0.65          # the block's half side: texel centres at +-0.625 lie under it, 40% of their square outside
SIDE = 16            # texels per side of the 4 x 4 floor: 0.25 units each


def _scene():
    floor = R.grid_quad([-2, 0, -2], [0, 0, 4], [4, 0, 0], 1, 1)[0]          # normal +y
    block = R.box_outside([-HALF, 0, -HALF], [HALF, 1, HALF], 1)[0]
    objs = quad_objects(np.concatenate([floor, block]), [[0.5] * 3] * 7, [[0.0] * 3] * 7)
    light = layout.zeros("Light", 1)
    light["kind"] = enums.LIGHT_DIRECTIONAL
    light["direction"] = [0.0, 1.0, 0.0]                                   # towards the light: straight up
    light["diffuse"] = [4.0, 4.0, 4.0]
    light["attenuation"] = [1.0, 0.0, 0.0]
    return objs, light


def test_samples_under_a_block_are_pushed_out_and_lit(ctx):
    objs, light = _scene()
    tx = texels_of(objs, SIDE)
    off = G.bake_texels(ctx, objs, tx, light, bounces=0, push=False)
    on = G.bake_texels(ctx, objs, tx, light, bounces=0)
    p = tx[0].position                                                     # the floor's texel centres
    m = np.maximum(np.abs(p[:, 0]), np.abs(p[:, 2]))
    rim = np.isclose(m, 0.625)                                             # under the block, partly outside
    inner, outer = m < 0.5, m > HALF
    n = tx[0].count
    d_off, d_on = off.per_object(off.direct)[0], on.per_object(on.direct)[0]
    moved, q = on.pushed[:n], on.samples[:n]
    assert rim.sum() == 20 and (d_off[rim] == 0).all()                   # the dark halo's texels
    assert moved[rim].all() and (d_on[rim].min(1) > 0).all()
    qm = np.maximum(np.abs(q[rim, 0]), np.abs(q[rim, 2]))
    assert (qm > HALF).all()                                               # out past the block's side
    assert (np.abs(q[rim] - p[rim]).max(1) <= 0.125 * np.sqrt(2) + 1e-9).all()   # within the texel
    assert not moved[inner].any() and not moved[outer].any()
    np.testing.assert_array_equal(d_on[outer], d_off[outer])
