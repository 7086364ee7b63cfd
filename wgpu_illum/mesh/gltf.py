"""glTF/GLB geometry: accessors read into NumPy from pygltflib's typed document (the container and
the JSON come bounded from core/glb.py), the uv sets of a whole-file mesh (trimesh keeps only the
first set, and none on a primitive without a material), and one primitive of one mesh as the
arrays of a mesh part (what a scene's glTF import draws, object by object).  Nothing here opens a
file: the loader hands in the bytes of the file and of the buffers it has checked
(mesh/sidefiles.py)."""

from __future__ import annotations

import base64

import numpy as np

from wgpu_illum.core.glb import MAX_GLB_CHUNKS, document, glb_container, parse_json  # noqa: F401 (re-exported)

#: componentType -> (NumPy type, the divisor of a normalized integer).
_COMPONENTS = {5120: ("<i1", 127.0), 5121: ("<u1", 255.0), 5122: ("<i2", 32767.0), 5123: ("<u2", 65535.0),
               5125: ("<u4", 4294967295.0), 5126: ("<f4", 1.0)}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
_TRIANGLES = 4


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


def decode_data_uri(uri: str) -> bytes:
    """The bytes of a base64 ``data:`` URI of any media type (pygltflib's decode_data_uri takes
    only ``application/octet-stream``); ValueError for another encoding or bad base64."""
    head, sep, body = uri.partition(",")
    if not sep or not head.endswith(";base64"):
        raise ValueError(f"data URI {head[:60]!r}...: only base64 data URIs are read")
    try:
        return base64.b64decode(body, validate=False)
    except (ValueError, TypeError) as e:
        raise ValueError(f"data URI: bad base64 ({e})") from None


class Accessors:
    """The accessors of one document: ``doc`` (pygltflib.GLTF2), ``bin_chunk`` (a GLB's BIN chunk)
    and ``files`` (the checked bytes of the buffers named by uri); data URIs decoded here.  Every read is bounded by the buffer view and the buffer it lies in."""

    def __init__(self, doc, bin_chunk: bytes | None, files: dict):
        self.doc, self.bin_chunk, self.files = doc, bin_chunk, files
        self._buffers: dict[int, bytes] = {}

    def buffer(self, i: int) -> bytes:
        if i not in self._buffers:
            uri = self.doc.buffers[i].uri
            if uri is None:
                if self.bin_chunk is None:
                    raise ValueError(f"buffers[{i}] has no uri and the file has no BIN chunk")
                data = self.bin_chunk
            elif uri.startswith("data:"):
                data = decode_data_uri(uri)
            else:
                data = self.files[uri]
            self._buffers[i] = data
        return self._buffers[i]

    def read(self, i: int, where: str, normalized: bool = False) -> np.ndarray:
        """Accessor ``i`` as (count, width) float64 (normalized integers divided out; ``normalized``:
        an integer accessor is read as normalized whatever it says, as the spec has texture
        coordinates) or, for an unnormalized integer accessor, int64; ValueError naming ``where`` for a sparse accessor,
        an unknown type or a range past its buffer view."""
        acc = self.doc.accessors[i]
        if acc.type not in _WIDTH or acc.componentType not in _COMPONENTS:
            raise ValueError(f"{where}: accessor {i} of type {acc.type} / componentType {acc.componentType} "
                             f"is not read (scalars and VEC2-4 of the spec's component types)")
        if acc.sparse is not None:
            raise ValueError(f"{where}: accessor {i} is sparse (not read)")
        dt, norm = _COMPONENTS[acc.componentType]
        width, size = _WIDTH[acc.type], np.dtype(dt).itemsize
        count = int(acc.count)
        if acc.bufferView is None:                  # the spec: all zeros
            return np.zeros((count, width))
        view = self.doc.bufferViews[acc.bufferView]
        raw = self.buffer(view.buffer)
        stride = view.byteStride or width * size
        start = (view.byteOffset or 0) + (acc.byteOffset or 0)
        need = (acc.byteOffset or 0) + (stride * (count - 1) + width * size if count else 0)
        end_view = (view.byteOffset or 0) + view.byteLength
        if count < 0 or need > view.byteLength or end_view > len(raw):
            raise ValueError(f"{where}: accessor {i} ({count} x {acc.type}) runs past its buffer view "
                             f"({view.byteLength} bytes) or buffer ({len(raw)} bytes)")
        a = np.ndarray((count, width), dtype=dt, buffer=raw, offset=start, strides=(stride, size))
        if acc.componentType == 5126:
            return a.astype(np.float64)
        if acc.normalized or normalized:
            return np.maximum(a.astype(np.float64) / norm, -1.0)
        return a.astype(np.int64)


