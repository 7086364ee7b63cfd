"""The float64 radiosity twin (reference/radiosity.py) against closed forms: Howell's parallel and
perpendicular rectangles, the furnace (B = E / (1 - rho)) with and without an occluder, a point
light over a plane (direct only, texel by texel), and the bounce count and residual of gathering.

The form factors' outer integral is a midpoint rule on sub-triangles, error O(h^2): halving h
(order s -> 2s) divides the error by about 4, so |F_2s - F| <= |F_2s - F_s| / 3 (Richardson); the
tests allow |F_2s - F_s| / 2, i.e. any convergence faster than a factor 3 per halving."""

import numpy as np
import pytest

from wgpu_illum.radiosity.checks import point_light
from wgpu_illum.reference import radiosity as R

NONE = np.zeros((0, 3, 3))


def _rect_ff(a, b, order):
    """F between two rectangles (tris, groups) given as patch grids, each rectangle one patch."""
    m = R.PatchMesh(np.concatenate([a[0], b[0]]), np.repeat([0, 1], [len(a[0]), len(b[0])]))
    return R.form_factors(m, order=order, occluders=NONE)[0, 1]


@pytest.mark.parametrize("a,b,c", [(1.0, 1.0, 1.0), (0.1, 0.1, 1.0), (10.0, 10.0, 1.0), (2.0, 0.5, 1.0)])
def test_parallel_rectangles_match_howell(a, b, c):
    exact = R.howell_parallel(a, b, c)
    lo = R.grid_quad([0, 0, 0], [a, 0, 0], [0, b, 0], 2, 2)
    hi = R.grid_quad([0, 0, c], [0, b, 0], [a, 0, 0], 2, 2)          # facing down
    f1, f2 = _rect_ff(lo, hi, 4), _rect_ff(lo, hi, 8)
    assert abs(f2 - exact) <= abs(f2 - f1) / 2 + 1e-12, (f1, f2, exact)


@pytest.mark.parametrize("w,h", [(1.0, 1.0), (0.2, 1.0), (1.0, 0.2), (3.0, 2.0)])
def test_perpendicular_rectangles_match_howell(w, h):
    exact = R.howell_perpendicular(1.0, w, h)
    floor = R.grid_quad([0, 0, 0], [0, 0, w], [1, 0, 0], 2, 2)       # y = 0, normal +y, z in [0, w]
    wall = R.grid_quad([0, 0, 0], [1, 0, 0], [0, h, 0], 2, 2)        # z = 0, normal +z, y in [0, h]
    f1, f2 = _rect_ff(floor, wall, 8), _rect_ff(floor, wall, 16)
    assert abs(f2 - exact) <= abs(f2 - f1) / 2 + 1e-12, (f1, f2, exact)
    # reciprocity: A_1 F_12 = A_2 F_21
    back = R.howell_perpendicular(1.0, h, w)
    assert w * exact == pytest.approx(h * back, rel=1e-12)


def test_howell_reference_values():
    # the catalogue's tabulated values for unit squares
    assert R.howell_parallel(1, 1, 1) == pytest.approx(0.1998, abs=1e-4)
    assert R.howell_perpendicular(1, 1, 1) == pytest.approx(0.2000, abs=1e-4)


def test_furnace_closed_box():
    mesh = R.PatchMesh(*R.box_inside([0, 0, 0], [1, 2, 1.5], 2))
    ff = R.form_factors(mesh, order=2)
    assert np.abs(R.row_defect(ff)).max() < 1e-12
    n = mesh.count
    rho = np.tile([0.5, 0.8, 0.9], (n, 1))
    e = np.full((n, 3), 0.25)
    sol = R.solve(ff, rho, e, np.zeros((n, 3)))
    np.testing.assert_allclose(sol.colour, e / (1 - rho), rtol=1e-12)


def test_furnace_with_occluder_within_the_row_defect_bound():
    """A closed box with a closed block inside: B = E / (1 - rho) still; visibility by rays makes
    the row sums s_i = 1 - delta_i inexact, and |B_i - E/(1-rho)| <= rho max|delta| B / (1 - rho)
    bounds the error (C = E + rho F C with C = B + e gives |e| <= rho |delta| B + rho |e|).
    Without visibility the row sums exceed 1 by the block's share."""
    room = R.box_inside([0, 0, 0], [2, 2, 2], 2)
    block = R.box_outside([0.7, 0.0001, 0.7], [1.3, 0.8, 1.3], 1)
    mesh = R.join(room, block)
    ff = R.form_factors(mesh, order=2, vis_order=2)
    delta = np.abs(R.row_defect(ff)).max()
    assert delta < 0.025                              # measured 0.018 (0.034 at vis_order 1, 0.008 at 3)
    no_vis = R.form_factors(mesh, order=2, occluders=NONE)
    assert R.row_defect(no_vis).min() < -0.05
    rho, e = 0.6, 0.3
    n = mesh.count
    sol = R.solve(ff, np.full((n, 3), rho), np.full((n, 3), e), np.zeros((n, 3)))
    b = e / (1 - rho)
    assert np.abs(sol.colour - b).max() <= rho * delta * b / (1 - rho) * (1 + 1e-9)


