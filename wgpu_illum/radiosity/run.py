"""``wgpu-illum bake`` and ``wgpu_illum.bake``: a scene in, light maps and a scene that uses them out.

Every object takes part as geometry and gets texels.  A baked object's light-map uvs are its own
(bake_layout: the mesh cut where another object's wall crosses it, radiosity/charts.py, and
unwrapped with its charts packed at the bake's resolution with gutters), written with the mesh as
DIR/mesh_NNN.glb (uv2 as TEXCOORD_1, which the renderer keeps), so the render of the baked scene
reads the maps on the very uvs they were baked on; the others (and mirrored or very large baked
meshes) use the renderer's own: plan/assets.py's lightmap_mesh, xatlas cached by content.  Each object with ``bake = true`` gets
DIR/lightmap_NNN.exr (atomic, images/write.py) holding L of radiosity/gather.py (mode "all": direct +
interreflected; "indirect": interreflected only), dilated by MARGIN texels around the texels it
owns (texels behind geometry left out for it to fill, gather.py BACKFACE) and its smooth seams
stitched (radiosity/seams.py), and DIR/baked.toml is the scene with those objects' materials copied, each with a light map
in mode "add" (I' = I + k_d L), margin 0 (the bake dilated it), its paths rebased to DIR.  In mode
"all" the baked objects' maps hold the lights' diffuse light, so their light maps say
``lights_diffuse = false`` (the lights shade them with k_d = 0: specular and ambient only); the
lights themselves are unchanged, so objects with ``bake = false`` keep their live diffuse light.
"""

from __future__ import annotations

import copy
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wgpu_illum.radiosity.gather import BakeObject, BakeResult, bake_texels
from wgpu_illum.radiosity.charts import on_planes, split_mesh, world_triangles
from wgpu_illum.radiosity.seams import seam_edges, stitch
from wgpu_illum.radiosity.texels import MAX_SIDE, map_size, object_texels, world_geometry
from wgpu_illum.core import camera as cam
from wgpu_illum.core.errors import InputError
from wgpu_illum.images.write import write_image
from wgpu_illum.mesh.lightmap_uv import SMALL_FACES, dilate, packed_lightmap_uvs
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.frame import light_records
from wgpu_illum.scene import declaration as d
from wgpu_illum.scene.model import BakeSettings, Scene, scene_to_dict

#: texels of dilation written around each map's own texels
MARGIN = 2
#: texels between a baked object's charts (xatlas padding, besides its bilinear gutter)
PADDING = 2
#: stitch each map's chart seams (radiosity/seams.py)
STITCH = True
#: bounces = "converge": at most this many, ending at the residual
CONVERGE = d.MAX_BOUNCES


@dataclass
class BakeReport:
    """What a bake wrote and how it went."""
    scene_path: Path
    maps: dict = field(default_factory=dict)        # object index -> EXR path
    texels: int = 0
    result: BakeResult | None = None

    def summary(self) -> str:
        r = self.result
        s = (f"baked {len(self.maps)} light maps ({self.texels} texels, {r.rays} rays each, {r.bounces} bounces, "
             f"residual {r.residual:.2e}) in {r.timings['total_s']:.1f} s")
        return s + (f"; stopped at the {r.stopped}: the best maps so far" if r.stopped else "")


def bake_settings(scene: Scene, bounces=None, resolution=None, rays=None) -> tuple[int, float, float, str, int]:
    """(bounces, residual, resolution, mode, rays): the scene's [bake] with the overrides; bounces
    "converge" is CONVERGE bounces ending at the residual, a number of bounces ignores it."""
    b = scene.bake or BakeSettings()
    src = scene.source or "<scene>"
    bounces = b.bounces if bounces is None else bounces
    if bounces != "converge" and not (isinstance(bounces, int) and 0 <= bounces <= d.MAX_BOUNCES):
        raise InputError(src, "--bounces", f"must be an integer in [0, {d.MAX_BOUNCES}] or 'converge' (got {bounces!r})")
    resolution = float(b.resolution if resolution is None else resolution)
    if not (0 < resolution <= 1024):
        raise InputError(src, "--resolution", f"must be in (0, 1024] texels per unit (got {resolution:g})")
    rays = int(b.rays if rays is None else rays)
    if not 16 <= rays <= 4096:
        raise InputError(src, "--rays", f"must be an integer in [16, 4096] (got {rays})")
    if bounces == "converge":
        return CONVERGE, float(b.residual), resolution, b.mode, rays
    return int(bounces), 0.0, resolution, b.mode, rays


