"""Hostile image files, as bytes made once per process and cached: decompression bombs (PNGs of
zeros whose header declares 4096^2..16384^2 and whose file is a few KB to 260 KB), headers that
lie about the size (a PNG or EXR declaring 16384^2 with one row of data), truncated files, and
float EXRs of extreme texel values (1e38, -1, -0, denormals, NaN, Inf, 65504).

The PNGs are written by hand (zlib, one IDAT of zero scanlines fed to the compressor in slices:
the 16384^2 image never exists in memory); the EXRs by OpenImageIO."""

from __future__ import annotations

import struct
import zlib
from functools import cache

__all__ = ["png_bomb", "png_lying", "exr_lying", "truncated", "extreme_exr", "EXTREME_VALUES"]

#: Texel values that break naive float handling: beyond half, half's max, denormals, signed zero.
EXTREME_VALUES = (1e38, -1.0, -0.0, 1e-40, float("nan"), float("inf"), float("-inf"), 65504.0, 65520.0, 1e-45)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def _png(width: int, height: int, idat: bytes, channels: int = 1) -> bytes:
    colour_type = {1: 0, 3: 2, 4: 6}[channels]
    ihdr = struct.pack(">IIBBBBB", width, height, 8, colour_type, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", idat) + _chunk(b"IEND", b"")


@cache
def png_bomb(side: int, channels: int = 1) -> bytes:
    """An honest ``side`` x ``side`` 8-bit PNG of zeros (16384^2 grey: 256 MiB of pixels in 260 KB)."""
    comp = zlib.compressobj(9)
    row = b"\x00" * (1 + side * channels)              # filter byte + the row
    rows_per_slice = max(1, 2**22 // len(row))
    parts, left = [], side
    while left:
        k = min(rows_per_slice, left)
        parts.append(comp.compress(row * k))
        left -= k
    parts.append(comp.flush())
    return _png(side, side, b"".join(parts), channels)


@cache
def png_lying(side: int) -> bytes:
    """A PNG whose header declares ``side`` x ``side`` and whose data holds one row."""
    return _png(side, side, zlib.compress(b"\x00" * (1 + side), 9))


@cache
def _small_exr(width: int = 8, height: int = 4) -> bytes:
    import numpy as np
    return extreme_exr(np.full((height, width, 3), 0.5, np.float32).tobytes(), width, height)


@cache
def exr_lying(side: int) -> bytes:
    """A small EXR with its dataWindow and displayWindow rewritten to ``side`` x ``side`` (its line
    offset table and pixel data are those of an 8x4 image)."""
    data = bytearray(_small_exr())
    for name in (b"dataWindow\x00box2i\x00", b"displayWindow\x00box2i\x00"):
        at = data.index(name) + len(name) + 4                         # past the attribute's size
        data[at:at + 16] = struct.pack("<iiii", 0, 0, side - 1, side - 1)
    return bytes(data)


def truncated(data: bytes, keep: float) -> bytes:
    """The first ``keep`` (0..1) of a file."""
    return data[:int(len(data) * keep)]


@cache
def extreme_exr(texels: bytes, width: int, height: int, channels: int = 3) -> bytes:
    """A float32 EXR (zip) of the given raw float32 texels, NaN and Inf kept (the package's writer
    verifies by reading back, which NaN fails): written by OpenImageIO directly."""
    import tempfile
    from pathlib import Path

    import numpy as np
    import OpenImageIO as oiio

    arr = np.frombuffer(texels, np.float32).reshape(height, width, channels)
    with tempfile.TemporaryDirectory() as d:
        p = str(Path(d) / "x.exr")
        out = oiio.ImageOutput.create(p)
        spec = oiio.ImageSpec(width, height, channels, "float")
        spec.attribute("compression", "zip")
        if not out.open(p, spec):
            raise RuntimeError(out.geterror())
        out.write_image(arr)
        out.close()
        return Path(p).read_bytes()
