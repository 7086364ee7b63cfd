"""What a fuzz case is (:class:`Case`) and how its files are spelt: the TOML and JSON writers
(with :class:`Nested` and :class:`Long`, values the writers spell specially), mesh files in four
formats, and small image files for the maps.

A case's scene text and files may hold ``@ROOT@``: the runner replaces it with the absolute path of
the folder the case is laid out in (``@ROOT@/case/scene.toml``; ``@ROOT@/outside.bin`` is outside
the scene's folder), so absolute paths to the case's own files can be written before it exists."""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Case", "to_toml", "to_json"]


# ------------------------------------------------------------------------------------------------
# Values that the writers spell specially
# ------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Nested:
    """``depth`` levels of arrays (``kind="array"``) or tables (``"table"``) around a number;
    written without recursion, so 10**5 levels cost nothing to produce."""
    depth: int
    kind: str = "array"


@dataclass(frozen=True)
class Long:
    """A string of ``n`` copies of ``char``."""
    n: int
    char: str = "a"


_BARE = re.compile(r"[A-Za-z0-9_-]+")


def _toml_str(s: str) -> str:
    out = json.dumps(s, ensure_ascii=False)   # escapes " \ and C0 controls; keeps the rest raw
    return out.replace("\x7f", "\\u007f")


def _toml_key(k) -> str:
    k = str(k)
    return k if _BARE.fullmatch(k) else _toml_str(k)


def _toml_val(v) -> str:
    if isinstance(v, Nested):
        if v.kind == "table":
            return "{a = " * v.depth + "0" + "}" * v.depth
        return "[" * v.depth + "0" + "]" * v.depth
    if isinstance(v, Long):
        return '"' + v.char * v.n + '"'
    if v is None:
        return '""'                                 # TOML has no null
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _toml_str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_val(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_val(x)}" for k, x in v.items()
                               if x is not None) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def to_toml(data, tables: bool = True) -> str:
    """Plain data as TOML.  ``tables``: top-level tables as ``[name]`` sections and top-level arrays
    of tables as ``[[name]]`` sections (as people write them); else everything inline."""
    if not isinstance(data, dict):
        return "value = " + _toml_val(data) + "\n"
    head, tail = [], []
    for k, v in data.items():
        if v is None:
            continue
        if tables and isinstance(v, dict) and v:
            tail.append(f"\n[{_toml_key(k)}]\n" + "".join(
                f"{_toml_key(a)} = {_toml_val(b)}\n" for a, b in v.items() if b is not None))
        elif tables and isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for x in v:
                tail.append(f"\n[[{_toml_key(k)}]]\n" + "".join(
                    f"{_toml_key(a)} = {_toml_val(b)}\n" for a, b in x.items() if b is not None))
        else:
            head.append(f"{_toml_key(k)} = {_toml_val(v)}\n")
    return "".join(head) + "".join(tail)


