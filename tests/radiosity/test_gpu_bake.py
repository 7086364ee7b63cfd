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

from wgpu_illum.radiosity import gather as G
from wgpu_illum.radiosity import texels as T
from wgpu_illum.core import enums, layout
from wgpu_illum.reference import radiosity as R

UV_QUAD = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def quad_objects(tris, rho, emission):
    """Each pair of triangles [p00, p10, p11], [p00, p11, p01] (R.grid_quad at 1 x 1) as one bake
    object with uv2 = (s, t) along its edges."""
    out = []
    for f in range(len(tris) // 2):
        a, b = tris[2 * f], tris[2 * f + 1]
        pos = np.array([a[0], a[1], a[2], b[2]])
        out.append(G.BakeObject(pos, np.array([[0, 1, 2], [0, 2, 3]], np.uint32), UV_QUAD, np.eye(4),
                                np.asarray(rho[f], np.float64), np.asarray(emission[f], np.float64)))
    return out


def texels_of(objects, side):
    return [T.object_texels(i, o.positions, o.faces, o.uvs2, o.model, side, side) for i, o in enumerate(objects)]


def no_lights():
    return layout.zeros("Light", 0)


def test_furnace_on_the_gpu_is_exact(ctx):
    tris, _ = R.box_inside([0, 0, 0], [2, 1.5, 1], 1)
    objs = quad_objects(tris, [[0.5, 0.7, 0.9]] * 6, [[0.25, 0.25, 0.25]] * 6)
    r = G.bake_texels(ctx, objs, texels_of(objs, 8), no_lights(), rays=32, bounces=3)
    rho = np.array([0.5, 0.7, 0.9])
    exact = 0.25 * (1 + rho + rho ** 2 + rho ** 3 + rho ** 4)     # the emitters' light is direct (bounce 0)
    np.testing.assert_allclose(r.colour, np.broadcast_to(exact, r.colour.shape), rtol=1e-12)
    assert r.bounces == 3 and r.rays == 32
    assert r.stderr.max() < 1e-15                     # every ray saw the same colour


def _room():
    room, block = R.box_inside([0, 0, 0], [2, 2, 2], 1)[0], R.box_outside([0.6, 0.3, 0.7], [1.3, 1.0, 1.2], 1)[0]
    wall = [0.7, 0.7, 0.7]
    # box faces: -x, +x, -y (floor), +y (ceiling), -z, +z
    rho = [[0.6, 0.1, 0.1], [0.1, 0.6, 0.1], wall, wall, wall, wall] + [[0.5, 0.5, 0.5]] * 6
    emission = [[0, 0, 0]] * 3 + [[0.4, 0.4, 0.4]] + [[0, 0, 0]] * 8
    light = layout.zeros("Light", 1)
    light["kind"] = enums.LIGHT_POINT
    light["position"] = [0.5, 1.6, 1.5]
    light["diffuse"] = [1.5, 1.4, 1.2]
    light["attenuation"] = [0.0, 0.0, 1.0]
    return room, block, np.array(rho, np.float64), np.array(emission, np.float64), light


def _twin(room, block, rho, emission, light, n):
    parts = [R.grid_quad(t[0], t[1] - t[0], t[2] - t[1], n, n) for t in room[::2]]
    parts += [R.grid_quad(t[0], t[1] - t[0], t[2] - t[1], 1, 1) for t in block[::2]]
    mesh = R.join(*parts)
    per_face = np.concatenate([np.full(n * n, f) for f in range(6)] + [np.arange(6, 12)])
    ff = R.form_factors(mesh, order=2, occluders=block)
    d = R.direct(mesh, light, order=2, occluders=block)
    return R.solve(ff, rho[per_face], emission[per_face], d).light_all


def _to_coarse(fine, n):
    """Twin values at 2n x 2n patches per room face to n x n (area means), the block unchanged."""
    room = fine[:6 * 4 * n * n].reshape(6, 2 * n, 2 * n, 3)
    coarse = room.reshape(6, n, 2, n, 2, 3).mean((2, 4)).reshape(-1, 3)
    return np.concatenate([coarse, fine[6 * 4 * n * n:]])


@pytest.mark.slow
def test_gpu_bake_agrees_with_the_twin(ctx):
    room, block, rho, emission, light = _room()
    objs = quad_objects(np.concatenate([room, block]), rho, emission)
    side, n = 16, 2
    r = G.bake_texels(ctx, objs, texels_of(objs, side), light, rays=64, bounces=64, residual=1e-7)
    assert r.stopped is None and r.residual <= 1e-7
    twin_n = _twin(room, block, rho, emission, light, n)
    twin_2n = _to_coarse(_twin(room, block, rho, emission, light, 2 * n), n)
    # GPU texels to twin patches: texel (x, y) of face f lies in patch (x n // side, y n // side)
    gpu, var = np.zeros_like(twin_n), np.zeros_like(twin_n)
    count = np.zeros(len(twin_n))
    for f, (tx, light_f, se_f) in enumerate(zip(r.texels, r.per_object(r.light), r.per_object(r.stderr))):
        x, y = tx.index % side, tx.index // side
        pid = f * n * n + (x * n // side) * n + (y * n // side) if f < 6 else np.full(len(x), 6 * n * n + (f - 6))
        np.add.at(gpu, pid, light_f)
        np.add.at(var, pid, se_f ** 2)
        np.add.at(count, pid, 1)
    gpu /= count[:, None]
    sigma = np.sqrt(var) / count[:, None]
    bound = 3 * np.abs(twin_n - twin_2n) + 4 * sigma + 1e-4 * np.abs(twin_n)
    ratio = np.abs(gpu - twin_n) / bound
    assert ratio.max() <= 1.0, (ratio.max(), np.unravel_index(ratio.argmax(), ratio.shape))
    # and the bound is not vacuous: well under the values themselves
    assert np.median(bound / np.abs(twin_n)) < 0.2


def test_no_bounce_is_direct_light_only_and_casts_no_gathering_rays(ctx):
    tris, _ = R.box_inside([0, 0, 0], [1, 1, 1], 1)
    objs = quad_objects(tris, [[0.5, 0.5, 0.5]] * 6, [[0.25, 0.25, 0.25]] + [[0, 0, 0]] * 5)
    r = G.bake_texels(ctx, objs, texels_of(objs, 4), no_lights(), rays=64, bounces=0)
    assert r.rays == 0 and r.bounces == 0
    np.testing.assert_array_equal(r.light, r.direct)
    # the emitter's light on the opposite face: its closed-form form factor to the whole face
    # (unit squares at distance 1: Howell's 0.1998) on average over the face's texels
    opposite = r.per_object(r.direct)[1]
    assert opposite.mean() == pytest.approx(0.25 * R.howell_parallel(1, 1, 1), rel=0.02)
