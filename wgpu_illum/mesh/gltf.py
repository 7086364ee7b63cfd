"""glTF/GLB by hand: the GLB container (bounded: at most MAX_GLB_CHUNKS chunks, walked before
trimesh parses it), the JSON document, and the uv sets read from the accessors (trimesh keeps only
the first set, and none on a primitive without a material).  Nothing here opens a file: the
loader hands in the bytes of the file and of the buffers it has checked."""

from __future__ import annotations

import base64
import json
import struct

import numpy as np

_GLTF_COMPONENTS = {5126: ("<f4", 1.0), 5121: ("<u1", 255.0), 5123: ("<u2", 65535.0)}
_JSON, _BIN = 0x4E4F534A, 0x004E4942

#: Chunks a GLB may hold: the spec has one JSON chunk and at most one BIN chunk, and asks readers
#: to skip unknown ones; 16 leaves room for extensions.  Each chunk costs trimesh's reader one
#: Python loop turn (10 MB of empty 8-byte chunks took 17 s), so the count, not the size, is bounded.
MAX_GLB_CHUNKS = 16


def glb_container(data: bytes) -> tuple[bytes, dict, bytes | None]:
    """(the GLB cut to its declared length, its JSON document, its first BIN chunk or None); raises
    ValueError with a one-line reason for a bad header, a chunk past the end, more than
    MAX_GLB_CHUNKS chunks, or a first chunk that is not JSON."""
    if len(data) < 20:
        raise ValueError(f"GLB shorter than its 20-byte header ({len(data)} bytes)")
    _, version, length = struct.unpack_from("<III", data, 0)
    if version != 2:
        raise ValueError(f"GLB version must be 2 (got {version})")
    if not 20 <= length <= len(data):
        raise ValueError(f"GLB header declares {length} bytes, the file has {len(data)}")
    data = data[:length]
    off, chunks, js, bin_chunk = 12, 0, None, None
    while off + 8 <= length:
        chunks += 1
        if chunks > MAX_GLB_CHUNKS:
            raise ValueError(f"GLB has more than {MAX_GLB_CHUNKS} chunks (a JSON chunk, a BIN chunk "
                             f"and a few for extensions are expected)")
        size, kind = struct.unpack_from("<II", data, off)
        if off + 8 + size > length:
            raise ValueError(f"GLB chunk {chunks - 1} at byte {off} declares {size} bytes, past the "
                             f"end ({length})")
        if chunks == 1:
            if kind != _JSON:
                raise ValueError("GLB's first chunk is not JSON")
            js = parse_json(data[off + 8: off + 8 + size])
        elif kind == _BIN and bin_chunk is None:
            bin_chunk = data[off + 8: off + 8 + size]
        off += 8 + size
    if js is None:
        raise ValueError("GLB has no JSON chunk")
    return data, js, bin_chunk


def parse_json(raw: bytes) -> dict:
    """A glTF JSON document (a table); ValueError with a one-line reason."""
    try:
        js = json.loads(raw)
    except RecursionError:
        raise ValueError("glTF JSON nested too deeply") from None
    except (ValueError, UnicodeDecodeError) as e:
        raise ValueError(f"glTF JSON: {e}") from None
    if not isinstance(js, dict):
        raise ValueError("glTF JSON is not a table at the top level")
    return js


def external_uris(js: dict, key: str) -> list[tuple[int, str]]:
    """(index, uri) of the ``js[key]`` entries (``"buffers"``, ``"images"``) whose uri names a file
    (not a ``data:`` URI)."""
    items = js.get(key)
    out = []
    for i, item in enumerate(items if isinstance(items, list) else []):
        uri = item.get("uri") if isinstance(item, dict) else None
        if isinstance(uri, str) and "base64," not in uri:   # what trimesh decodes itself
            out.append((i, uri))
    return out


def gltf_texcoords(js: dict, bin_chunk: bytes | None, files: dict) -> dict | None:
    """{set: (n, 2) float32} of a glTF document's TEXCOORD_n, when it holds exactly one mesh
    primitive (trimesh keeps only the first uv set, and none without a material; with one
    primitive its vertex order is the file's).  ``files``: the checked bytes of the buffers named
    by uri.  None when the file has several primitives or the attribute is in a form not read
    here (sparse accessors)."""
    if not js or len(js.get("meshes", [])) != 1 or len(js["meshes"][0].get("primitives", [])) != 1:
        return None

    def buffer(i):
        uri = js["buffers"][i].get("uri")
        if uri is None:
            return bin_chunk
        if "base64," in uri:
            return base64.b64decode(uri.split("base64,", 1)[1])
        return files[uri]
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
