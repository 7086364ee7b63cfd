"""The uv sets of a glTF/GLB file, read from its accessors by hand (trimesh keeps only the first
set, and none on a primitive without a material)."""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np

_GLTF_COMPONENTS = {5126: ("<f4", 1.0), 5121: ("<u1", 255.0), 5123: ("<u2", 65535.0)}


def gltf_texcoords(path) -> dict | None:
    """{set: (n, 2) float32} of a glTF/GLB file's TEXCOORD_n, when it holds exactly one mesh
    primitive (trimesh keeps only the first uv set, and none without a material; with one
    primitive its vertex order is the file's).  None when the file has several primitives or the
    attribute is in a form not read here (sparse accessors)."""
    p = Path(path)
    data = p.read_bytes()
    bin_chunk = None
    if data[:4] == b"glTF":
        off = 12
        js = None
        while off + 8 <= len(data):
            length, kind = struct.unpack_from("<II", data, off)
            chunk = data[off + 8: off + 8 + length]
            if kind == 0x4E4F534A:
                js = json.loads(chunk)
            elif kind == 0x004E4942:
                bin_chunk = chunk
            off += 8 + length
    else:
        js = json.loads(data)
    if not js or len(js.get("meshes", [])) != 1 or len(js["meshes"][0].get("primitives", [])) != 1:
        return None

    def buffer(i):
        b = js["buffers"][i]
        uri = b.get("uri")
        if uri is None:
            return bin_chunk
        if uri.startswith("data:"):
            return base64.b64decode(uri.split(",", 1)[1])
        return (p.parent / uri).read_bytes()
    out = {}
    for name, acc_i in js["meshes"][0]["primitives"][0].get("attributes", {}).items():
        if not name.startswith("TEXCOORD_"):
            continue
        acc = js["accessors"][acc_i]
        if "sparse" in acc or acc.get("type") != "VEC2" or acc.get("componentType") not in _GLTF_COMPONENTS:
            continue
        dt, norm = _GLTF_COMPONENTS[acc["componentType"]]
        view = js["bufferViews"][acc["bufferView"]]
        raw = buffer(view["buffer"])
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        item = 2 * np.dtype(dt).itemsize
        stride = view.get("byteStride", item)
        n = acc["count"]
        a = np.ndarray((n, 2), dtype=dt, buffer=raw, offset=start, strides=(stride, np.dtype(dt).itemsize))
        out[int(name.split("_")[1])] = (a.astype(np.float64) / norm).astype(np.float32)
    return out
