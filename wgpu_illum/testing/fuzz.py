"""Fuzzing: hostile scene files and mesh files through the same path as the command line.

Every case is a folder holding a scene file (TOML or JSON) and, when the scene refers to them, mesh
files, links, a FIFO or a folder.  The case is run in-process exactly as the command line runs it::

    wgpu_illum.cli.main(["render", SCENE, "-o", OUT.png, "--size", "16x12", "--quiet"])

with stdout and stderr captured, and it passes when the outcome is one of the two documented ones:

* **rendered**: exit status 0, the PNG exists with the requested size, nothing on stderr, the path
  (and only it) on stdout, no temporary file left beside it;
* **rejected**: exit status 2 and exactly one stderr line ``wgpu-illum: error: ...`` (printable,
  naming the scene file), nothing on stdout, no output file.

Anything else is a **crash**: an exception escaping ``main`` (a traceback), another exit status
(4 would be a GPU error, 5 an I/O error), an error logged by wgpu (a GPU fault), a malformed error
line, or a case that runs longer than the per-case limit (``SIGALRM``; a hang in native code that
never returns to Python is caught by ``faulthandler``, which dumps the stacks and ends the
process).

The cases come from hypothesis strategies (:func:`cases`):

* ``valid``: a well-formed scene (camera, 0-3 lights of each kind, materials, 0-3 objects from
  cheap primitives or small generated mesh files) - most of them render;
* ``mutated``: a valid scene with 1-4 edits: a value of the wrong type, a field deleted, an unknown
  field (near-misses such as ``atenuation`` or ``fov`` get a "did you mean"), NaN, +-Inf, negative,
  zero, tiny and huge numbers (1e308, 10**9, 2**64, 10**400), enormous sizes (width 10**9,
  segments 10**7, divisions [10**7, 1]), long strings, many copies of a light or an object, deep
  nesting (10..10**5 levels of arrays or tables), hostile mesh paths (``..``, absolute, ``~user``,
  NUL, lone surrogates, 5000 characters, a folder, a FIFO, a link to ``/dev/zero``, a link loop);
* ``bytes``: a valid file edited at the byte level: truncated, bytes inserted or replaced (invalid
  UTF-8, NUL, brackets, quotes, digits), a chunk duplicated, a UTF-8 BOM, UTF-16;
* ``mesh``: a valid scene whose object is a malformed mesh file (OBJ, OFF, PLY, STL): NaN/Inf and
  beyond-float32 vertices, indices out of range or negative, zero-area, duplicate and non-manifold
  faces, zero or NaN normals, lying header counts (10**9 vertices), truncation, no faces;
* ``junk``: no scene at all: random bytes, random text, empty, whitespace, a top-level array.

Output size.  Most cases run with ``--size 16x12`` (the scene's own size is then overridden, so
width 10**9 in the file is still rejected, but a valid 16384 x 16384 is not rendered).  About one
in five runs *without* ``--size`` to exercise the scene's own output settings; those cases are
kept cheap: a case runs without ``--size`` only when its file was not edited at the byte level and
the output size it asks for is at most 64 x 64 (or is not a valid size at all, and so is
rejected); any other case is run with ``--size`` (the validator allows up to 16384 x 16384, which
is valid input but far too slow to render per fuzz case on a CPU: 8192 x 8192 takes ~30 s and
9 GB here, and 16384 x 16384 currently fails outright - its 4 GiB colour target exceeds lavapipe's
2 GiB limit, see tests/test_fuzz.py::test_largest_valid_output_size_fails_cleanly).

``python -m wgpu_illum.testing.fuzz --cases N [--seed S]`` runs N cases with a progress line and prints the
counts (``make fuzz`` runs 10**4).  ``python -m wgpu_illum.testing.fuzz --longrun 1000`` draws 1000 frames
with one Renderer while the lights and the camera move, printing process memory and GPU object
counts every 100 frames.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import faulthandler
import io
import json
import logging
import math
import os
import re
import shutil
import signal
import stat
import sys
import tempfile
import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Case", "Outcome", "cases", "run_case", "run", "longrun", "main", "to_toml", "to_json"]

#: The size the cases are rendered at when ``--size`` is given.
FUZZ_SIZE = (16, 12)
#: The largest output (width x height) a case may render at without ``--size``.
MAX_UNSIZED_PIXELS = 64 * 64
#: Seconds one case may take (the first case also creates the device and compiles pipelines).
CASE_TIME_LIMIT = 30.0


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


def _encode(text: str) -> bytes:
    return text.encode("utf-8", "surrogatepass")    # a lone surrogate becomes invalid UTF-8


# ------------------------------------------------------------------------------------------------
# Mesh files
# ------------------------------------------------------------------------------------------------

_TETRA_V = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
_TETRA_F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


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


# ------------------------------------------------------------------------------------------------
# Cases
# ------------------------------------------------------------------------------------------------

@dataclass
class Case:
    """One fuzz case: the scene file and what lies beside it."""
    flavour: str                         # valid | mutated | bytes | mesh | junk
    fmt: str                             # toml | json
    text: bytes                          # the scene file
    files: dict = field(default_factory=dict)      # name -> bytes (meshes), relative to the folder
    special: dict = field(default_factory=dict)    # name -> "fifo" | "dir" | "zero" | "loop"
    use_size: bool = True                # pass --size 16x12
    data: object = None                  # the plain data before writing (None for byte edits)
    scene_special: str | None = None     # the scene path itself: None | "dir" | "fifo" | "zero"
    note: str = ""                       # what was done to it

    def describe(self) -> str:
        text = self.text[:300]
        return (f"{self.flavour} {self.fmt} size={'--size' if self.use_size else 'file'} "
                f"{self.note} files={sorted(self.files)} special={self.special} "
                f"scene_special={self.scene_special} text[:300]={text!r}")


def _strategies():
    """Build the hypothesis strategies (hypothesis is a test dependency: imported on first use)."""
    from hypothesis import strategies as st

    small = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
    unit = st.floats(0, 1, allow_nan=False)
    nonneg = st.one_of(st.floats(0, 4, allow_nan=False), st.integers(0, 3))
    colour = st.one_of(nonneg, st.tuples(nonneg, nonneg, nonneg).map(list))
    vec = st.tuples(small, small, small).map(list)

    @st.composite
    def camera(draw):
        r = draw(st.floats(2, 12))
        az = draw(st.floats(0, 2 * math.pi))
        el = draw(st.floats(-1.3, 1.3))
        eye = [r * math.cos(el) * math.cos(az), r * math.sin(el), r * math.cos(el) * math.sin(az)]
        cam = {"eye": eye, "target": draw(st.tuples(*[st.floats(-0.5, 0.5)] * 3).map(list))}
        if draw(st.booleans()):
            cam["up"] = [0, 1, 0]
        if draw(st.integers(0, 3)) == 0:
            cam["type"] = "orthographic"
            cam["height"] = draw(st.floats(0.5, 10))
            cam["near"] = draw(st.floats(-20, 0))
        else:
            cam["fov_y"] = draw(st.floats(10, 120))
            cam["near"] = draw(st.floats(0.01, 1))
        cam["far"] = cam["near"] + draw(st.floats(20, 1000))
        return cam

    @st.composite
    def light(draw):
        kind = draw(st.sampled_from(["point", "directional", "spot"]))
        d = {"type": kind}
        if draw(st.booleans()):
            d["color"] = draw(colour)
        if draw(st.booleans()):
            d["intensity"] = draw(nonneg)
        if kind != "directional":
            d["position"] = draw(vec)
            if draw(st.booleans()):
                a = draw(st.tuples(st.floats(0.1, 2), st.floats(0, 1), st.floats(0, 1)).map(list))
                d["attenuation"] = a
        if kind != "point":
            d["direction"] = draw(st.tuples(small, small, small).filter(lambda v: any(v)).map(list))
        if kind == "spot":
            d["cutoff"] = draw(st.one_of(st.floats(0, 90), st.sampled_from([0, 90, 180])))
            d["exponent"] = draw(st.one_of(st.floats(0, 128), st.just(0)))
        if draw(st.integers(0, 3)) == 0:
            d["ambient"] = draw(colour)
        if draw(st.integers(0, 4)) == 0:
            d["diffuse"] = draw(colour)
            d["specular"] = draw(colour)
        return d

    @st.composite
    def material(draw):
        m = {}
        for k in ("k_a", "k_d", "k_s", "emission"):
            if draw(st.booleans()):
                m[k] = draw(colour)
        if draw(st.booleans()):
            m["n_s"] = draw(st.one_of(st.floats(0, 200), st.sampled_from([0, 1, 10000])))
        if draw(st.booleans()):
            m["specular_model"] = draw(st.sampled_from(["phong", "blinn"]))
        return m

    @st.composite
    def primitive(draw):
        kind = draw(st.sampled_from(["sphere", "plane", "box", "cylinder", "torus"]))
        if draw(st.integers(0, 5)) == 0:
            return kind                                        # primitive = "box"
        p = {"kind": kind}
        if kind == "sphere":
            p.update(radius=draw(st.floats(0.1, 2)), segments=draw(st.integers(3, 24)),
                     rings=draw(st.integers(2, 12)))
        elif kind == "plane":
            p.update(size=[draw(st.floats(0.5, 6)), draw(st.floats(0.5, 6))],
                     divisions=draw(st.one_of(st.integers(1, 8), st.tuples(st.integers(1, 8), st.integers(1, 8)).map(list))))
        elif kind == "box":
            p.update(size=draw(st.one_of(st.floats(0.2, 2), st.tuples(*[st.floats(0.2, 2)] * 3).map(list))),
                     divisions=draw(st.integers(1, 4)))
        elif kind == "cylinder":
            p.update(radius=draw(st.floats(0.1, 1)), height=draw(st.floats(0.1, 2)),
                     segments=draw(st.integers(3, 24)), rings=draw(st.integers(1, 4)),
                     caps=draw(st.booleans()))
        else:
            big = draw(st.floats(0.5, 2))
            p.update(major_radius=big, minor_radius=big * draw(st.floats(0.05, 0.9)),
                     major_segments=draw(st.integers(3, 24)), minor_segments=draw(st.integers(3, 12)))
        for k in list(p):
            if k != "kind" and draw(st.integers(0, 3)) == 0:
                del p[k]                                       # default
        return p

    @st.composite
    def good_mesh(draw, name):
        fmt = draw(st.sampled_from(["obj", "off", "ply", "stl"]))
        scale = draw(st.floats(0.2, 2))
        v = [tuple(scale * x for x in p) for p in _TETRA_V]
        normals = None
        if fmt in ("obj", "ply") and draw(st.booleans()):
            normals = [(x - 0.25, y - 0.25, z - 0.25) for x, y, z in _TETRA_V]
        return f"{name}.{fmt}", write_mesh(fmt, v, _TETRA_F, normals)

    special_coord = st.sampled_from([math.nan, math.inf, -math.inf, 1e39, -1e39, 3.4e38, -0.0, 1e-45, 1e30])
    coord = st.one_of(*([st.floats(-3, 3, allow_nan=False)] * 12 + [special_coord]))

    @st.composite
    def bad_mesh(draw, name):
        """A malformed mesh file: (file name, bytes, what is wrong)."""
        fmt = draw(st.sampled_from(["obj", "off", "ply", "stl"]))
        what = draw(st.sampled_from(["random", "nan", "index", "negative", "degenerate", "duplicate",
                                     "nonmanifold", "normals", "lying", "truncate", "empty",
                                     "nofaces", "polygon", "garbage", "huge"]))
        v = list(_TETRA_V)
        f = list(_TETRA_F)
        normals = [(x - 0.25, y - 0.25, z - 0.25) for x, y, z in _TETRA_V] if fmt in ("obj", "ply") and draw(st.booleans()) else None
        counts = None
        if what == "random":
            nv = draw(st.integers(0, 9))
            v = draw(st.lists(st.tuples(coord, coord, coord), min_size=nv, max_size=nv))
            f = draw(st.lists(st.tuples(*[st.integers(-2, nv + 1)] * 3), max_size=10))
            normals = None
        elif what == "nan":
            v[draw(st.integers(0, 3))] = (draw(special_coord), 0.0, 0.0)
        elif what == "index":
            f.append((0, 1, draw(st.sampled_from([4, 5, 100, 2 ** 31, 2 ** 32 + 1]))))
        elif what == "negative":
            f.append((0, 1, draw(st.sampled_from([-1, -5, -2 ** 31]))))
        elif what == "degenerate":
            v.append((2.0, 2.0, 2.0))
            f += [(0, 0, 1), (1, 1, 1), (0, 1, 4)] if draw(st.booleans()) else [(4, 4, 4)]
            v.append((0.5, 0.0, 0.0))
            f.append((0, 1, 5))                                # collinear: zero area
        elif what == "duplicate":
            v += v                                            # every vertex twice
            f += [(a + 4, b + 4, c + 4) for a, b, c in f] + f  # and every face twice more
        elif what == "nonmanifold":
            v += [(0.5, -1.0, 0.5), (0.5, 0.5, -1.0)]
            f += [(0, 1, 4), (1, 0, 5), (2, 1, 0)]            # a fin, and a flipped duplicate
        elif what == "normals":
            normals = [draw(st.sampled_from([(0.0, 0.0, 0.0), (math.nan, 0.0, 0.0), (math.inf, 1.0, 0.0), (1e-30, 0.0, 0.0)])) for _ in v]
        elif what == "lying":
            counts = (draw(st.sampled_from([0, 1, 3, 10 ** 9, 2 ** 32, -1])), draw(st.sampled_from([0, 1, 10 ** 9, -1])))
        elif what == "empty":
            return f"{name}.{fmt}", b"", what
        elif what == "nofaces":
            f = []
        elif what == "polygon":
            v += [(1.0, 1.0, 0.0), (2.0, 0.5, 0.0)]
            f.append((1, 4, 5, 2, 0))                          # a pentagon
        elif what == "garbage":
            return f"{name}.{fmt}", draw(st.binary(max_size=200)), what
        elif what == "huge":
            v = [tuple(1e38 * x for x in p) for p in _TETRA_V]
        data = write_mesh(fmt, v, f, normals, counts)
        if what == "truncate":
            data = data[: draw(st.integers(0, max(len(data) - 1, 0)))]
        return f"{name}.{fmt}", data, what

    @st.composite
    def valid_scene(draw):
        """(data, files): a valid scene and the mesh files it uses."""
        files = {}
        d = {}
        if draw(st.booleans()):
            d["ambient"] = draw(colour)
        if draw(st.integers(0, 3)) == 0:
            d["viewer"] = draw(st.sampled_from(["local", "infinite"]))
        if draw(st.integers(0, 5)) > 0:
            d["camera"] = draw(camera())
        d["lights"] = draw(st.lists(light(), max_size=3))
        names = draw(st.lists(st.sampled_from(["red", "gold", "jade", "default", "two words", "ünï"]),
                              max_size=2, unique=True))
        d["materials"] = {n: draw(material()) for n in names}
        # maps on some materials (each references small image files written beside the scene):
        # combinations the renderer refuses (a bump map on a Gouraud object, a texture on a
        # mesh without uvs...) must give their documented one-line errors
        for n in names:
            kind = draw(st.integers(0, 9))
            if kind == 1:
                files["maps/t.png"] = _image_bytes("png")
                d["materials"][n]["texture"] = {
                    "path": "maps/t.png", "filter": draw(st.sampled_from(["nearest", "linear", "trilinear"])),
                    "wrap": draw(st.lists(st.sampled_from(["repeat", "clamp", "mirror"]), min_size=2, max_size=2)),
                    "mapping": draw(st.sampled_from(["mesh", "planar", "cylindrical", "spherical", "box"])),
                    "omap": draw(st.sampled_from(["object_normal", "surface_normal", "centroid"]))}
            elif kind == 2:
                files["maps/e.exr"] = _image_bytes("exr")
                d["materials"][n]["env"] = {"equirect": "maps/e.exr", "size": draw(st.integers(1, 16)),
                                            "combine": draw(st.sampled_from(["multiply", "mix", "add"])),
                                            "refraction": draw(st.sampled_from([0.0, 0.7, 1.5]))}
            elif kind == 3:
                files["maps/h.exr"] = _image_bytes("exr")
                d["materials"][n]["bump"] = {"path": "maps/h.exr", "scale": draw(st.floats(-0.01, 0.01)),
                                             "kind": draw(st.sampled_from(["height", "normal"]))}
            elif kind == 4:
                files["maps/l.exr"] = _image_bytes("exr")
                d["materials"][n]["lightmap"] = {"path": "maps/l.exr", "mode": draw(st.sampled_from(["multiply", "add"])),
                                                 "margin": draw(st.integers(0, 3))}
        choices = names + ["default"]
        objs = []
        for i in range(draw(st.integers(0, 3))):
            o = {}
            if draw(st.integers(0, 4)) == 0:
                name, data = draw(good_mesh(f"m{i}"))
                files[f"meshes/{name}"] = data
                o["mesh"] = f"meshes/{name}"
            else:
                o["primitive"] = draw(primitive())
            if draw(st.booleans()):
                o["material"] = draw(st.sampled_from(choices))
            if draw(st.booleans()):
                o["shading"] = draw(st.sampled_from(["flat", "gouraud", "phong"]))
            if draw(st.integers(0, 2)) == 0:
                o["normals"] = draw(st.sampled_from(["file", "uniform", "angle", "area"]))
            if draw(st.booleans()):
                s = st.one_of(st.floats(0.2, 2), st.floats(-2, -0.2))
                o["transform"] = {"translate": draw(st.tuples(*[st.floats(-2, 2)] * 3).map(list)),
                                  "rotate": draw(st.tuples(*[st.floats(-360, 360)] * 3).map(list)),
                                  "scale": draw(st.one_of(s, st.tuples(s, s, s).map(list)))}
            if draw(st.integers(0, 3)) == 0:
                o["name"] = f"object {i}"
            if draw(st.integers(0, 9)) == 0:
                files["maps/d.exr"] = _image_bytes("exr")
                o["displacement"] = {"path": "maps/d.exr", "scale": draw(st.floats(-0.2, 0.2)),
                                     "level": draw(st.integers(0, 2)), "adaptive": draw(st.booleans())}
            objs.append(o)
        d["objects"] = objs
        out = {"width": draw(st.integers(1, 64)), "height": draw(st.integers(1, 48))}
        if draw(st.booleans()):
            out["background"] = draw(st.one_of(st.tuples(unit, unit, unit).map(list),
                                               st.tuples(unit, unit, unit, unit).map(list)))
        if draw(st.integers(0, 3)) == 0:
            out["samples"] = 4
        d["output"] = out
        for k in list(d):
            if draw(st.integers(0, 9)) == 0:
                del d[k]                           # a missing section takes its defaults
        return d, files

    # -- mutations ---------------------------------------------------------------------------------
    huge = st.sampled_from([10 ** 9, 10 ** 7, 2 ** 31, 2 ** 32, 2 ** 63, 2 ** 64, 10 ** 30, -10 ** 30,
                            10 ** 400, 16384, 16385, 4096, 4097, 1e308, -1e308, 1.7976931348623157e308])
    tiny = st.sampled_from([0, -0.0, 1e-45, 5e-324, 1e-300, -1e-300, 1e-12, -1, -0.5, -1e9])
    special = st.sampled_from([math.nan, math.inf, -math.inf])
    numbers = st.one_of(huge, tiny, special, st.floats(allow_nan=True, allow_infinity=True),
                        st.integers(), st.integers(-5, 20000))
    junk = st.recursive(
        st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=8),
                  st.sampled_from(["", "point", "spot", "directional", "sphere", "box", "phong", "blinn",
                                   "flat", "gouraud", "file", "angle", "local", "infinite", "default",
                                   "red", "orthographic", "perspective", "a.obj", "NaN", "1e999"])),
        lambda inner: st.one_of(st.lists(inner, max_size=4),
                                st.dictionaries(st.text(max_size=6), inner, max_size=3)),
        max_leaves=5)
    field_names = st.sampled_from(
        ["type", "kind", "eye", "up", "target", "fov", "fovy", "fov_y", "cutoff", "exponent", "color",
         "colour", "k_d", "kd", "n_s", "ns", "scale", "mesh", "primitive", "material", "width", "widht",
         "samples", "background", "attenuation", "atenuation", "direction", "lights", "objects",
         "materials", "params", "source", "base_dir", "segments", "segmnets", "radius", "__class__",
         "__proto__", "", " ", "ä", "a.b", "x" * 300])
    hostile_paths = st.sampled_from(
        ["../outside.obj", "../../../../../../etc/passwd", "/etc/passwd", "/etc/hostname.obj",
         "/dev/zero", "/dev/null", "/proc/self/mem", "zero.obj", "fifo.obj", "loop.obj", "dir.obj",
         "empty.obj", "nope/nope.obj", ".", "..", "/", "meshes", "~/x.obj", "~nosuchuser_wgpu_illum/x.obj",
         "a\x00b.obj", "\ud800.obj", "\udcff.obj", "x" * 5000 + ".obj", "m.txt", "m.OBJ", "m.",
         "C:\\\\x.obj", "file:///etc/passwd", "$HOME/x.obj", "%s%n.obj", "\n.obj", "\u202e.obj"])
    hostile_specials = {"zero.obj": "zero", "fifo.obj": "fifo", "loop.obj": "loop", "dir.obj": "dir"}
    action = st.sampled_from(["junk", "delete", "add", "number", "number", "number", "vector",
                              "nest", "long", "many", "path", "enormous"])
    mutation = st.tuples(action, st.integers(0, 10 ** 6), junk, numbers, field_names,
                         st.lists(st.one_of(numbers, st.floats(-3, 3)), max_size=5),
                         st.sampled_from([10, 60, 200, 600, 995, 1500, 5000, 100_000]),
                         st.sampled_from(["array", "table"]), hostile_paths,
                         st.sampled_from([20, 100, 500, 1000]),
                         st.sampled_from([10_000, 100_000, 1_000_000]))

    enormous = [("output", "width", 10 ** 9), ("output", "height", 10 ** 9), ("output", "width", 16384),
                ("primitive", "segments", 10 ** 7), ("primitive", "rings", 10 ** 7),
                ("primitive", "divisions", [10 ** 7, 1]), ("primitive", "divisions", [4096, 4096]),
                ("primitive", "major_segments", 10 ** 7), ("primitive", "segments", 4096),
                ("primitive", "divisions", 4096)]

    def slots(node, out, path=""):
        items = node.items() if isinstance(node, dict) else enumerate(node)
        for k, v in items:
            p = f"{path}.{k}" if isinstance(node, dict) else f"{path}[{k}]"
            out.append((node, k, p))
            if isinstance(v, (dict, list)):
                slots(v, out, p)
        return out

    def mutate(data: dict, muts, files: dict, special: dict) -> tuple[dict, list]:
        import copy
        data = copy.deepcopy(data)
        notes = []
        for act, index, jk, num, name, vecv, depth, nkind, hpath, many, longn in muts:
            sl = slots(data, [])
            if act == "path":
                objs = data.get("objects") if isinstance(data.get("objects"), list) else None
                if not objs:
                    data["objects"] = objs = [{}]
                o = objs[index % len(objs)]
                if isinstance(o, dict):
                    o.pop("primitive", None)
                    o["mesh"] = hpath
                    if hpath in hostile_specials:
                        special[hpath] = hostile_specials[hpath]
                    elif hpath == "empty.obj":
                        files[hpath] = b""
                    elif hpath == "../outside.obj":
                        files["../outside.obj"] = write_mesh("obj", _TETRA_V, _TETRA_F)
                    elif hpath in ("m.txt", "m.OBJ", "m."):
                        files[hpath] = write_mesh("obj", _TETRA_V, _TETRA_F)
                notes.append(f"mesh={hpath[:40]!r}")
                continue
            if act == "enormous":
                sect, key, val = enormous[index % len(enormous)]
                if sect == "output":
                    if not isinstance(data.get("output"), dict):
                        data["output"] = {}
                    data["output"][key] = val
                else:
                    objs = data.get("objects") if isinstance(data.get("objects"), list) else None
                    if not objs:
                        data["objects"] = objs = [{}]
                    o = objs[index % len(objs)]
                    if isinstance(o, dict):
                        o.pop("mesh", None)
                        kind = {"segments": "sphere", "rings": "sphere", "divisions": "plane",
                                "major_segments": "torus"}[key]
                        o["primitive"] = {"kind": kind, key: val}
                notes.append(f"{sect}.{key}={val}")
                continue
            if not sl:
                continue
            node, key, p = sl[index % len(sl)]
            if act == "junk":
                node[key] = jk
            elif act == "delete":
                del node[key]
            elif act == "add":
                if isinstance(node, dict):
                    node[name] = jk
                else:
                    node.append(jk)
                    p += "[+]"
            elif act == "number":
                node[key] = num
            elif act == "vector":
                node[key] = vecv
            elif act == "nest":
                node[key] = Nested(depth, nkind)
            elif act == "long":
                node[key] = Long(longn, "é" if index % 2 else "a")
            elif act == "many":
                lst = data.get("lights") if index % 2 else data.get("objects")
                if isinstance(lst, list) and lst:
                    # bounded in total (repeated "many" edits must not multiply): at most 1100
                    # lights (past the 1024 limit) and 120 objects
                    count = min(many, 1100 - len(lst)) if index % 2 else min(many, 120 - len(lst))
                    lst.extend([lst[0]] * max(count, 0))
                    p = f"{'lights' if index % 2 else 'objects'} x{count}"
            notes.append(f"{act}@{p[:60]}")
        return data, notes

    @st.composite
    def byte_edit(draw, raw: bytes) -> tuple[bytes, list]:
        raw = bytearray(raw)
        notes = []
        for _ in range(draw(st.integers(1, 4))):
            act = draw(st.sampled_from(["truncate", "insert", "replace", "delete", "duplicate", "bom",
                                        "utf16", "nul"]))
            pos = draw(st.integers(0, len(raw)))
            chunk = draw(st.sampled_from([b"\xff", b"\xc3", b"\xc0\xaf", b"\xed\xa0\x80", b"\xf4\x90\x80\x80",
                                          b"\x00", b"[", b"]", b"{", b"}", b'"', b"'", b"=", b",", b"\n",
                                          b"#", b".", b"9", b"-", b"e", b"nan", b"inf", b"\\", b"\r",
                                          b"\xe2\x80\xae", b"[[", b"]]"]))
            if act == "truncate":
                del raw[pos:]
            elif act == "insert":
                raw[pos:pos] = chunk
            elif act == "replace":
                raw[pos:pos + len(chunk)] = chunk
            elif act == "delete":
                del raw[pos:pos + draw(st.integers(1, 20))]
            elif act == "duplicate":
                n = draw(st.integers(1, 200))
                raw[pos:pos] = raw[pos:pos + n]
            elif act == "bom":
                raw[0:0] = b"\xef\xbb\xbf"
            elif act == "utf16":
                raw = bytearray(bytes(raw).decode("utf-8", "replace").encode("utf-16"))
            elif act == "nul":
                raw[pos:pos] = b"\x00" * draw(st.integers(1, 8))
            notes.append(f"{act}@{pos}")
        return bytes(raw), notes

    def estimate_size(data) -> int:
        """Roughly the bytes the data writes as (iterative; shared sub-objects counted each time)."""
        total, stack = 0, [data]
        while stack and total < 2**26:
            v = stack.pop()
            if isinstance(v, dict):
                stack.extend(v.values())
                total += 8 * len(v) + sum(len(str(k)) for k in v)
            elif isinstance(v, list):
                stack.extend(v)
                total += 2 * len(v)
            elif isinstance(v, Long):
                total += v.n * len(v.char.encode())
            elif isinstance(v, Nested):
                total += 6 * v.depth
            else:
                total += 24
        return total

    def serialise(data, fmt, tables):
        return _encode(to_toml(data, tables) if fmt == "toml" else to_json(data))

    def output_size(data):
        out = data.get("output") if isinstance(data, dict) else None
        if not isinstance(out, dict):
            return (640, 480)                      # the defaults
        w, h = out.get("width", 640), out.get("height", 480)
        return w, h

    def cheap_unsized(data) -> bool:
        w, h = output_size(data)
        valid = all(isinstance(x, int) and not isinstance(x, bool) and 1 <= x <= 16384 for x in (w, h))
        return not valid or w * h <= MAX_UNSIZED_PIXELS

    @st.composite
    def case(draw):
        fmt = draw(st.sampled_from(["toml", "json"]))
        tables = draw(st.booleans())
        flavour = draw(st.sampled_from(["valid", "valid", "mutated", "mutated", "mutated", "mutated",
                                        "mutated", "bytes", "bytes", "mesh", "junk"]))
        data, files = draw(valid_scene())
        special, note = {}, ""
        if flavour == "mutated":
            data, notes = mutate(data, draw(st.lists(mutation, min_size=1, max_size=4)), files, special)
            note = " ".join(notes)
            if estimate_size(data) > 20 * 2**20:           # a long string copied 1000 times: keep
                for key in ("lights", "objects"):          # the file near the loader's 16 MiB cap
                    if isinstance(data.get(key), list):
                        data[key] = data[key][:8]
                note += " (lists cut to 8)"
        elif flavour == "mesh":
            name, mesh, what = draw(bad_mesh("bad"))
            files[f"meshes/{name}"] = mesh
            objs = data.get("objects") or [{}]
            data["objects"] = objs
            o = objs[draw(st.integers(0, len(objs) - 1))]
            o.pop("primitive", None)
            o["mesh"] = f"meshes/{name}"
            if draw(st.booleans()):
                o["shading"] = draw(st.sampled_from(["flat", "gouraud", "phong"]))
            if draw(st.booleans()):
                o["normals"] = draw(st.sampled_from(["file", "uniform", "angle", "area"]))
            note = f"mesh {name}: {what}"
        if flavour == "junk":
            kind = draw(st.sampled_from(["binary", "text", "empty", "space", "array", "scalar"]))
            text = {"binary": lambda: draw(st.binary(max_size=300)),
                    "text": lambda: _encode(draw(st.text(max_size=200))),
                    "empty": lambda: b"",
                    "space": lambda: b" \n\t\r\n" * draw(st.integers(1, 50)),
                    "array": lambda: b"[1, 2, 3]" if fmt == "json" else b"= [1]",
                    "scalar": lambda: b"3" if fmt == "json" else b"3 = 3\n\x00"}[kind]()
            return Case("junk", fmt, text, use_size=True, note=kind,
                        scene_special=draw(st.sampled_from([None] * 12 + ["dir", "fifo", "zero"])))
        text = serialise(data, fmt, tables)
        if flavour == "bytes":
            text, notes = draw(byte_edit(text))
            note = " ".join(notes)
            return Case("bytes", fmt, text, files, special, True, None, note=note)
        use_size = draw(st.integers(0, 4)) > 0 or not cheap_unsized(data)
        return Case(flavour, fmt, text, files, special, use_size, data, note=note)

    return case()


def cases():
    """The hypothesis strategy of fuzz cases (:class:`Case`)."""
    return _strategies()


# ------------------------------------------------------------------------------------------------
# Running one case
# ------------------------------------------------------------------------------------------------

@dataclass
class Outcome:
    status: str                  # "rendered" | "rejected" | "crash"
    kind: str                    # the error category (rejected), or what went wrong (crash)
    rc: int | None = None
    stderr: str = ""
    detail: str = ""             # a traceback, or why the outcome is wrong
    seconds: float = 0.0
    warnings: list = field(default_factory=list)   # Python warnings printed to stderr ("file:line: Category")

    @property
    def ok(self) -> bool:
        return self.status in ("rendered", "rejected")


class CaseTimeout(BaseException):
    """Raised by SIGALRM when a case runs longer than its limit (BaseException: no ``except
    Exception`` in the code under test may swallow it)."""


_CATEGORIES = [
    ("syntax error", re.compile(r"(TOML|JSON) (syntax )?error")),
    ("nested too deeply", re.compile(r"nested too deeply")),
    ("not UTF-8", re.compile(r"not valid UTF-8")),
    ("not a regular file", re.compile(r"not a regular file|is a directory|too large|cannot read:")),
    ("mesh path outside the folder", re.compile(r"outside the scene folder")),
    ("mesh file", re.compile(r"mesh file|mesh path|\.mesh: ")),
    ("too many triangles", re.compile(r"triangles|vertices; at most")),
    ("unknown field", re.compile(r"unknown (field|parameter)")),
    ("missing field", re.compile(r": missing")),
    ("wrong type", re.compile(r": expected ")),
    ("not finite", re.compile(r"must be finite")),
    ("no such material", re.compile(r"no material named")),
    ("mesh / primitive", re.compile(r"exactly one of mesh / primitive")),
    ("too many", re.compile(r"at most \d+ (lights|objects)")),
    ("out of range", re.compile(r"must |must$")),
]


def categorise(line: str) -> str:
    """The coarse error kind of an error line."""
    for name, rx in _CATEGORIES:
        if rx.search(line):
            return name
    return "other"


_WARNING_LINE = re.compile(r"^(?P<file>.+?):(?P<line>\d+): (?P<cat>\w*Warning): (?P<msg>.*)$")


def split_warnings(stderr: str) -> tuple[list, list]:
    """Python warnings (``file:line: SomeWarning: msg`` and the source line below it) apart from
    the other stderr lines: (["file:line: Category: msg", ...], [other lines])."""
    found, rest = [], []
    lines = stderr.split("\n")
    if lines and lines[-1] == "":
        lines = lines[:-1]
    i = 0
    while i < len(lines):
        m = _WARNING_LINE.match(lines[i])
        if m:
            found.append(f"{m['file'].rsplit('site-packages/', 1)[-1].rsplit('/wgpu_illum/', 1)[-1]}:"
                         f"{m['line']}: {m['cat']}: {m['msg'][:80]}")
            i += 1
            if i < len(lines) and lines[i].startswith("  "):
                i += 1
            continue
        rest.append(lines[i])
        i += 1
    return found, rest


def _png_size(path: Path) -> tuple[int, int] | None:
    data = path.read_bytes()[:24]
    if data[:8] != b"\x89PNG\r\n\x1a\n" or data[12:16] != b"IHDR":
        return None
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def _write_case(case: Case, root: Path) -> tuple[Path, Path]:
    """Lay the case out under ``root`` (``root/case/scene.EXT``, meshes beside it); returns (scene,
    output path)."""
    folder = root / "case"
    folder.mkdir(parents=True)
    for name, data in case.files.items():
        p = (folder / name)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    for name, kind in case.special.items():
        p = folder / name
        if kind == "fifo":
            os.mkfifo(p)
        elif kind == "dir":
            p.mkdir()
        elif kind == "zero":
            p.symlink_to("/dev/zero")
        elif kind == "loop":
            p.symlink_to(p.name)
    scene = folder / f"scene.{case.fmt}"
    if case.scene_special == "sparse":                       # 17 MiB, no disk used
        with open(scene, "wb") as f:
            f.truncate(17 * 2**20)
    elif case.scene_special == "dir":
        scene.mkdir()
    elif case.scene_special == "fifo":
        os.mkfifo(scene)
    elif case.scene_special == "zero":
        scene.symlink_to("/dev/zero")
    else:
        scene.write_bytes(case.text)
    out_dir = root / "out"
    out_dir.mkdir()
    return scene, out_dir / "out.png"


class _LogCatcher(logging.Handler):
    def __init__(self):
        super().__init__(logging.ERROR)
        self.records = []

    def emit(self, record):
        self.records.append(record.getMessage())


@contextlib.contextmanager
def _time_limit(seconds: float):
    """SIGALRM after ``seconds`` (main thread only) and, at 3x, faulthandler ends the process (a
    hang in native code)."""
    if seconds <= 0 or not hasattr(signal, "setitimer"):
        yield
        return
    import threading
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_alarm(signum, frame):
        raise CaseTimeout(f"case ran longer than {seconds:g} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    # (to the real stderr: a captured sys.stderr, as under pytest's capsys, has no file descriptor)
    faulthandler.dump_traceback_later(3 * seconds + 5, exit=True, file=sys.__stderr__)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        faulthandler.cancel_dump_traceback_later()


@contextlib.contextmanager
def _warnings_to_stderr():
    """Warnings as a fresh ``wgpu-illum`` process shows them: each location once per case, printed
    on (the redirected) sys.stderr - also under pytest, which otherwise records them."""
    import warnings

    def show(message, category, filename, lineno, file=None, line=None):
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))

    with warnings.catch_warnings():
        warnings.simplefilter("default")
        warnings.showwarning = show
        yield


_IMAGES: dict = {}


def _image_bytes(fmt: str) -> bytes:
    """A small image file's bytes (made once): an 8x4 PNG or EXR with varying texels."""
    if fmt not in _IMAGES:
        import tempfile

        import numpy as np

        from wgpu_illum.images.write import write_image
        img = np.ones((4, 8, 4), np.float32)
        img[..., :3] = np.linspace(0.05, 0.95, 32).reshape(4, 8, 1)
        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / f"i.{fmt}"
            write_image(p, img)
            _IMAGES[fmt] = p.read_bytes()
    return _IMAGES[fmt]


