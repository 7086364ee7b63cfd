"""The fuzzer's hostile-file families (issue 13), each a hypothesis strategy of :class:`Case`:

* ``sidefile``: a mesh whose own file names others - a ``.gltf`` whose ``buffers[].uri`` /
  ``images[].uri`` is inside, in a subfolder, ``../`` outside, absolute, ``/dev/zero``, a FIFO, a
  link to outside, a data URI with a wrong ``byteLength``, a missing file beside a decoy of the same
  base name, percent-encoded; an ``.obj`` whose ``mtllib`` is a FIFO, missing, outside, a device,
  a folder, or whose ``map_Kd`` is one.  Half of them run with ``--restrict-paths``; there a glTF
  whose geometry buffer resolves outside the folder must be refused (rendering it is an escape),
  and a missing buffer beside a decoy must be refused in either mode (reading the decoy is silent
  data loss);
* ``image``: a map (any kind) that is a decompression bomb (a PNG of zeros declaring 4096^2..16384^2
  in 16 KB..260 KB), a header that lies (16384^2 declared, one row of data; an EXR whose data
  window says 16384^2), a file past the size limit (16385^2), a truncated PNG or EXR, an empty
  file, a FIFO, a folder, ``/dev/zero``;
* ``texels``: float EXRs of extreme values (1e38, -1, -0, denormals, NaN, +-Inf, 65504, 65520) as
  every map kind: base texture, light map, bump (height and normal), displacement, environment
  faces, equirect, cross, the background environment;
* ``unwrap``: light maps on meshes that stress the unwrapper: spheres of 3-5 segments and up to 512
  rings, long thin planes, slivers, zero-area and duplicated faces, a 20,000-triangle mesh file;
* ``output``: output names near NAME_MAX and past it, spaces, unicode, a leading dash, an
  undecodable byte, ``.png`` alone, a name that is a folder or a FIFO, a missing folder, both
  extensions and wrong ones.

Every case renders at 16x12 (``--size``)."""

from __future__ import annotations

import base64
import json
import math
import struct
from functools import cache

import numpy as np
from hypothesis import strategies as st

from wgpu_illum.testing.fuzz.bombs import EXTREME_VALUES, exr_lying, extreme_exr, png_bomb, png_lying, truncated
from wgpu_illum.testing.fuzz.files import TETRA_F, TETRA_V, Case, encode, image_bytes, to_json, to_toml, write_mesh

__all__ = ["FAMILIES"]

_RESTRICT = ("--restrict-paths",)


def _scene(objects: list, materials: dict | None = None, extra: dict | None = None) -> dict:
    d = {"camera": {"eye": [0.5, 1.5, 4.0], "target": [0.3, 0.3, 0.3]},
         "lights": [{"type": "point", "position": [2.0, 3.0, 2.0]}],
         "materials": materials or {"default": {}}, "objects": objects}
    d.update(extra or {})
    return d


_coordinate = st.floats(-3, 3, allow_nan=False)


def _case(draw, flavour: str, data: dict, files: dict, special: dict | None = None, note: str = "",
          **kw) -> Case:
    """The case of a family: the scene written as TOML or JSON, its light placed anywhere (so that
    a family of few hostile files never runs out of new cases: hypothesis does not repeat one)."""
    fmt = draw(st.sampled_from(["toml", "json"]))
    data["lights"][0]["position"] = [draw(_coordinate), 3.0, draw(_coordinate)]
    text = encode(to_toml(data) if fmt == "toml" else to_json(data))
    return Case(flavour, fmt, text, files, special or {}, True, data, note=note, **kw)


# ------------------------------------------------------------------------------------------------
# side files: glTF URIs, OBJ mtllib / map_Kd
# ------------------------------------------------------------------------------------------------

@cache
def _gltf_blob() -> bytes:
    """A tetrahedron's positions, uvs and indices, as one glTF buffer (104 bytes)."""
    pos = b"".join(struct.pack("<3f", *v) for v in TETRA_V)
    uv = b"".join(struct.pack("<2f", v[0], v[1]) for v in TETRA_V)
    idx = b"".join(struct.pack("<3H", *f) for f in TETRA_F)
    return pos + uv + idx


