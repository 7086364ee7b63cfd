"""``wgpu-illum bench --raycast``: rays per second of the GPU's ray casting (gpu/raycast.py)
beside Embree through embreex and Mitsuba 3's LLVM variant (where installed: the bench extra) on
the same rays in the same run, and BVH build times against triangle count.

Ray sets, on the bench scene's geometry (the 80k sphere on its ground plane) and on an 82k-triangle
icosphere:
  * primary: the bench camera's rays through a WxH grid, in row order (coherent), closest hit;
  * shadow: from each primary hit (origin moved by ray_offset) to the bench's point light,
    occlusion with t_max = 1 (the direction is the unnormalised vector to the light);
  * incoherent: from a sphere of radius 3 at the centre with N(0, 0.3) jitter (the rays of
    shared/notes/gi-references.md), closest hit and occlusion.
Each figure is the median of ``rounds`` interleaved runs (ours, Embree's, Mitsuba's) after a warm-up
(Mitsuba's JIT compiles there), whose answers are compared with ours (the agreement columns); the
machine may be shared, so the ratios (same rays, same run) are the figures to compare.
"""

from __future__ import annotations

import math
import time

import numpy as np

from wgpu_illum.core.camera import look_at, perspective
from wgpu_illum.core.constants import RAY_T_FAR
from wgpu_illum.gpu.raycast import SceneBVH
from wgpu_illum.mesh.primitives import icosphere, make_primitive
from wgpu_illum.reference.raycast import ray_offset

LIGHT = np.array([2.5, 3.0, 2.5])          # the bench scene's point light (bench/configs.py)
EYE, TARGET, FOV_Y = (0.0, 1.8, 4.6), (0.0, -0.35, 0.0), 45.0
BUILD_LEVELS = (4, 5, 6, 7, 8)             # icosphere levels of the build-time table: 5k .. 1.3M triangles


def bench_objects():
    """The bench scene's geometry: the 80k sphere (200 x 201) and its 32 x 32 ground at y = -1."""
    sphere = make_primitive("sphere", {"radius": 1.0, "segments": 200, "rings": 201})
    ground = make_primitive("plane", {"size": (10.0, 10.0), "divisions": (32, 32)})
    m = np.eye(4)
    m[1, 3] = -1.0
    return [(sphere.positions, sphere.faces, np.eye(4)), (ground.positions, ground.faces, m)]


def primary_rays(width: int, height: int):
    """The bench camera's rays through pixel centres, row by row."""
    view = look_at(np.array(EYE), np.array(TARGET), np.array([0.0, 1.0, 0.0]))
    inv = np.linalg.inv(perspective(FOV_Y, width / height, 0.1, 50.0) @ view)
    x = (np.arange(width) + 0.5) / width * 2 - 1
    y = 1 - (np.arange(height) + 0.5) / height * 2
    X, Y = np.meshgrid(x, y)
    clip = np.stack([X.ravel(), Y.ravel(), np.ones(X.size), np.ones(X.size)], 1)
    far = clip @ inv.T
    far = far[:, :3] / far[:, 3:]
    o = np.broadcast_to(np.array(EYE), far.shape)
    d = far - o
    return np.ascontiguousarray(o), d / np.linalg.norm(d, axis=1, keepdims=True)


