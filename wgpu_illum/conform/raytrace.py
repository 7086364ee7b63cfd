"""``wgpu-illum conform --suite raytrace``, the visibility part: the GPU's ray casting
(gpu/raycast.py, wgsl/raycast.wgsl) against Embree (``embreex``, a conform extra) on random rays
and on adversarial ones, and the watertightness of closed meshes.

Every disagreement with Embree is classified.  Both sides are f32 ray-triangle tests, so each
may err by :func:`wgpu_illum.reference.raycast.hit_bounds` (dt in t, db in a barycentric); the
ambiguity band of a (ray, triangle) pair, from the float64 evaluation of that pair
(``pair_hit``), is twice that (one bound per side):
  * edge: the triangle's smallest exact barycentric is within 2 db of 0 (the ray passes within
    rounding of an edge or vertex, so either side may rightly count it in or out);
  * tie: the two sides' triangles are hit at exact t within 2 (dt_a + dt_b) of each other;
  * start: the hit is at exact t within 2 dt of 0 (a ray starting on that surface).
A disagreement whose triangles are all inside a band is "in band"; any other is a failure.  The
watertight cases need no reference: a ray from inside a closed mesh that hits nothing escaped.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from wgpu_illum.core.constants import RAY_T_FAR
from wgpu_illum.gpu.raycast import SceneBVH
from wgpu_illum.mesh.primitives import icosphere, make_primitive
from wgpu_illum.reference import raycast as R

_EMBREE_HINT = "embreex not installed (.venv/bin/python -m pip install embreex, or the 'conform' extra)"


@dataclass
class RayCase:
    name: str
    rays: int
    what: str                        # the criterion in words
    agree: int = 0                   # same answer (same triangle within the t bound, or both miss)
    in_band: dict = field(default_factory=dict)   # band kind -> count
    failures: int = 0
    worst_t_ratio: float = 0.0       # max |t_gpu - t_embree| / (2 dt) where both hit the same triangle
    embree: str = ""                 # Embree's own figure where it is informative
    seconds: float = 0.0
    examples: list = field(default_factory=list)   # a few failing rays (origin, direction)

    @property
    def ok(self) -> bool:
        return self.failures == 0


def _embree(tris: np.ndarray):
    try:
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh
    except ImportError:
        return None
    scene = rtcs.EmbreeScene()
    if len(tris):
        TriangleMesh(scene, np.ascontiguousarray(tris, np.float32))
    return scene


def embree_closest(scene, o, d) -> tuple[np.ndarray, np.ndarray]:
    """Embree's nearest hit per ray: (world triangle index or -1, t)."""
    out = scene.run(np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32), output=1)
    return out["primID"].astype(np.int64), out["tfar"].astype(np.float64)


def _world_index(rec, ids) -> np.ndarray:
    key = ids[:, 0].astype(np.int64) * (1 << 32) + ids[:, 1]
    k = np.searchsorted(key, rec["object"].astype(np.int64) * (1 << 32) + rec["triangle"])
    return np.where(rec["hit"] == 1, np.minimum(k, len(ids) - 1), -1)


def classify(case: RayCase, o, d, g_idx, g_t, e_idx, e_t, tris, moved) -> RayCase:
    """Fill ``case`` from the two sides' answers (world triangle index or -1, t) on rays (o, d)."""
    same = g_idx == e_idx
    both = same & (g_idx >= 0)
    if both.any():
        dt, _ = R.hit_bounds(o[both], d[both], tris[g_idx[both]], moved[g_idx[both]])
        ratio = np.abs(g_t[both] - e_t[both]) / (2 * dt)
        case.worst_t_ratio = float(ratio.max())
        bad_t = np.nonzero(both)[0][ratio > 1]
    else:
        bad_t = np.zeros(0, np.int64)
    case.agree = int(same.sum() - len(bad_t))
    case.failures += len(bad_t)
    case.in_band = {"edge": 0, "tie": 0, "start": 0}
    diff = np.nonzero(~same)[0]
    if len(diff):
        kinds = _explain(o[diff], d[diff], g_idx[diff], e_idx[diff], tris, moved)
        for k in ("edge", "tie", "start"):
            case.in_band[k] = int((kinds == k).sum())
        failed = diff[kinds == "fail"]
        case.failures += len(failed)
        case.examples += [(o[i].tolist(), d[i].tolist()) for i in failed[:3]]
    case.examples += [(o[i].tolist(), d[i].tolist()) for i in bad_t[:3]]
    return case


