"""The GLB container and the glTF JSON document, read with bounds before any parser walks them: at
most MAX_GLB_CHUNKS chunks, every chunk inside the declared length, a JSON table at the top level;
then the document as pygltflib's typed objects (:func:`document`).  Shared by the scene reader
(scene/gltf.py: nodes, cameras, lights, materials) and the mesh loader (mesh/gltf.py: accessors).
Nothing here opens a file."""

from __future__ import annotations

import json
import struct
import warnings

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



def read_gltf_bytes(data: bytes, ext: str) -> tuple[bytes, dict, bytes | None]:
    """(the bytes, the JSON document, the BIN chunk or None) of a ``.glb`` or ``.gltf`` file's
    bytes (``ext`` without the dot); ValueError with a one-line reason."""
    if ext == "glb":
        return glb_container(data)
    return data, parse_json(data), None


def document(js: dict):
    """The JSON document as a ``pygltflib.GLTF2`` (its typed nodes, meshes, accessors, ...);
    ValueError when a part of it does not have the types the spec gives (one line)."""
    import pygltflib

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")        # dataclasses_json warns of absent optional fields
            return pygltflib.GLTF2.from_dict(js)
    except (TypeError, ValueError, KeyError, AttributeError) as e:
        raise ValueError(f"glTF JSON does not have the spec's structure: {type(e).__name__}: {e}") from None



def write_glb(js: dict, blob: bytes) -> bytes:
    """A GLB of the JSON document ``js`` (whose buffer 0, without a uri, is ``blob``): the 12-byte
    header, the JSON chunk padded with spaces and the BIN chunk padded with zeros to 4 bytes."""
    text = json.dumps(js, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    blob = bytes(blob) + b"\0" * (-len(blob) % 4)
    chunks = struct.pack("<II", len(text), _JSON) + text
    if blob:
        chunks += struct.pack("<II", len(blob), _BIN) + blob
    return struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks
