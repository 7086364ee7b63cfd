"""Seams between light-map charts, measured on assets/scenes/seams.toml.

    python benchmarks/bake_seams.py [--delta 0.25]

The scene is baked three times: with the renderer's uvs (xatlas packed for a 1024 atlas,
radiosity/run.py bake_layout off), with the bake's own chart layout (charts packed at the bake's
resolution with gutters), and with that layout and the seams stitched (radiosity/seams.py); for each the light map is looked up as the renderer does
(radiosity/lookup.py) at points --delta texels from each of the sphere's edges into both faces:
the step |L_a - L_b| across chart seams against the step across edges inside a chart (the
exact light is smooth across both), as mean and max over the edges, relative to the map's mean.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

import wgpu_illum as wi
from wgpu_illum.images.write import read_image
from wgpu_illum.radiosity import run
from wgpu_illum.radiosity.lookup import baked_mesh, edge_steps

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "assets" / "scenes" / "seams.toml"


def measure(out: Path, delta_texels: float, index: int = 0) -> dict:
    """Seam and interior steps of object ``index`` of a bake in ``out``."""
    scene = wi.load_scene(SCENE)
    res = float(scene.bake.resolution)
    mesh, model = baked_mesh(out, index)
    img = read_image(out / f"lightmap_{index:03d}.exr")[..., :3].astype(np.float64)
    steps, seam = edge_steps(mesh, model, img, delta_texels / res)
    mean = float(img[img.max(-1) > 0].mean())
    return {"seam_mean": float(steps[seam].mean()) / mean, "seam_max": float(steps[seam].max()) / mean,
            "inner_mean": float(steps[~seam].mean()) / mean, "inner_max": float(steps[~seam].max()) / mean,
            "seams": int(seam.sum()), "inner": int((~seam).sum())}


VARIANTS = {                                   # name: (the bake's own layout, seam stitching)
    "renderer uvs": (False, False), "own layout": (True, False), "own + stitch": (True, True)}


def bake_variant(scene, folder: Path, layout: bool, stitch: bool) -> Path:
    keep = run.bake_layout, run.STITCH
    if not layout:
        run.bake_layout = lambda *a, **k: None
    run.STITCH = stitch
    try:
        wi.bake(scene, folder)
    finally:
        run.bake_layout, run.STITCH = keep
    return folder


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--delta", type=float, default=0.25, help="texels from the edge")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        scene = wi.load_scene(SCENE)
        for k, (name, (layout, stitch)) in enumerate(VARIANTS.items()):
            m = measure(bake_variant(scene, Path(tmp) / f"v{k}", layout, stitch), a.delta)
            print(f"{name:13s} seams ({m['seams']:3d} edges): mean {100 * m['seam_mean']:6.2f} %  max {100 * m['seam_max']:6.2f} %"
                  f"   inside charts ({m['inner']:3d}): mean {100 * m['inner_mean']:6.2f} %  max {100 * m['inner_max']:6.2f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