def run_case(case: Case, *, time_limit: float = CASE_TIME_LIMIT, workdir: str | os.PathLike | None = None,
             extra_args=()) -> Outcome:
    """Run one case through ``wgpu_illum.cli.main`` and judge the outcome (see the module doc)."""
    from wgpu_illum import cli
    from wgpu_illum.gpu.context import _import_wgpu
    _import_wgpu()                # before logging.getLogger("wgpu"): wgpu-py asserts its own logger class

    root = Path(tempfile.mkdtemp(prefix="wgpu-illum-fuzz-", dir=workdir))
    t0 = time.perf_counter()
    try:
        scene, out = _write_case(case, root)
        argv = ["render", str(scene), "-o", str(out), "--quiet", *extra_args]
        if case.use_size:
            argv += ["--size", f"{FUZZ_SIZE[0]}x{FUZZ_SIZE[1]}"]
        stdout, stderr = io.StringIO(), io.StringIO()
        catcher = _LogCatcher()
        wgpu_logger = logging.getLogger("wgpu")
        wgpu_logger.addHandler(catcher)
        rc, tb = None, None
        try:
            with _time_limit(time_limit), contextlib.redirect_stdout(stdout), \
                    contextlib.redirect_stderr(stderr), _warnings_to_stderr():
                rc = cli.main(argv)
        except CaseTimeout as e:
            return Outcome("crash", "timeout", None, stderr.getvalue(), str(e), time.perf_counter() - t0)
        except SystemExit as e:
            rc = e.code if isinstance(e.code, int) else 1
        except BaseException as e:  # noqa: BLE001 - that is the point: nothing may escape
            if isinstance(e, KeyboardInterrupt):
                raise
            tb = traceback.format_exc()
            return Outcome("crash", f"traceback {type(e).__name__}", None, stderr.getvalue(), tb,
                           time.perf_counter() - t0)
        finally:
            wgpu_logger.removeHandler(catcher)
        dt = time.perf_counter() - t0
        err, so = stderr.getvalue(), stdout.getvalue()
        if catcher.records:
            return Outcome("crash", "wgpu logged an error", rc, err, "\n".join(catcher.records)[:2000], dt)
        warned, rest = split_warnings(err)
        leftovers = [p.name for p in out.parent.iterdir() if p.name != out.name]
        if rc == 0:
            problems = []
            if not out.is_file():
                problems.append("no output file")
            elif case.use_size and _png_size(out) != FUZZ_SIZE:
                problems.append(f"PNG size {_png_size(out)} != {FUZZ_SIZE}")
            if rest:
                problems.append(f"stderr not empty: {err[:200]!r}")
            if so != f"{out}\n":
                problems.append(f"stdout {so[:200]!r}")
            if leftovers:
                problems.append(f"files left beside the output: {leftovers}")
            if problems:
                return Outcome("crash", "bad render", rc, err, "; ".join(problems), dt, warned)
            return Outcome("rendered", "rendered", rc, err, "", dt, warned)
        if rc == 2:
            problems = []
            if len(rest) != 1 or not err.endswith("\n"):
                problems.append(f"expected exactly one line on stderr, got {err[:300]!r}")
            line = rest[0] if rest else ""
            if not line.startswith("wgpu-illum: error: "):
                problems.append(f"line does not start with 'wgpu-illum: error: ': {line[:200]!r}")
            if not line.isprintable():
                problems.append(f"line has unprintable characters: {line[:300]!r}")
            if str(scene) not in line:
                problems.append(f"line does not name the scene file: {line[:300]!r}")
            if so:
                problems.append(f"stdout not empty: {so[:200]!r}")
            if out.exists() or leftovers:
                problems.append("an output file was written")
            if problems:
                return Outcome("crash", "bad error line", rc, err, "; ".join(problems), dt, warned)
            return Outcome("rejected", categorise(line[len("wgpu-illum: error: "):]), rc, line + "\n", "",
                           dt, warned)
        kind = {4: "exit 4 (GPU error)", 5: "exit 5 (I/O error)", 3: "exit 3 (no adapter)"}.get(rc, f"exit {rc}")
        return Outcome("crash", kind, rc, err, err[:2000], dt)
    finally:
        _rmtree(root)


