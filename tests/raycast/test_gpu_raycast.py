"""raycast.wgsl on the GPU (gpu/raycast.py SceneBVH) against its float64 twin: closest hits and
occlusion on rays at two transformed objects, watertightness through the vertices and edges of a
closed mesh, moving an object (only the instance records change), ray_offset bit for bit."""

import numpy as np
import pytest

from wgpu_illum.core.constants import RAY_UNFINISHED
from wgpu_illum.core.errors import GPUError, InputError
from wgpu_illum.gpu.raycast import BLAS_LEAF, SceneBVH, object_bvh, ray_offset_gpu
from wgpu_illum.mesh.primitives import icosphere
from wgpu_illum.reference import raycast as R

pytestmark = pytest.mark.gpu


def _scene():
    p, f = icosphere(2)
    m2 = np.eye(4)
    m2[:3, :3] = [[0.5, 0.0, 0.2], [0.0, 0.7, 0.0], [0.0, 0.1, 0.4]]
    m2[:3, 3] = [2.5, 0.3, -0.4]
    return [(p.astype(np.float32), f, np.eye(4)), (p.astype(np.float32), f[::2], m2)]


def _rays_at(objs, n, seed):
    """Rays from outside at random points inside random triangles (away from their edges)."""
    rng = np.random.default_rng(seed)
    tris, ids = R.world_triangles(objs)
    k = rng.integers(0, len(tris), n)
    w = rng.dirichlet([4, 4, 4], n)
    target = np.einsum("nj,njc->nc", w, tris[k])
    o = rng.uniform(-3, 5, (n, 3))
    return o, target - o, tris, ids


def _index(r, ids):
    """Each record's row in the world triangle list."""
    return np.searchsorted(ids[:, 0] * (1 << 32) + ids[:, 1], r["object"].astype(np.int64) * (1 << 32) + r["triangle"])


def _agree(g, r, o, d, tris):
    """Same hits, same triangles, t and barycentrics within the derived bounds (hit_bounds)."""
    assert (g["hit"] == r["hit"]).all()
    h = r["hit"] == 1
    assert (g["object"][h] == r["object"][h]).all() and (g["triangle"][h] == r["triangle"][h]).all()
    dt, db = R.hit_bounds(o[h], d[h], tris[h], moved=r["object"][h] == 1)
    assert (np.abs(g["t"][h] - r["t"][h]) <= dt).all()
    assert (np.abs(g["b1"][h] - r["b1"][h]) <= db).all() and (np.abs(g["b2"][h] - r["b2"][h]) <= db).all()


def test_closest_and_occluded_agree_with_the_twin(ctx):
    objs = _scene()
    o, d, tris, ids = _rays_at(objs, 600, 1)
    bvh = SceneBVH(ctx, objs)
    try:
        g = bvh.cast(o, d, 10.0)
        r = R.ray_closest(o, d, 10.0, tris, ids)
        assert r["hit"].all()
        _agree(g, r, o, d, tris[_index(r, ids)])
        # occlusion up to just before and just after the closest hit (well apart: no band)
        t = r["t"].astype(np.float64)
        assert not bvh.cast(o, d, t * 0.999, "occluded").any()
        assert bvh.cast(o, d, t * 1.001, "occluded").all()
    finally:
        bvh.destroy()


def test_moving_an_object_rewrites_only_its_instance(ctx):
    objs = _scene()
    bvh = SceneBVH(ctx, objs)
    try:
        tri_buffer = bvh._tris
        moved = np.eye(4)
        moved[:3, 3] = [0.0, 4.0, 0.0]
        bvh.update_transforms([objs[0][2], moved])
        assert bvh._tris is tri_buffer
        objs2 = [objs[0], (objs[1][0], objs[1][1], moved)]
        o, d, tris, ids = _rays_at(objs2, 300, 2)
        r = R.ray_closest(o, d, 10.0, tris, ids)
        _agree(bvh.cast(o, d, 10.0), r, o, d, tris[_index(r, ids)])
        with pytest.raises(InputError, match="models"):
            bvh.update_transforms([np.eye(4)])
    finally:
        bvh.destroy()


def test_no_ray_escapes_through_vertices_and_edges(ctx):
    p, f = icosphere(3)
    p = p.astype(np.float32)
    edges = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), 1), axis=0)
    pd = p.astype(np.float64)
    targets = np.concatenate([pd, (pd[edges[:, 0]] + pd[edges[:, 1]]) / 2])
    bvh = SceneBVH(ctx, [(p, f, np.eye(4))])
    try:
        for o in ([0.0, 0.0, 0.0], [0.1, -0.2, 0.3], [-0.5, 0.5, 0.25]):
            origin = np.broadcast_to(np.asarray(o), targets.shape)
            assert bvh.cast(origin, targets - origin, 10.0, "occluded").all()
            assert bvh.cast(origin, targets - origin, 10.0)["hit"].all()
    finally:
        bvh.destroy()


