"""Writing images: PNG (8-bit, sRGB-encoded) and EXR (float), atomically.

The image goes to a temporary file in the destination folder first and is moved over the target
with ``os.replace`` only once OpenImageIO has closed it without error, so a failed or interrupted
write never leaves a partial file and never destroys an existing one.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from wgpu_illum.core.errors import InputError

FORMATS = {".png": "png", ".exr": "exr"}


def check_output_path(path) -> str:
    """The format of ``path`` by extension; InputError for anything else or a missing folder."""
    p = Path(path)
    fmt = FORMATS.get(p.suffix.lower())
    if fmt is None:
        raise InputError(str(p), "output", f"unsupported image format '{p.suffix or '(none)'}' (use .png or .exr)")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(str(p), "output", f"folder does not exist: {parent}")
    return fmt


def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB encoding of linear values, clipped to [0, 1]."""
    x = np.clip(np.nan_to_num(np.asarray(x, dtype=np.float64), nan=0.0), 0.0, 1.0)
    return np.clip(np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055), 0.0, 1.0)


def srgb_to_linear(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))


def to_png8(rgba: np.ndarray) -> np.ndarray:
    """Linear float RGBA -> uint8 RGBA: colour sRGB-encoded, alpha linear, rounded to nearest."""
    out = np.empty(rgba.shape, dtype=np.uint8)
    out[..., :3] = np.round(linear_to_srgb(rgba[..., :3]) * 255.0).astype(np.uint8)
    out[..., 3] = np.round(np.clip(np.nan_to_num(rgba[..., 3]), 0, 1) * 255.0).astype(np.uint8)
    return out


def write_image(path, rgba: np.ndarray) -> Path:
    """Write (H, W, 4) linear float RGBA to ``path`` (.png or .exr), atomically.  Returns the path."""
    import OpenImageIO as oiio

    path = Path(path)
    fmt = check_output_path(path)
    rgba = np.asarray(rgba)
    if rgba.ndim != 3 or rgba.shape[2] not in (1, 3, 4):
        raise InputError(str(path), "image", f"must be an (H, W, 1|3|4) array (got shape {rgba.shape})")
    h, w = rgba.shape[:2]
    if fmt == "png":
        data, spec = to_png8(rgba), oiio.ImageSpec(w, h, rgba.shape[2], "uint8")
        spec.attribute("oiio:ColorSpace", "sRGB")
        spec.attribute("oiio:UnassociatedAlpha", 1)     # our alpha is not premultiplied
    else:
        data, spec = np.ascontiguousarray(rgba, dtype=np.float32), oiio.ImageSpec(w, h, rgba.shape[2], "float")
        spec.attribute("compression", "zip")
        spec.attribute("oiio:ColorSpace", "lin_rec709")
    spec.channelnames = ("R", "G", "B", "A")[: rgba.shape[2]]
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent or ".")
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)                    # mkstemp makes 0600; outputs follow the umask
        out = oiio.ImageOutput.create(tmp)
        if out is None or not out.open(tmp, spec):
            raise OSError(f"{path}: cannot open for writing: {oiio.geterror()}")
        ok = out.write_image(data)
        err = out.geterror() if not ok else ""
        if not out.close() or not ok:
            raise OSError(f"{path}: write failed: {err or out.geterror()}")
        del out
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def read_image(path) -> np.ndarray:
    """Read an image as float32 (H, W, C) as stored (no colour conversion); for tests and tools."""
    import OpenImageIO as oiio
    cfg = oiio.ImageSpec()
    cfg.attribute("oiio:UnassociatedAlpha", 1)           # return PNG values as stored
    inp = oiio.ImageInput.open(str(path), cfg)
    if inp is None:
        raise InputError(str(path), None, f"cannot read image: {oiio.geterror()}")
    try:
        return inp.read_image("float")
    finally:
        inp.close()
