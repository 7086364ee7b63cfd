"""Bake time against error on the Cornell box (assets/scenes/cornell.toml).

    python benchmarks/bake_error.py [--size 128] [--ref-rays 512] [--out out/bake_error.json]

The reference is a bake at --ref-resolution texels per unit with --ref-rays rays per texel to a
residual of 1e-5; every other bake is rendered at --size^2 and compared pixel by pixel with the
reference's render: RMS of the difference over the RMS of the reference (the relative RMS error;
the reference's own gathering noise is in it, about sqrt(rays / ref_rays) of a bake's).  Rows:
resolution x rays (converged), then bounces at one resolution and ray count.  Times are the
bake's own (texels, xatlas from its disk cache, GPU casts, bounces), on whatever machine runs it.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import wgpu_illum as wi

ROOT = Path(__file__).resolve().parents[1]


def render_baked(folder: Path, size: int, renderer) -> np.ndarray:
    scene = wi.load_scene(folder / "baked.toml").with_overrides(width=size, height=size)
    return renderer.render(scene)[..., :3].astype(np.float64)


def run(size: int, ref_res: float, ref_rays: int, grid, bounce_sweep, out: Path | None) -> list[dict]:
    scene = wi.load_scene(ROOT / "assets" / "scenes" / "cornell.toml")
    r = wi.Renderer()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        residual, scene.bake.residual = scene.bake.residual, 1e-5
        wi.bake(scene, Path(tmp) / "ref", resolution=ref_res, rays=ref_rays, bounces="converge")
        scene.bake.residual = residual
        ref = render_baked(Path(tmp) / "ref", size, r)
        print(f"reference: resolution {ref_res}, {ref_rays} rays, {time.perf_counter() - t:.1f} s", file=sys.stderr)
        norm = float(np.sqrt((ref ** 2).mean()))
        cases = [(res, rays, "converge") for res in grid[0] for rays in grid[1]]
        cases += [(bounce_sweep[0], bounce_sweep[1], b) for b in bounce_sweep[2]]
        for i, (res, rays, bounces) in enumerate(cases):
            folder = Path(tmp) / f"c{i}"
            rep = wi.bake(scene, folder, resolution=res, rays=rays, bounces=bounces)
            img = render_baked(folder, size, r)
            err = float(np.sqrt(((img - ref) ** 2).mean())) / norm
            row = {"resolution": res, "rays": rays, "bounces": bounces, "bounces_done": rep.result.bounces,
                   "texels": rep.texels, "bake_s": rep.result.timings["total_s"], "rel_rms": err}
            rows.append(row)
            print(f"res {res:4g}  rays {rays:4d}  bounces {str(bounces):>8} ({rep.result.bounces:2d})  "
                  f"texels {rep.texels:6d}  bake {row['bake_s']:6.1f} s  rel RMS {100 * err:6.2f} %", flush=True)
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"size": size, "ref_resolution": ref_res, "ref_rays": ref_rays, "rows": rows}, indent=1))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--ref-resolution", type=float, default=8.0)
    ap.add_argument("--ref-rays", type=int, default=512)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args(argv)
    run(a.size, a.ref_resolution, a.ref_rays, ((2.0, 4.0, 8.0), (16, 64, 256)), (8.0, 64, (0, 1, 2, 4, 8)), a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
