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


def test_texels_behind_a_surface_are_filled_from_their_valid_neighbours(ctx):
    """A one-sided rug 0.02 over the floor (facing up), lit straight from above: the floor
    texels under it see its back in every gathering ray (gather.py BACKFACE), so they are left
    out of the map and dilation fills them from the lit texels around (run.py light_map_image).
    Lookups on the visible floor within a texel of the rug's edge then read the lit value D
    exactly (every lit floor texel has the same direct light and the ring's mean of equal values
    is that value); keeping the dark texels under the rug (the old map) gives about
    (1 - 0.46) D there."""
    from wgpu_illum.radiosity.run import light_map_image
    floor = R.grid_quad([-2, 0, -2], [0, 0, 4], [4, 0, 0], 1, 1)[0]
    rug = R.grid_quad([-1, 0.02, -1], [0, 0, 2], [2, 0, 0], 1, 1)[0]
    objs = quad_objects(np.concatenate([floor, rug]), [[0.5] * 3] * 2, [[0.0] * 3] * 2)
    light = _scene()[1]
    tx = texels_of(objs, SIDE)
    r = G.bake_texels(ctx, objs, tx, light, rays=16, bounces=1)
    p = tx[0].position
    under = np.maximum(np.abs(p[:, 0]), np.abs(p[:, 2])) < 1.0
    valid = r.per_object(r.valid)[0]
    assert not valid[under].any() and valid[~under].all()
    d = r.per_object(r.direct)[0]
    lit = d[~under, 0].max()
    assert lit > 0 and np.ptp(d[~under, 0]) == 0
    img = light_map_image(tx[0], d, valid)
    old = light_map_image(tx[0], d)
    # floor uv2 = (s, t): s along edge_u (z), t along edge_v (x); x just outside the rug's +x edge
    x, z = 1.01, np.linspace(-0.6, 0.6, 7)
    u, v = (z + 2) / 4, np.full_like(z, (x + 2) / 4)

    def look(im):
        fx, fy = u * SIDE - 0.5, v * SIDE - 0.5
        i, j = np.floor(fx).astype(int), np.floor(fy).astype(int)
        a, b = fx - i, fy - j
        return ((1 - a) * (1 - b) * im[j, i, 0] + a * (1 - b) * im[j, i + 1, 0]
                + (1 - a) * b * im[j + 1, i, 0] + a * b * im[j + 1, i + 1, 0])
    np.testing.assert_allclose(look(img), lit, rtol=1e-6)
    assert (look(old) < 0.6 * lit).all()


def test_direct_light_at_the_interpolated_normal(ctx):
    """A smooth sphere's texels take the lights' diffuse term at their interpolated vertex normal
    (texels.py ``shading``), as the renderer's Phong shading does, not at their triangle's normal
    (which baked a faceted map: every face one shade).  A directional light of intensity 4:
    D = 4 max(n_s . l, 0), to float32 rounding of cs_shade_points."""
    from wgpu_illum.mesh.lightmap_uv import with_lightmap_uvs
    from wgpu_illum.mesh.primitives import make_primitive
    from wgpu_illum.radiosity.texels import object_texels
    m = with_lightmap_uvs(make_primitive("sphere", {"segments": 16, "rings": 8}))
    obj = G.BakeObject(m.positions, m.faces, m.uvs2, np.eye(4), np.full(3, 0.5), np.zeros(3), m.normals)
    tx = [object_texels(0, m.positions, m.faces, m.uvs2, np.eye(4), 32, 32, m.normals)]
    light = _scene()[1]
    r = G.bake_texels(ctx, [obj], tx, light, bounces=0, push=False)
    ns, ng = tx[0].shading, tx[0].normal
    lit = ns[:, 1] > 0.05
    np.testing.assert_allclose(r.direct[lit, 0], 4 * ns[lit, 1], rtol=1e-5)
    assert np.abs(4 * ng[lit, 1] - 4 * ns[lit, 1]).max() > 0.05        # the faceted map was this far off
