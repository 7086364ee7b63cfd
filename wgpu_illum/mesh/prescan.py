"""Checks of a mesh file's bytes before trimesh parses them, for what trimesh would misread or
report badly: a binary STL whose triangle count does not match its size, and OBJ face indices
that are 0 or beyond the vertices (trimesh wraps 0 to the last vertex).  Each returns the problem
as the tail of a one-line message, or None."""

from __future__ import annotations

import re
import warnings

import numpy as np

_FACE = re.compile(r"(?m)^f[ \t]([^\n#]*)")
_KINDS = ("vertex", "texture coordinate", "normal")


def stl_problem(data: bytes) -> str | None:
    """Why ``data`` is neither a binary STL (an 80-byte header, a uint32 triangle count n, and
    exactly 84 + 50 n bytes) nor text for trimesh's ASCII reader (UTF-8), or None."""
    if len(data) >= 84:
        n = int.from_bytes(data[80:84], "little")
        if 84 + 50 * n == len(data):
            return None
        binary = (f"its header declares {n} triangles, which take 84 + 50 x {n} = {84 + 50 * n} "
                  f"bytes, and the file has {len(data)}")
    else:
        binary = f"{len(data)} bytes, shorter than the 84-byte binary header"
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as e:
        return (f"is neither a binary STL ({binary}) nor ASCII STL text (byte 0x{data[e.start]:02x} "
                f"at offset {e.start})")
    return None


def _ints(text: str) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                 # trailing junk: trimesh reports it
        return np.fromstring(text, sep=" ", dtype=np.int64)


def obj_index_problem(text: str) -> str | None:
    """The first OBJ face index that is 0 (any of v/vt/vn) or names a vertex beyond the file's
    (1..n, or -n..-1 counting back; n = the ``v`` lines, as trimesh counts them), with its line
    number; None when all are in range.  The scan of the whole text is vectorised; only a file
    with a bad index is walked line by line to name it."""
    norm = "\n" + text.strip().replace("\r\n", "\n") + "\n"
    n = norm.count("\nv ")
    faces = " ".join(_FACE.findall(norm))
    if not faces:
        return None
    every, first = _ints(faces.replace("/", " ")), _ints(re.sub(r"/\S*", "", faces))
    if not ((every == 0).any() or (first > n).any() or (first < -n).any()):
        return None
    for line_no, line in enumerate(text.replace("\r\n", "\n").split("\n"), 1):
        m = _FACE.match(line)
        if m is None:
            continue
        for token in m.group(1).split():
            for j, part in enumerate(token.split("/")[:3]):
                try:
                    k = int(part)
                except ValueError:
                    continue
                if k == 0:
                    return f"line {line_no}: face index 0 ({_KINDS[j]}): OBJ indices count from 1"
                if j == 0 and not -n <= k <= n:
                    return (f"line {line_no}: face vertex index {k} is out of range: the file has {n} "
                            f"vertices (indices 1..{n}, or -{n}..-1 counting back)")
    return None
