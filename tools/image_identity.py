"""Bit-identity of every image and every GPU-evaluated shading point, before and after a refactor.

    python tools/image_identity.py --write out/identity-before.json     # on the old tree
    python tools/image_identity.py --compare out/identity-before.json   # on the new tree: exit 1 on any change

It renders every example scene (assets/scenes/*.toml) in every shading mode (as written, flat, gouraud,
phong, auto), at its own size with MSAA as written and at 1 sample, and every conformance image case
(the default suite and the hard cases), hashing the colour (rgba32float), depth and visibility buffers;
and it evaluates every conformance point case (the hard point cases, the generated ones and model-check's
random cases) through ``cs_shade_points``, hashing each term's values.  The hashes are SHA-256 of the
raw bytes: the comparison is to the bit, with no tolerance.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _imports():
    """The modules this script needs, wherever the tree keeps them (the flat tree or the layered one)."""
    import importlib

    def first(*names):
        for n in names:
            try:
                return importlib.import_module(n)
            except ModuleNotFoundError:
                continue
        raise ModuleNotFoundError(names[0])

    wi = importlib.import_module("wgpu_illum")
    conf = first("wgpu_illum.conform.suites", "wgpu_illum.conformance")
    hard = first("wgpu_illum.conform.hardcases", "wgpu_illum.hardcases")
    mc = first("wgpu_illum.conform.modelcheck", "wgpu_illum.modelcheck")
    points = first("wgpu_illum.gpu.points", "wgpu_illum.points")
    return wi, conf, hard, mc, points


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def collect(progress=print) -> dict[str, str]:
    wi, conf, hard, mc, points = _imports()
    r = wi.Renderer()
    out: dict[str, str] = {}

    def frame(name, scene, **kw):
        res = r.render_frame(scene, depth=True, visibility=True, **kw)
        out[name] = _digest(res.color, res.depth, res.visibility)

    for path in sorted((ROOT / "assets" / "scenes").glob("*.toml")):
        scene = wi.load_scene(path)
        for shading in (None, "flat", "gouraud", "phong", "auto"):
            for samples in (None, 1):
                try:
                    frame(f"scene/{path.stem}/{shading or 'as-written'}/samples={samples or 'as-written'}",
                          scene, shading=shading, samples=samples)
                except wi.InputError as e:       # e.g. a Phong-only map asked for in flat: recorded, must stay
                    out[f"scene/{path.stem}/{shading or 'as-written'}/samples={samples or 'as-written'}"] = "InputError: " + str(e).replace(str(ROOT), "<root>")
        progress(f"scene {path.stem}: {len(out)} records")

    for case in conf.default_suite():
        frame(f"conform/default/{case.name}", case.scene, samples=1)
    progress(f"default suite: {len(out)} records")
    with tempfile.TemporaryDirectory() as tmp:
        for case, _intended in hard.image_cases(tmp):
            frame(f"conform/hard-images/{case.name}", case.scene, samples=1)
    progress(f"hard image cases: {len(out)} records")

    pcs = hard.point_cases() + [hard.generated_cases(20_000)]
    for c in pcs:
        g = points.shade_points_gpu(c.points, c.materials, c.lights, c.frame, r.ctx)
        out[f"conform/hard-points/{c.name}"] = _digest(g)
    for seed in range(3):
        pts, mats, lights, fr = mc.random_case(100_000, seed=seed)
        out[f"conform/model-check/seed={seed}"] = _digest(points.shade_points_gpu(pts, mats, lights, fr, r.ctx))
    progress(f"point cases: {len(out)} records")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", type=Path, help="write the hashes to this JSON file")
    g.add_argument("--compare", type=Path, help="compare against the hashes in this JSON file")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    got = collect(lambda m: print(m, file=sys.stderr, flush=True))
    if args.write:
        args.write.parent.mkdir(parents=True, exist_ok=True)
        args.write.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
        print(f"{len(got)} records written to {args.write} in {time.perf_counter() - t0:.0f} s")
        return 0
    want = json.loads(args.compare.read_text())
    changed = sorted(k for k in want if k in got and got[k] != want[k])
    missing = sorted(set(want) - set(got))
    added = sorted(set(got) - set(want))
    for k in changed:
        print(f"CHANGED {k}")
    for k in missing:
        print(f"MISSING {k}")
    for k in added:
        print(f"NEW     {k}")
    same = len(want) - len(changed) - len(missing)
    print(f"{same} identical, {len(changed)} changed, {len(missing)} missing, {len(added)} new "
          f"({time.perf_counter() - t0:.0f} s)")
    return 1 if changed or missing else 0


if __name__ == "__main__":
    sys.exit(main())
