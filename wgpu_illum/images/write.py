"""Writing images: PNG (8-bit, sRGB-encoded) and EXR (float), atomically and verified.

The image goes to a temporary file in the destination folder first.  Before it is moved over the
target with ``os.replace``, the file is closed, fsynced and read back whole, and its pixels must
equal what was written: a short write that the encoder did not report (OpenImageIO's PNG writer
on a full file system or past ``ulimit -f``) is an I/O error, and the old image stays as it was.
So a failed or interrupted write never leaves a partial file and never destroys an existing one.

Temporary files are named ``.wgpu-illum-<pid>-<8 hex>.tmp`` (32 bytes at most, so one fits
wherever the target's name fits); a write removes the ones in its folder that a killed process left
behind (their process is gone and they are over a minute old).  ``check_output_path`` checks the
target before any GPU work: format, folder, not a folder itself, a name the file system takes, a
folder we may write.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import stat
import time
from pathlib import Path

import numpy as np

from wgpu_illum.core.errors import InputError
from wgpu_illum.core.text import file_kind
from wgpu_illum.images.codec import c_stderr_captured
from wgpu_illum.images.color import linear_to_srgb8

FORMATS = {".png": "png", ".exr": "exr"}
_OIIO_FORMAT = {"png": "png", "exr": "openexr"}
#: the PNG's zlib level and row filter (libpng's PNG_FILTER_SUB): at 960x540 (the default scene)
#: the encode takes 19 ms instead of 61 ms with libpng's level 6 and adaptive filters, for a file
#: 25 % larger (167 KiB vs 133 KiB); the same pixels (the file is read back and compared)
PNG_ZLIB_LEVEL = 3
PNG_FILTER_SUB = 0x10
TEMP_PREFIX = ".wgpu-illum-"
TEMP_SUFFIX = ".tmp"
_TEMP_RE = re.compile(rf"^{re.escape(TEMP_PREFIX)}(\d+)-[0-9a-f]{{8}}{re.escape(TEMP_SUFFIX)}$")
#: a leftover temporary file younger than this is left alone (another process may be writing it)
STALE_TEMP_SECONDS = 60.0


def temp_name() -> str:
    return f"{TEMP_PREFIX}{os.getpid()}-{secrets.token_hex(4)}{TEMP_SUFFIX}"


def check_output_path(path) -> str:
    """The format of ``path`` by extension, after every check that can be made before rendering:
    InputError for another extension, a missing or unwritable folder, a target that is a folder (or
    a FIFO, device, socket), or a name or path the file system cannot take."""
    p = Path(path)
    fmt = FORMATS.get(p.suffix.lower())
    if fmt is None:
        raise InputError(str(p), "output", f"unsupported image format '{p.suffix or '(none)'}' (use .png or .exr)")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(str(p), "output", f"folder does not exist: {parent}")
    if not str(p).isprintable():            # a newline would break the one path printed on stdout
        raise InputError(repr(str(p)), "output", "the path has a control character (newline, tab, ...); "
                                                 "use a printable name")
    name_max = os.pathconf(parent, "PC_NAME_MAX")
    path_max = os.pathconf(parent, "PC_PATH_MAX")
    n = len(os.fsencode(p.name))
    if n > name_max:
        raise InputError(str(p), "output", f"file name too long: {n} bytes (at most {name_max} here)")
    try:
        st = os.stat(p)
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise InputError(str(p), "output", f"cannot use this path: {e.strerror}") from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise InputError(str(p), "output", f"is {file_kind(st.st_mode)}, not an image file")
    longest = os.fsencode(str(parent.resolve() / ("x" * max(len(p.name), len(temp_name())))))
    if len(longest) >= path_max:
        raise InputError(str(p), "output", f"path too long: {len(longest)} bytes with the temporary file "
                                           f"(at most {path_max - 1} here)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(str(p), "output", f"folder is not writable: {parent}")
    return fmt


def remove_stale_temps(folder, dead_pids=None) -> list[str]:
    """Delete the temporary files a killed writer left in ``folder``: ours by name, their process
    gone, over STALE_TEMP_SECONDS old; or, given ``dead_pids`` (processes the caller saw end), those
    of these processes at any age.  Returns the names removed."""
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    now = time.time()
    for e in entries:
        m = _TEMP_RE.match(e.name)
        if not m:
            continue
        try:
            pid = int(m.group(1))
            if dead_pids is not None:
                if pid not in dead_pids or not e.is_file(follow_symlinks=False):
                    continue
            elif not e.is_file(follow_symlinks=False) or now - e.stat(follow_symlinks=False).st_mtime < STALE_TEMP_SECONDS:
                continue
            elif pid == os.getpid() or _alive(pid):
                continue
            os.unlink(e.path)
            removed.append(e.name)
        except OSError:
            continue
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def to_png8(rgba: np.ndarray) -> np.ndarray:
    """Linear float (H, W, 1|3|4) -> uint8 of the same channels: colour (grey, RGB) sRGB-encoded
    (round(linear_to_srgb(v) * 255), by images.color.linear_to_srgb8's table for float32), alpha
    (the fourth channel) linear, rounded to nearest."""
    out = np.empty(rgba.shape, dtype=np.uint8)
    colour = min(rgba.shape[-1], 3)
    band = max(1, _BAND_TEXELS // max(rgba.shape[1], 1))   # rows at a time: the float64 curve's
    for y in range(0, rgba.shape[0], band):               # temporaries stay small (elementwise: same bytes)
        part = rgba[y:y + band]
        if part.dtype == np.float32:                      # by table, the same bytes; all channels at
            out[y:y + band, :, :colour] = linear_to_srgb8(part)[..., :colour]   # once (no strided copy)
        else:
            out[y:y + band, :, :colour] = linear_to_srgb8(part[..., :colour])
        if rgba.shape[-1] == 4:
            out[y:y + band, :, 3] = np.round(np.clip(np.nan_to_num(part[..., 3]), 0, 1) * 255.0).astype(np.uint8)
    return out


def png_bytes(rgba: np.ndarray) -> bytes:
    """A PNG file's bytes (8-bit RGBA, sRGB-encoded by :func:`to_png8`, no file written): what
    Jupyter shows (``_repr_png_``).  Rows unfiltered, zlib level 6."""
    import struct
    import zlib

    a = np.asarray(rgba, dtype=np.float32)
    if a.ndim == 2:
        a = a[..., None]
    if a.shape[-1] < 4:                                   # grey / RGB: opaque
        a = np.concatenate([np.repeat(a, 3, -1) if a.shape[-1] == 1 else a,
                            np.ones(a.shape[:2] + (1,), np.float32)], -1)
    px = to_png8(a[..., :4])
    h, w = px.shape[:2]
    raw = np.concatenate([np.zeros((h, 1), np.uint8), px.reshape(h, w * 4)], axis=1).tobytes()

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
            + chunk(b"sRGB", b"\0") + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


#: texels per band of :func:`to_png8` (float64 temporaries of a few tens of MiB)
_BAND_TEXELS = 1 << 20


def write_image(path, rgba: np.ndarray, *, clean_stale: bool = True) -> Path:
    """Write (H, W, 1|3|4) linear float RGBA to ``path`` (.png or .exr), atomically, verified by
    reading it back.  Returns the path.  InputError for a bad path or array; OSError (naming the
    path) when the file system does not take the whole file.  ``clean_stale``: first remove the
    folder's stale temporary files (a scan of the folder: a batch writing many frames to one folder
    cleans it once instead, batch/output.py)."""
    import OpenImageIO as oiio

    path = Path(path)
    fmt = check_output_path(path)
    rgba = np.asarray(rgba)
    if rgba.ndim != 3 or rgba.shape[2] not in (1, 3, 4):
        raise InputError(str(path), "image", f"must be an (H, W, 1|3|4) array (got shape {rgba.shape})")
    h, w, nc = rgba.shape
    if fmt == "png":
        data, spec = to_png8(rgba), oiio.ImageSpec(w, h, nc, "uint8")
        spec.attribute("oiio:ColorSpace", "sRGB")
        spec.attribute("oiio:UnassociatedAlpha", 1)     # our alpha is not premultiplied
        spec.attribute("png:compressionLevel", PNG_ZLIB_LEVEL)
        spec.attribute("png:filter", PNG_FILTER_SUB)
    else:
        data, spec = np.ascontiguousarray(rgba, dtype=np.float32), oiio.ImageSpec(w, h, nc, "float")
        spec.attribute("compression", "zip")
        spec.attribute("oiio:ColorSpace", "lin_rec709")
    spec.channelnames = ("R", "G", "B", "A")[:nc] if nc != 1 else ("Y",)
    folder = path.parent if str(path.parent) else Path(".")
    if clean_stale:
        remove_stale_temps(folder)
    tmp = str(folder / temp_name())
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))    # the umask applies
    try:
        _encode(oiio, _OIIO_FORMAT[fmt], tmp, spec, data, path)
        _verify(oiio, tmp, data, path)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    with contextlib.suppress(OSError):                 # the rename itself, durable
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    return path


def _encode(oiio, format_name: str, tmp: str, spec, data: np.ndarray, path: Path) -> None:
    with c_stderr_captured() as said:
        out = oiio.ImageOutput.create(format_name)
        if out is None or not out.open(str(tmp), spec):
            raise OSError(f"{path}: cannot open for writing: {oiio.geterror() or said()}")
        ok = out.write_image(data)
        err = out.geterror() if not ok else ""
        closed = out.close()
        err = err or out.geterror()
        del out
    if not (ok and closed):
        why = (err or said() or "the encoder gave no reason").splitlines()[0].replace(str(tmp), str(path))
        raise OSError(f"{path}: write failed: {why}")
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())


def _verify(oiio, tmp: str, data: np.ndarray, path: Path) -> None:
    """Read the closed temporary file back: it must decode to exactly ``data``."""
    short = OSError(f"{path}: write failed: the file on disk is incomplete (a full file system or a file size "
                    "limit?); an existing file there is kept")
    if os.stat(tmp).st_size == 0:
        raise short
    cfg = oiio.ImageSpec()
    cfg.attribute("oiio:UnassociatedAlpha", 1)
    with c_stderr_captured():
        inp = oiio.ImageInput.open(str(tmp), cfg)
        if inp is None:
            oiio.geterror()
            raise short
        try:
            back = inp.read_image(0, 0, 0, data.shape[2], data.dtype.name if data.dtype == np.uint8 else "float")
            inp.geterror()
        finally:
            inp.close()
    if back is None:
        raise short
    back = np.asarray(back).reshape(data.shape)
    same = np.array_equal(back.view(np.uint8), np.ascontiguousarray(data).view(np.uint8))
    if not same:
        raise short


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