def _explain(o, d, gi, ei, tris, moved) -> np.ndarray:
    """For rays where the sides disagree: the band that explains it, or "fail"."""
    n = len(o)
    out = np.full(n, "fail", dtype=object)
    t = {}
    for name, idx in (("g", gi), ("e", ei)):
        has = idx >= 0
        tt, bmin, dt, db = (np.full(n, np.inf), np.ones(n), np.zeros(n), np.zeros(n))
        if has.any():
            tt[has], bmin[has] = R.pair_hit(o[has], d[has], tris[idx[has]])
            dt[has], db[has] = R.hit_bounds(o[has], d[has], tris[idx[has]], moved[idx[has]])
        t[name] = (has, tt, np.abs(bmin) <= 2 * db, np.abs(tt) <= 2 * dt, dt)
    gh, gt, g_edge, g_start, g_dt = t["g"]
    eh, et, e_edge, e_start, e_dt = t["e"]
    with np.errstate(invalid="ignore"):                 # inf - inf: two degenerate triangles
        tie = gh & eh & (np.abs(gt - et) <= 2 * (g_dt + e_dt))
    # the triangle one side reported and the other passed over (the nearer one, or the only one)
    g_nearer = gh & (~eh | (gt < et))
    edge = np.where(g_nearer, g_edge, e_edge)
    start = np.where(g_nearer, g_start, e_start)
    out[start] = "start"
    out[edge] = "edge"
    out[tie] = "tie"
    return out


def _compare(name, what, objects, o, d, ctx, progress) -> RayCase:
    """One case: the GPU's closest hits on rays (o, d) against Embree's over the same objects."""
    t0 = time.perf_counter()
    case = RayCase(name, len(o), what)
    tris, ids = R.world_triangles(objects)
    scene = _embree(tris.astype(np.float32))
    bvh = SceneBVH(ctx, objects)
    try:
        g = bvh.cast(o, d, RAY_T_FAR)
    finally:
        bvh.destroy()
    moved = np.concatenate([np.full(len(t), not np.array_equal(m, np.eye(4))) for _, t, m in objects])
    if scene is None:
        case.embree = _EMBREE_HINT
        case.failures = 0
    else:
        e_idx, e_t = embree_closest(scene, o, d)
        classify(case, o, d, _world_index(g, ids), g["t"].astype(np.float64), e_idx, e_t, tris, moved)
    case.seconds = time.perf_counter() - t0
    progress(f"raytrace {name}: {case.agree}/{case.rays} agree, {sum(case.in_band.values())} in band, "
             f"{case.failures} failed ({case.seconds:.1f} s)")
    return case


def _scene_objects():
    """The random-ray scene: an icosphere, a rotated torus, a box, a floor plane."""
    p, f = icosphere(4)
    torus = make_primitive("torus", {"major_segments": 48, "minor_segments": 24})
    box = make_primitive("box", {})
    plane = make_primitive("plane", {"size": (8.0, 8.0), "divisions": (4, 4)})
    mt = np.eye(4)
    c, s = np.cos(0.7), np.sin(0.7)
    mt[:3, :3] = [[1, 0, 0], [0, c, -s], [0, s, c]]
    mt[:3, 3] = [1.8, 0.2, -0.5]
    mb = np.eye(4)
    mb[:3, :3] = np.diag([0.8, 1.6, 0.8])
    mb[:3, 3] = [-1.7, 0.1, 0.6]
    mp = np.eye(4)
    mp[:3, 3] = [0.0, -1.2, 0.0]
    return [(p.astype(np.float32), f, np.eye(4)), (torus.positions, torus.faces, mt),
            (box.positions, box.faces, mb), (plane.positions, plane.faces, mp)]


def random_rays(n: int, rng, lo=-3.0, hi=3.0):
    o = rng.uniform(lo, hi, (n, 3))
    d = rng.normal(size=(n, 3))
    return o, d / np.linalg.norm(d, axis=1, keepdims=True)