def incoherent_rays(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    o = 3 * u
    return o, -o + rng.normal(0, 0.3, (n, 3))


def shadow_rays(bvh: SceneBVH, objects, o, d):
    """From the closest hits of (o, d), offset along the face normal towards the light, to LIGHT."""
    h = bvh.cast(o, d, RAY_T_FAR)
    hit = h["hit"] == 1
    p = o[hit] + h["t"][hit, None] * d[hit]
    tri = np.concatenate([_world_tris(pos, f, m) for pos, f, m in objects])
    first = np.cumsum([0] + [len(f) for _, f, _ in objects])
    t = tri[first[h["object"][hit]] + h["triangle"][hit]]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n *= np.sign(((LIGHT - p) * n).sum(1, keepdims=True))
    start = ray_offset(p, n)
    return start, LIGHT - start


def _world_tris(p, f, m):
    w = np.asarray(p, np.float64) @ m[:3, :3].T + m[:3, 3]
    return w[np.asarray(f, np.int64)]


def _embree(objects):
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh
    scene = rtcs.EmbreeScene()
    TriangleMesh(scene, np.concatenate([_world_tris(*o) for o in objects]).astype(np.float32))
    return scene


# Debian 12's libLLVM, which Mitsuba's LLVM variant needs (Mesa's lavapipe installs it)
_LIBLLVM = "/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1"


def mitsuba_missing() -> str | None:
    """Why Mitsuba 3's LLVM variant cannot run here (None: it can)."""
    import os
    if os.path.exists(_LIBLLVM):
        os.environ.setdefault("DRJIT_LIBLLVM_PATH", _LIBLLVM)
    try:
        import mitsuba as mi
        mi.set_variant("llvm_ad_rgb")
    except (ImportError, AttributeError, ValueError, RuntimeError) as e:
        return f"{type(e).__name__}: {e}".splitlines()[0]
    return None


def _mitsuba(objects):
    """Mitsuba 3's LLVM variant over the objects' world-space triangles, or None without it:
    cast(o, d, t_max, query, detail=False) -> t along d's unit vector (inf: no hit), or the
    occlusion flags; with detail, closest also gives (t, object, triangle) (-1: no hit)."""
    if mitsuba_missing() is not None:
        return None
    import mitsuba as mi
    shapes = {}
    for i, (p, f, m) in enumerate(objects):
        w = (np.asarray(p, np.float64) @ m[:3, :3].T + m[:3, 3]).astype(np.float32)
        mesh = mi.Mesh(f"o{i}", vertex_count=len(w), face_count=len(f))
        params = mi.traverse(mesh)
        params["vertex_positions"] = mi.Float(w.ravel())
        params["faces"] = mi.UInt32(np.asarray(f, np.uint32).ravel())
        params.update()
        shapes[f"o{i}"] = mesh
    scene = mi.load_dict({"type": "scene", **shapes})
    ids = np.array([int(sh.id()[1:]) for sh in scene.shapes()])        # shape_index -> our object

    def cast(o, d, t_max, query, detail=False):
        length = np.linalg.norm(d, axis=1)
        u = d / length[:, None]
        ray = mi.Ray3f(mi.Point3f(*[mi.Float(o[:, k]) for k in range(3)]), mi.Vector3f(*[mi.Float(u[:, k]) for k in range(3)]),
                       mi.Float((np.minimum(t_max, 1e30) * length).astype(np.float32)), mi.Float(0.0), mi.Color0f())
        if query == "closest":
            pi = scene.ray_intersect_preliminary(ray)
            t = np.array(pi.t)
            if not detail:
                return t
            hit = np.isfinite(t)
            obj = np.where(hit, ids[np.where(hit, np.array(pi.shape_index), 0)], -1)
            return t, obj, np.where(hit, np.array(pi.prim_index).astype(np.int64), -1)
        return np.array(scene.ray_test(ray))
    return cast


def agreement(ours, peer, query: str) -> float:
    """The fraction of rays a peer answers as we do: occlusion, the same flag; closest hit, both
    missing or both hitting the same (object, triangle).  ``ours``: SceneBVH.cast's answer;
    ``peer``: occlusion flags, or (object, triangle) arrays with -1 for a miss."""
    if query != "closest":
        return float((np.asarray(ours, bool) == np.asarray(peer, bool)).mean())
    obj, tri = peer
    hit = ours["hit"] == 1
    same = np.where(hit, (ours["object"] == obj) & (ours["triangle"] == tri), obj < 0)
    return float(same.mean())


def _embree_answer(objects, hits, query: str):
    """Embree's run() output as agreement() takes it: its primitive ids over the concatenated
    triangles back to (object, triangle)."""
    if query != "closest":
        return hits >= 0
    first = np.cumsum([0] + [len(f) for _, f, _ in objects])
    obj = np.where(hits >= 0, np.searchsorted(first, hits, side="right") - 1, -1)
    return obj, np.where(hits >= 0, hits - first[np.maximum(obj, 0)], -1)


def _median_rate(fn, n: int, rounds: int) -> float:
    ts = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return n / float(np.median(ts)) / 1e6


def ray_rates(ctx, objects, rays: dict, rounds: int, embree, mitsuba=None) -> list[dict]:
    """Mrays/s of each (name, query) -> (o, d, t_max) ray set: ours, Embree's and Mitsuba's
    (where installed), interleaved round by round, medians."""
    bvh = SceneBVH(ctx, objects)
    rows = []
    try:
        for (name, query), (o, d, t_max) in rays.items():
            o32, d32 = o.astype(np.float32), d.astype(np.float32)
            dist = np.broadcast_to(np.float32(t_max), (len(o),)).astype(np.float32)
            peers = {"ours": lambda: bvh.cast(o32, d32, t_max, query)}
            if embree is not None:
                peers["embree"] = lambda: embree.run(o32, d32, dists=dist, query="INTERSECT" if query == "closest" else "OCCLUDED")
            if mitsuba is not None:
                peers["mitsuba"] = lambda: mitsuba(o32, d32, t_max, query)
            rates = {k: [] for k in peers}
            warm = {k: fn() for k, fn in peers.items()}     # warm-up (Mitsuba: its JIT); answers compared
            row_agree = {}
            if "embree" in warm:
                row_agree["agree_embree"] = agreement(warm["ours"], _embree_answer(objects, warm["embree"], query), query)
            if "mitsuba" in warm:
                m = mitsuba(o32, d32, t_max, query, detail=True) if query == "closest" else warm["mitsuba"]
                row_agree["agree_mitsuba"] = agreement(warm["ours"], m[1:] if query == "closest" else m, query)
            for _ in range(rounds):
                for k, fn in peers.items():
                    rates[k].append(_median_rate(fn, len(o), 1))
            row = {"rays": name, "query": query, "n": len(o), **row_agree}
            for k, v in rates.items():
                row[f"{k}_mrays"] = float(np.median(v))
            for k in ("embree", "mitsuba"):
                if f"{k}_mrays" in row:
                    row[f"ratio_{k}"] = row["ours_mrays"] / row[f"{k}_mrays"]
            rows.append(row)
    finally:
        bvh.destroy()
    return rows


def build_times(ctx, levels=BUILD_LEVELS, rounds: int = 3, embree: bool = True) -> list[dict]:
    """SceneBVH construction (the CPU build and the upload) and its bottom-level build alone,
    against triangle count, median of ``rounds``; Embree's scene build beside it."""
    rows = []
    for level in levels:
        p, f = icosphere(level)
        objs = [(p.astype(np.float32), f, np.eye(4))]
        total, blas, up, cpu, eb = [], [], [], [], []
        for _ in range(rounds):
            t0, c0 = time.perf_counter(), time.process_time()
            bvh = SceneBVH(ctx, objs)
            total.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            blas.append(bvh.build_s)
            up.append(bvh.upload_s)
            bvh.destroy()
            if embree:
                t0 = time.perf_counter()
                scene = _embree(objs)
                scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))   # commits the BVH
                eb.append(time.perf_counter() - t0)
        row = {"triangles": len(f), "build_s": float(np.median(blas)), "upload_s": float(np.median(up)),
               "scene_bvh_s": float(np.median(total)), "scene_bvh_cpu_s": float(np.median(cpu))}
        if eb:
            row["embree_s"] = float(np.median(eb))
        rows.append(row)
    return rows