def _rmtree(root: Path):
    def onerror(func, path, exc):
        try:
            os.chmod(path, stat.S_IRWXU)
            func(path)
        except OSError:
            pass
    shutil.rmtree(root, onerror=onerror)


# ------------------------------------------------------------------------------------------------
# The named bad inputs (the table of messages; tests/test_fuzz.py runs every one)
# ------------------------------------------------------------------------------------------------

_OBJ = write_mesh("obj", _TETRA_V, _TETRA_F)
_LIGHT = '[[lights]]\ntype = "point"\n'


def _toml(text: str, **kw) -> Case:
    return Case("named", "toml", text.encode("utf-8", "surrogatepass"), **kw)


def _json(text: str, **kw) -> Case:
    return Case("named", "json", text.encode("utf-8", "surrogatepass"), **kw)


def _mesh_scene(path: str, data: bytes | None = None, special: str | None = None, extra: str = "") -> Case:
    files = {path: data} if data is not None else {}
    return _toml(f'[[objects]]\nmesh = {json.dumps(path)}\n{extra}', files=files,
                 special={path: special} if special else {})


def named_cases() -> list[tuple[str, Case, str]]:
    """(what, case, expected): expected is "rendered" or a fragment the error line must hold."""
    nan_v = list(_TETRA_V)
    nan_v[1] = (math.nan, 0.0, 0.0)
    return [
        ("empty file (all defaults)", _toml(""), "rendered"),
        ("TOML syntax error", _toml("[camera\nfov_y = 40\n"), "TOML syntax error at line 1"),
        ("JSON syntax error", _json('{"camera": {"fov_y": 40,}}'), "JSON syntax error at line 1"),
        ("truncated JSON", _json('{"lights": [{"type": "po'), "JSON syntax error"),
        ("JSON duplicate key", _json('{"ambient": 1, "ambient": 2}'), "duplicate key 'ambient'"),
        ("top level is an array", _json("[1, 2]"), "expected a table at the top level"),
        ("invalid UTF-8", Case("named", "toml", b"ambient = 0.1\n# caf\xe9\n"), "not valid UTF-8: byte 0xe9 at line 2"),
        ("UTF-16 file", Case("named", "toml", 'ambient = 0.1\n'.encode("utf-16")), "not valid UTF-8: byte 0xff at line 1"),
        ("NUL byte", Case("named", "toml", b"ambient = 0.1\x00\n"), "TOML syntax error"),
        ("lone surrogate (CESU-8)", Case("named", "json", b'{"a": "\xed\xa0\x80"}'), "not valid UTF-8: byte 0xed"),
        ("arrays nested 100000 deep (TOML)", _toml("x = " + "[" * 100000 + "]" * 100000), "nested too deeply"),
        ("arrays nested 100000 deep (JSON)", _json('{"x": ' + "[" * 100000 + "]" * 100000 + "}"), "nested too deeply"),
        ("tables nested 40 deep", _json('{"camera": ' + '{"a": ' * 40 + "0" + "}" * 41), "camera.a.a"),
        ("17 MiB file", Case("named", "toml", b"", scene_special="sparse"), "file too large: 17825792 bytes"),
        ("scene is a FIFO", Case("named", "toml", b"", scene_special="fifo"), "not a regular file (a FIFO)"),
        ("scene links to /dev/zero", Case("named", "json", b"", scene_special="zero"), "not a regular file (a device)"),
        ("scene is a folder", Case("named", "toml", b"", scene_special="dir"), "is a directory, not a scene file"),
        ("unknown field, near miss", _toml("[camera]\nfov = 40\n"), "camera.fov: unknown field (did you mean 'fov_y'?)"),
        ("unknown field of another light kind", _toml(_LIGHT + "cutoff = 30\n"),
         "lights[0].cutoff: unknown field ('cutoff' is a field of spot lights)"),
        ("loader field in the file", _toml("restrict_paths = false\n"), "restrict_paths: unknown field"),
        ("missing light type", _toml("[[lights]]\nposition = [0, 1, 0]\n"), "lights[0].type: missing"),
        ("wrong type: string for a vector", _toml('[camera]\neye = "far away"\n'),
         "camera.eye: expected 3 numbers [x, y, z] (got 'far away')"),
        ("wrong type: string for an integer", _toml('[output]\nwidth = "640"\n'), "output.width: expected an integer"),
        ("wrong type: bool for samples", _toml("[output]\nsamples = true\n"), "output.samples: expected an integer"),
        ("NaN (JSON)", _json('{"lights": [{"type": "point", "intensity": NaN}]}'), "lights[0].intensity: must be finite (got nan)"),
        ("Inf (TOML)", _toml("ambient = [inf, 0, 0]\n"), "ambient: must be finite (got [inf, 0, 0])"),
        ("1e999 (JSON: inf)", _json('{"camera": {"fov_y": 1e999}}'), "camera.fov_y: must be finite"),
        ("negative intensity", _toml(_LIGHT + "intensity = -1\n"), "lights[0].intensity: must be >= 0 (got -1)"),
        ("zero attenuation", _toml(_LIGHT + "attenuation = [0, 0, 0]\n"), "a0, a1, a2 must be >= 0 with a0 + a1 + a2 > 0"),
        ("spot cutoff 120", _toml('[[lights]]\ntype = "spot"\ncutoff = 120\n'), "lights[0].cutoff: must be in [0, 90] degrees or exactly 180"),
        ("width 10**9", _toml("[output]\nwidth = 1000000000\n"), "output.width: must be an integer in [1, 16384] (got 1000000000)"),
        ("width 10**400", _toml("[output]\nwidth = 1" + "0" * 400 + "\n"), "(got a very large integer)"),
        ("integer with 5000 digits", _json('{"ambient": ' + "9" * 5000 + "}"), "JSON error: an integer literal has more than 4300 digits"),
        ("segments 10**7", _toml('[[objects]]\nprimitive = {kind = "sphere", segments = 10000000}\n'),
         "objects[0].primitive.segments: must be an integer in [3, 4096] (got 10000000)"),
        ("divisions [10**7, 1]", _toml('[[objects]]\nprimitive = {kind = "plane", divisions = [10000000, 1]}\n'),
         "objects[0].primitive.divisions: must be an integer in [1, 4096] or 2 such integers"),
        ("sphere 4096 x 4096 (33 M triangles)", _toml('[[objects]]\nprimitive = {kind = "sphere", segments = 4096, rings = 4096}\n'),
         "a sphere with these parameters has 33546240 triangles; at most 4194240 are allowed"),
        ("unknown primitive parameter", _toml('[[objects]]\nprimitive = {kind = "sphere", segmnets = 8}\n'),
         "objects[0].primitive.segmnets: unknown parameter for a sphere (did you mean 'segments'?)"),
        ("radius 10**400", _toml('[[objects]]\nprimitive = {kind = "sphere", radius = 1' + "0" * 400 + "}\n"),
         "objects[0].primitive.radius: must be finite"),
        ("light direction 1e-300 (would normalise to NaN)", _toml('[[lights]]\ntype = "directional"\ndirection = [1e-300, 0, 0]\n'),
         "lights[0].direction: length must be in [1e-30, 1e+30]"),
        ("light position 1e300 (beyond float32)", _toml(_LIGHT + "position = [1e300, 0, 0]\n"),
         "lights[0].position: components must be in [-1e+30, 1e+30]"),
        ("scale 1e-300 (singular model matrix)", _toml('[[objects]]\nprimitive = "box"\ntransform = {scale = 1e-300}\n'),
         "objects[0].transform.scale: components must have a magnitude in [1e-30, 1e+30]"),
        ("colour 1e308 (would overflow float32)", _toml("[materials.default]\nk_d = 1e308\n"),
         "materials.default.k_d: components must be <= 1000000000 (got [1e+308, 1e+308, 1e+308])"),
        ("intensity 1e300", _toml(_LIGHT + "intensity = 1e300\n"), "lights[0].intensity: must be <= 1000000000"),
        ("orthographic height 1e-300", _toml('[camera]\ntype = "orthographic"\nheight = 1e-300\n'),
         "camera.height: must be in [1e-30, 1e+30]"),
        ("eye = target", _toml("[camera]\neye = [1, 1, 1]\ntarget = [1, 1, 1]\n"), "camera.target: must differ from camera.eye"),
        ("up parallel to the view", _toml("[camera]\neye = [0, 5, 0]\ntarget = [0, 0, 0]\n"), "camera.up: must not be parallel"),
        ("1025 lights", _toml(_LIGHT * 1025), "lights: at most 1024 lights are allowed (got 1025)"),
        ("4097 objects", _toml('[[objects]]\nprimitive = "box"\n' * 4097), "objects: at most 4096 objects are allowed (got 4097)"),
        ("no such material", _toml('[[objects]]\nprimitive = "box"\nmaterial = "gld"\n[materials.gold]\n'),
         "objects[0].material: no material named 'gld' (defined: 'gold', 'default') (did you mean 'gold'?)"),
        ("mesh and primitive", _toml('[[objects]]\nprimitive = "box"\nmesh = "a.obj"\n'), "exactly one of mesh / primitive must be given (got both)"),
        ("mesh file missing", _mesh_scene("nope.obj"), "objects[0].mesh: mesh file not found: "),
        ("mesh with a NaN vertex", _mesh_scene("m.obj", write_mesh("obj", nan_v, _TETRA_F)),
         "has 1 vertex with non-finite positions (NaN, Inf or beyond float32), first: vertex 1"),
        ("mesh vertex 1e39 (beyond float32)", _mesh_scene("m.ply", write_mesh("ply", [(1e39, 0.0, 0.0)] + _TETRA_V[1:], _TETRA_F)),
         "non-finite positions"),
        ("mesh index out of range (PLY)", _mesh_scene("m.ply", write_mesh("ply", _TETRA_V, _TETRA_F + [(0, 1, 7)])),
         "has a face index out of range: indices must be in [0, 3] (got 7)"),
        ("mesh index out of range (OBJ)", _mesh_scene("m.obj", write_mesh("obj", _TETRA_V, _TETRA_F + [(0, 1, 7)])),
         "cannot read mesh file"),
        ("mesh without faces", _mesh_scene("m.off", write_mesh("off", _TETRA_V, [])), "mesh file contains no triangles"),
        ("empty mesh file", _mesh_scene("m.obj", b""), "mesh file contains no triangles"),
        ("garbage mesh file", _mesh_scene("m.ply", b"\x00\xffgarbage" * 10), "cannot read mesh file"),
        ("mesh header claims 10**9 vertices", _mesh_scene("m.off", write_mesh("off", _TETRA_V, _TETRA_F, header_counts=(10**9, 4))),
         "cannot read mesh file"),
        ("mesh with zero-area, duplicate and non-manifold faces",
         _mesh_scene("m.obj", write_mesh("obj", _TETRA_V + [(0.5, 0.0, 0.0)], _TETRA_F * 2 + [(0, 1, 4), (0, 0, 1), (0, 1, 2)])),
         "rendered"),
        ("mesh with zero normals", _mesh_scene("m.ply", write_mesh("ply", _TETRA_V, _TETRA_F, [(0.0, 0.0, 0.0)] * 4)), "rendered"),
        ("mesh is a FIFO", _mesh_scene("fifo.obj", special="fifo"), "mesh path is not a file (a FIFO)"),
        ("mesh links to /dev/zero", _mesh_scene("zero.obj", special="zero"), "mesh path is not a file (a device)"),
        ("mesh is a folder", _mesh_scene("dir.obj", special="dir"), "mesh path is not a file: "),
        ("mesh link loop", _mesh_scene("loop.obj", special="loop"), "mesh file not found: "),
        ("mesh /dev/zero", _mesh_scene("/dev/zero"), "mesh path is not a file (a device): /dev/zero"),
        ("mesh path with NUL", _json('{"objects": [{"mesh": "a\\u0000.obj"}]}'), "must not contain a NUL character"),
        ("mesh path with a lone surrogate", _json('{"objects": [{"mesh": "\\ud800.obj"}]}'), "not a valid file name"),
        ("mesh name 5000 characters", _mesh_scene("x" * 5000 + ".obj"), "cannot access mesh file"),
        ("mesh path ~nosuchuser/", _mesh_scene("~nosuchuser_wgpu_illum/x.obj"), "mesh file not found: "),
        ("mesh unsupported format", _mesh_scene("m.txt", b"hello"), "unsupported mesh format '.txt'"),
        ("mesh outside the folder (not restricted)", _mesh_scene("../outside.obj", _OBJ), "rendered"),
    ]


