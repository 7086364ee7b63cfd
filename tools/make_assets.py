"""Makes the project's own small texture images in assets/textures (run once; the files are committed).

    python tools/make_assets.py
"""

from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def checker(n=256, squares=8):
    """An sRGB-coloured checker with a hue ramp and a thin grid: shows orientation, seams and mips."""
    y, x = np.mgrid[0:n, 0:n] / n
    c = ((np.floor(x * squares) + np.floor(y * squares)) % 2)[..., None]
    ramp = np.stack([0.3 + 0.6 * x, 0.25 + 0.5 * y, 0.9 - 0.6 * x], -1)
    img = ramp * (0.35 + 0.65 * c)
    grid = ((x * squares) % 1 < 0.04) | ((y * squares) % 1 < 0.04)
    img[grid] = (0.95, 0.95, 0.9)
    img[(x < 0.12) & (y < 0.12)] = (0.9, 0.1, 0.1)          # a red corner: u = v = 0
    return img


def bricks(w=256, h=128):
    y, x = np.mgrid[0:h, 0:w]
    row = y // 16
    xo = (x + (row % 2) * 16) % 32
    mortar = (y % 16 < 2) | (xo < 2)
    rng = np.random.default_rng(1)
    tint = rng.uniform(0.8, 1.1, (h // 16 + 1, w // 32 + 2))[row, (x + (row % 2) * 16) // 32]
    img = np.stack([0.62 * tint, 0.28 * tint, 0.2 * tint], -1)
    img[mortar] = (0.75, 0.74, 0.7)
    return img


def sky(w=256, h=128):
    """A linear HDR lat-long sky: blue gradient, a warm sun (values > 1), a checkered ground."""
    j, i = np.mgrid[0:h, 0:w]
    u, v = (i + 0.5) / w, (j + 0.5) / h
    theta = v * np.pi                                # 0 up
    phi = (u - 0.5) * 2 * np.pi                      # 0 towards -z
    img = np.zeros((h, w, 3))
    up = np.cos(theta)
    img[:] = np.stack([0.25 + 0.3 * (1 - up), 0.45 + 0.25 * (1 - up), 0.9 - 0.1 * (1 - up)], -1) * (up > 0)[..., None]
    ground = up <= 0
    chk = ((np.floor(phi / (np.pi / 8)) + np.floor(theta / (np.pi / 16))) % 2)
    img[ground] = (np.stack([0.25 + 0.2 * chk, 0.2 + 0.15 * chk, 0.15 + 0.1 * chk], -1))[ground]
    sun = np.exp(-((theta - 0.7) ** 2 + (phi - 0.9) ** 2) / 0.004)
    img += sun[..., None] * np.array([8.0, 7.0, 5.0])
    return img


def bumps(w=256, h=128):
    """A height map (linear, in [0, 1]): rounded studs on a grid."""
    y, x = np.mgrid[0:h, 0:w]
    cx, cy = (x % 32) - 15.5, (y % 32) - 15.5
    r2 = (cx * cx + cy * cy) / 100.0
    return np.clip(1.0 - r2, 0, 1) ** 0.5


def lightmap(n=128):
    """A light map on [0, 1]^2 (linear): three soft pools of light on a dim floor, as a
    Quake-style baked illumination would leave them."""
    y, x = (np.mgrid[0:n, 0:n] + 0.5) / n
    img = np.full((n, n, 3), 0.12)
    for cx, cy, col in ((0.3, 0.3, (1.0, 0.85, 0.6)), (0.72, 0.4, (0.5, 0.7, 1.0)), (0.5, 0.78, (1.0, 0.6, 0.5))):
        img += np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / 0.012)[..., None] * np.array(col) * 1.2
    return img


def main():
    import OpenImageIO as oiio
    out = ROOT / "assets" / "textures"
    out.mkdir(parents=True, exist_ok=True)
    for name, img in (("checker.png", checker()), ("bricks.png", bricks())):
        data = np.round(np.clip(img, 0, 1) * 255).astype(np.uint8)     # stored as sRGB code values
        o = oiio.ImageOutput.create(str(out / name))
        o.open(str(out / name), oiio.ImageSpec(data.shape[1], data.shape[0], 3, "uint8"))
        o.write_image(data)
        o.close()
        print(out / name)
    hb = bumps().astype(np.float32)[..., None]
    o = oiio.ImageOutput.create(str(out / "studs.exr"))
    o.open(str(out / "studs.exr"), oiio.ImageSpec(hb.shape[1], hb.shape[0], 1, "half"))
    o.write_image(hb)
    o.close()
    print(out / "studs.exr")
    lm = lightmap().astype(np.float32)
    o = oiio.ImageOutput.create(str(out / "lightmap.exr"))
    o.open(str(out / "lightmap.exr"), oiio.ImageSpec(lm.shape[1], lm.shape[0], 3, "half"))
    o.write_image(lm)
    o.close()
    print(out / "lightmap.exr")
    img = sky().astype(np.float32)                 # linear, HDR: EXR
    o = oiio.ImageOutput.create(str(out / "sky.exr"))
    spec = oiio.ImageSpec(img.shape[1], img.shape[0], 3, "half")
    spec.attribute("compression", "zip")
    o.open(str(out / "sky.exr"), spec)
    o.write_image(img)
    o.close()
    print(out / "sky.exr")
    gltf_assets()


def gltf_assets():
    """assets/scenes/lit.glb: issue 16's test file (a blue sphere and a floor, a point light, a
    spotlight, a perspective camera), built by wgpu_illum.testing.gltf_files."""
    import sys
    sys.path.insert(0, str(ROOT))
    from wgpu_illum.testing.gltf_files import lit_scene
    print(lit_scene().write(ROOT / "assets" / "scenes" / "lit.glb"))


if __name__ == "__main__":
    main()
