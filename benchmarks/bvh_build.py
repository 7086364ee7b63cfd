"""SceneBVH's build against triangle count (bench/raycast.py build_times' measurement, without the
rays and Embree: the icosphere levels 4-8, 5k-1.3M triangles), this tree against another commit's,
alternated in separate processes (that commit's tree extracted with ``git archive``): each process
builds every size once to warm up, then ``--rounds`` times; the medians of wall and CPU time
(time.process_time, lavapipe's threads included: the steadier figure on a shared machine) and the
load average (docs/raycast-profile.md, "BVH build times").  ``--identical``: first, whether both trees'
bottom levels (gpu/raycast.py object_bvh: the compact node records, the triangle records, the stack
need) are the same bytes, on those icospheres and the bench scene's two meshes.

    python benchmarks/bvh_build.py [--base main] [--alternations 5] [--rounds 2] [--levels 4 5 6 7 8] [--identical]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _child(tree: str, rounds: int, levels: list[int], cache: str, dump: str | None = None) -> None:
    """One process's builds with the package of ``tree`` (the editable install's finder set aside,
    so that ``tree`` comes first): a JSON line per build; or, with ``dump``, its bottom levels
    written there instead."""
    sys.meta_path[:] = [f for f in sys.meta_path if "__editable__" not in getattr(f, "__module__", "")]
    sys.path.insert(0, tree)
    import numpy as np

    import wgpu_illum
    if not wgpu_illum.__file__.startswith(tree):
        raise SystemExit(f"wgpu_illum imported from {wgpu_illum.__file__}, not {tree}")
    from wgpu_illum.gpu.context import Context
    from wgpu_illum.gpu.raycast import SceneBVH
    from wgpu_illum.mesh.primitives import icosphere

    meshes = {}
    for level in levels:
        path = Path(cache) / f"icosphere{level}.npz"
        if not path.exists():
            p, f = icosphere(level)
            tmp = path.with_suffix(".tmp.npz")
            np.savez(tmp, p=p.astype(np.float32), f=f)
            os.replace(tmp, path)
        with np.load(path, allow_pickle=False) as d:
            meshes[level] = [(d["p"], d["f"], np.eye(4))]
    if dump:
        from wgpu_illum.bench.raycast import bench_objects
        from wgpu_illum.gpu.raycast import object_bvh
        named = {f"icosphere {level}": meshes[level][0] for level in levels}
        named.update(zip(("bench sphere", "bench ground"), bench_objects()))
        for i, (name, (p, f, _)) in enumerate(named.items()):
            _, rec, compact, need = object_bvh(np.asarray(p, np.float32), f)
            np.savez(Path(dump) / f"{i}.npz", name=name, rec=rec, compact=compact, need=need)
        return
    ctx = Context()
    for level in levels:
        SceneBVH(ctx, meshes[level]).destroy()
    for _ in range(rounds):
        for level in levels:
            t0, c0 = time.perf_counter(), time.process_time()
            bvh = SceneBVH(ctx, meshes[level])
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            print(json.dumps({"tree": tree, "triangles": bvh.num_triangles, "wall": wall, "cpu": cpu,
                              "load": os.getloadavg()[0]}), flush=True)
            bvh.destroy()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", default="main")
    ap.add_argument("--alternations", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--levels", type=int, nargs="+", default=[4, 5, 6, 7, 8])
    ap.add_argument("--identical", action="store_true")
    ap.add_argument("--child", nargs=2, metavar=("TREE", "CACHE"), help=argparse.SUPPRESS)
    ap.add_argument("--dump", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        _child(a.child[0], a.rounds, a.levels, a.child[1], a.dump)
        return
    import numpy as np

    with tempfile.TemporaryDirectory(prefix="bvh_build_") as tmp:
        base = Path(tmp) / "base"
        base.mkdir()
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", a.base], capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
        trees = {a.base: str(base), "this tree": str(ROOT)}
        env = {**os.environ, "XDG_RUNTIME_DIR": os.environ.get("XDG_RUNTIME_DIR", "/tmp")}
        if a.identical:
            dumps = []
            for name, tree in trees.items():
                d = Path(tmp) / f"dump{len(dumps)}"
                d.mkdir()
                subprocess.run([sys.executable, __file__, "--child", tree, tmp, "--dump", str(d), "--levels",
                                *map(str, a.levels)], check=True, env=env)
                dumps.append(d)
            for path in sorted(dumps[0].iterdir()):
                with np.load(path, allow_pickle=False) as x, np.load(dumps[1] / path.name, allow_pickle=False) as y:
                    same = all(x[k].tobytes() == y[k].tobytes() and x[k].shape == y[k].shape for k in ("rec", "compact", "need"))
                    print(f"{x['name']} ({len(x['rec'])} triangles): bottom level {'identical' if same else 'DIFFERS'}")
        rows = []
        for i in range(a.alternations):
            for name, tree in trees.items():
                out = subprocess.run([sys.executable, __file__, "--child", tree, tmp, "--rounds", str(a.rounds),
                                      "--levels", *map(str, a.levels)], capture_output=True, text=True, check=True, env=env)
                rows += [dict(json.loads(line), name=name) for line in out.stdout.splitlines() if line.startswith("{")]
            print(f"alternation {i + 1} of {a.alternations} done", file=sys.stderr, flush=True)
    loads = [r["load"] for r in rows]
    n = a.alternations * a.rounds
    print(f"SceneBVH build (icosphere), medians of {n} a cell, {a.base} and this tree alternated in separate "
          f"processes; load average {min(loads):.1f}-{max(loads):.1f}")
    print(f"| triangles | {a.base}: wall s | {a.base}: CPU s | this tree: wall s | this tree: CPU s | CPU ratio | wall ratio |")
    print("|---|---|---|---|---|---|---|")
    for tris in sorted({r["triangles"] for r in rows}):
        med = {(name, key): float(np.median([r[key] for r in rows if r["name"] == name and r["triangles"] == tris]))
               for name in trees for key in ("wall", "cpu")}
        b, t = a.base, "this tree"
        print(f"| {tris:,} | {med[b, 'wall']:.3f} | {med[b, 'cpu']:.3f} | {med[t, 'wall']:.3f} | {med[t, 'cpu']:.3f} | "
              f"{med[t, 'cpu'] / med[b, 'cpu']:.2f} | {med[t, 'wall'] / med[b, 'wall']:.2f} |")


if __name__ == "__main__":
    main()