def bad_input_table() -> list[tuple[str, str, str]]:
    """Run every named case: (what, status, the stderr line with the case folder shortened)."""
    rows = []
    for what, case, expected in named_cases():
        o = run_case(case)
        line = o.stderr.split("\n")[0] if o.status == "rejected" else o.status if o.ok else f"CRASH {o.kind}: {o.detail[:200]}"
        line = re.sub(r"/\S*?/wgpu-illum-fuzz-[^/]+/case/", "", line)
        rows.append((what, o.status, line))
    return rows


# ------------------------------------------------------------------------------------------------
# Many cases
# ------------------------------------------------------------------------------------------------

@dataclass
class Stats:
    tried: int = 0
    rendered: int = 0
    rejected: Counter = field(default_factory=Counter)
    crashes: list = field(default_factory=list)          # (case, outcome)
    flavours: Counter = field(default_factory=Counter)
    formats: Counter = field(default_factory=Counter)
    sized: Counter = field(default_factory=Counter)
    messages: Counter = field(default_factory=Counter)   # fine-grained: field pattern + message head
    seconds: float = 0.0
    slowest: tuple = (0.0, "")
    warnings: Counter = field(default_factory=Counter)   # "file:line: Category: msg" -> cases
    warned_cases: int = 0

    def add(self, case: Case, outcome: Outcome):
        self.tried += 1
        self.flavours[case.flavour] += 1
        self.formats[case.fmt] += 1
        self.sized["--size 16x12" if case.use_size else "the file's size"] += 1
        self.seconds += outcome.seconds
        if outcome.warnings:
            self.warned_cases += 1
            self.warnings.update(set(outcome.warnings))
        if outcome.seconds > self.slowest[0]:
            self.slowest = (outcome.seconds, case.describe()[:200])
        if outcome.status == "rendered":
            self.rendered += 1
        elif outcome.status == "rejected":
            self.rejected[outcome.kind] += 1
            self.messages[_message_pattern(outcome.stderr)] += 1
        else:
            self.crashes.append((case, outcome))

    def summary(self) -> str:
        lines = [f"cases tried: {self.tried}  ({_fmt_counter(self.flavours)}; {_fmt_counter(self.formats)}; "
                 f"{_fmt_counter(self.sized)})",
                 f"rendered:    {self.rendered}",
                 f"rejected:    {sum(self.rejected.values())}  (exit 2, one line 'wgpu-illum: error: ...')"]
        for k, n in self.rejected.most_common():
            lines.append(f"    {n:7d}  {k}")
        kinds = Counter(o.kind for _, o in self.crashes)
        lines.append(f"crashes:     {len(self.crashes)}" + (f"  ({_fmt_counter(kinds)})" if kinds else ""))
        lines.append(f"warnings:    {self.warned_cases} cases printed Python warnings before their outcome"
                     + (":" if self.warnings else ""))
        for k, n in self.warnings.most_common(12):
            lines.append(f"    {n:7d}  {k}")
        lines.append(f"time:        {self.seconds:.1f} s in cases, slowest {self.slowest[0]:.2f} s")
        return "\n".join(lines)