def watertight_case(ctx, progress) -> RayCase:
    """Rays from inside closed meshes aimed exactly at every vertex, every edge's midpoint and
    random points of edges (the f32 vertices, the aim in float64): none may escape."""
    t0 = time.perf_counter()
    meshes = [("icosphere", *icosphere(3), [(0, 0, 0), (0.3, -0.2, 0.1)]),
              ("icosphere at 1e5", *icosphere(3), [(0, 0, 0)]),
              ("torus", make_primitive("torus", {}).positions, make_primitive("torus", {}).faces, [(1, 0, 0), (0.1, 0.1, -0.95)]),
              ("box", make_primitive("box", {}).positions, make_primitive("box", {}).faces, [(0, 0, 0), (0.2, 0.3, -0.4)])]
    rng = np.random.default_rng(5)
    total = escaped = e_escaped = 0
    for name, p, f, inside in meshes:
        shift = np.full(3, 1e5) if "1e5" in name else np.zeros(3)
        p = (np.asarray(p, np.float64) + shift).astype(np.float32).astype(np.float64)
        f = np.asarray(f, np.int64)
        edges = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), 1), axis=0)
        s = rng.uniform(0, 1, (len(edges), 1))
        targets = np.concatenate([p, (p[edges[:, 0]] + p[edges[:, 1]]) / 2,
                                  p[edges[:, 0]] + s * (p[edges[:, 1]] - p[edges[:, 0]])])
        bvh = SceneBVH(ctx, [(p.astype(np.float32), f.astype(np.uint32), np.eye(4))])
        scene = _embree(p[f].astype(np.float32))
        try:
            for x in inside:
                o = np.broadcast_to(np.asarray(x, np.float64) + shift, targets.shape)
                hit = bvh.cast(o, targets - o, RAY_T_FAR, "occluded")
                total += len(hit)
                escaped += int((~hit).sum())
                if scene is not None:
                    e_escaped += int((embree_closest(scene, o, targets - o)[0] < 0).sum())
        finally:
            bvh.destroy()
    case = RayCase("watertight", total, "rays from inside closed meshes at vertices and edges: none escapes",
                   agree=total - escaped, failures=escaped, in_band={})
    case.embree = f"Embree: {e_escaped} escaped" if _embree(np.zeros((0, 3, 3))) is not None else _EMBREE_HINT
    case.seconds = time.perf_counter() - t0
    progress(f"raytrace watertight: {escaped} of {total} escaped ({case.embree})")
    return case


def surface_case(ctx, progress, n: int = 20000) -> RayCase:
    """Rays starting on a convex closed mesh's triangles, origins moved by ray_offset: outward
    (along the face's side) none may hit anything; inward each must hit another triangle."""
    t0 = time.perf_counter()
    p, f = icosphere(3)
    p = p.astype(np.float32)
    tris = p[f.astype(np.int64)].astype(np.float64)
    rng = np.random.default_rng(6)
    k = rng.integers(0, len(f), n)
    w = rng.dirichlet([1, 1, 1], n)
    x = np.einsum("nj,njc->nc", w, tris[k]).astype(np.float32)
    ng = np.cross(tris[k, 1] - tris[k, 0], tris[k, 2] - tris[k, 0])
    ng /= np.linalg.norm(ng, axis=1, keepdims=True)
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    out_dir = np.where((v * ng).sum(1, keepdims=True) > 0, v, -v)
    bvh = SceneBVH(ctx, [(p, f, np.eye(4))])
    try:
        outward = bvh.cast(R.ray_offset(x, ng), out_dir, RAY_T_FAR)
        inward = bvh.cast(R.ray_offset(x, -ng), -out_dir, RAY_T_FAR)
    finally:
        bvh.destroy()
    self_hit = outward["hit"] == 1
    bad_in = (inward["hit"] == 0) | (inward["triangle"] == k)
    case = RayCase("on surface", 2 * n, "offset origins on a convex mesh: outward hits nothing, inward hits another face",
                   agree=int(2 * n - self_hit.sum() - bad_in.sum()), failures=int(self_hit.sum() + bad_in.sum()), in_band={})
    case.seconds = time.perf_counter() - t0
    progress(f"raytrace on surface: {int(self_hit.sum())} self-hits outward, {int(bad_in.sum())} bad inward of {2 * n}")
    return case


