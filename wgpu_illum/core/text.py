"""How values and texts appear in one-line messages: shared by every layer that reports bad input."""

from __future__ import annotations

import argparse
import math
import numbers
import os
import re
import stat
from collections.abc import Mapping
from pathlib import Path


def one_line(text) -> str:
    """``text`` with every run of white space (newlines included) folded to one space."""
    return " ".join(str(text).split())


def fmt_number(x) -> str:
    """A number as a scene file would spell it (integers without '.0', huge integers named, not printed)."""
    x = float(x) if not isinstance(x, numbers.Integral) else x
    if isinstance(x, numbers.Integral):
        x = int(x)
        return str(x) if abs(x) < 10**30 else ("-" if x < 0 else "") + "a very large integer"
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x.is_integer() and abs(x) < 1e16:
        return str(int(x))
    return repr(x)


def _is_sequence(v) -> bool:
    if isinstance(v, (list, tuple)):
        return True
    shape = getattr(v, "shape", None)
    return isinstance(shape, tuple) and len(shape) >= 1


def fmt_value(v, limit: int = 80) -> str:
    """A value roughly as the file would spell it, for "(got ...)": one printable line of at most
    ``limit`` characters."""
    if v is None:
        text = "null"
    elif isinstance(v, bool):
        text = "true" if v else "false"
    elif isinstance(v, numbers.Real):
        text = fmt_number(v)
    elif isinstance(v, str):
        text = repr(v)
    elif isinstance(v, Path):
        text = repr(str(v))
    elif isinstance(v, Mapping):
        text = "a table" if v else "an empty table"
    elif _is_sequence(v):
        text = "[" + ", ".join(fmt_value(x, limit) for x in list(v)[:limit]) + "]"
    else:
        text = f"a {type(v).__name__}"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def show_path(path) -> str:
    """A path for a message: as it is when printable, else escaped (repr); long ones shortened."""
    text = os.fspath(path) if isinstance(path, os.PathLike) else str(path)
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if not text.isprintable():
        text = repr(text)
    return text if len(text) <= 160 else f"{text[:90]}...{text[-60:]}"


def file_kind(mode: int) -> str:
    """What a path that is not a regular file is, for a message: "a folder", "a FIFO", "a device",
    "a socket" or "special" (from ``os.stat().st_mode``)."""
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "special"


def parse_size(text: str, max_side: int = 16384) -> tuple[int, int]:
    """'WxH' -> (W, H); ValueError with a one-line reason."""
    m = re.fullmatch(r"([0-9]+)x([0-9]+)", str(text).strip().lower())
    if not m:
        raise ValueError(f"expected WxH, e.g. 1024x768 (got {text!r})")
    w, h = int(m.group(1)), int(m.group(2))
    if not (1 <= w <= max_side and 1 <= h <= max_side):
        raise ValueError(f"width and height must be in [1, {max_side}] (got {text!r})")
    return w, h


def size_argument(text: str) -> tuple[int, int]:
    """:func:`parse_size` as an argparse ``type=`` (its error becomes argparse's one-line usage error)."""
    try:
        return parse_size(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
