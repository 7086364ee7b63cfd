"""Ray casting against another commit's on the same rays, interleaved in one process
(docs/raycast-profile.md): that commit's wgsl/raycast.wgsl and cs_raycast.wgsl (read with
``git show``), its gpu/raycast.py (node layout) and its bottom-level leaf size beside this
tree's, with Embree through embreex and Mitsuba 3's LLVM variant (where it loads), on the
bench's ray sets: wall-clock Mrays/s, the CPU-time ratio (lavapipe's threads included), which
the shared machine's other processes disturb less, whether the two trees' hits are identical,
and the peers' agreement with this tree (bench/raycast.py agreement).  Also lavapipe's loop
limit, probed.

    python benchmarks/raycast_ab.py [--base main] [--base-leaf 1] [--rounds 5] [--scenes ...] [--sets ...] [--limit]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import types

import numpy as np

import wgpu_illum.gpu.raycast as grc
import wgpu_illum.gpu.shaders as shaders
from wgpu_illum.bench.raycast import _embree, _embree_answer, _mitsuba, agreement, bench_objects, incoherent_rays, primary_rays, shadow_rays
from wgpu_illum.core.constants import RAY_T_FAR
from wgpu_illum.gpu.context import Context
from wgpu_illum.mesh.primitives import icosphere

_SOURCES = ("raycast.wgsl", "cs_raycast.wgsl")
_LIMIT_PROBE = """
@group(0) @binding(0) var<storage, read_write> io: array<u32>;
@compute @workgroup_size(8)
fn main(@builtin(global_invocation_id) gid: vec3u) {
    var n = 0u;
    var inner = 0u;
    let goal = io[2u * gid.x];
    let m = io[2u * gid.x + 1u];
    loop {
        if n >= goal { break; }
        n++;
        for (var j = 0u; j < m; j++) { inner++; }
    }
    io[2u * gid.x] = n;
    io[2u * gid.x + 1u] = inner;
}
"""


def _probe(ctx, pipe, rows: np.ndarray) -> np.ndarray:
    """The probe on one group of 8 invocations, row i to invocation i: (outer run, inner run in all)."""
    S = ctx.wgpu.BufferUsage
    buf = ctx.buffer(np.ascontiguousarray(rows, np.uint32), S.STORAGE | S.COPY_SRC)
    bg = ctx.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=[{"binding": 0, "resource": {"buffer": buf}}])
    ctx.run_compute(pipe, [bg], 1, "probing the loop limit")
    out = np.frombuffer(ctx.read_buffer(buf), np.uint32).reshape(-1, 2).copy()
    buf.destroy()
    return out


def loop_limit(ctx) -> list:
    """[(what, asked (outer, inner a pass), ran (outer, inner in all))]: each case alone in a group
    of 8 (all 8 asked the same), then one group of 7 long outer loops beside 1 long inner loop."""
    pipe = ctx.device.create_compute_pipeline(layout="auto", compute={
        "module": ctx.device.create_shader_module(code=_LIMIT_PROBE), "entry_point": "main"})
    out = []
    for case in ([65534, 0], [65535, 0], [65536, 0], [10**6, 0], [1000, 100], [10, 10**5]):
        out.append(("alone", case, _probe(ctx, pipe, [case] * 8)[0].tolist()))
    mixed = [[10**5, 0]] * 7 + [[10, 10**5]]
    ran = _probe(ctx, pipe, mixed)
    out += [("mixed", mixed[0], ran[0].tolist()), ("mixed", mixed[7], ran[7].tolist())]
    return out


def _base_module(base: str):
    """The base commit's gpu/raycast.py as a module of its own (its node layout and build), with
    the base's mesh/bvh.py under it, run against this tree's other modules."""
    def source(path):
        return subprocess.run(["git", "show", f"{base}:{path}"], check=True, capture_output=True, text=True).stdout

    bvh = types.ModuleType(f"bvh_{base}")
    sys.modules[bvh.__name__] = bvh                  # (dataclasses look their module up)
    exec(compile(source("wgpu_illum/mesh/bvh.py"), f"{base}:wgpu_illum/mesh/bvh.py", "exec"), bvh.__dict__)
    mod = types.ModuleType(f"raycast_{base}")
    mod.__file__ = f"{base}:wgpu_illum/gpu/raycast.py"
    stock = sys.modules["wgpu_illum.mesh.bvh"]
    sys.modules["wgpu_illum.mesh.bvh"] = bvh
    try:
        exec(compile(source("wgpu_illum/gpu/raycast.py"), mod.__file__, "exec"), mod.__dict__)
    finally:
        sys.modules["wgpu_illum.mesh.bvh"] = stock
    return mod


def _variants(ctx, objects, base: str, base_leaf: int):
    """{name: (SceneBVH, its pipelines)} for the base commit's shaders, node layout and leaves,
    and this tree's."""
    base_src = {n: subprocess.run(["git", "show", f"{base}:wgsl/{n}"], check=True, capture_output=True, text=True).stdout
                for n in _SOURCES}
    # the base's declarations of the sets "raycast" and "raycast_rays" (storage buffers before the textures)
    binds = types.ModuleType(f"bindings_{base}")
    sys.modules[binds.__name__] = binds              # (dataclasses look their module up)
    exec(compile(subprocess.run(["git", "show", f"{base}:wgpu_illum/gpu/bindings.py"], check=True, capture_output=True,
                                text=True).stdout, f"{base}:wgpu_illum/gpu/bindings.py", "exec"), binds.__dict__)
    for name in ("raycast", "raycast_rays"):
        base_src[binds.include_name(name)] = binds.wgsl(name)
    base_mod = _base_module(base)
    base_mod.BLAS_LEAF = base_leaf
    stock = shaders.read_source
    out = {}
    try:
        for name, mod, src in ((base, base_mod, base_src), ("this", grc, {})):
            shaders.read_source = lambda n, src=src: src.get(n) or stock(n)
            ctx._modules.clear()
            ctx._pipelines.clear()
            bvh = mod.SceneBVH(ctx, objects)
            for q in ("closest", "occluded"):
                bvh.cast(np.zeros((1, 3)), np.ones((1, 3)), 1.0, q)
            out[name] = (bvh, dict(ctx._pipelines))
    finally:
        shaders.read_source = stock
    return out


