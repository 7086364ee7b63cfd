"""The same glTF file through pygfx's loader (``pygfx.load_gltf``) and through ours, side by side,
with loose checks that they agree where pygfx supports the feature.

    python -m wgpu_illum.bench.gltf_peer assets/scenes/lit.glb -o out/gltf_peer.png [--size 320x240]

What pygfx 0.17's loader does not load as the spec says, and what is done about it here (each
correction is printed):

* a camera without ``zfar`` (infinite far plane) raises ``TypeError`` in PerspectiveCamera: the
  file handed to pygfx gets our importer's far plane;
* ``yfov`` (radians) is passed as pygfx's ``fov`` (degrees, and spanning the mean of the width and
  height, not the height): the camera is rebuilt with :func:`pygfx_fov`;
* lights get ``decay = 0`` (no falloff) instead of glTF's inverse square: decay is set to 2;
* a spotlight's ``angle`` is its ``innerConeAngle`` (penumbra 0): set to ``outerConeAngle`` with
  penumbra 1 - inner / outer (pygfx's smooth edge, like glTF's);
* ``range`` becomes ``distance`` (kept).

The checks (:func:`compare`), on the two 8-bit sRGB images, all loose by design - the models differ
(Blinn-Phong against GGX; our hard-edged cone against pygfx's smooth one):

* framing: the masks of covered pixels (any channel > 2/255) overlap with IoU >= 0.95;
* lit side (a render with the point light alone): the direction from the sphere's centroid to the
  centroid of its brightest fifth differs by < 30 degrees;
* spot cone (a render with the spotlight alone): the lit floor regions (luminance > 15 % of the
  image's largest) have centroids within 5 % of the image width and areas within a factor 2;
* brightness (the point light alone): the median ratio of linear luminance on the grey floor,
  where both are lit, is within a factor 1.25 (the intensity / pi mapping of docs/gltf.md).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
from pathlib import Path

import numpy as np

from wgpu_illum.bench.peers import pygfx_fov
from wgpu_illum.core.glb import read_gltf_bytes, write_glb
from wgpu_illum.images.color import srgb_to_linear
from wgpu_illum.core.text import size_argument

THRESHOLDS = {"framing_iou": 0.95, "lit_side_degrees": 30.0, "spot_centroid": 0.05, "spot_area_factor": 2.0,
              "floor_factor": 1.25}


def pygfx_copy(src: Path, dst: Path, far: float, drop_lights=()) -> None:
    """``src`` (a .glb) written to ``dst`` with every perspective camera's ``zfar`` set to ``far``
    where it had none, and the lights of ``drop_lights`` (node indices) removed from their nodes."""
    _, js, blob = read_gltf_bytes(src.read_bytes(), "glb")
    js = copy.deepcopy(js)
    for c in js.get("cameras", []):
        if c.get("type") == "perspective" and "zfar" not in c["perspective"]:
            c["perspective"]["zfar"] = far
    for i in drop_lights:
        js["nodes"][i].pop("extensions", None)
    dst.write_bytes(write_glb(js, blob or b""))


def render_pygfx(path: Path, size: tuple[int, int], camera_index: int = 0) -> tuple[np.ndarray, list[str]]:
    """(H, W, 4) uint8 sRGB of pygfx's loader's scene with the corrections of the module's text."""
    import pygfx as gfx
    from rendercanvas.offscreen import RenderCanvas

    notes = []
    g = gfx.load_gltf(str(path), quiet=True)
    _, js, _ = read_gltf_bytes(path.read_bytes(), "glb")
    lights_js = js.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    for ob in g.scene.iter():
        if isinstance(ob, (gfx.PointLight, gfx.SpotLight)) and ob.decay != 2:
            notes.append(f"{type(ob).__name__} decay {ob.decay} -> 2 (glTF's inverse square)")
            ob.decay = 2.0
        if isinstance(ob, gfx.SpotLight):
            spot = next(li["spot"] for li in lights_js if li["type"] == "spot")
            inner, outer = spot.get("innerConeAngle", 0.0), spot.get("outerConeAngle", math.pi / 4)
            notes.append(f"SpotLight angle {ob.angle:.3f} (inner) -> {outer:.3f} (outer), penumbra "
                         f"{1 - inner / outer:.3f}")
            ob.angle, ob.penumbra = outer, 1.0 - inner / outer
    cam_js = js["cameras"][camera_index]["perspective"]
    loaded = g.cameras[camera_index]
    w, h = size
    fov = pygfx_fov(cam_js["yfov"], w / h)
    notes.append(f"camera fov {loaded.fov:.3f} (yfov in radians taken as degrees, and as pygfx's fov) -> "
                 f"{fov:.3f} degrees (pygfx's fov spans (width + height) / 2)")
    cam = gfx.PerspectiveCamera(fov, w / h, depth_range=(cam_js["znear"], cam_js["zfar"]))
    cam.local.matrix = loaded.world.matrix
    g.scene.add(gfx.Background.from_color((0, 0, 0, 1)))
    canvas = RenderCanvas(size=(w, h), pixel_ratio=1)
    renderer = gfx.renderers.WgpuRenderer(canvas, pixel_scale=1, ppaa="none")
    canvas.request_draw(lambda: renderer.render(g.scene, cam))
    img = np.asarray(canvas.draw()).copy()
    canvas.close()
    return img, notes