def bake_objects(scene: Scene, assets: AssetCache, keep_meshes: bool = False):
    """Every object's mesh with its light-map uvs, model matrix and diffuse material, before any
    GPU work (a bad mesh or an unwrap that fails is an InputError here); with ``keep_meshes`` also
    the meshes as loaded (MeshData, without uv2)."""
    src = scene.source or "<scene>"
    out, raw = [], []
    for i, obj in enumerate(scene.objects):
        if getattr(obj, "displacement", None) is not None:
            raise InputError(src, f"objects[{i}].displacement", "displaced objects cannot be baked (the "
                             "subdivided mesh has no light-map uvs); remove the displacement to bake the scene")
        t = obj.transform
        model = cam.model_matrix(t.translate, t.rotate, t.scale)
        mesh, key = assets.mesh(scene, i, obj, bool(np.linalg.det(model[:3, :3]) < 0))
        raw.append(mesh)
        mesh, _ = assets.lightmap_mesh(key, mesh, src, f"objects[{i}]")
        m = scene.materials[obj.material]
        out.append(BakeObject(mesh.positions, mesh.faces, mesh.uvs2, model, _rgb(m.k_d), _rgb(m.emission),
                              mesh.normals))
    return (out, raw) if keep_meshes else out


def _rgb(v) -> np.ndarray:
    return np.broadcast_to(np.asarray(v, np.float64), (3,)).copy()


