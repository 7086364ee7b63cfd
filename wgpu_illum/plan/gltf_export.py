"""glTF scenes out: ``wgpu-illum export SCENE -o out.glb`` writes a scene as one GLB.

Each object's mesh as loaded (primitives generated, files read, normals as drawn; one glTF mesh
per distinct mesh) under a node carrying the object's transform as a matrix (glTF's winding rule
follows the matrix's determinant, as ours does); the camera as a node (its eye-to-world matrix)
with a perspective or orthographic camera (``aspectRatio`` from the output size); the lights
through ``KHR_lights_punctual`` and the materials by the inverse of scene/gltf_convert.py's
conversion (metallic 0; roughness from n_s; F0 = 8 k_s / (n_s + 2) as
``KHR_materials_specular.specularColorFactor`` = F0 / 0.04).  What glTF cannot say (k_a, the
attenuation, a light's separate ambient / diffuse / specular colours, the spot exponent, the
scene's ambient, viewer mode, background and size) is kept in ``extras.wgpu_illum``, which our
importer reads back; a base-colour texture with ``mapping = "mesh"`` becomes ``baseColorTexture``
(its file referenced relative to the output); other maps are kept in extras only, with one line
each in the returned notes.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from urllib.parse import quote

import numpy as np

from wgpu_illum.core import camera as cam
from wgpu_illum.core.glb import write_glb
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.scene.model import Scene, scene_to_dict

_WRAP_CODES = {"repeat": 10497, "clamp": 33071, "mirror": 33648}
_MIN_FILTERS = {"nearest": 9728, "linear": 9729, "trilinear": 9987}
_MAG_FILTERS = {"nearest": 9728, "linear": 9729, "trilinear": 9729}


def phong_to_pbr(k_d, k_s, n_s: float) -> dict:
    """The pbrMetallicRoughness (metallic 0) and KHR_materials_specular values whose conversion
    (scene/gltf_convert.py ``pbr_to_phong``) gives back k_d, k_s and n_s: roughness =
    (2 / (n_s + 2))^(1/4), F0 = 8 k_s / (n_s + 2), specularColorFactor = F0 / 0.04."""
    n_s = float(n_s)
    roughness = (2.0 / (n_s + 2.0)) ** 0.25
    f0 = [8.0 * float(k) / (n_s + 2.0) for k in k_s]
    return {"pbrMetallicRoughness": {"baseColorFactor": [float(x) for x in k_d] + [1.0], "metallicFactor": 0.0,
                                     "roughnessFactor": roughness},
            "extensions": {"KHR_materials_specular": {"specularFactor": 1.0,
                                                      "specularColorFactor": [f / 0.04 for f in f0]}}}


class _Writer:
    def __init__(self, out_dir: Path, scene: Scene):
        self.scene = scene
        self.js = {"asset": {"version": "2.0", "generator": "wgpu-illum export"}, "scene": 0,
                   "scenes": [{"nodes": []}], "nodes": [], "meshes": [], "accessors": [], "bufferViews": [],
                   "buffers": [{"byteLength": 0}], "materials": [], "extensionsUsed": ["KHR_materials_specular"]}
        self.blob = bytearray()
        self.out_dir = out_dir
        self.notes: list[str] = []

    def add(self, key: str, item: dict) -> int:
        self.js.setdefault(key, []).append(item)
        return len(self.js[key]) - 1

    def accessor(self, a: np.ndarray, indices: bool = False) -> int:
        a = np.ascontiguousarray(a, dtype=np.uint32 if indices else np.float32)
        self.blob += b"\0" * (-len(self.blob) % 4)
        view = self.add("bufferViews", {"buffer": 0, "byteOffset": len(self.blob), "byteLength": a.nbytes,
                                        "target": 34963 if indices else 34962})
        self.blob += a.tobytes()
        self.js["buffers"][0]["byteLength"] = len(self.blob)
        a2 = a.reshape(len(a), -1)
        acc = {"bufferView": view, "componentType": 5125 if indices else 5126, "count": len(a2),
               "type": {1: "SCALAR", 2: "VEC2", 3: "VEC3"}[a2.shape[1]]}
        if not indices:
            acc["min"], acc["max"] = a2.min(axis=0).tolist(), a2.max(axis=0).tolist()
        return self.add("accessors", acc)

    def node(self, **kw) -> int:
        i = self.add("nodes", kw)
        self.js["scenes"][0]["nodes"].append(i)
        return i

    def mesh(self, mesh, material: int) -> int:
        attrs = {"POSITION": self.accessor(mesh.positions), "NORMAL": self.accessor(mesh.normals)}
        if mesh.uvs is not None:                                     # v runs down the image in both
            attrs["TEXCOORD_0"] = self.accessor(mesh.uvs)
        if mesh.uvs2 is not None:
            attrs["TEXCOORD_1"] = self.accessor(mesh.uvs2)
        prim = {"attributes": attrs, "indices": self.accessor(mesh.faces.reshape(-1), indices=True),
                "material": material, "mode": 4}
        return self.add("meshes", {"primitives": [prim]})

    def image(self, path) -> dict:
        """A glTF image: a file as a uri relative to the output; an image embedded in a glTF file
        (``FILE.glb#images/N``) embedded again, in a bufferView."""
        from wgpu_illum.core.paths import PathPolicy
        from wgpu_illum.mesh.loaders import gltf_image_bytes
        from wgpu_illum.plan.assets import embedded_image
        resolved = self.scene.resolve_path(path)
        embedded = embedded_image(resolved)
        if embedded is None:
            return {"uri": quote(os.path.relpath(resolved, self.out_dir).replace(os.sep, "/"))}
        data, suffix = gltf_image_bytes(*embedded, source=self.scene.source,
                                        policy=PathPolicy(self.scene.base_dir, self.scene.restrict_paths))
        self.blob += b"\0" * (-len(self.blob) % 4)
        view = self.add("bufferViews", {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)})
        self.blob += data
        self.js["buffers"][0]["byteLength"] = len(self.blob)
        return {"bufferView": view, "mimeType": "image/png" if suffix == ".png" else "image/jpeg"}

    def material(self, name: str, m) -> int:
        md = {"name": name, **phong_to_pbr(m.k_d, m.k_s, m.n_s), "emissiveFactor": [float(x) for x in m.emission],
              "extras": {"wgpu_illum": scene_to_dict_part(m)}}
        emax = max(md["emissiveFactor"])
        if emax > 1.0:                                 # emissiveFactor is in [0, 1]: the rest as strength
            md["emissiveFactor"] = [x / emax for x in md["emissiveFactor"]]
            md["extensions"]["KHR_materials_emissive_strength"] = {"emissiveStrength": emax}
            if "KHR_materials_emissive_strength" not in self.js["extensionsUsed"]:
                self.js["extensionsUsed"].append("KHR_materials_emissive_strength")
        t = m.texture
        if t is not None and t.mapping == "mesh":
            img = self.add("images", self.image(t.path))
            smp = self.add("samplers", {"magFilter": _MAG_FILTERS[t.filter], "minFilter": _MIN_FILTERS[t.filter],
                                        "wrapS": _WRAP_CODES[t.wrap[0]], "wrapT": _WRAP_CODES[t.wrap[1]]})
            md["pbrMetallicRoughness"]["baseColorTexture"] = {"index": self.add("textures", {"source": img,
                                                                                           "sampler": smp})}
        em = getattr(m, "emission_map", None)
        if em is not None:                             # bilinear on level 0: LINEAR both ways
            img = self.add("images", self.image(em.path))
            smp = self.add("samplers", {"magFilter": 9729, "minFilter": 9729, "wrapS": _WRAP_CODES[em.wrap[0]],
                                        "wrapT": _WRAP_CODES[em.wrap[1]]})
            md["emissiveTexture"] = {"index": self.add("textures", {"source": img, "sampler": smp})}
        if t is not None and t.uv_transform is not None:
            self.notes.append(f"materials.{name}.texture.uv_transform: not written (the texture without it is)")
        for kind in ("texture", "env", "bump", "lightmap"):
            if getattr(m, kind) is not None and not (kind == "texture" and t.mapping == "mesh"):
                self.notes.append(f"materials.{name}.{kind}: kept in extras only (no glTF equivalent written)")
        return self.add("materials", md)


