"""What a frame plan loads from files or computes once per mesh, cached across frames: prepared
meshes, decoded images, light-map meshes and their dilated maps, orientation and edge spread."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from wgpu_illum.core.paths import PathPolicy
from wgpu_illum.mesh.data import MeshData
from wgpu_illum.mesh.lightmap_uv import dilate, lightmap_coverage, with_lightmap_uvs
from wgpu_illum.mesh.loaders import load_mesh
from wgpu_illum.mesh.normals import closed_orientation, edge_spread, prepare_mesh
from wgpu_illum.mesh.primitives import make_primitive
from wgpu_illum.scene.model import Scene


class AssetCache:
    """Loaded and derived assets by what defines them: a mesh by file + mtime (or primitive +
    parameters), normals mode and mirroring; an image by file + mtime + colour space; derived
    meshes, maps and measures by the key of what they derive from."""

    def __init__(self):
        self._items: dict = {}

    def mesh(self, scene: Scene, i: int, obj, mirrored: bool) -> tuple[MeshData, tuple]:
        """(mesh, key) of scene object ``i``: loaded or built, normals prepared, and its winding
        reversed when its transform mirrors."""
        src = scene.source or "<scene>"
        if obj.mesh is not None:
            path = scene.resolve_path(obj.mesh)
            try:
                stamp = path.stat().st_mtime_ns
            except OSError:
                stamp = None
            part = getattr(obj, "part", None)
            part = None if part is None else (int(part[0]), int(part[1]))
            base_key = ("file", str(path), stamp, obj.normals) + ((part,) if part is not None else ())
        else:
            base_key = ("primitive", obj.primitive.kind, _freeze(obj.primitive.params), obj.normals)
        key = base_key + (mirrored,)
        if key not in self._items:
            if base_key not in self._items:
                if obj.mesh is not None:
                    raw = load_mesh(path, source=src, field=f"objects[{i}].mesh",
                                    policy=PathPolicy(scene.base_dir, scene.restrict_paths), part=part)
                else:
                    raw = make_primitive(obj.primitive.kind, obj.primitive.params, source=src,
                                         field=f"objects[{i}].primitive")
                self._items[base_key] = prepare_mesh(raw, obj.normals)
            mesh = self._items[base_key]
            if mirrored:
                mesh = MeshData(mesh.positions, mesh.normals, np.ascontiguousarray(mesh.faces[:, [0, 2, 1]]),
                                mesh.uvs, mesh.normals_from_file, mesh.uvs2)
            self._items[key] = mesh
        return self._items[key], key

    def image(self, scene: Scene, field: str, t):
        """(key, texels) of a map's image, loaded once per file, mtime and colour space.  A base
        texture (scene.model.Texture) stays as stored (images.read.Texels: codes and their table,
        the GPU decodes them); light maps, bump and displacement maps are Texels of linear float32
        with the file's channels (dilation reads the values; the twins read ``astype``, RGBA).
        Texel ranges by map kind: images.read.TEXEL_RANGES."""
        from wgpu_illum.images.read import Texels, decode_image
        from wgpu_illum.scene.model import BumpMap, Displacement, LightMap, Texture
        path = scene.resolve_path(t.path, field=field)
        embedded = embedded_image(path)
        key = ("image", str(path), _stamp(embedded[0] if embedded else path), t.colorspace)
        if key not in self._items:
            kind = "lightmap" if isinstance(t, LightMap) else "height" if isinstance(t, (BumpMap, Displacement)) \
                else "texture"
            args = dict(source=scene.source or "<scene>", field=field, kind=kind, compact=isinstance(t, Texture))
            if embedded:                  # (pinned: its temporary file is gone once decoded)
                tex = _decode_embedded(embedded, t.colorspace, PathPolicy(scene.base_dir, scene.restrict_paths),
                                       dict(args, keep=True)).pin()
            else:
                tex = decode_image(path, t.colorspace, **args)
            self._items[key] = tex if isinstance(t, Texture) else Texels(tex.values())
        return key, self._items[key]

    def cube(self, scene: Scene, env, field: str, max_size: int):
        """images.read.load_cube's (key, faces, equirect), loaded once per cube key: materials
        naming the same environment (and the background) share one decode, and through the key one
        conversion and one GPU cube."""
        from wgpu_illum.images.read import cube_key, cube_paths, load_cube
        k = ("env",) + cube_key(env, scene, field) + tuple(_stamp(p) for p in cube_paths(env, scene, field))
        if k not in self._items:
            self._items[k] = load_cube(env, scene, field, max_size)
        return self._items[k]

    def lightmap_mesh(self, key, mesh, source: str | None = None, field: str | None = None) -> tuple[MeshData, tuple]:
        """The mesh with light-map uvs (kept, or generated by xatlas; also cached on disk), cached;
        a failed unwrap is an InputError at ``field`` naming the mesh file or primitive."""
        k = key + ("uv2",)
        if k not in self._items:
            if key[0] == "file":
                what = f"mesh '{key[1]}'"
            else:
                what = f"primitive {key[1]}" + (f" ({', '.join(f'{n}={v}' for n, v in key[2])})" if key[2] else "")
            self._items[k] = with_lightmap_uvs(mesh, source, field, what)
        return self._items[k], k

    def dilated(self, ikey, img, mesh_key, mesh, margin) -> np.ndarray:
        """A light map dilated by ``margin`` texels around the charts of the mesh's uv2, cached."""
        k = ("dilated", ikey, mesh_key, margin)
        if k not in self._items:
            from wgpu_illum.images.read import Texels
            h, w = img.shape[:2]
            cov = lightmap_coverage(mesh.uvs2, mesh.faces, w, h)
            self._items[k] = Texels(dilate(img.data, cov, margin)) if margin else img
        return self._items[k]

    def largest_colour(self, key, image) -> float:
        """The largest colour texel (R, G, B) of the decoded image ``key`` names, cached with it: a
        float array, or images.read.Texels (integer codes through their monotonic table).  The plan
        checks it every frame (the multiplying maps' budget); over a 4096^2 texture the max alone
        took ~100 ms."""
        k = ("largest colour",) + tuple(key)
        if k not in self._items:
            if hasattr(image, "colour_max"):            # Texels: kept with them (when released too)
                self._items[k] = image.colour_max
            else:
                self._items[k] = float(np.asarray(image)[..., :3].max())
        return self._items[k]

    def orientation(self, key, mesh) -> int:
        """mesh.normals.closed_orientation of a prepared mesh, cached with it."""
        k = ("orientation",) + key
        if k not in self._items:
            self._items[k] = closed_orientation(mesh.positions, mesh.faces)
        return self._items[k]

    def spread(self, key, mesh) -> tuple[float, float]:
        """mesh.normals.edge_spread of a prepared mesh, cached with it."""
        k = ("spread",) + key
        if k not in self._items:
            self._items[k] = edge_spread(mesh)
        return self._items[k]

    def __len__(self):
        return len(self._items)


