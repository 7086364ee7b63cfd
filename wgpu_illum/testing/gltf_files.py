"""Small glTF files built in code, for the tests and tools/make_assets.py (no network, no
sample-model downloads): :class:`GltfBuilder` lays out accessors in one buffer and writes GLB or
``.gltf`` + ``.bin``; :func:`lit_scene` is the issue's file (a blue sphere and a floor, a point
light, a spotlight, a perspective camera)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from wgpu_illum.core.glb import write_glb

_TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}
_CTYPES = {np.dtype("<f4"): 5126, np.dtype("<u4"): 5125, np.dtype("<u2"): 5123, np.dtype("<u1"): 5121}


class GltfBuilder:
    """A glTF document under construction: ``js`` (the JSON) and ``blob`` (buffer 0)."""

    def __init__(self):
        self.js = {"asset": {"version": "2.0", "generator": "wgpu-illum tests"}, "scene": 0,
                   "scenes": [{"nodes": []}], "nodes": [], "meshes": [], "accessors": [], "bufferViews": [],
                   "buffers": [{"byteLength": 0}], "materials": []}
        self.blob = bytearray()

    def _add(self, key: str, item: dict) -> int:
        self.js.setdefault(key, []).append(item)
        return len(self.js[key]) - 1

    def accessor(self, a, ctype=None, indices=False) -> int:
        a = np.ascontiguousarray(a, dtype=ctype or (np.uint32 if indices else np.float32))
        a2 = a.reshape(len(a), -1)
        self.blob += b"\0" * (-len(self.blob) % 4)
        view = self._add("bufferViews", {"buffer": 0, "byteOffset": len(self.blob), "byteLength": a.nbytes})
        self.blob += a.tobytes()
        self.js["buffers"][0]["byteLength"] = len(self.blob)
        acc = {"bufferView": view, "componentType": _CTYPES[a.dtype], "count": len(a2),
               "type": _TYPES[a2.shape[1]]}
        if not indices:
            acc["min"], acc["max"] = a2.min(axis=0).tolist(), a2.max(axis=0).tolist()
        return self._add("accessors", acc)

    def primitive(self, positions, normals=None, uv0=None, uv1=None, faces=None, material=None) -> dict:
        attrs = {"POSITION": self.accessor(positions)}
        for name, arr in (("NORMAL", normals), ("TEXCOORD_0", uv0), ("TEXCOORD_1", uv1)):
            if arr is not None:
                attrs[name] = self.accessor(arr)
        p = {"attributes": attrs}
        if faces is not None:
            p["indices"] = self.accessor(np.asarray(faces).reshape(-1), indices=True)
        if material is not None:
            p["material"] = material
        return p

    def mesh(self, *primitives) -> int:
        return self._add("meshes", {"primitives": list(primitives)})

    def node(self, root=True, **kw) -> int:
        i = self._add("nodes", kw)
        if root:
            self.js["scenes"][0]["nodes"].append(i)
        return i

    def material(self, **kw) -> int:
        return self._add("materials", kw)

    def light(self, **kw) -> int:
        self.js.setdefault("extensionsUsed", [])
        if "KHR_lights_punctual" not in self.js["extensionsUsed"]:
            self.js["extensionsUsed"].append("KHR_lights_punctual")
        lights = self.js.setdefault("extensions", {}).setdefault("KHR_lights_punctual", {"lights": []})["lights"]
        lights.append(kw)
        return len(lights) - 1

    def camera(self, **kw) -> int:
        return self._add("cameras", kw)

    def glb(self) -> bytes:
        return write_glb(self.js, self.blob)

    def write(self, path: Path) -> Path:
        """``path``.glb, or ``path``.gltf with its buffer in a .bin beside it."""
        path = Path(path)
        if path.suffix == ".glb":
            path.write_bytes(self.glb())
        else:
            bin_path = path.with_suffix(".bin")
            bin_path.write_bytes(bytes(self.blob))
            js = json.loads(json.dumps(self.js))
            js["buffers"][0]["uri"] = bin_path.name
            path.write_text(json.dumps(js, indent=1))
        return path


def uv_sphere(radius=1.0, seg=32, rings=16):
    """(positions, normals, uvs, faces) of a uv sphere (glTF's uv convention: v down)."""
    th, ph = np.meshgrid(np.linspace(0, math.pi, rings + 1), np.linspace(0, 2 * math.pi, seg + 1), indexing="ij")
    n = np.stack([np.sin(th) * np.sin(ph), np.cos(th), np.sin(th) * np.cos(ph)], -1).reshape(-1, 3)
    uv = np.stack([ph / (2 * math.pi), th / math.pi], -1).reshape(-1, 2)
    i = np.arange(rings)[:, None] * (seg + 1) + np.arange(seg)[None, :]
    a, b, c, d = i, i + seg + 1, i + 1, i + seg + 2
    f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([c, b, d], -1).reshape(-1, 3)])
    return n * radius, n, uv, f


