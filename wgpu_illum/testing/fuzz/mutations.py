"""Hypothesis strategies that break a valid scene: edits of its data (a value of the wrong type,
a field deleted or added, hostile numbers, vectors, deep nesting, long strings, many copies, hostile
mesh paths, enormous sizes) and edits of its bytes (truncation, insertions, BOM, UTF-16...)."""

from __future__ import annotations

import copy
import math

from hypothesis import strategies as st

from wgpu_illum.testing.fuzz.files import TETRA_F, TETRA_V, Long, Nested, write_mesh


huge = st.sampled_from([10 ** 9, 10 ** 7, 2 ** 31, 2 ** 32, 2 ** 63, 2 ** 64, 10 ** 30, -10 ** 30,
                        10 ** 400, 16384, 16385, 4096, 4097, 1e308, -1e308, 1.7976931348623157e308])
tiny = st.sampled_from([0, -0.0, 1e-45, 5e-324, 1e-300, -1e-300, 1e-12, -1, -0.5, -1e9])
non_finite = st.sampled_from([math.nan, math.inf, -math.inf])
numbers = st.one_of(huge, tiny, non_finite, st.floats(allow_nan=True, allow_infinity=True),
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
    """Every (container, key, path) of the data, depth first, appended to ``out``."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for k, v in items:
        p = f"{path}.{k}" if isinstance(node, dict) else f"{path}[{k}]"
        out.append((node, k, p))
        if isinstance(v, (dict, list)):
            slots(v, out, p)
    return out


def _first_objects(data: dict) -> list:
    """The scene's objects list (made: one empty object, where there is none)."""
    objs = data.get("objects") if isinstance(data.get("objects"), list) else None
    if not objs:
        data["objects"] = objs = [{}]
    return objs


def _mesh_path(data: dict, index: int, hpath: str, files: dict, special: dict) -> str:
    """An object's mesh becomes the hostile path ``hpath`` (with what it names laid beside it)."""
    objs = _first_objects(data)
    o = objs[index % len(objs)]
    if isinstance(o, dict):
        o.pop("primitive", None)
        o["mesh"] = hpath
        if hpath in hostile_specials:
            special[hpath] = hostile_specials[hpath]
        elif hpath == "empty.obj":
            files[hpath] = b""
        elif hpath == "../outside.obj":
            files["../outside.obj"] = write_mesh("obj", TETRA_V, TETRA_F)
        elif hpath in ("m.txt", "m.OBJ", "m."):
            files[hpath] = write_mesh("obj", TETRA_V, TETRA_F)
    return f"mesh={hpath[:40]!r}"


def _enormous(data: dict, index: int) -> str:
    """One of :data:`enormous`: an output size or a primitive's count far past its limit."""
    sect, key, val = enormous[index % len(enormous)]
    if sect == "output":
        if not isinstance(data.get("output"), dict):
            data["output"] = {}
        data["output"][key] = val
    else:
        objs = _first_objects(data)
        o = objs[index % len(objs)]
        if isinstance(o, dict):
            o.pop("mesh", None)
            kind = {"segments": "sphere", "rings": "sphere", "divisions": "plane",
                    "major_segments": "torus"}[key]
            o["primitive"] = {"kind": kind, key: val}
    return f"{sect}.{key}={val}"


def _edit_slot(data: dict, sl: list, mut) -> str:
    """Edit one slot of the data (chosen by the mutation's index) as the mutation's action says."""
    act, index, jk, num, name, vecv, depth, nkind, hpath, many, longn = mut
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
    return f"{act}@{p[:60]}"


def mutate(data: dict, muts, files: dict, special: dict) -> tuple[dict, list]:
    """A copy of ``data`` with the mutations ``muts`` (drawn from :data:`mutation`) applied in
    turn; mesh files and special files they need go into ``files`` and ``special``.  Returns the
    data and a note per mutation."""
    data = copy.deepcopy(data)
    notes = []
    for mut in muts:
        act, index, hpath = mut[0], mut[1], mut[8]
        if act == "path":
            notes.append(_mesh_path(data, index, hpath, files, special))
        elif act == "enormous":
            notes.append(_enormous(data, index))
        elif sl := slots(data, []):
            notes.append(_edit_slot(data, sl, mut))
    return data, notes


@st.composite
def byte_edit(draw, raw: bytes) -> tuple[bytes, list]:
    """1-4 byte-level edits of a file: (the edited bytes, a note per edit)."""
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
