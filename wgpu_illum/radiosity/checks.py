"""The radiosity checks shared by the tests and `wgpu-illum conform --suite radiosity`: the twin
against closed forms (Howell's rectangles, the furnace, a point light over a plane), the GPU bake
against the furnace and against its twin on a room with a floating block.  Each case returns
(error, bound); it conforms when error <= bound.  The bounds (tests/radiosity's docstrings):
the twin's midpoint rule converges O(h^2), so |F_2s - F| <= |F_2s - F_s| / 2; the GPU against the
twin within 3 |T_n - T_2n| (the twin's piecewise-constant patches, O(h)) + 4 sigma (the gathering's
standard error) + 1e-4 |T|."""

from __future__ import annotations

import numpy as np

from wgpu_illum.core import enums, layout
from wgpu_illum.radiosity import gather as G
from wgpu_illum.radiosity import texels as T
from wgpu_illum.reference import radiosity as R

UV_QUAD = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
NONE = np.zeros((0, 3, 3))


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


def point_light(pos, intensity, attenuation=(0.0, 0.0, 1.0)) -> np.ndarray:
    """One point Light record."""
    light = layout.zeros("Light", 1)
    light["kind"] = enums.LIGHT_POINT
    light["position"] = pos
    light["diffuse"] = intensity
    light["attenuation"] = attenuation
    return light


def room():
    room, block = R.box_inside([0, 0, 0], [2, 2, 2], 1)[0], R.box_outside([0.6, 0.3, 0.7], [1.3, 1.0, 1.2], 1)[0]
    wall = [0.7, 0.7, 0.7]
    # box faces: -x, +x, -y (floor), +y (ceiling), -z, +z
    rho = [[0.6, 0.1, 0.1], [0.1, 0.6, 0.1], wall, wall, wall, wall] + [[0.5, 0.5, 0.5]] * 6
    emission = [[0, 0, 0]] * 3 + [[0.4, 0.4, 0.4]] + [[0, 0, 0]] * 8
    light = point_light([0.5, 1.6, 1.5], [1.5, 1.4, 1.2])
    return room, block, np.array(rho, np.float64), np.array(emission, np.float64), light


def twin(room, block, rho, emission, light, n):
    parts = [R.grid_quad(t[0], t[1] - t[0], t[2] - t[1], n, n) for t in room[::2]]
    parts += [R.grid_quad(t[0], t[1] - t[0], t[2] - t[1], 1, 1) for t in block[::2]]
    mesh = R.join(*parts)
    per_face = np.concatenate([np.full(n * n, f) for f in range(6)] + [np.arange(6, 12)])
    ff = R.form_factors(mesh, order=2, occluders=block)
    d = R.direct(mesh, light, order=2, occluders=block)
    return R.solve(ff, rho[per_face], emission[per_face], d).light_all


def to_coarse(fine, n):
    """Twin values at 2n x 2n patches per room face to n x n (area means), the block unchanged."""
    room = fine[:6 * 4 * n * n].reshape(6, 2 * n, 2 * n, 3)
    coarse = room.reshape(6, n, 2, n, 2, 3).mean((2, 4)).reshape(-1, 3)
    return np.concatenate([coarse, fine[6 * 4 * n * n:]])