def quad(size=1.0):
    """(positions, normals, uvs, faces) of a square in y = 0 facing +y."""
    p = np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]], float) * size
    return p, np.tile([0.0, 1.0, 0.0], (4, 1)), np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float), \
        np.array([[0, 2, 1], [0, 3, 2]])


def quat_look(direction) -> list:
    """The unit quaternion (x, y, z, w) turning -Z onto ``direction`` (about the axis -Z x d)."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    z = np.array([0.0, 0.0, -1.0])
    axis = np.cross(z, d)
    s = np.linalg.norm(axis)
    if s < 1e-12:
        return [0.0, 0.0, 0.0, 1.0] if d[2] < 0 else [0.0, 1.0, 0.0, 0.0]
    ang = math.atan2(s, float(np.dot(z, d)))
    axis = axis / s * math.sin(ang / 2)
    return [*axis.tolist(), math.cos(ang / 2)]


def lit_scene(b: GltfBuilder | None = None, camera=True, spot=True) -> GltfBuilder:
    """The issue's file: a blue sphere (metallic 0, roughness 0.5) on a grey floor (two primitives
    of one mesh, the floor non-indexed), lit by a point light and a spotlight aimed at the floor,
    seen by a perspective camera (infinite far plane) from a node with a parent."""
    b = b or GltfBuilder()
    blue = b.material(name="blue", pbrMetallicRoughness={"baseColorFactor": [0.1, 0.3, 0.9, 1.0],
                                                         "metallicFactor": 0.0, "roughnessFactor": 0.5})
    grey = b.material(name="floor", pbrMetallicRoughness={"baseColorFactor": [0.6, 0.6, 0.6, 1.0],
                                                          "metallicFactor": 0.0, "roughnessFactor": 1.0})
    sp, sn, suv, sf = uv_sphere(0.8)
    qp, qn, quv, qf = quad(3.0)
    qp, qn, quv = qp[qf.reshape(-1)] - [0, 0.8, 0], qn[qf.reshape(-1)], quv[qf.reshape(-1)]  # not indexed
    mesh = b.mesh(b.primitive(sp, sn, suv, faces=sf, material=blue), b.primitive(qp, qn, quv, material=grey))
    b.node(name="things", mesh=mesh, translation=[0.0, 0.0, 0.0])
    b.node(name="lamp", translation=[2.0, 3.0, 2.0],
           extensions={"KHR_lights_punctual": {"light": b.light(type="point", color=[1, 1, 1], intensity=40.0)}})
    if spot:
        li = b.light(type="spot", color=[1.0, 0.8, 0.5], intensity=60.0,
                     spot={"innerConeAngle": 0.25, "outerConeAngle": 0.45})
        b.node(name="spot", translation=[-2.0, 3.0, 1.0], rotation=quat_look([1.2, -3.8, -1.0]),
               extensions={"KHR_lights_punctual": {"light": li}})
    if camera:
        cam = b.camera(name="main", type="perspective", perspective={"yfov": 0.8, "znear": 0.1, "aspectRatio": 4 / 3})
        child = b.node(root=False, name="eye", camera=cam, translation=[0.0, 0.0, 6.0])
        b.node(name="rig", children=[child], rotation=[-math.sin(0.2), 0.0, 0.0, math.cos(0.2)],
               translation=[0.0, 0.5, 0.0])
    return b
