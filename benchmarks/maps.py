"""ms per frame at 1024x1024 of the default scene with and without each map (render + readback,
median of N frames after warm-up, interleaved rounds).

    python benchmarks/maps.py [--frames 10]
"""

import argparse
import copy
import time
from pathlib import Path

import numpy as np

import wgpu_illum as wi
from wgpu_illum.scene.model import (BumpMap, Displacement, EnvMap, LightMap, Texture)

ROOT = Path(__file__).resolve().parents[1]
TEX = ROOT / "assets" / "textures"


def variants():
    base = wi.load_scene(ROOT / "assets" / "scenes" / "default.toml").with_overrides(width=1024, height=1024)
    out = {"no maps": base}
    s = copy.deepcopy(base)
    s.materials["red_plastic"].texture = Texture(path=str(TEX / "checker.png"))
    s.materials["default"].texture = Texture(path=str(TEX / "checker.png"), mapping="planar", axis=(0, 1, 0),
                                             up=(1, 0, 0), size=3.0)
    out["texture (ground planar + sphere uvs, trilinear)"] = s
    s = copy.deepcopy(base)
    s.materials["red_plastic"].env = EnvMap(equirect=str(TEX / "sky.exr"), size=128, combine="add", reflectivity=0.3)
    out["environment map (sphere)"] = s
    s = copy.deepcopy(base)
    s.materials["red_plastic"].bump = BumpMap(path=str(TEX / "studs.exr"), scale=0.004)
    out["bump map (sphere)"] = s
    s = copy.deepcopy(base)
    s.objects[1].displacement = Displacement(path=str(TEX / "studs.exr"), scale=0.08, level=3)
    out["displacement map (sphere, level 3: 147k triangles)"] = s
    s = copy.deepcopy(base)
    s.materials["default"].lightmap = LightMap(path=str(TEX / "lightmap.exr"))
    out["light map (ground, xatlas uv2)"] = s
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=10)
    args = ap.parse_args(argv)
    r = wi.Renderer()
    scenes = variants()
    for s in scenes.values():
        for _ in range(2):
            r.render(s)
    times = {k: [] for k in scenes}
    for i in range(args.frames):
        for k, s in scenes.items():
            t = time.perf_counter()
            r.render(s)
            times[k].append(1e3 * (time.perf_counter() - t))
        print(f"round {i + 1}/{args.frames}", flush=True, end="\r")
    print(f"\n1024x1024, {args.frames} interleaved rounds after 2 warm-up frames, on {r.ctx.adapter.summary}")
    base = np.median(times["no maps"])
    for k, v in times.items():
        print(f"{k:50} {np.median(v):8.1f} ms  (min {min(v):.1f}, max {max(v):.1f}; x{np.median(v) / base:.2f})")


if __name__ == "__main__":
    main()