def render_ours(path: Path, size: tuple[int, int], renderer=None) -> np.ndarray:
    """(H, W, 4) uint8 sRGB of our render of the glTF file."""
    from wgpu_illum.gpu.renderer import Renderer
    from wgpu_illum.images.write import to_png8
    from wgpu_illum.scene.files import load_scene

    renderer = renderer or Renderer()
    return to_png8(renderer.render(load_scene(path), size=size))


def _mask_centroid(mask: np.ndarray) -> np.ndarray:
    ys, xs = np.nonzero(mask)
    return np.array([xs.mean(), ys.mean()])


def lit_direction(img: np.ndarray) -> np.ndarray:
    """Unit image-plane vector from the blue sphere's centroid to that of its brightest fifth."""
    rgb = img[..., :3].astype(float)
    sphere = (rgb[..., 2] > rgb[..., 0] + 20) & (rgb[..., 2] > 30)
    lum = rgb.sum(-1)
    bright = sphere & (lum >= np.quantile(lum[sphere], 0.8))
    d = _mask_centroid(bright) - _mask_centroid(sphere)
    n = np.linalg.norm(d)
    return d / n if n > 0 else d                    # evenly lit: no direction (the check then fails)


def compare(images: dict) -> dict:
    """The figures of the module's checks and whether each passes; ``images``: {(who, lights):
    uint8 image} for who in ours / pygfx and lights in all / point / spot."""
    ours, theirs = images["ours", "all"], images["pygfx", "all"]
    ours_spot, theirs_spot = images["ours", "spot"], images["pygfx", "spot"]
    a, b = ours[..., :3].max(-1) > 2, theirs[..., :3].max(-1) > 2
    iou = float((a & b).sum() / (a | b).sum())
    da, db = lit_direction(images["ours", "point"]), lit_direction(images["pygfx", "point"])
    angle = math.degrees(math.acos(max(-1.0, min(1.0, float(da @ db)))))
    spots = []
    for img in (ours_spot, theirs_spot):
        lum = img[..., :3].astype(float).sum(-1)
        spots.append(lum > 0.15 * lum.max())
    dc = float(np.linalg.norm(_mask_centroid(spots[0]) - _mask_centroid(spots[1])) / ours.shape[1])
    lin = [srgb_to_linear(images[who, "point"][..., :3] / 255.0) for who in ("ours", "pygfx")]
    floor = (np.abs(lin[0][..., 0] - lin[0][..., 2]) < 0.02) & (lin[0].max(-1) > 0.05) & (lin[1].max(-1) > 0.05)
    floor_ratio = float(np.median(lin[0][floor].sum(-1) / lin[1][floor].sum(-1))) if floor.any() else math.nan
    ratio = float(spots[0].sum() / max(spots[1].sum(), 1))
    t = THRESHOLDS
    return {"framing_iou": iou, "lit_side_degrees": angle, "spot_centroid": dc, "spot_area_ratio": ratio,
            "floor_ratio": floor_ratio,
            "pass": {"framing": iou >= t["framing_iou"], "lit_side": angle < t["lit_side_degrees"],
                     "floor": 1 / t["floor_factor"] <= floor_ratio <= t["floor_factor"],
                     "spot": dc < t["spot_centroid"] and 1 / t["spot_area_factor"] <= ratio <= t["spot_area_factor"]}}


def side_by_side(path: Path, size: tuple[int, int], work: Path, renderer=None) -> tuple[np.ndarray, dict, list]:
    """(rows: every light, the spotlight alone, the point light alone; columns: ours | pygfx, as one
    uint8 image; compare()'s figures; the corrections made for pygfx)."""
    from wgpu_illum.scene.files import load_scene

    scene = load_scene(path)
    _, js, _ = read_gltf_bytes(path.read_bytes(), "glb")
    kinds = {i: js["extensions"]["KHR_lights_punctual"]["lights"][n["extensions"]["KHR_lights_punctual"]["light"]]
             ["type"] for i, n in enumerate(js["nodes"]) if "KHR_lights_punctual" in n.get("extensions", {})}
    images, notes = {}, []
    for lights in ("all", "spot", "point"):
        copy_path = work / f"gltf_peer_{lights}.glb"
        pygfx_copy(path, copy_path, scene.camera.far, [i for i, k in kinds.items() if lights not in ("all", k)])
        images["ours", lights] = render_ours(copy_path, size, renderer)
        images["pygfx", lights], n = render_pygfx(copy_path, size)
        notes = notes or n
    figures = compare(images)
    img = np.concatenate([np.concatenate([images["ours", k], images["pygfx", k]], 1) for k in ("all", "spot", "point")])
    return img, figures, notes


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gltf", type=Path, help="a .glb with a perspective camera, a spotlight and a blue sphere")
    ap.add_argument("-o", "--output", type=Path, default=Path("out/gltf_peer.png"))
    ap.add_argument("--size", type=size_argument, default=(320, 240))
    args = ap.parse_args(argv)
    from wgpu_illum.images.write import write_image

    args.output.parent.mkdir(parents=True, exist_ok=True)
    img, figures, notes = side_by_side(args.gltf, args.size, args.output.parent)
    for n in notes:
        print(f"pygfx correction: {n}")
    print(json.dumps(figures, indent=1))
    write_image(args.output, srgb_to_linear(img.astype(np.float32) / 255.0))
    print(args.output)
    return 0 if all(figures["pass"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
