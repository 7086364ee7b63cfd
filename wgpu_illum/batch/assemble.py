"""A batch folder's frames put together: an H.264 MP4 (``--video``) and a contact sheet (``--contact-sheet``).

The video goes through imageio-ffmpeg (the ``video`` extra: ``pip install 'wgpu-illum[video]'``; it
ships its own ffmpeg), libx264 at CRF 18, yuv420p (what players take), the frames in frame order,
an odd width or height padded by one black pixel (yuv420p needs even sizes).  PNG frames go in as
they are stored (8-bit sRGB); EXR frames are encoded to sRGB first (images/write.py's to_png8).
The contact sheet is the frames side by side, row by row, in frame order, scaled down by an
integer factor to at most ``cell`` pixels wide, as a PNG.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np

from wgpu_illum.core.errors import InputError
from wgpu_illum.images.color import srgb_to_linear
from wgpu_illum.images.write import read_image, to_png8, write_image

CRF = 18


def check_video_path(path) -> Path:
    """``path`` for --video, checked before any frame renders: .mp4, its folder there, the encoder installed."""
    p = Path(path)
    if p.suffix.lower() != ".mp4":
        raise InputError(str(p), "--video", f"the video must be an .mp4 file (got '{p.suffix or '(none)'}')")
    if not (p.parent if str(p.parent) else Path(".")).is_dir():
        raise InputError(str(p), "--video", f"folder does not exist: {p.parent}")
    if importlib.util.find_spec("imageio_ffmpeg") is None:
        raise InputError(str(p), "--video", "needs imageio-ffmpeg: pip install 'wgpu-illum[video]'")
    return p


def frame_rgb8(path) -> np.ndarray:
    """A frame file as (H, W, 3) uint8 sRGB."""
    img = np.asarray(read_image(path))
    if Path(path).suffix.lower() == ".exr":
        return to_png8(img[..., :3])
    return np.round(np.clip(img[..., :3], 0.0, 1.0) * 255.0).astype(np.uint8)


def write_video(frames, out, fps: float = 30.0) -> Path:
    """The frame files ``frames`` (in order) as an H.264 MP4 at ``out``."""
    import imageio_ffmpeg

    out = check_video_path(out)
    frames = list(frames)
    if not frames:
        raise InputError(str(out), "--video", "no frames to encode")
    first = frame_rgb8(frames[0])
    h, w = first.shape[:2]
    writer = imageio_ffmpeg.write_frames(str(out), (w, h), fps=fps, codec="libx264", pix_fmt_in="rgb24",
                                         pix_fmt_out="yuv420p", macro_block_size=1, quality=None,
                                         output_params=["-crf", str(CRF), "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
    writer.send(None)
    try:
        for k, f in enumerate(frames):
            img = first if k == 0 else frame_rgb8(f)
            if img.shape[:2] != (h, w):
                raise InputError(str(f), None, f"frame size {img.shape[1]}x{img.shape[0]} differs from the first "
                                               f"frame's {w}x{h}: one video needs one size")
            writer.send(np.ascontiguousarray(img))
    finally:
        writer.close()
    return out


def contact_sheet(frames, out, columns: int | None = None, cell: int = 320) -> Path:
    """The frame files side by side (``columns`` of them a row; default about square) as a PNG."""
    frames = list(frames)
    imgs = [frame_rgb8(f) for f in frames]
    h, w = imgs[0].shape[:2]
    step = max(1, math.ceil(w / cell))
    small = [im[::step, ::step] for im in imgs]
    sh, sw = small[0].shape[:2]
    cols = columns or math.ceil(math.sqrt(len(small)))
    rows = math.ceil(len(small) / cols)
    gap = 2
    sheet = np.zeros((rows * (sh + gap) - gap, cols * (sw + gap) - gap, 3), np.uint8)
    for k, im in enumerate(small):
        r, c = divmod(k, cols)
        sheet[r * (sh + gap): r * (sh + gap) + sh, c * (sw + gap): c * (sw + gap) + sw] = im
    # back to linear for write_image's sRGB encoding: the decode of each 8-bit value re-encodes to itself
    write_image(out, srgb_to_linear(sheet.astype(np.float64) / 255.0).astype(np.float32))
    return Path(out)