def gltf_doc(buffer_uri: str, byte_length: int, image_uri: str | None) -> bytes:
    """A .gltf of one tetrahedron whose buffer (and base-colour image, when given) is at the URIs."""
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2}]}],
           "accessors": [
               {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                "min": [0, 0, 0], "max": [1, 1, 1]},
               {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
               {"bufferView": 2, "componentType": 5123, "count": 12, "type": "SCALAR"}],
           "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
                           {"buffer": 0, "byteOffset": 48, "byteLength": 32},
                           {"buffer": 0, "byteOffset": 80, "byteLength": 24}],
           "buffers": [{"uri": buffer_uri, "byteLength": byte_length}]}
    if image_uri is not None:
        doc["images"] = [{"uri": image_uri}]
        doc["textures"] = [{"source": 0}]
        doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
        doc["meshes"][0]["primitives"][0]["material"] = 0
    return json.dumps(doc).encode()


#: where a side file points: name -> (uri, files to lay, specials to lay, outside the folder?)
def _targets(stem: str, data: bytes) -> dict:
    return {
        "inside": (f"{stem}", {stem: data}, {}, False),
        "subfolder": (f"sub/{stem}", {f"sub/{stem}": data}, {}, False),
        "percent-encoded": (f"{stem[:1]}%20{stem[1:]}", {f"{stem[:1]} {stem[1:]}": data}, {}, False),
        "absolute inside": (f"@ROOT@/case/{stem}", {stem: data}, {}, False),
        "../ outside": (f"../{stem}", {f"../{stem}": data}, {}, True),
        "absolute outside": (f"@ROOT@/{stem}", {f"../{stem}": data}, {}, True),
        "link to outside": (f"link-{stem}", {f"../{stem}": data}, {f"link-{stem}": f"link:../{stem}"}, True),
        "/dev/zero": ("/dev/zero", {}, {}, True),
        "/etc/hostname": ("/etc/hostname", {}, {}, True),
        "a FIFO": (f"fifo-{stem}", {}, {f"fifo-{stem}": "fifo"}, False),
        "a folder": (f"dir-{stem}", {}, {f"dir-{stem}": "dir"}, False),
        "a link to /dev/zero": (f"zero-{stem}", {}, {f"zero-{stem}": "zero"}, False),
        "missing": (f"gone-{stem}", {}, {}, False),
        "missing, a decoy beside": (f"nope/{stem}", {stem: data}, {}, False),
    }


@st.composite
def gltf_case(draw, restricted: bool) -> Case:
    """A .gltf whose buffer and image URIs point at the drawn targets."""
    blob = _gltf_blob()
    buffers = _targets("m.bin", blob)
    images = _targets("t.png", image_bytes("png"))
    bkey = draw(st.sampled_from(sorted(buffers) + ["data URI", "data URI, byteLength too large",
                                                    "data URI, byteLength too small"]))
    files, special, outside = {}, {}, False
    if bkey.startswith("data URI"):
        uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
        length = {"data URI": len(blob), "data URI, byteLength too large": 10**9,
                  "data URI, byteLength too small": 40}[bkey]
    else:
        uri, f, sp, outside = buffers[bkey]
        files.update(f)
        special.update(sp)
        length = len(blob)
    ikey = draw(st.sampled_from([None] + sorted(images)))
    iuri = None
    if ikey is not None:
        iuri, f, sp, _ = images[ikey]
        files.update(f)
        special.update(sp)
    files["m.gltf"] = gltf_doc(uri, length, iuri)
    must = ""
    if restricted and outside:
        must = f"its glTF buffer ({bkey}) is outside the scene folder and --restrict-paths is on"
    elif bkey == "missing, a decoy beside":
        must = "its glTF buffer nope/m.bin does not exist (only a decoy m.bin beside the .gltf)"
    data = _scene([{"mesh": "m.gltf", "normals": "area"}])
    return _case(draw, "sidefile", data, files, special, f"gltf buffer={bkey} image={ikey}",
                 extra_args=_RESTRICT if restricted else (), must_reject=must)