def _fmt_counter(c: Counter) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(c.items(), key=lambda kv: -kv[1]))


def _message_pattern(stderr: str) -> str:
    """'FIELD: message' with the file, indices, quoted names and numbers abstracted."""
    line = stderr.split("\n")[0][len("wgpu-illum: error: "):]
    line = re.sub(r"^\S*?/case/[^:]*: ", "", line)                      # the scene file
    line = re.sub(r"\[\d+\]", "[i]", line)
    line = re.sub(r"\(got .*$", "(got ...)", line)
    line = re.sub(r"'[^']*'|\"[^\"]*\"", "'...'", line)
    line = re.sub(r"-?\d+(\.\d+)?(e[-+]?\d+)?", "N", line)
    return line[:140]


def run(n: int, seed: int | None = 0, *, time_limit: float = CASE_TIME_LIMIT, progress=None,
        shrink: bool = False, derandomize: bool = False, stats: Stats | None = None) -> Stats:
    """Run ``n`` hypothesis-generated cases; returns their :class:`Stats`.

    ``shrink``: raise on the first failing case (hypothesis then shrinks it and reports the minimal
    one: for tests); else every case is run and failures are collected in ``stats.crashes``.
    ``progress(stats)`` is called after each case."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hseed

    stats = stats if stats is not None else Stats()
    phases = [Phase.generate, Phase.shrink] if shrink else [Phase.generate]

    @settings(max_examples=n, deadline=None, database=None, derandomize=derandomize,
              suppress_health_check=list(HealthCheck), phases=phases, print_blob=shrink)
    @given(cases())
    def one(case):
        outcome = run_case(case, time_limit=time_limit)
        stats.add(case, outcome)
        if progress is not None:
            progress(stats)
        if shrink and not outcome.ok:
            raise AssertionError(f"{outcome.kind}: {outcome.detail}\ncase: {case.describe()}")

    if seed is not None and not derandomize:
        one = hseed(seed)(one)
    one()
    return stats


# ------------------------------------------------------------------------------------------------
# Long runs
# ------------------------------------------------------------------------------------------------

def rss_bytes() -> int:
    """Resident set size of this process, from /proc/self/statm."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


