"""Hypothesis strategies of fuzz cases (:func:`cases`): valid scenes (camera, lights, materials
with maps, objects from primitives or small mesh files), malformed mesh files, and the case itself -
valid, mutated, edited at the byte level, with a bad mesh, or junk."""

from __future__ import annotations

import math

from hypothesis import strategies as st

from wgpu_illum.testing.fuzz.shares import SHARES
from wgpu_illum.testing.fuzz.files import TETRA_F, TETRA_V, Case, encode, image_bytes, to_json, to_toml, write_mesh
from wgpu_illum.testing.fuzz.mutations import byte_edit, estimate_size, mutate, mutation

__all__ = ["cases"]

#: The largest output (width x height) a case may render at without ``--size``.
MAX_UNSIZED_PIXELS = 64 * 64


small = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
unit = st.floats(0, 1, allow_nan=False)
nonneg = st.one_of(st.floats(0, 4, allow_nan=False), st.integers(0, 3))
colour = st.one_of(nonneg, st.tuples(nonneg, nonneg, nonneg).map(list))
vec = st.tuples(small, small, small).map(list)


@st.composite
def camera(draw):
    """A camera on a sphere around the origin: perspective, or orthographic one time in four."""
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
    """A point, directional or spot light with some of its optional fields."""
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
    """A material with some of its coefficients, exponent and specular model."""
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
    """A cheap primitive: a bare kind name, or a table with some of its parameters."""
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
    """A small valid mesh file (a tetrahedron, maybe with normals): (file name, bytes)."""
    fmt = draw(st.sampled_from(["obj", "off", "ply", "stl"]))
    scale = draw(st.floats(0.2, 2))
    v = [tuple(scale * x for x in p) for p in TETRA_V]
    normals = None
    if fmt in ("obj", "ply") and draw(st.booleans()):
        normals = [(x - 0.25, y - 0.25, z - 0.25) for x, y, z in TETRA_V]
    return f"{name}.{fmt}", write_mesh(fmt, v, TETRA_F, normals)

special_coord = st.sampled_from([math.nan, math.inf, -math.inf, 1e39, -1e39, 3.4e38, -0.0, 1e-45, 1e30])
coord = st.one_of(*([st.floats(-3, 3, allow_nan=False)] * 12 + [special_coord]))


@st.composite
def bad_mesh(draw, name):
    """A malformed mesh file: (file name, bytes, what is wrong)."""
    fmt = draw(st.sampled_from(["obj", "off", "ply", "stl"]))
    what = draw(st.sampled_from(["random", "nan", "index", "negative", "degenerate", "duplicate",
                                 "nonmanifold", "normals", "lying", "truncate", "empty",
                                 "nofaces", "polygon", "garbage", "huge"]))
    v = list(TETRA_V)
    f = list(TETRA_F)
    normals = [(x - 0.25, y - 0.25, z - 0.25) for x, y, z in TETRA_V] if fmt in ("obj", "ply") and draw(st.booleans()) else None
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
        v = [tuple(1e38 * x for x in p) for p in TETRA_V]
    data = write_mesh(fmt, v, f, normals, counts)
    if what == "truncate":
        data = data[: draw(st.integers(0, max(len(data) - 1, 0)))]
    return f"{name}.{fmt}", data, what


