"""docs/cornell.png: the Cornell box live / direct only (--bounces 0) / baked (converged, 64 rays), 256^2 each.

    python tools/cornell_strip.py docs/cornell.png
"""
import sys, tempfile, numpy as np, wgpu_illum as wi
from pathlib import Path
from PIL import Image
from wgpu_illum.images.color import linear_to_srgb8
scene = wi.load_scene("assets/scenes/cornell.toml")
r = wi.Renderer()
size = dict(width=256, height=256)
panels = [r.render(scene.with_overrides(**size))]
with tempfile.TemporaryDirectory() as tmp:
    for name, kw in (("direct", {"bounces": 0}), ("baked", {})):
        rep = wi.bake(scene, Path(tmp) / name, **kw)
        print(rep.summary())
        panels.append(r.render(wi.load_scene(Path(tmp) / name / "baked.toml").with_overrides(**size)))
img = np.concatenate([linear_to_srgb8(np.clip(p[..., :3], 0, 1)) for p in panels], 1)
tmp = Path(sys.argv[1] + ".tmp.png")
Image.fromarray(img).save(tmp)
tmp.replace(sys.argv[1])
