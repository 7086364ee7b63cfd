"""bench --raycast (bench/raycast.py): its ray sets and one small run of the tables."""

import numpy as np
import pytest

from wgpu_illum.bench import raycast as B


def test_primary_rays_go_through_the_pixel_grid_from_the_eye():
    o, d = B.primary_rays(8, 6)
    assert o.shape == d.shape == (48, 3) and np.allclose(o, B.EYE)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    centre = d[[27, 28, 19, 20]].mean(0)          # the four pixels round the image centre
    aim = np.subtract(B.TARGET, B.EYE)
    assert np.dot(centre / np.linalg.norm(centre), aim / np.linalg.norm(aim)) > 0.999
    assert d[0, 0] < 0 and d[0, 1] > d[-1, 1]    # row 0 is the top row, pixel 0 the left


@pytest.mark.gpu
def test_a_small_run_has_every_table(ctx):
    pytest.importorskip("embreex")
    res = B.run(ctx, size=(32, 32), rays=2000, rounds=1, levels=(2, 3), log=lambda m: None)
    for rows in res["rates"].values():
        assert [(r["rays"], r["query"]) for r in rows] == [("primary", "closest"), ("shadow", "occluded"),
                                                           ("incoherent", "closest"), ("incoherent", "occluded")]
        assert all(r["ours_mrays"] > 0 and r["ratio_embree"] > 0 for r in rows)
        assert all(r["agree_embree"] > 0.99 for r in rows)            # the same work (the peers' own answers)
    assert [r["triangles"] for r in res["builds"]] == [320, 1280]
    assert "ours/Embree" in B.format_rates("x", rows) and "Embree s" in B.format_builds(res["builds"])


def test_agreement_counts_the_same_triangle_or_both_missing():
    from wgpu_illum.core import layout
    ours = layout.zeros("RayRecord", 4)
    ours["hit"] = [1, 1, 0, 1]
    ours["object"] = [0, 1, 0, 1]
    ours["triangle"] = [5, 7, 0, 7]
    # ray 0 the same, ray 1 another object's triangle 7, ray 2 both miss, ray 3 the peer misses
    assert B.agreement(ours, (np.array([0, 0, -1, -1]), np.array([5, 7, -1, -1])), "closest") == 0.5
    assert B.agreement(np.array([True, False]), np.array([True, True]), "occluded") == 0.5
    # Embree's ids over the concatenated triangles: objects of 3 and 2 triangles
    objs = [(None, np.zeros((3, 3)), None), (None, np.zeros((2, 3)), None)]
    obj, tri = B._embree_answer(objs, np.array([0, 2, 3, 4, -1]), "closest")
    assert obj.tolist() == [0, 0, 1, 1, -1] and tri.tolist() == [0, 2, 0, 1, -1]


@pytest.mark.gpu
def test_shadow_rays_start_off_the_surface_and_end_at_the_light(ctx):
    from wgpu_illum.gpu.raycast import SceneBVH
    objs = B.bench_objects()
    bvh = SceneBVH(ctx, objs)
    try:
        o, d = B.primary_rays(24, 24)
        so, sd = B.shadow_rays(bvh, objs, o, d)
        assert 0 < len(so) < len(o)
        np.testing.assert_allclose(so + sd, np.broadcast_to(B.LIGHT, so.shape))
        # the lit side of the sphere sees the light: not every shadow ray is blocked, and none is
        # blocked by its own surface right at the start
        occ = bvh.cast(so, sd, 1.0, "occluded")
        assert 0 < occ.mean() < 1
        h = bvh.cast(so, sd, 1.0)
        assert (h["t"][h["hit"] == 1] > 1e-4).all()
    finally:
        bvh.destroy()


@pytest.mark.gpu
def test_the_peers_answer_as_we_do(ctx):
    """Embree and Mitsuba (where installed) hit the same rays as ours: their rates are of the same work."""
    pytest.importorskip("embreex")
    from wgpu_illum.gpu.raycast import SceneBVH
    objs = B.bench_objects()
    o, d = B.incoherent_rays(3000, seed=2)
    bvh = SceneBVH(ctx, objs)
    try:
        ours = bvh.cast(o, d, 1e30)["hit"] == 1
        t = bvh.cast(o, d, 1e30)["t"]
    finally:
        bvh.destroy()
    embree = B._embree(objs).run(o.astype(np.float32), d.astype(np.float32)) >= 0
    assert (ours == embree).mean() > 0.999
    mitsuba = B._mitsuba(objs)
    if mitsuba is None:
        pytest.skip("mitsuba not installed (the bench extra)")
    mt = mitsuba(o.astype(np.float32), d.astype(np.float32), 1e30, "closest")
    mhit = np.isfinite(mt)
    assert (ours == mhit).mean() > 0.999
    both = ours & mhit
    np.testing.assert_allclose(mt[both], t[both] * np.linalg.norm(d[both], axis=1), rtol=1e-4)