@st.composite
def obj_case(draw, restricted: bool) -> Case:
    """An .obj naming an mtllib (and the .mtl a map_Kd) at the drawn targets."""
    body = "".join(f"v {x} {y} {z}\nvt {x} {y}\n" for x, y, z in TETRA_V) + \
        "".join("f " + " ".join(f"{i + 1}/{i + 1}" for i in f) + "\n" for f in TETRA_F)
    files, special = {}, {}
    maps = _targets("t.png", image_bytes("png"))
    mkey = draw(st.sampled_from([None] + sorted(maps)))
    mtl = b"newmtl mat\nKd 0.8 0.2 0.2\n"
    if mkey is not None:
        uri, f, sp, _ = maps[mkey]
        files.update(f)
        special.update(sp)
        mtl += f"map_Kd {uri}\n".encode()
    libs = _targets("m.mtl", mtl)
    lkey = draw(st.sampled_from(sorted(libs) + ["none"]))
    head = b""
    if lkey != "none":
        uri, f, sp, _ = libs[lkey]
        files.update(f)
        special.update(sp)
        head = f"mtllib {uri}\nusemtl mat\n".encode()
    files["m.obj"] = head + body.encode()
    data = _scene([{"mesh": "m.obj"}])
    return _case(draw, "sidefile", data, files, special, f"obj mtllib={lkey} map_Kd={mkey}",
                 extra_args=_RESTRICT if restricted else ())


@st.composite
def sidefile_case(draw) -> Case:
    restricted = draw(st.booleans())
    return draw(gltf_case(restricted) if draw(st.booleans()) else obj_case(restricted))


# ------------------------------------------------------------------------------------------------
# maps of every kind, holding whatever file the family gives
# ------------------------------------------------------------------------------------------------

MAP_KINDS = ("texture", "lightmap", "bump height", "bump normal", "displacement", "env equirect",
             "env faces", "env cross", "background_env")


@cache
def _good_square() -> bytes:
    return extreme_exr(np.full((4, 4, 3), 0.5, np.float32).tobytes(), 4, 4)


def map_scene(kind: str, path: str, files: dict) -> dict:
    """A one-sphere scene whose map of ``kind`` is the file at ``path`` (faces: the first face;
    the other five are good 4x4 EXRs written into ``files``)."""
    obj = {"primitive": {"kind": "sphere", "segments": 12, "rings": 6}, "material": "m"}
    mat: dict = {}
    extra = {}
    if kind == "texture":
        mat["texture"] = {"path": path}
    elif kind == "lightmap":
        mat["lightmap"] = {"path": path}
    elif kind.startswith("bump"):
        mat["bump"] = {"path": path, "kind": kind.split()[1], "scale": 0.01}
        obj["shading"] = "phong"
    elif kind == "displacement":
        obj["displacement"] = {"path": path, "scale": 0.1, "level": 1}
    elif kind == "background_env":
        extra["background_env"] = {"equirect": path, "size": 8}
    else:
        obj["shading"] = "phong"
        how = kind.split()[1]
        if how == "faces":
            files["maps/good.exr"] = _good_square()
            mat["env"] = {"faces": [path] + ["maps/good.exr"] * 5}
        else:
            mat["env"] = {how: path, **({"size": 8} if how == "equirect" else {})}
    return _scene([obj], {"m": mat}, extra)


