"""Texture images on the CPU: loading (OpenImageIO), colour spaces, cube-map layouts.

Images are decoded to linear float on the CPU: 8- and 16-bit PNG/JPEG (and anything whose
metadata says sRGB) through the IEC 61966-2-1 curve, EXR and HDR as stored (linear).  The size and
channel count are checked from the header, before any pixel is decoded or memory allocated.  The
GPU side of textures (upload, mip levels, cube conversion) is :mod:`wgpu_illum.gpu.textures`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wgpu_illum.core.enums import COLORSPACES
from wgpu_illum.core.errors import InputError
from wgpu_illum.images.codec import c_stderr_captured, check_regular_file
from wgpu_illum.images.color import srgb_to_linear

LINEAR_EXTENSIONS = {".exr", ".hdr", ".pfm"}


def _decode(oiio, p: Path, src, field, max_size: int):
    """(texels as float, spec, stored as integers?) of the file's first subimage, its size and
    channel count checked from the header before any texel is decoded."""
    cfg = oiio.ImageSpec()
    cfg.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(str(p), cfg)
    if inp is None:
        err = oiio.geterror()                       # (reading it clears it)
        raise InputError(src, field, f"cannot read image {p}: {err.splitlines()[0] if err else 'unknown format'}")
    try:
        spec = inp.spec()
        w, h, nc = spec.width, spec.height, spec.nchannels
        if not (1 <= w <= max_size and 1 <= h <= max_size):
            raise InputError(src, field, f"image {p.name} is {w}x{h}; each side must be in [1, {max_size}] "
                                         "(the device's maximum texture size)")
        if nc not in (1, 2, 3, 4):
            raise InputError(src, field, f"image {p.name} has {nc} channels; 1 (grey), 2 (grey+alpha), 3 (RGB) or 4 (RGBA) supported")
        data = inp.read_image(0, 0, 0, nc, "float")
        if data is None:
            err = inp.geterror() or oiio.geterror()
            raise InputError(src, field, f"image {p.name} is truncated or corrupt: {(err or 'read failed').splitlines()[0]}")
        is_int = spec.format.basetype in (oiio.UINT8, oiio.UINT16, oiio.INT8, oiio.INT16)
        return data, spec, is_int
    finally:
        inp.close()


def load_image(path, colorspace: str = "auto", *, source=None, field=None, max_size: int = 16384) -> np.ndarray:
    """(H, W, 4) float32 linear RGBA.  InputError (naming ``source`` and ``field``) for a missing,
    unreadable, truncated or oversized file, or an unsupported channel count."""
    import OpenImageIO as oiio
    p = Path(path)
    src = source or str(p)
    if colorspace not in COLORSPACES:
        raise InputError(src, field, f"colorspace must be one of {', '.join(COLORSPACES)} (got {colorspace!r})")
    check_regular_file(p, src, field)
    with c_stderr_captured():                        # libpng's own error lines stay off stderr
        data, spec, is_int = _decode(oiio, p, src, field, max_size)
    h, w, nc = spec.height, spec.width, spec.nchannels
    cs = str(spec.getattribute("oiio:ColorSpace") or "").lower()
    img = np.asarray(data, dtype=np.float64).reshape(h, w, nc)
    if not np.isfinite(img).all():
        raise InputError(src, field, f"image {p.name} holds NaN or Inf texels")
    if colorspace == "auto":
        srgb = ("srgb" in cs) or (is_int and p.suffix.lower() not in LINEAR_EXTENSIONS and "lin" not in cs)
    else:
        srgb = colorspace == "srgb"
    rgba = np.ones((h, w, 4))
    if nc in (1, 2):
        rgba[..., :3] = img[..., :1]
        if nc == 2:
            rgba[..., 3] = img[..., 1]
    else:
        rgba[..., :3] = img[..., :3]
        if nc == 4:
            rgba[..., 3] = img[..., 3]
    if srgb:
        rgba[..., :3] = srgb_to_linear(np.clip(rgba[..., :3], 0, 1))
    return rgba.astype(np.float32)


# Cross layouts, in face-size cells (column, row); each cell holds the face as the face table
# sees it (s right, t down), except the vertical cross's -Z, stored rotated by 180 degrees.
CROSS_H = {0: (2, 1), 1: (0, 1), 2: (1, 0), 3: (1, 2), 4: (1, 1), 5: (3, 1)}      # 4 x 3 cells
CROSS_V = {0: (2, 1), 1: (0, 1), 2: (1, 0), 3: (1, 2), 4: (1, 1), 5: (1, 3)}      # 3 x 4 cells


def cross_to_faces(img: np.ndarray, source=None, field=None) -> np.ndarray:
    """(6, n, n, 4) faces of a horizontal (4:3) or vertical (3:4) cross image."""
    h, w = img.shape[:2]
    if w * 3 == h * 4 and w % 4 == 0:
        n, layout_, vertical = w // 4, CROSS_H, False
    elif h * 3 == w * 4 and w % 3 == 0:
        n, layout_, vertical = w // 3, CROSS_V, True
    else:
        raise InputError(source, field, f"a cube cross must be 4:3 (horizontal) or 3:4 (vertical) with square "
                         f"cells (got {w}x{h})")
    faces = np.stack([img[r * n:(r + 1) * n, c * n:(c + 1) * n] for c, r in (layout_[k] for k in range(6))])
    if vertical:
        faces[5] = faces[5][::-1, ::-1]
    return faces


def faces_to_cross(faces: np.ndarray, vertical: bool = False) -> np.ndarray:
    """The inverse of cross_to_faces (empty cells black): for tests and tools."""
    n = faces.shape[1]
    lay = CROSS_V if vertical else CROSS_H
    w, h = (3 * n, 4 * n) if vertical else (4 * n, 3 * n)
    out = np.zeros((h, w, faces.shape[3]), faces.dtype)
    for k, (c, r) in lay.items():
        f = faces[k][::-1, ::-1] if (vertical and k == 5) else faces[k]
        out[r * n:(r + 1) * n, c * n:(c + 1) * n] = f
    return out


def load_cube(env, scene, field: str, max_size: int = 16384):
    """(key, faces (6, n, n, 4) | None, equirect (h, w, 4) | None) of an EnvMap, checked before GPU work."""
    src = scene.source or "<scene>"
    if env.faces:
        if len(env.faces) != 6:
            raise InputError(src, f"{field}.faces", f"must list 6 images +X, -X, +Y, -Y, +Z, -Z (got {len(env.faces)})")
        imgs = []
        for k, f in enumerate(env.faces):
            p = scene.resolve_path(f, field=f"{field}.faces[{k}]")
            imgs.append(load_image(p, env.colorspace, source=src, field=f"{field}.faces[{k}]", max_size=max_size))
        shapes = {im.shape[:2] for im in imgs}
        if len(shapes) != 1 or imgs[0].shape[0] != imgs[0].shape[1]:
            raise InputError(src, f"{field}.faces", "cube faces must be square and all the same size "
                             f"(got {', '.join(f'{s[1]}x{s[0]}' for s in (im.shape[:2] for im in imgs))})")
        key = ("cube",) + tuple(str(scene.resolve_path(f)) for f in env.faces) + (env.colorspace,)
        return key, np.stack(imgs), None
    if getattr(env, "cross", None) is not None:
        p = scene.resolve_path(env.cross, field=f"{field}.cross")
        img = load_image(p, env.colorspace, source=src, field=f"{field}.cross", max_size=max_size)
        return ("cross", str(p), env.colorspace), cross_to_faces(img, src, f"{field}.cross"), None
    p = scene.resolve_path(env.equirect, field=f"{field}.equirect")
    img = load_image(p, env.colorspace, source=src, field=f"{field}.equirect", max_size=max_size)
    return ("equirect", str(p), env.colorspace, int(env.size)), None, img