def gpu_against_twin(ctx, side: int = 16, n: int = 2, rays: int = 64) -> dict:
    """The room baked on the GPU (side^2 texels per face) against the twin at n x n patches per
    face: per patch |GPU mean - T_n| and its bound; the bake result for more checks."""
    rm, block, rho, emission, light = room()
    objs = quad_objects(np.concatenate([rm, block]), rho, emission)
    r = G.bake_texels(ctx, objs, texels_of(objs, side), light, rays=rays, bounces=64, residual=1e-7)
    twin_n = twin(rm, block, rho, emission, light, n)
    twin_2n = to_coarse(twin(rm, block, rho, emission, light, 2 * n), n)
    gpu, var = np.zeros_like(twin_n), np.zeros_like(twin_n)
    count = np.zeros(len(twin_n))
    for f, (tx, light_f, se_f) in enumerate(zip(r.texels, r.per_object(r.light), r.per_object(r.stderr))):
        x, y = tx.index % side, tx.index // side     # texel (x, y) of face f lies in patch (x n // side, y n // side)
        pid = f * n * n + (x * n // side) * n + (y * n // side) if f < 6 else np.full(len(x), 6 * n * n + (f - 6))
        np.add.at(gpu, pid, light_f)
        np.add.at(var, pid, se_f ** 2)
        np.add.at(count, pid, 1)
    gpu /= count[:, None]
    sigma = np.sqrt(var) / count[:, None]
    bound = 3 * np.abs(twin_n - twin_2n) + 4 * sigma + 1e-4 * np.abs(twin_n)
    return {"result": r, "error": np.abs(gpu - twin_n), "bound": bound, "twin": twin_n}


def furnace_gpu(ctx) -> tuple[float, float]:
    """A closed box, every face emitting 0.25 with rho (0.5, 0.7, 0.9), 3 bounces: C = E sum_{i<=4} rho^i."""
    tris, _ = R.box_inside([0, 0, 0], [2, 1.5, 1], 1)
    objs = quad_objects(tris, [[0.5, 0.7, 0.9]] * 6, [[0.25, 0.25, 0.25]] * 6)
    r = G.bake_texels(ctx, objs, texels_of(objs, 8), layout.zeros("Light", 0), rays=32, bounces=3)
    rho = np.array([0.5, 0.7, 0.9])
    exact = 0.25 * (1 + rho + rho ** 2 + rho ** 3 + rho ** 4)
    return float(np.abs(r.colour / exact - 1).max()), 1e-12


def howell(kind: str, order: int = 8) -> tuple[float, float]:
    """Unit squares, parallel at distance 1 or perpendicular with a shared edge: |F_2s - exact|
    and |F_2s - F_s| / 2."""
    if kind == "parallel":
        a = R.grid_quad([0, 0, 0], [1, 0, 0], [0, 1, 0], 2, 2)
        b = R.grid_quad([0, 0, 1], [0, 1, 0], [1, 0, 0], 2, 2)
        exact = R.howell_parallel(1, 1, 1)
    else:
        a = R.grid_quad([0, 0, 0], [0, 0, 1], [1, 0, 0], 2, 2)
        b = R.grid_quad([0, 0, 0], [1, 0, 0], [0, 1, 0], 2, 2)
        exact = R.howell_perpendicular(1, 1, 1)
    m = R.PatchMesh(np.concatenate([a[0], b[0]]), np.repeat([0, 1], [len(a[0]), len(b[0])]))
    f1, f2 = (R.form_factors(m, order=o, occluders=NONE)[0, 1] for o in (order // 2, order))
    return abs(f2 - exact), abs(f2 - f1) / 2


def furnace_twin() -> tuple[float, float]:
    """The twin on a closed box: C = E / (1 - rho) to rounding."""
    mesh = R.PatchMesh(*R.box_inside([0, 0, 0], [1, 2, 1.5], 2))
    ff = R.form_factors(mesh, order=2)
    rho = np.tile([0.5, 0.8, 0.9], (mesh.count, 1))
    e = np.full((mesh.count, 3), 0.25)
    sol = R.solve(ff, rho, e, np.zeros((mesh.count, 3)))
    return float(np.abs(sol.colour * (1 - rho) / e - 1).max()), 1e-12


def cases(ctx, progress=None) -> list[dict]:
    """Every check: name, error, bound, ok."""
    out = []
    for name, fn in (("Howell C-11, parallel unit squares at 1", lambda: howell("parallel")),
                     ("Howell C-14, perpendicular unit squares", lambda: howell("perpendicular", 16)),
                     ("twin furnace, closed box", furnace_twin),
                     ("GPU furnace, closed box, 3 bounces", lambda: furnace_gpu(ctx)),
                     ("GPU against the twin, room + block (max err/bound)", lambda: _ratio(ctx))):
        err, bound = fn()
        out.append({"name": name, "error": err, "bound": bound, "ok": bool(err <= bound)})
        if progress:
            progress(f"{name}: error {err:.3g}, bound {bound:.3g}")
    return out


def _ratio(ctx) -> tuple[float, float]:
    g = gpu_against_twin(ctx)
    return float((g["error"] / g["bound"]).max()), 1.0