NATIVE_KINDS = ("Buffer", "Texture", "TextureView", "BindGroup", "BindGroupLayout", "CommandBuffer",
                "RenderPipeline", "ComputePipeline", "ShaderModule")


def native_counts() -> dict:
    """Live wgpu-native objects per kind (wgpu.diagnostics: what the driver side holds, whatever
    the renderer's own counters say)."""
    import wgpu
    d = wgpu.diagnostics.wgpu_native_counts.get_dict()
    return {k: d[k]["count"] for k in NATIVE_KINDS if k in d}


def longrun_scene():
    """The scene the long run draws: each shading mode, each light kind."""
    from wgpu_illum.scene.model import (Camera, DirectionalLight, Material, Object, Output, PointLight, Primitive, Scene, SpotLight, Transform)
    return Scene(
        camera=Camera(eye=(0.0, 1.5, 5.0)),
        ambient=(0.05, 0.05, 0.05),
        lights=[PointLight(position=(2.0, 3.0, 2.0), attenuation=(1.0, 0.05, 0.01)),
                SpotLight(position=(-2.0, 3.0, 1.0), direction=(0.5, -1.0, -0.3), cutoff=30.0, exponent=4.0),
                DirectionalLight(direction=(0.3, -1.0, -0.5), intensity=0.3)],
        materials={"default": Material(k_s=(0.5, 0.5, 0.5), n_s=32.0),
                   "shiny": Material(k_d=(0.7, 0.2, 0.2), k_s=(0.8, 0.8, 0.8), n_s=80.0, specular_model="phong")},
        objects=[Object(primitive=Primitive("sphere", {"segments": 24, "rings": 12}), shading="phong",
                        transform=Transform(translate=(-1.2, 0.0, 0.0))),
                 Object(primitive=Primitive("torus", {"major_segments": 24, "minor_segments": 12}),
                        shading="gouraud", material="shiny", transform=Transform(rotate=(60.0, 0.0, 0.0))),
                 Object(primitive=Primitive("box"), shading="flat", transform=Transform(translate=(1.4, 0.0, 0.0))),
                 Object(primitive=Primitive("plane", {"size": (8.0, 8.0)}), transform=Transform(translate=(0.0, -1.0, 0.0)))],
        output=Output(width=64, height=48))


