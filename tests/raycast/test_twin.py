"""The float64 twin of raycast.wgsl (reference/raycast.py): known answers of the watertight test,
the open interval (0, t_max), both windings, watertightness on a closed mesh, the origin offset,
and the one-line messages for bad inputs."""

import numpy as np
import pytest

from wgpu_illum.core.errors import InputError
from wgpu_illum.core.rays import check_objects, check_rays
from wgpu_illum.mesh.primitives import icosphere
from wgpu_illum.reference import raycast as R

TRI = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])


def test_known_hit_t_and_barycentrics():
    o = np.array([[0.25, 0.5, 2.0], [0.25, 0.5, -3.0]])
    d = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 2.0]])
    h = R.ray_closest(o, d, 10.0, TRI)
    assert h["hit"].tolist() == [1, 1]                    # both windings
    np.testing.assert_allclose(h["t"], [2.0, 1.5], rtol=1e-15)
    np.testing.assert_allclose(h["b1"], 0.25, rtol=1e-15)
    np.testing.assert_allclose(h["b2"], 0.5, rtol=1e-15)


def test_t_max_and_zero_are_open_ends():
    o = np.array([[0.25, 0.25, 1.0]] * 3)
    d = np.array([[0.0, 0.0, -1.0]] * 3)
    assert R.ray_occluded(o, d, [0.999, 1.0, 1.001], TRI).tolist() == [False, False, True]
    # a ray starting on the triangle (t = 0) does not hit it, in either direction
    assert not R.ray_occluded(np.array([[0.25, 0.25, 0.0]] * 2), np.array([[0, 0, 1.0], [0, 0, -1.0]]), 5.0, TRI).any()


def test_misses_outside_and_on_degenerate_triangles():
    o = np.array([[1.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
    d = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    assert R.ray_closest(o, d, 10.0, TRI)["hit"].tolist() == [0, 1]       # vertex 0 itself is inside
    line = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]])
    assert not R.ray_occluded(np.array([[0.5, 0.0, 1.0]]), np.array([[0.0, 0.0, -1.0]]), 10.0, line).any()


def test_closest_of_several_and_ids():
    tris = np.concatenate([TRI + [0, 0, -2.0], TRI, TRI + [0, 0, -1.0]])
    h = R.ray_closest([[0.2, 0.2, 1.0]], [[0, 0, -1.0]], 10.0, tris, ids=np.array([[5, 0], [6, 1], [7, 2]]))
    assert (h["object"][0], h["triangle"][0], h["t"][0]) == (6, 1, 1.0)


def test_no_ray_escapes_a_closed_mesh_through_its_vertices_and_edges():
    p, f = icosphere(2)
    p = p.astype(np.float32).astype(np.float64)
    tris = p[f.astype(np.int64)]
    edges = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), 1), axis=0)
    targets = np.concatenate([p, (p[edges[:, 0]] + p[edges[:, 1]]) / 2])
    for o in ([0.0, 0.0, 0.0], [0.1, -0.2, 0.3]):
        origin = np.broadcast_to(o, targets.shape)
        assert R.ray_occluded(origin, targets - origin, 10.0, tris).all()
        assert R.ray_closest(origin, targets - origin, 10.0, tris)["hit"].all()


def test_ray_offset_moves_by_ulps_away_from_the_origin_and_by_a_step_near_it():
    p = np.array([[1.0, -1.0, 1e5], [1e-3, 0.0, -1e-3]])
    n = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    q = R.ray_offset(p, n)
    assert q[0, 0] == np.nextafter(np.float32(1.0), np.float32(2), dtype=np.float32) + 255 * np.spacing(np.float32(1.0))
    assert q[0, 1] == -1.0 and q[0, 2] == np.float32(1e5)                 # n = 0 there: unchanged
    assert q[1, 1] == 1.0 / 65536 and q[1, 0] == np.float64(np.float32(1e-3))


@pytest.mark.parametrize("args, field", [
    (([[0, 0, 0]], [[0, 0, 0]], 1.0), "dirs"),
    (([[0, 0, np.nan]], [[0, 0, 1]], 1.0), "origins"),
    (([[0, 0, 0]], [[0, 0, 1]], 0.0), "t_max"),
    (([[0, 0, 0]], [[0, 0, 1]], [1.0, 2.0]), "t_max"),
])
def test_bad_rays_are_one_line_errors(args, field):
    with pytest.raises(InputError) as e:
        check_rays(*args)
    assert e.value.field == field and "\n" not in str(e.value) and str(e.value).startswith("<raycast>")


@pytest.mark.parametrize("obj, field", [
    ((np.zeros((3, 2)), [[0, 1, 2]], np.eye(4)), "objects[0].positions"),
    ((np.zeros((3, 3)), [[0, 1, 3]], np.eye(4)), "objects[0].triangles"),
    ((np.zeros((3, 3)), [[0, 1, 2]], np.zeros((4, 4))), "objects[0].model"),
])
def test_bad_objects_are_one_line_errors(obj, field):
    with pytest.raises(InputError) as e:
        check_objects([obj])
    assert e.value.field == field and "\n" not in str(e.value)


def test_a_ray_that_hits_a_triangle_enters_its_box_even_when_the_box_is_flat():
    rng = np.random.default_rng(4)
    n = 3000
    tri = rng.normal(size=(n, 3, 3))
    tri[: n // 2, :, 2] = 0.5                          # axis-aligned triangles: boxes of zero thickness
    tri = tri.astype(np.float32).astype(np.float64)
    target = np.einsum("nj,njc->nc", rng.dirichlet([1, 1, 1], n), tri)
    o = rng.normal(size=(n, 3)) * 4
    d = target - o
    lo, hi = tri.min(1), tri.max(1)
    t, bmin = R.pair_hit(o, d, tri)
    assert (bmin >= 0).all() and np.allclose(t, 1.0)  # each ray hits its triangle at t = 1
    assert (R.box_entry(lo, hi, o, d, 2.0) >= 0).all()
    # missed when beyond t_max or behind the origin
    assert (R.box_entry(lo, hi, o, d, 1e-3) < 0).mean() > 0.99
    assert (R.box_entry(lo, hi, o + 3 * d, d, 10.0) < 0).mean() > 0.99