#: hostile image files: name -> (file name, bytes or None, special kind or None)
def _image_payloads() -> dict:
    small_png = image_bytes("png")
    small_exr = image_bytes("exr")
    return {
        "PNG 4096^2 of zeros (16 KB)": ("bomb.png", lambda: png_bomb(4096), None),
        "PNG 8192^2 of zeros (RGB)": ("bomb.png", lambda: png_bomb(8192, 3), None),
        "PNG 16384^2 of zeros (260 KB)": ("bomb.png", lambda: png_bomb(16384), None),
        "PNG declares 16384^2, one row of data": ("lie.png", lambda: png_lying(16384), None),
        "PNG declares 16385^2, one row of data": ("lie.png", lambda: png_lying(16385), None),
        "EXR data window 16384^2 in 383 bytes": ("lie.exr", lambda: exr_lying(16384), None),
        "EXR data window 65536^2": ("lie.exr", lambda: exr_lying(65536), None),
        "PNG truncated to 60%": ("cut.png", lambda: truncated(small_png, 0.6), None),
        "PNG truncated to its header": ("cut.png", lambda: small_png[:33], None),
        "EXR truncated to 70%": ("cut.exr", lambda: truncated(small_exr, 0.7), None),
        "EXR truncated to 30%": ("cut.exr", lambda: truncated(small_exr, 0.3), None),
        "empty file": ("empty.png", lambda: b"", None),
        "a FIFO": ("fifo.png", None, "fifo"),
        "a folder": ("dir.exr", None, "dir"),
        "a link to /dev/zero": ("zero.exr", None, "zero"),
    }


@st.composite
def image_case(draw) -> Case:
    payloads = _image_payloads()
    what = draw(st.sampled_from(sorted(payloads)))
    kind = draw(st.sampled_from(MAP_KINDS))
    name, make, special_kind = payloads[what]
    files, special = {}, {}
    path = f"maps/{name}"
    if make is not None:
        files[path] = make()
    else:
        special[path] = special_kind
    return _case(draw, "image", map_scene(kind, path, files), files, special, f"{kind}: {what}")


_texel = st.one_of(st.sampled_from(EXTREME_VALUES), st.floats(-2, 2, allow_nan=False))


@st.composite
def texel_case(draw) -> Case:
    """A float EXR of extreme texels as one map kind (a 4x4 image, a 4:3 cross of 2x2 cells)."""
    kind = draw(st.sampled_from(MAP_KINDS))
    w, h = (8, 6) if kind == "env cross" else (8, 4) if kind in ("env equirect", "background_env") else (4, 4)
    channels = draw(st.sampled_from([3, 3, 1, 4]))
    fill = draw(st.sampled_from(EXTREME_VALUES))
    texels = np.full(h * w * channels, fill, np.float32)
    for i, v in enumerate(draw(st.lists(_texel, max_size=8))):
        texels[(i * 7919) % texels.size] = v
    files = {}
    files["maps/x.exr"] = extreme_exr(texels.tobytes(), w, h, channels)
    note = f"{kind}: {channels}-channel EXR, mostly {fill!r}"
    return _case(draw, "texels", map_scene(kind, "maps/x.exr", files), files, {}, note)


# ------------------------------------------------------------------------------------------------
# light-map unwrapping
# ------------------------------------------------------------------------------------------------

@cache
def grid_mesh(n: int = 100) -> bytes:
    """An OBJ grid of 2 n^2 triangles (n = 100: 20,000), gently waved."""
    k = np.arange(n + 1)
    x, z = np.meshgrid(k / n, k / n)
    y = 0.05 * np.sin(12 * x) * np.cos(9 * z)
    v = np.stack([x.ravel(), y.ravel(), z.ravel()], 1)
    i = (k[:-1, None] * (n + 1) + k[None, :-1]).ravel()
    f = np.concatenate([np.stack([i, i + n + 1, i + 1], 1), np.stack([i + 1, i + n + 1, i + n + 2], 1)])
    lines = [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in v] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f]
    return ("\n".join(lines) + "\n").encode()


def _sliver_mesh(aspect: float) -> bytes:
    """A fan of triangles 1 long and ``aspect`` wide, with zero-area and repeated faces."""
    v = [(0.0, 0.0, 0.0)] + [(math.cos(t), aspect * math.sin(t), 0.3 * t) for t in np.linspace(0, 3, 40)]
    f = [(0, i, i + 1) for i in range(1, 40)]
    f += [(1, 2, 2), (3, 3, 3)] + f[:5]
    return write_mesh("obj", v, f)