def test_ray_offset_matches_its_twin(ctx):
    rng = np.random.default_rng(3)
    p = (rng.normal(size=(4000, 3)) * 10.0 ** rng.uniform(-4, 6, (4000, 1))).astype(np.float32)
    n = rng.normal(size=(4000, 3))
    n = (n / np.linalg.norm(n, axis=1, keepdims=True)).astype(np.float32)
    g = ray_offset_gpu(ctx, p, n).astype(np.float64)
    r = R.ray_offset(p, n)
    far = np.abs(p) >= 1.0 / 32
    assert far.sum() > 1000 and (~far).sum() > 1000
    assert (g[far] == r[far]).all()                     # integer steps: exact
    # near the origin: p + n / 65536, one f32 rounding of an exact product
    assert (np.abs(g - r)[~far] <= 0.5 * np.spacing(np.abs(r[~far]).astype(np.float32))).all()


def test_empty_scene_hits_nothing(ctx):
    bvh = SceneBVH(ctx, [])
    try:
        assert not bvh.cast([[0, 0, 0]], [[0, 0, 1.0]], 1.0, "occluded").any()
        assert bvh.cast(np.zeros((0, 3)), np.zeros((0, 3)), 1.0).shape == (0,)
    finally:
        bvh.destroy()


@pytest.mark.parametrize("entry, feats", [
    ("render_mesh.wgsl", {"SHADING_PHONG", "HAS_LIGHTS", "NEEDS_NORMALS"}),
    ("cs_shade_mesh.wgsl", {"SHADING_GOURAUD", "HAS_LIGHTS", "NEEDS_NORMALS"}),
    ("cs_shade_mesh.wgsl", {"SHADING_FLAT", "HAS_LIGHTS", "NEEDS_INDICES"}),
])
def test_mesh_passes_compile_with_raycast_and_are_unchanged_without(ctx, entry, feats):
    from wgpu_illum.gpu.shaders import assemble
    with_rc = assemble(entry, feats | {"RAYCAST"}).code
    without = assemble(entry, feats).code
    assert "fn ray_occluded" in with_rc and "@group(2)" in with_rc
    assert "ray_" not in without and "@group(2)" not in without
    ctx.shader(entry, frozenset(feats | {"RAYCAST"}))      # compiles (a GPUError otherwise)


def test_many_objects_under_a_deep_top_level(ctx):
    rng = np.random.default_rng(7)
    p, f = icosphere(1)
    objs = []
    for i in range(11):
        m = np.eye(4)
        m[:3, :3] *= rng.uniform(0.2, 0.6)
        m[:3, 3] = rng.uniform(-3, 3, 3)
        objs.append((p.astype(np.float32), f, m))
    o, d, tris, ids = _rays_at(objs, 800, 8)
    bvh = SceneBVH(ctx, objs)
    try:
        assert bvh.depth > bvh.blas_depth + 2                   # a top level of several levels
        r = R.ray_closest(o, d, 10.0, tris, ids)
        g = bvh.cast(o, d, 10.0)
        # the same hits on the same triangles (aimed inside triangles: no edge band), within the bounds
        assert (g["hit"] == r["hit"]).all() and r["hit"].all()
        assert ((g["object"] == r["object"]) & (g["triangle"] == r["triangle"])).all()
        dt, _ = R.hit_bounds(o, d, tris[_index(r, ids)], moved=np.ones(len(o), bool))
        assert (np.abs(g["t"] - r["t"]) <= dt).all()
    finally:
        bvh.destroy()


def _slot_kinds(compact):
    """Each compact record's four child kinds (0 none, 1 inner node, 2 leaf; mesh/bvh.py compact_wide)."""
    meta = compact.view(np.uint32)[:, 0, 3] >> 24
    return (meta[:, None] >> np.array([0, 2, 4, 6], np.uint32)) & 3


def test_bottom_levels_hold_one_triangle_a_leaf():
    # one a leaf: lavapipe's SIMD lanes wait for the fullest leaf (docs/raycast-profile.md)
    p, f = icosphere(2)
    tree, rec, compact, _ = object_bvh(p, f, BLAS_LEAF)
    kinds = _slot_kinds(compact)
    assert (kinds == 2).sum() == len(f) and (kinds == 1).sum() == len(compact) - 1   # a leaf slot a triangle
    assert sorted(rec[:, 0, 3].view(np.uint32)) == list(range(len(f)))
    assert (rec[:, 0, 3].view(np.uint32) == tree.order).all()
    with pytest.raises(ValueError, match="one primitive a leaf"):
        object_bvh(p, f, 4)
    # one a leaf at any size: the compact nodes' records (half a 48-byte record a triangle) stay
    # smaller than the triangles' own, whose buffer reaches the binding limit first
    assert BLAS_LEAF == 1