def animate(scene, frame: int):
    """Move the lights and the camera and change light parameters (colour, intensity, attenuation,
    cutoff, exponent) for frame number ``frame``; the set of light kinds stays the same."""
    t = 2.0 * math.pi * frame / 100.0
    p, s, d = scene.lights
    p.position = (3.0 * math.cos(t), 2.0 + math.sin(3 * t), 3.0 * math.sin(t))
    p.color = (1.0, 0.5 + 0.5 * math.cos(t), 0.5 + 0.5 * math.sin(t))
    p.intensity = 1.0 + 0.5 * math.sin(2 * t)
    p.attenuation = (1.0, 0.1 * (1 + math.sin(t)), 0.01)
    s.position = (-2.0 + math.sin(t), 3.0, 1.0)
    s.cutoff = 20.0 + 20.0 * (1 + math.sin(t))
    s.exponent = 8.0 * (1 + math.cos(t))
    d.direction = (math.sin(t), -1.0, math.cos(t) - 0.5)
    scene.camera.eye = (5.0 * math.sin(0.5 * t), 1.5 + math.cos(t), 5.0 * math.cos(0.5 * t))
    scene.camera.fov_y = 45.0 + 10.0 * math.sin(t)


def longrun(frames: int = 1000, every: int = 100, warmup: int = 50, renderer=None, out=print) -> list[dict]:
    """Draw ``frames`` frames with one Renderer; every ``every`` frames ``out`` gets a line with the
    RSS and ``renderer.stats()``.  Returns the samples (frame, rss, stats)."""
    import gc

    from wgpu_illum.gpu.renderer import Renderer
    r = renderer if renderer is not None else Renderer()
    scene = longrun_scene()
    samples = []
    t0 = time.perf_counter()
    for i in range(frames):
        animate(scene, i)
        img = r.render(scene)
        if not math.isfinite(float(img.sum())):
            raise AssertionError(f"frame {i}: non-finite pixels")
        if i + 1 == warmup or (i + 1) % every == 0 or i + 1 == frames:
            gc.collect()
            st = r.stats()
            sample = {"frame": i + 1, "rss": rss_bytes(), "stats": st, "native": native_counts(),
                      "seconds": time.perf_counter() - t0}
            samples.append(sample)
            if out is not None:
                counts = " ".join(f"{k}={st[k]}" for k in ("shader_modules", "pipelines", "buffers", "textures",
                                                           "bind_groups", "mesh_buffers", "targets", "meshes"))
                native = " ".join(f"{k}={v}" for k, v in sample["native"].items())
                out(f"frame {i + 1:5d}  rss {sample['rss'] / 2**20:7.1f} MiB  renderer.stats: {counts}  "
                    f"| wgpu-native live: {native}  ({sample['seconds']:.1f} s)")
    return samples


