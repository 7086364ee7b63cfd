"""Gathering noise of the Cornell box bake by sampler, at equal rays.

    python benchmarks/bake_noise.py [--size 128] [--ref-rays 1024] [--rays 16 64 256]

One reference bake (8 texels per unit, --ref-rays rays, Sobol directions, seed 0, to a residual of
1e-5), then per ray count a bake with each sampler (radiosity/gather.py SAMPLER: "jittered", each
pass of 16 rays its own jittered 4 x 4 grid rotated per texel, the sampler before; "sobol", a
texel's rays over all passes one (0, m, 2)-net, Cranley-Patterson rotated per texel), seed 1 (a
seed of its own: the reference's first rays must not be the bake's), converged, at the same
resolution, rendered at --size^2 and compared pixel by pixel with the reference's render (relative
RMS, as benchmarks/bake_error.py; the reference's own noise, about sqrt(rays / ref_rays) of a
bake's, is in it).  The samplers alternate within one process.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import wgpu_illum as wi
from wgpu_illum.radiosity import gather

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bake_error import ROOT, render_baked  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--ref-rays", type=int, default=1024)
    ap.add_argument("--rays", type=int, nargs="+", default=[16, 64, 256])
    a = ap.parse_args(argv)
    scene = wi.load_scene(ROOT / "assets" / "scenes" / "cornell.toml")
    r = wi.Renderer()
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        residual, scene.bake.residual = scene.bake.residual, 1e-5
        gather.SAMPLER = "sobol"
        wi.bake(scene, Path(tmp) / "ref", rays=a.ref_rays, bounces="converge", seed=0)
        scene.bake.residual = residual
        ref = render_baked(Path(tmp) / "ref", a.size, r)
        norm = float(np.sqrt((ref ** 2).mean()))
        print(f"reference: {a.ref_rays} rays, {time.perf_counter() - t:.1f} s", file=sys.stderr)
        for rays in a.rays:
            for sampler in ("jittered", "sobol"):
                gather.SAMPLER = sampler
                folder = Path(tmp) / f"{sampler}{rays}"
                rep = wi.bake(scene, folder, rays=rays, seed=1)
                err = float(np.sqrt(((render_baked(folder, a.size, r) - ref) ** 2).mean())) / norm
                print(f"rays {rays:4d}  {sampler:8s}  bake {rep.result.timings['total_s']:6.1f} s  "
                      f"rel RMS {100 * err:6.3f} %", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