def _json_val(v) -> str:
    if isinstance(v, Nested):
        if v.kind == "table":
            return '{"a": ' * v.depth + "0" + "}" * v.depth
        return "[" * v.depth + "0" + "]" * v.depth
    if isinstance(v, Long):
        return json.dumps(v.char * v.n)
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))}: {_json_val(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_json_val(x) for x in v) + "]"
    return json.dumps(v)                            # NaN / Infinity / -Infinity as Python writes them


def to_json(data) -> str:
    return _json_val(data) + "\n"


def encode(text: str) -> bytes:
    return text.encode("utf-8", "surrogatepass")    # a lone surrogate becomes invalid UTF-8


# ------------------------------------------------------------------------------------------------
# Mesh files
# ------------------------------------------------------------------------------------------------

TETRA_V = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
TETRA_F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


def write_mesh(fmt: str, verts, faces, normals=None, header_counts=None) -> bytes:
    """A mesh file (obj, off, ply ascii, stl ascii).  ``faces`` are 0-based tuples of any length
    (indices may be out of range); ``header_counts`` replaces the (vertices, faces) counts that
    OFF and PLY headers declare."""
    def num(x):
        return repr(float(x)) if math.isfinite(x) else ("nan" if math.isnan(x) else ("inf" if x > 0 else "-inf"))

    nv, nf = header_counts or (len(verts), len(faces))
    lines = []
    if fmt == "obj":
        lines += [f"v {num(a)} {num(b)} {num(c)}" for a, b, c in verts]
        if normals is not None:
            lines += [f"vn {num(a)} {num(b)} {num(c)}" for a, b, c in normals]
            lines += ["f " + " ".join(f"{i + 1}//{i + 1}" for i in f) for f in faces]
        else:
            lines += ["f " + " ".join(str(i + 1) for i in f) for f in faces]
    elif fmt == "off":
        lines += ["OFF", f"{nv} {nf} 0"]
        lines += [f"{num(a)} {num(b)} {num(c)}" for a, b, c in verts]
        lines += [f"{len(f)} " + " ".join(str(i) for i in f) for f in faces]
    elif fmt == "ply":
        lines += ["ply", "format ascii 1.0", f"element vertex {nv}",
                  "property float x", "property float y", "property float z"]
        if normals is not None:
            lines += ["property float nx", "property float ny", "property float nz"]
        lines += [f"element face {nf}", "property list uchar int vertex_indices", "end_header"]
        for k, (a, b, c) in enumerate(verts):
            extra = ""
            if normals is not None:
                n = normals[k] if k < len(normals) else (0.0, 0.0, 0.0)
                extra = " " + " ".join(num(x) for x in n)
            lines.append(f"{num(a)} {num(b)} {num(c)}{extra}")
        lines += [f"{len(f)} " + " ".join(str(i) for i in f) for f in faces]
    elif fmt == "stl":
        lines.append("solid fuzz")
        for f in faces:
            lines += ["facet normal 0 0 0", "outer loop"]
            for i in f[:3]:
                a, b, c = verts[i] if 0 <= i < len(verts) else (0.0, 0.0, 0.0)
                lines.append(f"vertex {num(a)} {num(b)} {num(c)}")
            lines += ["endloop", "endfacet"]
        lines.append("endsolid fuzz")
    else:
        raise ValueError(fmt)
    return ("\n".join(lines) + "\n").encode()


@dataclass
class Case:
    """One fuzz case: the scene file and what lies beside it."""
    flavour: str                         # valid | mutated | bytes | mesh | junk | sidefile | image | texels | unwrap | output
    fmt: str                             # toml | json
    text: bytes                          # the scene file
    files: dict = field(default_factory=dict)      # name -> bytes (meshes), relative to the folder
    special: dict = field(default_factory=dict)    # name -> "fifo" | "dir" | "zero" | "loop"
    use_size: bool = True                # pass --size 16x12
    data: object = None                  # the plain data before writing (None for byte edits)
    scene_special: str | None = None     # the scene path itself: None | "dir" | "fifo" | "zero"
    note: str = ""                       # what was done to it
    extra_args: tuple = ()               # more command-line arguments (``--restrict-paths``)
    output: str = "out.png"              # the output's name in the (empty) output folder
    out_special: dict = field(default_factory=dict)   # name -> "fifo" | "dir" laid in the output folder first
    must_reject: str = ""                # why rendering would be wrong (a read outside the folder in restricted mode)

    def describe(self) -> str:
        text = self.text[:300]
        extra = (f" args={list(self.extra_args)}" if self.extra_args else "") + \
                (f" output={self.output[:80]!r}" if self.output != "out.png" else "") + \
                (f" out_special={self.out_special}" if self.out_special else "")
        return (f"{self.flavour} {self.fmt} size={'--size' if self.use_size else 'file'} "
                f"{self.note} files={sorted(self.files)} special={self.special} "
                f"scene_special={self.scene_special}{extra} text[:300]={text!r}")


_IMAGES: dict = {}


def image_bytes(fmt: str) -> bytes:
    """A small image file's bytes (made once): an 8x4 PNG or EXR with varying texels."""
    if fmt not in _IMAGES:
        import numpy as np
        img = np.ones((4, 8, 4), np.float32)
        img[..., :3] = np.linspace(0.05, 0.95, 32).reshape(4, 8, 1)
        _IMAGES[fmt] = array_image_bytes(img, fmt)
    return _IMAGES[fmt]


def array_image_bytes(img, fmt: str) -> bytes:
    """An image file's bytes (PNG or float EXR) of the (H, W, 1|3|4) array ``img`` as the
    package's own writer writes it."""
    import tempfile

    from wgpu_illum.images.write import write_image
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"i.{fmt}"
        write_image(p, img)
        return p.read_bytes()
