"""Light leaking through a thin wall, on assets/scenes/leaks.toml (docs/bake-quality.md).

    python benchmarks/bake_leaks.py

Bakes the scene with the bake's own layout (charts cut at the wall, radiosity/charts.py) and with
the renderer's uvs (radiosity/run.py bake_layout off), at 0 and 2 bounces, and measures as
tests/radiosity/test_leaks.py does (its ``leak``): the largest lookup on the dark floor within one
texel of the wall against the lit floor's mean within four texels.
"""
import sys
import tempfile
from pathlib import Path

import wgpu_illum as wi
from wgpu_illum.radiosity import run

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "radiosity"))
import test_leaks as T  # noqa: E402
scene = wi.load_scene(Path(__file__).resolve().parents[1] / "assets" / "scenes" / "leaks.toml")
with tempfile.TemporaryDirectory() as tmp:
    for name, off in (("cut charts", False), ("renderer uvs", True)):
        keep = run.bake_layout
        if off:
            run.bake_layout = lambda *a, **k: None
        for b in (0, 2):
            out = Path(tmp) / f"{name}{b}".replace(" ", "_")
            wi.bake(scene, out, bounces=b)
            dark, lit = T.leak(out)
            print(f"{name:12s} bounces {b}: dark side within a texel max {dark:.4f}, lit side near the wall mean {lit:.4f}: {100*dark/lit:.1f} %")
        run.bake_layout = keep