def test_scene_bvh_builds_one_triangle_leaves_and_casts_the_same(ctx):
    objs = _scene()
    bvh = SceneBVH(ctx, objs)
    o, d, tris, ids = _rays_at(objs, 500, 3)
    try:
        assert bvh.leaf_max == 1
        g = bvh.cast(o, d, 10.0)
        r = R.ray_closest(o, d, 10.0, tris, ids)
        assert (g["hit"] == r["hit"]).all() and r["hit"].all()
        assert ((g["object"] == r["object"]) & (g["triangle"] == r["triangle"])).all()
    finally:
        bvh.destroy()


def _comb(n):
    """n thin tilted triangles along x whose boxes a ray along x at (y, z) = (0.9, 0.4) enters
    one after another while missing every triangle: a traversal of about 4n / 3 loop passes."""
    x = np.arange(n, dtype=np.float64) * 1e-3
    p = np.stack([np.stack([x, np.zeros(n), np.full(n, -0.5)], 1), np.stack([x + 5e-4, np.zeros(n), np.full(n, 0.5)], 1),
                  np.stack([x, np.ones(n), np.zeros(n)], 1)], 1).reshape(-1, 3)
    return [(p.astype(np.float32), np.arange(3 * n).reshape(n, 3), np.eye(4))]


def test_a_traversal_past_lavapipes_loop_limit_is_reported_not_partial(ctx):
    # lavapipe ends every loop after 65535 iterations (8 lanes together): the traversal that falls out is marked
    bvh = SceneBVH(ctx, _comb(150_000))            # about 4n / 3 loop passes (a triangle or a node a pass)
    o, d = np.array([[-1.0, 0.9, 0.4]]), np.array([[1.0, 0.0, 0.0]])
    try:
        with pytest.raises(GPUError, match="cut off"):
            bvh.cast(o, d, 1e30)
        with pytest.raises(GPUError, match="cut off"):
            bvh.cast(o, d, 1e30, "occluded")
        r = bvh.cast(o, d, 3.0)                       # the first 2000 boxes only: it finishes
        assert r["hit"][0] == 0 and 1000 < r["steps"][0] < RAY_UNFINISHED
        # a long ray among short ones (8 lanes share lavapipe's count): only the long one is cut off
        o8, d8 = np.repeat(o, 8, 0), np.repeat(d, 8, 0)
        t8 = np.array([3.0] * 7 + [1e30])
        with pytest.raises(GPUError, match="1 of 8 rays"):
            bvh.cast(o8, d8, t8)
    finally:
        bvh.destroy()


def test_packed_rays_are_the_checked_rays_in_float32_and_refuse_what_float32_cannot_hold():
    from wgpu_illum.core.rays import check_rays
    from wgpu_illum.gpu.raycast import _packed_rays
    rng = np.random.default_rng(11)
    o, d = rng.normal(size=(500, 3)) * 10, rng.normal(size=(500, 3))
    t = rng.uniform(0.1, 5.0, 500)
    t[:3] = np.inf, 1e300, 3e38
    rays = _packed_rays(o, d, t, "closest")
    co, cd, ct = check_rays(o, d, t)
    assert rays.dtype == np.float32 and rays.shape == (500, 2, 4)
    assert (rays[:, 0, :3] == co.astype(np.float32)).all() and (rays[:, 1, :3] == cd.astype(np.float32)).all()
    assert (rays[:, 0, 3] == np.minimum(ct, np.finfo(np.float32).max).astype(np.float32)).all() and (rays[:, 1, 3] == 0).all()
    for args, field in (((np.zeros((1, 3)), np.zeros((1, 3)), 1.0), "dirs"),          # check_rays' own errors first
                        (([[0, 0, np.nan]], [[0, 0, 1]], 1.0), "origins"),
                        (([[0, 0, 0]], [[0, 0, 1]], -1.0), "t_max"),
                        (([[1e39, 0, 0]], [[0, 0, 1]], 1.0), "origins"),                # finite in float64 only
                        (([[0, 0, 0]], [[1e-50, 0, 0]], 1.0), "origins"),               # a direction float32 rounds to 0
                        (([[0, 0, 0]], [[0, 0, 1]], 1e-60), "origins")):                # a t_max float32 rounds to 0
        with pytest.raises(InputError) as e:
            _packed_rays(*args, "closest")
        assert e.value.field == field and "\n" not in str(e.value), (args, str(e.value))
    assert "float32" in str(pytest.raises(InputError, _packed_rays, [[1e39, 0, 0]], [[0, 0, 1]], 1.0, "closest").value)