def bake(scene: Scene, out_dir, *, bounces=None, resolution=None, rays=None, time_limit: float | None = None,
         ctx=None, progress=None, seed: int = 0) -> BakeReport:
    """Bake ``scene``'s light maps into ``out_dir`` (see the module docstring)."""
    from wgpu_illum.gpu.context import Context
    src = scene.source or "<scene>"
    if time_limit is not None and not time_limit > 0:
        raise InputError(src, "--time-limit", f"must be > 0 seconds (got {time_limit:g})")
    n_bounces, residual, res, mode, n_rays = bake_settings(scene, bounces, resolution, rays)
    if not any(o.bake for o in scene.objects):
        raise InputError(src, "objects", "no object to bake (every object has bake = false, or there are none)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    objs, meshes = bake_objects(scene, AssetCache(), keep_meshes=True)
    texels, written = [], {}
    for i, o in enumerate(objs):
        if scene.objects[i].bake and (packed := bake_layout(scene, i, objs, meshes[i], res)) is not None:
            objs[i], written[i], (w, h) = packed[0], packed[1], packed[2]
            texels.append(object_texels(i, objs[i].positions, objs[i].faces, objs[i].uvs2, objs[i].model, w, h,
                                        objs[i].normals))
            continue
        _, _, area = world_geometry(o.positions, o.faces, o.model)
        side = map_size(o.uvs2, o.faces, area, res)
        texels.append(object_texels(i, o.positions, o.faces, o.uvs2, o.model, side, side, o.normals))
    ctx = ctx or Context.default()
    result = bake_texels(ctx, objs, texels, light_records(scene, np.eye(4)), rays=n_rays, bounces=n_bounces,
                         residual=residual, time_limit=time_limit, seed=seed, progress=progress)
    report = BakeReport(out / "baked.toml", texels=sum(t.count for t in texels), result=result)
    values = result.per_object(result.light if mode == "all" else result.indirect())
    valid = result.per_object(result.valid)
    for i, (obj, tx, v, ok) in enumerate(zip(scene.objects, texels, values, valid)):
        if obj.bake:
            seams = seam_edges(objs[i].positions, objs[i].faces, objs[i].uvs2, _walls(objs[i]),
                               objs[i].normals) if STITCH else None
            report.maps[i] = write_image(out / f"lightmap_{i:03d}.exr", light_map_image(tx, v, ok, seams))
    mesh_files = {i: write_mesh_glb(out / f"mesh_{i:03d}.glb", m) for i, m in written.items() if i in report.maps}
    write_baked_scene(scene, out, report.maps, mode, mesh_files)
    return report


def bake_layout(scene: Scene, i: int, objs: list[BakeObject], mesh, res: float):
    """A baked object's own light-map layout (radiosity/charts.py): its mesh cut where another
    object's wall crosses it, then unwrapped with charts PADDING texels and a bilinear gutter
    apart at the bake's resolution (mesh/lightmap_uv.py packed_lightmap_uvs), so no texel serves
    two charts.  (BakeObject, the mesh with its uv2, (w, h)); None for a mirrored object, a mesh
    over SMALL_FACES triangles (one xatlas call, uncached: the renderer's chunked, cached unwrap
    serves those) or a map over MAX_SIDE (the renderer's own uvs then, as before)."""
    o = objs[i]
    if np.linalg.det(o.model[:3, :3]) < 0 or len(mesh.faces) > SMALL_FACES:
        return None
    others = [world_triangles(p.positions, p.faces, p.model) for j, p in enumerate(objs) if j != i]
    cut = split_mesh(mesh, o.model, others)
    m, planes = cut if cut is not None else (mesh, [])
    p = np.asarray(m.positions, np.float64) @ o.model[:3, :3].T + o.model[:3, 3]
    src = scene.source or "<scene>"
    packed, w, h = packed_lightmap_uvs(m, p, res, PADDING, src, f"objects[{i}]")
    if max(w, h) > MAX_SIDE or min(w, h) < 1:
        return None
    bo = BakeObject(packed.positions, packed.faces, packed.uvs2, o.model, o.rho, o.emission, packed.normals, planes)
    return bo, packed, (w, h)


def _walls(o: BakeObject):
    """The test for points on the object's cut planes (bake_layout), or None."""
    planes = o.walls
    if not planes:
        return None
    p = np.asarray(o.positions, np.float64)
    scale = float(np.linalg.norm(p.max(0) - p.min(0))) or 1.0
    return lambda q: on_planes(q, planes, scale)


def write_mesh_glb(path: Path, mesh) -> Path:
    """The baked object's mesh as a GLB (positions, normals, its uvs, the bake's uv2 as
    TEXCOORD_1, which the renderer keeps), written atomically."""
    from wgpu_illum.core.glb import write_glb
    js = {"asset": {"version": "2.0"}, "buffers": [{"byteLength": 0}], "bufferViews": [], "accessors": [],
          "meshes": [], "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}], "scene": 0}
    blob = bytearray()

    def acc(a, indices=False):
        a = np.ascontiguousarray(a, dtype=np.uint32 if indices else np.float32)
        blob.extend(b"\0" * (-len(blob) % 4))
        js["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": a.nbytes,
                                  "target": 34963 if indices else 34962})
        blob.extend(a.tobytes())
        a2 = a.reshape(len(a), -1)
        rec = {"bufferView": len(js["bufferViews"]) - 1, "componentType": 5125 if indices else 5126,
               "count": len(a2), "type": {1: "SCALAR", 2: "VEC2", 3: "VEC3"}[a2.shape[1]]}
        if not indices:
            rec["min"], rec["max"] = a2.min(0).tolist(), a2.max(0).tolist()
        js["accessors"].append(rec)
        return len(js["accessors"]) - 1

    attrs = {"POSITION": acc(mesh.positions), "NORMAL": acc(mesh.normals)}
    if mesh.uvs is not None:
        attrs["TEXCOORD_0"] = acc(mesh.uvs)
    attrs["TEXCOORD_1"] = acc(mesh.uvs2)
    js["meshes"].append({"primitives": [{"attributes": attrs, "indices": acc(mesh.faces.reshape(-1), True), "mode": 4}]})
    js["buffers"][0]["byteLength"] = len(blob)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(write_glb(js, bytes(blob)))
    os.replace(tmp, path)
    return path


def light_map_image(tx, values, valid=None, seams=None) -> np.ndarray:
    """The (h, w, 3) float32 map of an object's texel values, dilated MARGIN texels around the
    valid ones (gather.py BACKFACE: a texel behind geometry is filled from its valid neighbours),
    then stitched along ``seams`` (radiosity/seams.py) where given."""
    keep = np.ones(tx.count, bool) if valid is None else np.asarray(valid, bool)
    img = np.zeros((tx.h * tx.w, 3), np.float32)
    img[tx.index[keep]] = values[keep]
    covered = np.zeros(tx.h * tx.w, bool)
    covered[tx.index[keep]] = True
    img = dilate(img.reshape(tx.h, tx.w, 3), covered.reshape(tx.h, tx.w), MARGIN)
    return stitch(img, covered.reshape(tx.h, tx.w), seams) if seams else img


def write_baked_scene(scene: Scene, out: Path, maps: dict, mode: str, meshes: dict | None = None) -> Path:
    """DIR/baked.toml (see the module docstring), written atomically; ``meshes``: object index ->
    the GLB of its baked mesh (bake_layout), which replaces its mesh or primitive."""
    data = scene_to_dict(scene)
    data.pop("bake", None)
    _rebase(data, "scene", scene, out.resolve())
    for i, path in (meshes or {}).items():
        o = data["objects"][i]
        for k in ("primitive", "part"):
            o.pop(k, None)
        o["mesh"], o["normals"] = path.name, "file"
    for i, path in maps.items():
        o = data["objects"][i]
        name = f"{o['material']}__baked_{i:03d}"
        m = copy.deepcopy(data["materials"][o["material"]])
        m["lightmap"] = {"path": path.name, "mode": "add", "intensity": 1.0, "colorspace": "linear", "margin": 0,
                         "lights_diffuse": mode != "all"}
        data["materials"][name] = m
        o["material"] = name
    target = out / "baked.toml"
    tmp = out / f".baked.toml.{os.getpid()}.tmp"
    tmp.write_text(toml_text(data), encoding="utf-8")
    os.replace(tmp, target)
    return target


def _rebase(data, section: str, scene: Scene, out: Path) -> None:
    """Every path field under ``data`` (of ``section``) made relative to ``out``."""
    for f in d.SECTIONS[section].fields:
        v = data.get(f.name)
        if v is None:
            continue
        spec = f.spec
        if isinstance(spec, d.Path):
            data[f.name] = [_rel(scene, p, out) for p in v] if isinstance(v, list) else _rel(scene, v, out)
        elif isinstance(spec, d.Table):
            _rebase(v, spec.section, scene, out)
        elif isinstance(spec, d.Tables):
            items = v.values() if spec.named else v
            for item in items:
                _rebase(item, item.get("type", "light") if spec.by_type else spec.section, scene, out)


def _rel(scene: Scene, p: str, out: Path) -> str:
    return os.path.relpath(Path(scene.resolve_path(p)).absolute(), out)


def toml_text(data: dict) -> str:
    """Plain data (the scene's dict) as TOML: top-level keys, tables inline."""
    lines = ["# written by wgpu-illum bake"]
    for k, v in data.items():
        if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            lines.append(f"{_key(k)} = [\n" + "".join(f"  {_value(x)},\n" for x in v) + "]")
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    return "\n".join(lines) + "\n"


def _key(k) -> str:
    return json.dumps(str(k))


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write {v!r} as TOML")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items() if x is not None) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")