def scene_to_dict_part(value) -> dict:
    """A dataclass (a material, a light) in the scene file's layout."""
    return scene_to_dict(Scene(materials={"x": value}))["materials"]["x"] if not hasattr(value, "type") \
        else scene_to_dict(Scene(lights=[value]))["lights"][0]


def _light(w: _Writer, light) -> None:
    color = [float(x) for x in light.color]
    peak = max(color) if max(color) > 1.0 else 1.0     # glTF's color is in [0, 1]: the excess goes to intensity
    ld = {"type": light.type, "color": [x / peak for x in color], "intensity": float(light.intensity) * math.pi * peak,
          "extras": {"wgpu_illum": scene_to_dict_part(light)}}
    m = np.eye(4)
    if light.type != "point":
        d = np.asarray(light.direction, float)
        z = -d / np.linalg.norm(d)                                   # the light shines down its -Z
        helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        m[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    if light.type != "directional":
        m[:3, 3] = light.position
        if light.range is not None:
            ld["range"] = float(light.range)             # the same window in glTF (docs/gltf.md)
    if light.type == "spot":
        outer = math.radians(min(float(light.cutoff), 90.0))
        ld["spot"] = {"innerConeAngle": 0.0, "outerConeAngle": min(outer, math.pi / 2)}
    if tuple(light.attenuation) != (0.0, 0.0, 1.0) and light.type != "directional":
        w.notes.append(f"a {light.type} light's attenuation {list(light.attenuation)}: glTF viewers use the "
                       "inverse square (the original kept in extras)")
    ext = w.js.setdefault("extensions", {}).setdefault("KHR_lights_punctual", {"lights": []})
    ext["lights"].append(ld)
    if "KHR_lights_punctual" not in w.js["extensionsUsed"]:
        w.js["extensionsUsed"].append("KHR_lights_punctual")
    w.node(matrix=m.T.reshape(-1).tolist(), extensions={"KHR_lights_punctual": {"light": len(ext["lights"]) - 1}})


def _camera(w: _Writer, scene: Scene, c) -> None:
    aspect = scene.output.width / scene.output.height
    if c.type == "orthographic":
        cd = {"type": "orthographic", "orthographic": {"xmag": c.height / 2 * aspect, "ymag": c.height / 2,
                                                       "znear": float(c.near), "zfar": float(c.far)}}
    else:
        cd = {"type": "perspective", "perspective": {"yfov": math.radians(c.fov_y), "aspectRatio": aspect,
                                                     "znear": float(c.near), "zfar": float(c.far)}}
    w.node(name="camera", camera=w.add("cameras", cd),
           matrix=np.linalg.inv(cam.look_at(c.eye, c.target, c.up)).T.reshape(-1).tolist())


def export_gltf(scene: Scene, out: str | os.PathLike, assets: AssetCache | None = None) -> list[str]:
    """Write ``scene`` as a GLB at ``out`` (see the module's text); returns the notes (what was
    kept in extras only).  Loads every mesh first (InputError before writing anything)."""
    from wgpu_illum.plan.frame import load_assets, make_plan

    out = Path(out)
    assets = assets or AssetCache()
    plan = make_plan(scene, assets)                               # validates; resolves camera.frame
    loaded, _ = load_assets(scene, assets)
    w = _Writer(out.parent.resolve(), scene)
    materials, meshes = {}, {}
    for i, (obj, a) in enumerate(zip(scene.objects, loaded)):
        if obj.material not in materials:
            materials[obj.material] = w.material(obj.material, scene.materials[obj.material])
        raw, key = assets.mesh(scene, i, obj, False)                 # unmirrored: glTF reverses by itself
        if (key, obj.material) not in meshes:
            meshes[(key, obj.material)] = w.mesh(raw, materials[obj.material])
        if obj.displacement is not None:
            w.notes.append(f"objects[{i}].displacement: not written (the undisplaced mesh is)")
        w.node(name=obj.name or f"object{i}", mesh=meshes[(key, obj.material)],
               matrix=cam.transform_matrix(obj.transform).T.reshape(-1).tolist(),
               extras={"wgpu_illum": {"shading": obj.shading}})
    _camera(w, scene, plan.camera)
    for light in scene.lights:
        _light(w, light)
    full = scene_to_dict(scene)
    w.js["scenes"][0]["extras"] = {"wgpu_illum": {k: full[k] for k in ("ambient", "viewer", "output")}}
    if len(w.js["extensionsUsed"]) == 0:
        del w.js["extensionsUsed"]
    data = write_glb(w.js, w.blob)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, out)
    return w.notes