def run(ctx, size=(512, 512), rays: int = 262_144, rounds: int = 5, levels=BUILD_LEVELS, log=print) -> dict:
    try:
        import embreex  # noqa: F401
        have_embree = True
    except ImportError:
        have_embree = False
        log("embreex not installed: our figures only (pip install -e '.[bench]')")
    why = mitsuba_missing()
    if why is not None:
        log(f"Mitsuba 3 (llvm_ad_rgb) skipped: {why} (pip install -e '.[bench]'; it needs libLLVM, {_LIBLLVM})")
    result = {"size": list(size), "rays": rays, "rounds": rounds, "adapter": ctx.adapter.summary, "rates": {}}
    po, pd = primary_rays(*size)
    io, idir = incoherent_rays(rays)
    for label, objects in (("bench sphere + ground", bench_objects()),
                           ("icosphere 82k", [(icosphere(6)[0].astype(np.float32), icosphere(6)[1], np.eye(4))])):
        bvh = SceneBVH(ctx, objects)
        so, sd = shadow_rays(bvh, objects, po, pd)
        bvh.destroy()
        sets = {("primary", "closest"): (po, pd, RAY_T_FAR), ("shadow", "occluded"): (so, sd, 1.0),
                ("incoherent", "closest"): (io, idir, RAY_T_FAR), ("incoherent", "occluded"): (io, idir, RAY_T_FAR)}
        embree = _embree(objects) if have_embree else None
        result["rates"][label] = ray_rates(ctx, objects, sets, rounds, embree, _mitsuba(objects))
        log(format_rates(label, result["rates"][label]))
    result["builds"] = build_times(ctx, levels, embree=have_embree)
    log(format_builds(result["builds"]))
    return result


def format_rates(label: str, rows: list[dict]) -> str:
    out = [f"{label}: Mrays/s (median of interleaved rounds); agree: the fraction of rays answered as ours "
           "(closest: the same triangle or both missing)",
           f"  {'rays':12} {'query':9} {'count':>8} {'ours':>8} {'Embree':>8} {'Mitsuba':>8} {'ours/Embree':>12} {'ours/Mitsuba':>13}"
           f" {'agree E':>8} {'agree M':>8}"]
    fig = lambda r, k, w, f: f"{r[k]:{w}{f}}" if k in r else f"{'-':>{w}}"
    for r in rows:
        out.append(f"  {r['rays']:12} {r['query']:9} {r['n']:8d} {r['ours_mrays']:8.3f} {fig(r, 'embree_mrays', 8, '.3f')} "
                   f"{fig(r, 'mitsuba_mrays', 8, '.3f')} {fig(r, 'ratio_embree', 12, '.3f')} {fig(r, 'ratio_mitsuba', 13, '.3f')}"
                   f" {fig(r, 'agree_embree', 8, '.5f')} {fig(r, 'agree_mitsuba', 8, '.5f')}")
    return "\n".join(out)


def format_builds(rows: list[dict]) -> str:
    out = ["BVH build (icosphere, median, wall s): the bottom level on the CPU (compact 4-wide, mesh/bvh.py build_wide), the "
           "buffers' upload, SceneBVH in all and its CPU time (lavapipe's threads included), Embree's scene build",
           f"  {'triangles':>10} {'build s':>9} {'upload s':>9} {'SceneBVH s':>11} {'(CPU s)':>8} {'Embree s':>9}"]
    for r in rows:
        e = f"{r['embree_s']:9.3f}" if "embree_s" in r else f"{'-':>9}"
        out.append(f"  {r['triangles']:10d} {r['build_s']:9.3f} {r['upload_s']:9.3f} {r['scene_bvh_s']:11.3f} "
                   f"{r['scene_bvh_cpu_s']:8.3f} {e}")
    return "\n".join(out)