# ------------------------------------------------------------------------------------------------
# Command line
# ------------------------------------------------------------------------------------------------

def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m wgpu_illum.testing.fuzz", description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", type=int, default=1000, help="number of fuzz cases (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="hypothesis seed (default 0)")
    p.add_argument("--time-limit", type=float, default=CASE_TIME_LIMIT, help="seconds per case")
    p.add_argument("--save", help="write every crashing case into this folder")
    p.add_argument("--messages", type=int, default=0, metavar="K",
                   help="also print the K most frequent error messages (abstracted)")
    p.add_argument("--table", action="store_true",
                   help="instead of fuzzing: run the named bad inputs and print the message each gets")
    p.add_argument("--longrun", type=int, metavar="FRAMES",
                   help="instead of fuzzing: draw FRAMES frames with one Renderer, printing memory and "
                        "GPU object counts every 100 frames")
    args = p.parse_args(argv)
    os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")
    logging.getLogger("trimesh").setLevel(logging.ERROR)

    if args.table:
        rows = bad_input_table()
        print("| input | outcome |\n|---|---|")
        for what, status, line in rows:
            print(f"| {what} | `{line.replace('|', '&#124;')}` |")
        return 0 if all(status in ("rendered", "rejected") for _, status, _ in rows) else 1

    if args.longrun:
        samples = longrun(args.longrun, out=lambda s: print(s, flush=True))
        first = next(s for s in samples if s["frame"] >= 50)
        last = samples[-1]
        print(f"rss growth after warm-up (frame {first['frame']} -> {last['frame']}): "
              f"{(last['rss'] - first['rss']) / 2**20:+.2f} MiB")
        changed = {k: (first["stats"][k], last["stats"][k]) for k in first["stats"]
                   if k != "frames" and first["stats"][k] != last["stats"][k]}
        print("renderer.stats() changed after warm-up: " + (str(changed) if changed else "none"))
        nchanged = {k: (first["native"][k], last["native"][k]) for k in first["native"]
                    if first["native"][k] != last["native"][k]}
        print("wgpu-native live objects changed after warm-up: " + (str(nchanged) if nchanged else "none"))
        return 0

    t0 = time.perf_counter()
    last = [0.0]

    reported = [0]

    def progress(stats: Stats):
        while reported[0] < len(stats.crashes):
            case, outcome = stats.crashes[reported[0]]
            reported[0] += 1
            print(f"\ncrash {reported[0]} at case {stats.tried}: {outcome.kind}: "
                  f"{outcome.detail.strip().splitlines()[-1][:300] if outcome.detail.strip() else ''}\n"
                  f"  case: {case.describe()[:400]}", file=sys.stderr, flush=True)
        now = time.perf_counter()
        if now - last[0] > 1.0 or stats.tried == args.cases:
            last[0] = now
            rate = stats.tried / max(now - t0, 1e-9)
            print(f"\r[{stats.tried}/{args.cases}] rendered {stats.rendered}  rejected "
                  f"{sum(stats.rejected.values())}  crashes {len(stats.crashes)}  ({rate:.1f} cases/s)   ",
                  end="", file=sys.stderr, flush=True)

    stats = run(args.cases, args.seed, time_limit=args.time_limit, progress=progress)
    print(file=sys.stderr)
    print(stats.summary())
    print(f"wall:        {time.perf_counter() - t0:.1f} s  (seed {args.seed})")
    if args.messages:
        print(f"most frequent error messages ({len(stats.messages)} distinct):")
        for m, n in stats.messages.most_common(args.messages):
            print(f"    {n:7d}  {m}")
    for k, (case, outcome) in enumerate(stats.crashes):
        print(f"\nCRASH {k}: {outcome.kind} (exit {outcome.rc})\n  case: {case.describe()}\n  "
              + outcome.detail.replace("\n", "\n  "))
        if args.save:
            folder = Path(args.save) / f"crash-{k}"
            folder.mkdir(parents=True, exist_ok=True)
            (folder / f"scene.{case.fmt}").write_bytes(case.text)
            for name, data in case.files.items():
                q = folder / name
                q.parent.mkdir(parents=True, exist_ok=True)
                q.write_bytes(data)
            (folder / "outcome.txt").write_text(f"{outcome}\n{case.describe()}\n")
    return 1 if stats.crashes else 0


if __name__ == "__main__":
    sys.exit(main())