def gltf_texcoords(js: dict, bin_chunk: bytes | None, files: dict) -> dict | None:
    """{set: (n, 2) float32} of a glTF document's TEXCOORD_n, when it holds exactly one mesh
    primitive (trimesh keeps only the first uv set, and none without a material; with one
    primitive its vertex order is the file's).  ``files``: the checked bytes of the buffers named
    by uri.  None when the file has several primitives; a set in a form not read here (sparse) is
    left out."""
    if not js or len(js.get("meshes", [])) != 1 or len(js["meshes"][0].get("primitives", [])) != 1:
        return None
    doc = document(js)
    acc = Accessors(doc, bin_chunk, files)
    out = {}
    for name, acc_i in (js["meshes"][0]["primitives"][0].get("attributes") or {}).items():
        if not name.startswith("TEXCOORD_"):
            continue
        try:
            a = acc.read(acc_i, name, normalized=True)
        except ValueError:
            continue
        if a.shape[1] == 2:
            out[int(name.split("_")[1])] = a.astype(np.float32)
    return out


def primitive_arrays(doc, bin_chunk: bytes | None, files: dict, mesh: int, prim: int) -> tuple:
    """Primitive ``prim`` of mesh ``mesh`` as (positions (n, 3), faces (m, 3) int64, normals or
    None, TEXCOORD_0 or None, TEXCOORD_1 or None), float64, in the mesh's own frame (the node's
    matrix is the scene object's).  Triangles only (mode 4); indexed or not.  ValueError with the
    reason on one line."""
    where = f"meshes[{mesh}].primitives[{prim}]"
    try:
        p = doc.meshes[mesh].primitives[prim]
    except (IndexError, TypeError):
        raise ValueError(f"{where}: no such primitive (the file has {len(doc.meshes)} meshes)") from None
    if (p.mode if p.mode is not None else _TRIANGLES) != _TRIANGLES:
        raise ValueError(f"{where}: mode {p.mode} is not triangles (4); points, lines, strips and fans "
                         f"are not drawn")
    acc = Accessors(doc, bin_chunk, files)
    attrs = p.attributes if isinstance(p.attributes, dict) else vars(p.attributes)
    if attrs.get("POSITION") is None:
        raise ValueError(f"{where}: no POSITION attribute")
    v = acc.read(attrs["POSITION"], f"{where}.attributes.POSITION")
    if v.shape[1] != 3:
        raise ValueError(f"{where}.attributes.POSITION: not VEC3")
    if p.indices is not None:
        idx = acc.read(p.indices, f"{where}.indices")
        if idx.shape[1] != 1 or idx.dtype.kind != "i":
            raise ValueError(f"{where}.indices: not unsigned integer scalars")
        idx = idx[:, 0]
    else:
        idx = np.arange(len(v), dtype=np.int64)
    if len(idx) % 3:
        raise ValueError(f"{where}: {len(idx)} indices is not a multiple of 3 (triangles)")
    f = idx.reshape(-1, 3)
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"{where}.indices: index {int(f.max())} out of range: indices must be in "
                         f"[0, {len(v) - 1}]")

    def optional(name, width):
        i = attrs.get(name)
        if i is None:
            return None
        a = acc.read(i, f"{where}.attributes.{name}", normalized=name != "NORMAL")
        if a.shape != (len(v), width):
            raise ValueError(f"{where}.attributes.{name}: expected {len(v)} x VEC{width} (got {a.shape})")
        return a.astype(np.float64)
    return v, f, optional("NORMAL", 3), optional("TEXCOORD_0", 2), optional("TEXCOORD_1", 2)