def embedded_image(path) -> tuple | None:
    """(the glTF file, the image index) of a texture path ``FILE.glb#images/N`` (or ``.gltf``) whose
    FILE exists and whose whole name does not: an image embedded in a glTF file."""
    import re
    m = re.match(r"^(.*\.(?:glb|gltf))#images/(\d+)$", str(path), re.I)
    if m is None or os.path.exists(path) or not os.path.isfile(m[1]):
        return None
    return Path(m[1]), int(m[2])


def _decode_embedded(embedded, colorspace: str, policy: PathPolicy, args: dict):
    """An embedded image decoded as a texture file is (header checks, budget, ranges): its bytes
    (mesh/loaders.py gltf_image_bytes) written to a private temporary file named after the glTF."""
    import tempfile

    from wgpu_illum.images.read import decode_image
    from wgpu_illum.mesh.loaders import gltf_image_bytes
    glb, index = embedded
    data, suffix = gltf_image_bytes(glb, index, source=args["source"], field=args["field"], policy=policy)
    with tempfile.TemporaryDirectory(prefix="wgpu-illum-") as d:
        tmp = Path(d) / f"{glb.stem}-images-{index}{suffix}"
        tmp.write_bytes(data)
        return decode_image(tmp, colorspace, **args)


def _stamp(path):
    """A file's mtime (ns), or None where it cannot be read (the loader then says why)."""
    try:
        return path.stat().st_mtime_ns
    except OSError:
        return None


def _freeze(v):
    if isinstance(v, dict):
        return tuple(sorted((k, _freeze(x)) for k, x in v.items()))
    if isinstance(v, (list, tuple)):
        return tuple(_freeze(x) for x in v)
    return v