def test_point_light_over_a_plane_texel_by_texel():
    """L_dir(x) = I h / d^3 at each point (f_rad = 1/d^2), and its patch mean is I Omega / A, the
    rectangle's solid angle from the light (int cos / d^2 dA = Omega)."""
    h, intensity = 0.7, np.array([2.0, 1.0, 0.5])
    light = point_light([0.3, 0.2, h], intensity)
    tris, groups = R.grid_quad([-1, -1, 0], [2, 0, 0], [0, 2, 0], 4, 4)
    mesh = R.PatchMesh(tris, groups)
    x = R.sample_points(tris, 3).reshape(-1, 3)
    got = R.direct_at_points(x, np.tile([0, 0, 1.0], (len(x), 1)), light, tris)
    pos = light["position"][0].astype(np.float64)                     # the f32 record's values
    intensity = light["diffuse"][0].astype(np.float64)
    d = np.linalg.norm(x - pos, axis=1)
    np.testing.assert_allclose(got, intensity * (pos[2] / d ** 3)[:, None], rtol=1e-12)
    omega = np.bincount(groups, weights=R.solid_angle(pos, tris))
    area = R.patch_areas(mesh)
    exact = intensity * (omega / area)[:, None]
    d4, d8 = R.direct(mesh, light, order=4), R.direct(mesh, light, order=8)
    assert (np.abs(d8 - exact) <= np.abs(d8 - d4) / 2 + 1e-12).all()
    # below the plane the light does not reach it
    assert not R.direct_at_points(x, np.tile([0, 0, 1.0], (len(x), 1)), point_light([0, 0, -1], intensity), tris).any()


def test_shadow_rays_block_direct_light():
    light = point_light([0, 0, 2.0], np.ones(3), attenuation=(1.0, 0.0, 0.0))
    floor = R.grid_quad([-2, -2, 0], [4, 0, 0], [0, 4, 0], 1, 1)[0]
    blocker = R.grid_quad([-0.5, -0.5, 1.0], [0, 1, 0], [1, 0, 0], 1, 1)[0]
    x = np.array([[0.0, 0.0, 0.0], [1.9, 0.0, 0.0]])
    n = np.tile([0, 0, 1.0], (2, 1))
    lit = R.direct_at_points(x, n, light, np.concatenate([floor, blocker]))
    assert lit[0].max() == 0.0 and lit[1].min() > 0


def test_gathering_bounces_converge_to_the_dense_solution():
    mesh = R.PatchMesh(*R.box_inside([0, 0, 0], [1, 1, 1], 2))
    ff = R.form_factors(mesh, order=2)
    n = mesh.count
    rho = np.full((n, 3), 0.5)
    e = np.zeros((n, 3))
    e[0] = 1.0
    dense = R.solve(ff, rho, e, np.zeros((n, 3)))
    zero = R.gather(ff, rho, e, np.zeros((n, 3)), 0)
    np.testing.assert_array_equal(zero.light_all, 0.0)                # no bounce: direct only
    one = R.gather(ff, rho, e, np.zeros((n, 3)), 1)
    np.testing.assert_allclose(one.light_indirect, ff @ e, rtol=1e-15)
    conv = R.gather(ff, rho, e, np.zeros((n, 3)), 64, residual=1e-12, area=R.patch_areas(mesh))
    assert conv.bounces < 64 and conv.residual <= 1e-12
    np.testing.assert_allclose(conv.colour, dense.colour, rtol=1e-10)
    np.testing.assert_allclose(conv.light_all, dense.light_all, rtol=1e-10)
    # each bounce shrinks the residual by about rho (row sums 1)
    r2 = R.gather(ff, rho, e, np.zeros((n, 3)), 2, area=R.patch_areas(mesh)).residual
    r3 = R.gather(ff, rho, e, np.zeros((n, 3)), 3, area=R.patch_areas(mesh)).residual
    assert 0.3 < r3 / r2 < 0.7


def test_sample_points_are_equal_area_centroids():
    tri = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
    for s in (1, 2, 5):
        p = R.sample_points(tri, s)
        assert p.shape == (1, s * s, 3)
        np.testing.assert_allclose(p[0].mean(0), [1 / 3, 1 / 3, 0], atol=1e-15)