def adversarial_scenes(rng, n: int = 20000):
    """(name, objects, origins, directions) of the Embree-compared adversarial cases, n rays each."""
    out = []
    # grazing: rays nearly in the plane of a floor, just above and below it
    plane = make_primitive("plane", {"size": (4.0, 4.0), "divisions": (8, 8)})
    o = np.stack([rng.uniform(-3, -2.5, n), rng.choice([-1, 1], n) * 10.0 ** rng.uniform(-7, -3, n),
                  rng.uniform(-2, 2, n)], 1)
    d = np.stack([np.ones(n), -np.sign(o[:, 1]) * 10.0 ** rng.uniform(-7, -2, n), rng.uniform(-0.3, 0.3, n)], 1)
    out.append(("grazing", [(plane.positions, plane.faces, np.eye(4))], o, d))
    # degenerate and sliver triangles: repeated vertices, collinear ones, heights down to 1e-7
    a = rng.uniform(-1, 1, (300, 3))
    b = a + rng.normal(size=(300, 3))
    h = 10.0 ** rng.uniform(-7, -2, 300)[:, None]
    c = (a + b) / 2 + h * np.cross(b - a, [0.3, 0.5, 0.8])
    pos = np.concatenate([a, b, c, (a + b) / 2]).astype(np.float32)
    i = np.arange(300)
    faces = np.concatenate([np.stack([i, i + 300, i + 600], 1), np.stack([i, i + 300, i + 900], 1),
                            np.stack([i, i, i + 300], 1)]).astype(np.uint32)
    tri = pos[faces.astype(np.int64)].astype(np.float64)
    k = rng.integers(0, len(faces), n)
    target = np.einsum("nj,njc->nc", rng.dirichlet([1, 1, 1], n), tri[k])
    o = rng.uniform(-3, 3, (n, 3))
    out.append(("degenerate and sliver", [(pos, faces, np.eye(4))], o, target - o))
    # far from the origin: an icosphere 1e5 away, once baked into the positions, once by its matrix
    p, f = icosphere(3)
    m = np.eye(4)
    m[:3, 3] = [1e5, -1e5, 1e5]
    baked = (p + m[:3, 3] + [3.0, 0, 0]).astype(np.float32)
    objs = [(baked, f, np.eye(4)), (p.astype(np.float32), f, m)]
    o = m[:3, 3] + rng.uniform(-4, 6, (n, 3))
    tris, _ = R.world_triangles(objs)
    k = rng.integers(0, len(tris), n)
    target = np.einsum("nj,njc->nc", rng.dirichlet([2, 2, 2], n), tris[k])
    out.append(("1e5 from the origin", objs, o, target - o))
    return out


def run(ctx, rays: int = 1_000_000, seed: int = 0, progress=lambda m: None, adversarial: int = 20000) -> list[RayCase]:
    """Every case of the suite: ``rays`` random rays on the random-ray scene, ``adversarial`` rays
    in each adversarial case."""
    rng = np.random.default_rng(seed)
    cases = [_compare("random", f"{rays} random rays in a 6-unit cube, 4 objects", _scene_objects(),
                      *random_rays(rays, rng), ctx, progress)]
    cases.append(watertight_case(ctx, progress))
    cases.append(surface_case(ctx, progress, adversarial))
    for name, objs, o, d in adversarial_scenes(rng, adversarial):
        cases.append(_compare(name, f"{len(o)} rays, against Embree", objs, o, d, ctx, progress))
    return cases


def format_table(cases: list[RayCase]) -> str:
    head = f"{'case':24} {'rays':>9} {'agree':>9} {'edge':>6} {'tie':>5} {'start':>6} {'failed':>7} {'t err/bound':>12} {'s':>6}"
    rows = [head, "-" * len(head)]
    for c in cases:
        b = c.in_band
        rows.append(f"{c.name:24} {c.rays:9d} {c.agree:9d} {b.get('edge', 0):6d} {b.get('tie', 0):5d} "
                    f"{b.get('start', 0):6d} {c.failures:7d} {c.worst_t_ratio:12.3g} {c.seconds:6.1f}"
                    + (f"  ({c.embree})" if c.embree else ""))
    return "\n".join(rows)