def _material_maps(draw, material: dict, files: dict) -> None:
    """Maybe a map on ``material`` (a texture, an environment, a bump map or a light map; none in
    six of ten), its image file written into ``files``."""
    kind = draw(st.integers(0, 9))
    if kind == 1:
        files["maps/t.png"] = image_bytes("png")
        material["texture"] = {
            "path": "maps/t.png", "filter": draw(st.sampled_from(["nearest", "linear", "trilinear"])),
            "wrap": draw(st.lists(st.sampled_from(["repeat", "clamp", "mirror"]), min_size=2, max_size=2)),
            "mapping": draw(st.sampled_from(["mesh", "planar", "cylindrical", "spherical", "box"])),
            "omap": draw(st.sampled_from(["object_normal", "surface_normal", "centroid"]))}
    elif kind == 2:
        files["maps/e.exr"] = image_bytes("exr")
        material["env"] = {"equirect": "maps/e.exr", "size": draw(st.integers(1, 16)),
                           "combine": draw(st.sampled_from(["multiply", "mix", "add"])),
                           "refraction": draw(st.sampled_from([0.0, 0.7, 1.5]))}
    elif kind == 3:
        files["maps/h.exr"] = image_bytes("exr")
        material["bump"] = {"path": "maps/h.exr", "scale": draw(st.floats(-0.01, 0.01)),
                            "kind": draw(st.sampled_from(["height", "normal"]))}
    elif kind == 4:
        files["maps/l.exr"] = image_bytes("exr")
        material["lightmap"] = {"path": "maps/l.exr", "mode": draw(st.sampled_from(["multiply", "add"])),
                                "margin": draw(st.integers(0, 3))}


def _scene_object(draw, i: int, choices: list, files: dict) -> dict:
    """Object ``i``: a small mesh file (written into ``files``) or a primitive, with a material of
    ``choices``, a shading mode, normals, a transform, a name and a displacement map, each maybe."""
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
        files["maps/d.exr"] = image_bytes("exr")
        o["displacement"] = {"path": "maps/d.exr", "scale": draw(st.floats(-0.2, 0.2)),
                             "level": draw(st.integers(0, 2)), "adaptive": draw(st.booleans())}
    return o


def _output(draw) -> dict:
    """The output section: a small size, maybe a background (RGB or RGBA), maybe 4x MSAA."""
    out = {"width": draw(st.integers(1, 64)), "height": draw(st.integers(1, 48))}
    if draw(st.booleans()):
        out["background"] = draw(st.one_of(st.tuples(unit, unit, unit).map(list),
                                           st.tuples(unit, unit, unit, unit).map(list)))
    if draw(st.integers(0, 3)) == 0:
        out["samples"] = 4
    return out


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
        _material_maps(draw, d["materials"][n], files)
    choices = names + ["default"]
    d["objects"] = [_scene_object(draw, i, choices, files) for i in range(draw(st.integers(0, 3)))]
    d["output"] = _output(draw)
    for k in list(d):
        if draw(st.integers(0, 9)) == 0:
            del d[k]                           # a missing section takes its defaults
    return d, files


def serialise(data, fmt, tables):
    """The scene data as a file's bytes: TOML (with tables or inline) or JSON."""
    return encode(to_toml(data, tables) if fmt == "toml" else to_json(data))


def output_size(data):
    """The (width, height) the data asks for (the defaults where it has no output table)."""
    out = data.get("output") if isinstance(data, dict) else None
    if not isinstance(out, dict):
        return (640, 480)                      # the defaults
    w, h = out.get("width", 640), out.get("height", 480)
    return w, h


def cheap_unsized(data) -> bool:
    """Whether the case may run without ``--size``: its own size is invalid or small."""
    w, h = output_size(data)
    valid = all(isinstance(x, int) and not isinstance(x, bool) and 1 <= x <= 16384 for x in (w, h))
    return not valid or w * h <= MAX_UNSIZED_PIXELS


@st.composite
def classic_case(draw):
    """One fuzz case of a flavour drawn among valid, mutated, bytes, mesh and junk."""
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
                "text": lambda: encode(draw(st.text(max_size=200))),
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


def family_strategies() -> dict:
    """Each family's strategy of cases, by the keys of :data:`SHARES`."""
    from wgpu_illum.testing.fuzz.families import FAMILIES
    return {"classic": classic_case(), **FAMILIES}


def cases(families=tuple(SHARES)):
    """A hypothesis strategy of fuzz cases (:class:`Case`): ``families`` (keys of :data:`SHARES`)
    sampled in roughly their shares (hypothesis' choice is not uniform: campaigns draw each family
    in a block of its own, shares.blocks)."""
    strategies = family_strategies()
    mix = [name for name in families for _ in range(SHARES[name])]
    if len(set(mix)) == 1:
        return strategies[mix[0]]
    return st.sampled_from(mix).flatmap(lambda name: strategies[name])