def compare(ctx, base: str, base_leaf: int, rounds: int, scenes=None, only=None) -> None:
    po, pd = primary_rays(256, 256)
    io, idir = incoherent_rays(65536)
    p, f = icosphere(6)
    for label, objects in (("bench", bench_objects()), ("ico82k", [(p.astype(np.float32), f, np.eye(4))])):
        if scenes and label not in scenes:
            continue
        var = _variants(ctx, objects, base, base_leaf)
        so, sd = shadow_rays(var["this"][0], objects, po, pd)
        embree = _embree(objects)
        mitsuba = _mitsuba(objects)
        sets = {"primary closest": (po, pd, RAY_T_FAR, "closest"), "shadow occluded": (so, sd, 1.0, "occluded"),
                "incoherent closest": (io, idir, RAY_T_FAR, "closest"), "incoherent occluded": (io, idir, RAY_T_FAR, "occluded")}
        for name, (o, d, t, q) in sets.items():
            if only and not any(w in name for w in only):
                continue
            o32, d32 = o.astype(np.float32), d.astype(np.float32)
            dist = np.full(len(o), t, np.float32)
            names = (*var, "embree") + (("mitsuba",) if mitsuba is not None else ())
            wall, cpu, got = {k: [] for k in names}, {k: [] for k in names}, {}
            if mitsuba is not None:
                peer_m = mitsuba(o32, d32, t, q, detail=True)           # its JIT's warm-up, and its answers
            for _ in range(rounds):
                for k in wall:
                    t0, c0 = time.perf_counter(), time.process_time()
                    if k == "embree":
                        got[k] = embree.run(o32, d32, dists=dist, query="INTERSECT" if q == "closest" else "OCCLUDED")
                    elif k == "mitsuba":
                        mitsuba(o32, d32, t, q)
                    else:
                        ctx._pipelines = dict(var[k][1])
                        got[k] = var[k][0].cast(o32, d32, t, q)
                    wall[k].append(time.perf_counter() - t0)
                    cpu[k].append(time.process_time() - c0)
            a, b = got[base], got["this"]
            same = bool(all((a[f] == b[f]).all() for f in ("hit", "t", "object", "triangle", "b1", "b2"))
                        if q == "closest" else (a == b).all())
            rate = {k: len(o) / np.median(v) / 1e6 for k, v in wall.items()}
            steps = (f" steps {a['steps'].mean():.1f} -> {b['steps'].mean():.1f}" if q == "closest" else "")
            if not same and q == "closest":
                diff = (a["triangle"] != b["triangle"]) | (a["object"] != b["object"]) | (a["t"] != b["t"]) | (a["hit"] != b["hit"])
                steps += (f" [{int(diff.sum())} differ: {int((a['t'] != b['t'])[diff].sum())} in t, "
                          f"{int((a['hit'] != b['hit']).sum())} in hit]")
            agree = f" agree E {agreement(b, _embree_answer(objects, got['embree'], q), q):.5f}"
            if mitsuba is not None:
                agree += f" M {agreement(b, peer_m[1:] if q == 'closest' else peer_m, q):.5f}"
                agree += f" | Mitsuba {rate['mitsuba']:.3f} this/Mitsuba {rate['this'] / rate['mitsuba']:.3f}"
            print(f"{label:7} {name:20} n={len(o):6d} Mrays/s: {base} {rate[base]:.3f} this {rate['this']:.3f} "
                  f"Embree {rate['embree']:.3f} | this/{base} wall {rate['this'] / rate[base]:.2f} "
                  f"cpu {np.median(cpu[base]) / np.median(cpu['this']):.2f} | this/Embree {rate['this'] / rate['embree']:.3f} "
                  f"| same hits {same}{steps} |{agree}", flush=True)
        for bvh, _ in var.values():
            bvh.destroy()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default="main")
    ap.add_argument("--base-leaf", type=int, default=4, help="the base commit's triangles a bottom-level leaf")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--scenes", nargs="*", help="bench, ico82k (default both)")
    ap.add_argument("--sets", nargs="*", help="ray sets whose name contains one of these words (default all)")
    ap.add_argument("--limit", action="store_true", help="only probe lavapipe's loop limit")
    args = ap.parse_args()
    ctx = Context.default()
    if args.limit:
        for what, asked, ran in loop_limit(ctx):
            print(f"{what}: asked outer {asked[0]:7d}, inner {asked[1]:6d} a pass -> ran outer {ran[0]:7d}, inner {ran[1]:7d} in all")
        return
    compare(ctx, args.base, args.base_leaf, args.rounds, args.scenes, args.sets)


if __name__ == "__main__":
    main()