@st.composite
def unwrap_case(draw) -> Case:
    what = draw(st.sampled_from(["sphere", "plane strip", "cylinder", "torus", "sliver", "duplicates",
                                 "grid 20k"]))
    files, note = {}, what
    if what == "sphere":
        seg, rings = draw(st.integers(3, 5)), draw(st.sampled_from([2, 64, 200, 512]))
        obj = {"primitive": {"kind": "sphere", "segments": seg, "rings": rings}}
        note = f"sphere {seg} segments x {rings} rings"
    elif what == "plane strip":
        obj = {"primitive": {"kind": "plane", "size": [draw(st.sampled_from([1e-4, 1.0, 1e4])), 1.0],
                             "divisions": [1, draw(st.sampled_from([1, 512, 2048]))]}}
    elif what == "cylinder":
        obj = {"primitive": {"kind": "cylinder", "segments": 3, "rings": draw(st.sampled_from([1, 100, 400])),
                             "radius": draw(st.sampled_from([1e-3, 1.0])), "caps": draw(st.booleans())}}
    elif what == "torus":
        obj = {"primitive": {"kind": "torus", "major_segments": 3, "minor_segments": 3,
                             "minor_radius": draw(st.sampled_from([1e-4, 0.2]))}}
    elif what == "sliver":
        aspect = draw(st.sampled_from([1e-3, 1e-6, 1e-9, 0.0]))
        files["s.obj"] = _sliver_mesh(aspect)
        obj = {"mesh": "s.obj"}
        note = f"sliver fan, aspect {aspect:g}, zero-area and repeated faces"
    elif what == "duplicates":
        files["d.obj"] = write_mesh("obj", TETRA_V, TETRA_F * draw(st.sampled_from([2, 10, 100])))
        obj = {"mesh": "d.obj"}
    else:
        files["g.obj"] = grid_mesh(100)
        obj = {"mesh": "g.obj"}
    obj["material"] = "m"
    files["maps/l.exr"] = image_bytes("exr")
    mat = {"lightmap": {"path": "maps/l.exr", "margin": draw(st.sampled_from([0, 2, 64]))}}
    if draw(st.booleans()):
        files["maps/t.png"] = image_bytes("png")
        mat["texture"] = {"path": "maps/t.png"}
    return _case(draw, "unwrap", _scene([obj], {"m": mat}), files, {}, note)


# ------------------------------------------------------------------------------------------------
# output names
# ------------------------------------------------------------------------------------------------

OUTPUT_NAMES = {
    "254 bytes": ("x" * 250 + ".png", {}),
    "255 bytes (NAME_MAX)": ("x" * 251 + ".exr", {}),
    "256 bytes": ("x" * 252 + ".png", {}),
    "255 bytes of 2-byte UTF-8": ("é" * 125 + "x.png", {}),
    "spaces": ("my image .png", {}),
    "unicode": ("ünï 🎨 \u202e.png", {}),
    "leading dash": ("-o.png", {}),
    "an undecodable byte": ("\udcff.png", {}),
    "a newline": ("a\nb.png", {}),
    ".png alone": (".png", {}),
    "upper case": ("OUT.PNG", {}),
    "EXR": ("out.exr", {}),
    "double extension": ("out.png.exr", {}),
    "JPEG": ("out.jpg", {}),
    "no extension": ("out", {}),
    "a folder called x.png": ("x.png", {"x.png": "dir"}),
    "a FIFO called x.exr": ("x.exr", {"x.exr": "fifo"}),
    "in a missing folder": ("nope/x.png", {}),
    "in a folder called d.png": ("d.png/x.png", {"d.png": "dir"}),
}


@st.composite
def output_case(draw) -> Case:
    what = draw(st.sampled_from(sorted(OUTPUT_NAMES)))
    name, out_special = OUTPUT_NAMES[what]
    data = _scene([{"primitive": {"kind": "sphere", "segments": 8, "rings": 4}}])
    return _case(draw, "output", data, {}, {}, f"output: {what}", output=name, out_special=dict(out_special))


#: the families and their strategies
FAMILIES = {"sidefile": sidefile_case(), "image": image_case(), "texels": texel_case(),
            "unwrap": unwrap_case(), "output": output_case()}
