"""Mitsuba 3 as the outside reference for the baker: the same scene path-traced, diffuse BSDFs,
the same lights, against our baked render, pixel by pixel.

    python benchmarks/mitsuba_cornell.py [SCENE] [--size 128] [--spp 256] [--bounces 0 1 2 4 8 converge]

Needs the `mitsuba` package (`pip install mitsuba`; the `bench` extra); without it, says so and
exits 0.  Units: our colour is radiance, our light maps store L with C = E + k_d L, so Mitsuba's
diffuse BSDF takes reflectance k_d, an area emitter radiance E, and a point light intensity
pi I (our point lights carry no 1/pi: k_d I cos / d^2 is Mitsuba's (k_d / pi) (pi I) cos / d^2).
Only point lights with attenuation [0, 0, 1] (physical) and emissive surfaces are converted.
Our bake with N bounces is compared with Mitsuba's path tracer at max_depth N + 2 (N = 0: direct
light only), "converge" with max_depth 64.  Error: the RMS of the difference over the RMS of
Mitsuba's image, over the pixels both cover with the same object (edges differ: ours is one sample
per pixel).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import wgpu_illum as wi
from wgpu_illum.bench.mitsuba import compare, interior, mitsuba_scene

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default=str(ROOT / "assets/scenes/cornell.toml"))
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--rays", type=int, default=64)
    ap.add_argument("--bounces", nargs="+", default=["0", "1", "2", "4", "8", "converge"])
    ap.add_argument("--images", type=Path, help="write ours | Mitsuba's side by side per bounce count here (EXR)")
    a = ap.parse_args(argv)
    try:
        import mitsuba as mi
    except ImportError:
        print("mitsuba is not installed (pip install mitsuba): no outside reference", file=sys.stderr)
        return 0
    mi.set_variant("scalar_rgb")
    scene = wi.load_scene(a.scene).with_overrides(width=a.size, height=a.size)
    r = wi.Renderer()
    with tempfile.TemporaryDirectory() as tmp:
        for b in a.bounces:
            bounces = b if b == "converge" else int(b)
            t = time.perf_counter()
            rep = wi.bake(scene, Path(tmp) / f"b{b}", bounces=bounces, rays=a.rays)
            t_bake = time.perf_counter() - t
            baked = wi.load_scene(Path(tmp) / f"b{b}" / "baked.toml").with_overrides(width=a.size, height=a.size)
            frame = r.render_frame(baked, visibility=True)
            ours = frame.color[..., :3].astype(np.float64)
            depth = 64 if b == "converge" else bounces + 2
            t = time.perf_counter()
            ref = np.asarray(mi.render(mi.load_dict(mitsuba_scene(mi, scene, Path(tmp), a.spp, depth))), np.float64)[..., :3]
            t_mi = time.perf_counter() - t
            same = interior(frame.visibility)
            print(f"bounces {b:>8}: ours {t_bake:5.1f} s bake (+ {rep.result.bounces} bounces), Mitsuba path "
                  f"max_depth {depth} {a.spp} spp {t_mi:5.1f} s; rel RMS {100 * compare(ours, ref, same):6.2f} % "
                  f"over {same.mean() * 100:.0f}% of the pixels", flush=True)
            if a.images:
                from wgpu_illum.images.write import write_image
                a.images.mkdir(parents=True, exist_ok=True)
                write_image(a.images / f"bounces_{b}.exr", np.concatenate([ours, ref], 1).astype(np.float32))
    return 0


if __name__ == "__main__":
    sys.exit(main())
