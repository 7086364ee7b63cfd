"""glTF scenes in: a ``.gltf`` / ``.glb`` file as a whole Scene (``load_scene``, ``wgpu-illum
render scene.glb``), or pulled into a TOML/JSON scene by its ``[[gltf]]`` tables.

The document is read bounded (core/glb.py: the file cap, the GLB chunk count) and parsed into
pygltflib's typed objects; the node hierarchy (``matrix`` or TRS, children, the default scene)
gives each mesh primitive one Object (``mesh`` = the glTF file, ``part`` = [mesh, primitive],
``transform.matrix`` = the node's world matrix), drawn by the mesh loader (mesh/gltf.py) with
buffers through the scene's path policy.  Materials, lights and textures convert as in
scene/gltf_convert.py; cameras here: perspective ``yfov`` / ``znear`` / ``zfar`` (an infinite far
plane, no ``zfar``, becomes 1.01 x the distance from the eye to the farthest corner of the scene's
bounds, from the POSITION accessors' min/max, plus near), orthographic ``ymag`` as half the
height; the camera looks down its node's -Z with +Y up.  Without a camera (or with none asked
for) a whole-file scene frames its bounds (``camera.frame``).  Every property not used is one
warning line (``Scene.warnings``).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from wgpu_illum.core.errors import InputError
from wgpu_illum.core.glb import document, read_gltf_bytes
from wgpu_illum.core.paths import FileRefused, read_regular_file
from wgpu_illum.core.text import fmt_value, one_line, show_path
from wgpu_illum.scene import paths
from wgpu_illum.scene.declaration import MAX_COORDINATE, MAX_LIGHTS, MAX_OBJECTS, SHADING_MODES
from wgpu_illum.scene.gltf_convert import Images, Notes, convert_light, convert_material, number, ours
from wgpu_illum.scene.model import Camera, GltfImport, Material, Object, Scene, Transform

#: A glTF file read for its document is at most this large (the mesh file cap).
MAX_GLTF_BYTES = 2**30
#: Node hierarchies deeper than this are refused (a cycle is refused at once).
MAX_NODE_DEPTH = 256
_USED_TOP = {"asset", "scene", "scenes", "nodes", "meshes", "accessors", "bufferViews", "buffers", "materials",
             "textures", "images", "samplers", "cameras", "extensions", "extensionsUsed", "extensionsRequired"}
_USED_NODE = {"children", "matrix", "translation", "rotation", "scale", "mesh", "camera", "extensions"}
_USED_PRIM = {"attributes", "indices", "material", "mode"}
_USED_ATTR = {"POSITION", "NORMAL", "TEXCOORD_0", "TEXCOORD_1"}
_EXTENSIONS = {"KHR_lights_punctual", "KHR_materials_emissive_strength", "KHR_materials_specular"}


class Imported:
    """What one glTF file adds to a scene."""

    def __init__(self):
        self.objects, self.lights, self.cameras = [], [], []     # cameras: (name, Camera, aspect or None)
        self.materials: dict[str, Material] = {}
        self.bounds: tuple[np.ndarray, np.ndarray] | None = None
        self.warnings: list[str] = []
        self.js: dict = {}


def _node_matrix(node) -> np.ndarray:
    """A node's local matrix: ``matrix`` (column-major) or T R S (the rotation a unit quaternion x, y, z, w)."""
    if node.matrix is not None:
        return np.asarray(node.matrix, dtype=np.float64).reshape(4, 4).T
    m = np.eye(4)
    x, y, z, w = node.rotation if node.rotation is not None else (0.0, 0.0, 0.0, 1.0)
    n = math.sqrt(x * x + y * y + z * z + w * w) or 1.0
    x, y, z, w = x / n, y / n, z / n, w / n
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    s = node.scale if node.scale is not None else (1.0, 1.0, 1.0)
    m[:3, :3] = r @ np.diag(np.asarray(s, dtype=np.float64))
    if node.translation is not None:
        m[:3, 3] = node.translation
    return m


def _walk(doc, fail):
    """(node index, world matrix) of the default scene's nodes, parents first."""
    n = len(doc.nodes)
    if doc.scenes:
        k = doc.scene if doc.scene is not None else 0
        if not 0 <= k < len(doc.scenes):
            fail("scene", f"must name one of the {len(doc.scenes)} scenes (got {k})")
        roots = list(doc.scenes[k].nodes or [])
    else:
        children = {c for nd in doc.nodes for c in (nd.children or [])}
        roots = [i for i in range(n) if i not in children]
    out, seen = [], set()
    stack = [(i, np.eye(4), 0) for i in reversed(roots)]
    while stack:
        i, parent, depth = stack.pop()
        if not (isinstance(i, int) and 0 <= i < n):
            fail("nodes", f"a node index must be in [0, {n - 1}] (got {fmt_value(i)})")
        if i in seen:
            fail(f"nodes[{i}]", "appears twice in the hierarchy (a cycle or a shared child)")
        if depth > MAX_NODE_DEPTH:
            fail(f"nodes[{i}]", f"the hierarchy is deeper than {MAX_NODE_DEPTH} levels")
        seen.add(i)
        world = parent @ _node_matrix(doc.nodes[i])
        if not np.all(np.isfinite(world)):
            fail(f"nodes[{i}]", "its world matrix is not finite")
        out.append((i, world))
        stack.extend((c, world, depth + 1) for c in reversed(doc.nodes[i].children or []))
    return out


def _bounds(doc, js, mesh_i: int, world: np.ndarray):
    """World-space corners of a mesh's POSITION min/max boxes (None where a primitive lacks them)."""
    corners = []
    for p in js["meshes"][mesh_i].get("primitives", []):
        acc = js["accessors"][p["attributes"]["POSITION"]] if "POSITION" in p.get("attributes", {}) else {}
        if "min" not in acc or "max" not in acc:
            return None
        lo, hi = np.asarray(acc["min"], float), np.asarray(acc["max"], float)
        box = np.array([[(lo, hi)[b >> k & 1][k] for k in range(3)] for b in range(8)])
        corners.append(box @ world[:3, :3].T + world[:3, 3])
    return np.concatenate(corners) if corners else None


def _camera(cd: dict, world: np.ndarray, where: str, notes: Notes, fail):
    """(Camera, aspect or None, infinite far?) of a glTF camera at a node; None for a camera of
    another type (one warning line).  Values outside the spec's ranges that leave no view to draw
    are one error line (:func:`_camera_values`); an ``aspectRatio`` that is not a number > 0 is one
    warning line and the output's aspect is used, as the spec says for an absent one."""
    eye = world[:3, 3]
    fwd = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
    up = world[:3, :3] @ np.array([0.0, 1.0, 0.0])
    fwd /= np.linalg.norm(fwd)
    common = dict(eye=tuple(map(float, eye)), target=tuple(map(float, eye + fwd)), up=tuple(map(float, up)))
    kind = cd.get("type")
    if kind not in ("perspective", "orthographic"):
        notes.unused(f"{where}.type", f"camera type {kind!r} not used (perspective or orthographic): the camera "
                     "is skipped")
        return None
    other = "orthographic" if kind == "perspective" else "perspective"
    if other in cd:
        notes.unused(f"{where}.{other}", f"not used: the camera's type is {kind}")
    if kind == "orthographic":
        o = cd.get("orthographic") or {}
        notes.unknown_keys(o, {"xmag", "ymag", "znear", "zfar"}, f"{where}.orthographic")
        xmag, ymag, near, far = _camera_values(o, f"{where}.orthographic", fail, ortho=True)
        cam = Camera(type="orthographic", height=2 * abs(ymag), near=near, far=far, **common)
        return cam, abs(xmag / ymag), False
    p = cd.get("perspective") or {}
    notes.unknown_keys(p, {"yfov", "aspectRatio", "znear", "zfar"}, f"{where}.perspective")
    yfov, near, far = _camera_values(p, f"{where}.perspective", fail, ortho=False)
    aspect = number(p, "aspectRatio")
    if "aspectRatio" in p and not (aspect is not None and 1e-6 <= aspect <= 1e6):
        notes.unused(f"{where}.perspective.aspectRatio", f"{p['aspectRatio']!r} not used: glTF's aspectRatio "
                     "is a number > 0: the output's aspect is used")
        aspect = None
    cam = Camera(type="perspective", fov_y=math.degrees(yfov), near=near, far=far if far is not None else 0.0,
                 **common)
    return cam, aspect, far is None


def _camera_values(d: dict, where: str, fail, ortho: bool):
    """The checked numbers of a camera (the spec's required ones present, each in its range):
    perspective (yfov in (0, pi), znear > 0, zfar > znear or absent) or orthographic (xmag, ymag
    not 0, znear >= 0, zfar > znear)."""
    def need(key, ok, allowed):
        v = number(d, key)
        if v is None or not ok(v) or abs(v) > MAX_COORDINATE:
            fail(f"{where}.{key}", f"must be {allowed} (got {fmt_value(d.get(key))})")
        return v
    near = need("znear", (lambda v: v >= 0) if ortho else (lambda v: v > 0), "a number >= 0" if ortho else
                "a number > 0")
    far = None
    if ortho or "zfar" in d:
        far = need("zfar", lambda v: v > near, f"a number > znear {fmt_value(near)}")
    if ortho:
        return (need("xmag", lambda v: v != 0, "a number other than 0"),
                need("ymag", lambda v: v != 0, "a number other than 0"), near, far)
    return need("yfov", lambda v: 0 < v < math.pi, "a number in (0, pi) (radians)"), near, far


def import_gltf(rel: str, file: Path, policy_fail, shown: str | None = None) -> Imported:
    """The objects, materials, lights and cameras of the glTF file ``file`` (named ``rel`` in the
    scene: the objects' ``mesh``, the folder of its images).  ``policy_fail(field, message)``
    raises the scene's InputError."""
    try:
        raw = read_regular_file(file, MAX_GLTF_BYTES)
        _, js, _ = read_gltf_bytes(raw, file.suffix.lower().lstrip("."))
        doc = document(js)
    except FileRefused as e:
        policy_fail(None, f"cannot read glTF file {show_path(file)}: {e}")
    except ValueError as e:
        policy_fail(None, f"cannot read glTF file {show_path(file)}: {one_line(e)}")

    def fail(where, message):
        policy_fail(None, f"glTF file {show_path(file)}: {where}: {message}")
    try:
        return _convert(js, doc, rel, shown or show_path(file), fail)
    except InputError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, AttributeError) as e:   # a part not of the spec's shape
        policy_fail(None, f"glTF file {show_path(file)}: malformed ({type(e).__name__}: {one_line(e)}) - the "
                          f"glTF Validator names the part")


def _convert(js: dict, doc, rel: str, shown: str, fail) -> Imported:
    """import_gltf's work on the parsed document."""
    notes = Notes(shown)
    out = Imported()
    _extension_notes(js, notes)
    images = Images(js, rel, notes)
    stem = Path(rel).stem
    mat_names = {}
    for k, md in enumerate(js.get("materials") or []):
        name = f"{stem}/{md.get('name') or k}"
        name = name if name not in out.materials else f"{name}#{k}"
        mat_names[k] = name
        out.materials[name] = convert_material(md, f"materials[{k}]", images, notes)
    lights_js = ((js.get("extensions") or {}).get("KHR_lights_punctual") or {}).get("lights") or []
    corners = []
    for i, world in _walk(doc, fail):
        nd = js["nodes"][i]
        notes.unknown_keys(nd, _USED_NODE, f"nodes[{i}]")
        if nd.get("mesh") is not None:
            _mesh_objects(js, i, world, rel, mat_names, out, notes, fail)
            corners.append(_bounds(doc, js, nd["mesh"], world))
        if nd.get("camera") is not None:
            k = nd["camera"]
            cd = (js.get("cameras") or [])[k] if isinstance(k, int) and 0 <= k < len(js.get("cameras") or []) else None
            if cd is None:
                fail(f"nodes[{i}].camera", f"names no camera (got {fmt_value(k)})")
            got = _camera(cd, world, f"cameras[{k}]", notes, fail)
            if got is not None:
                out.cameras.append((cd.get("name") or str(k), k) + got)
        ext = nd.get("extensions") or {}
        for name in ext:
            if name != "KHR_lights_punctual":
                notes.unused(f"nodes[{i}].extensions.{name}")
        if "KHR_lights_punctual" in ext:
            li = ext["KHR_lights_punctual"].get("light")
            if not (isinstance(li, int) and 0 <= li < len(lights_js)):
                fail(f"nodes[{i}].extensions.KHR_lights_punctual.light", f"names no light (got {fmt_value(li)})")
            d = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
            light = convert_light(lights_js[li], f"KHR_lights_punctual.lights[{li}]", tuple(map(float, world[:3, 3])),
                                  tuple(map(float, d / np.linalg.norm(d))), notes)
            if light is not None:
                out.lights.append(light)
    if corners and all(c is not None for c in corners):
        pts = np.concatenate(corners)
        out.bounds = (pts.min(axis=0), pts.max(axis=0))
    out.warnings = notes.lines()
    out.js = js
    return out


def _extension_notes(js: dict, notes: Notes):
    for k in js:
        if k not in _USED_TOP and k not in ("extras",):
            notes.unused(k)
    for name in js.get("extensionsUsed") or []:
        if name not in _EXTENSIONS:
            required = name in (js.get("extensionsRequired") or [])
            notes.unused(f"extensionsUsed {name}", "required extension not supported: drawn without it"
                         if required else "extension not used")
    for name in js.get("extensions") or {}:
        if name != "KHR_lights_punctual":
            notes.unused(f"extensions.{name}")


def _mesh_objects(js, i, world, rel, mat_names, out: Imported, notes: Notes, fail):
    """One Object per triangle primitive of node ``i``'s mesh."""
    m = js["nodes"][i]["mesh"]
    meshes = js.get("meshes") or []
    if not (isinstance(m, int) and 0 <= m < len(meshes)):
        fail(f"nodes[{i}].mesh", f"names no mesh (got {fmt_value(m)})")
    notes.unknown_keys(meshes[m], {"primitives"}, f"meshes[{m}]")
    for j, p in enumerate(meshes[m].get("primitives") or []):
        notes.unknown_keys(p, _USED_PRIM, f"meshes[{m}].primitives[{j}]")
        for a in p.get("attributes") or {}:
            if a not in _USED_ATTR:
                notes.unused(f"meshes[{m}].primitives[{j}].attributes.{a}",
                             "not used (tangents come from the uvs)" if a == "TANGENT" else "not used")
        if p.get("mode", 4) != 4:
            notes.unused(f"meshes[{m}].primitives[{j}].mode", f"mode {p.get('mode')} (not triangles) not drawn")
            continue
        mat = p.get("material")
        if mat is None:
            mat_name = "gltf-default"
            out.materials.setdefault(mat_name, convert_material({}, "default material", Images({}, "", notes), notes))
        elif mat in mat_names:
            mat_name = mat_names[mat]
        else:
            fail(f"meshes[{m}].primitives[{j}].material", f"names no material (got {fmt_value(mat)})")
        if len(out.objects) >= MAX_OBJECTS:
            fail("nodes", f"more than {MAX_OBJECTS} primitives to draw (at most {MAX_OBJECTS} objects)")
        name = js["nodes"][i].get("name") or f"node{i}"
        shading = (ours(js["nodes"][i]) or {}).get("shading", "phong")       # kept by wgpu-illum export
        if shading not in SHADING_MODES:
            fail(f"nodes[{i}].extras.wgpu_illum.shading", f"must be one of {', '.join(SHADING_MODES)} (got "
                 f"{fmt_value(shading)})")
        out.objects.append(Object(mesh=rel, part=(float(m), float(j)), material=mat_name, name=f"{name}/{j}",
                                  shading=shading,
                                  transform=Transform(matrix=tuple(float(x) for x in world.reshape(-1)))))


def _far_for(cam: Camera, bounds) -> float:
    """An infinite far plane's stand-in: past the farthest corner of the bounds."""
    if bounds is None:
        return cam.near * 1e6
    lo, hi = bounds
    box = np.array([[(lo, hi)[b >> k & 1][k] for k in range(3)] for b in range(8)])
    return float(np.linalg.norm(box - np.asarray(cam.eye), axis=1).max() * 1.01 + cam.near)


def pick_camera(imp: Imported, which: str | None, fail):
    """(Camera, aspect) of the camera named or numbered ``which`` (the first with None)."""
    if not imp.cameras:
        fail(f"has no cameras (asked for {fmt_value(which)})")
    if which is None:
        chosen = imp.cameras[0]
    else:
        hits = [c for c in imp.cameras if c[0] == which or str(c[1]) == which]
        if not hits:
            fail(f"no camera {fmt_value(which)} (cameras: " + ", ".join(f"{c[1]} {c[0]!r}" for c in imp.cameras) + ")")
        chosen = hits[0]
    _, _, cam, aspect, infinite = chosen
    if infinite:
        cam.far = _far_for(cam, imp.bounds)
    return cam, aspect


def fit_aspect(cam: Camera, aspect, out_aspect: float) -> str | None:
    """Widen ``cam`` so that a glTF camera's frame of aspect ``aspect`` (``aspectRatio``, or xmag /
    ymag) fits an output of a narrower aspect whole: the spec says a viewer SHOULD NOT crop or
    stretch when they differ.  Our camera keeps its vertical extent and takes the horizontal one
    from the output, which shows more of the scene for a wider output (nothing cropped) but crops
    the sides of a narrower one; there tan(fov_y / 2) (or the height) grows by aspect / out_aspect.
    The line to report, or None when nothing changed."""
    if not aspect or out_aspect >= aspect * (1 - 1e-9):
        return None
    k = aspect / out_aspect
    if cam.type == "orthographic":
        cam.height *= k
        return f"xmag / ymag {aspect:.4g} is wider than the output's {out_aspect:.4g}: height {cam.height:.4g} " \
               "so that the frame fits uncropped"
    cam.fov_y = math.degrees(2 * math.atan(math.tan(math.radians(cam.fov_y) / 2) * k))
    return f"aspectRatio {aspect:.4g} is wider than the output's {out_aspect:.4g}: fov_y {cam.fov_y:.4g} " \
           "degrees so that the frame fits uncropped"


def expand_imports(scene: Scene) -> None:
    """Add each ``scene.gltf`` import's objects, materials and (when asked) lights and camera to
    ``scene``, then empty ``scene.gltf``; warnings go to ``scene.warnings``."""
    src = scene.source or "<scene>"
    for k, g in enumerate(scene.gltf):
        where = f"gltf[{k}]"

        def fail(field, message, where=where):
            raise InputError(src, f"{where}.path" if field is None else field, message)
        file = paths.resolve_path(g.path, scene.base_dir, scene.restrict_paths, src, f"{where}.path")
        imp = import_gltf(os.fspath(g.path), file, fail)
        scene.objects.extend(imp.objects)
        scene.materials.update(imp.materials)
        if g.lights:
            scene.lights.extend(imp.lights)
        if g.camera is not None:
            scene.camera, aspect = pick_camera(imp, g.camera, lambda m: fail(f"{where}.camera", m))
            note = fit_aspect(scene.camera, aspect, scene.output.width / scene.output.height)
            if note:
                scene.warnings.append(f"glTF {show_path(file)}: {where}.camera: {note}")
            if scene.camera.type == "orthographic":
                scene.viewer = "infinite"     # V is the view direction everywhere, as in a parallel projection
        scene.warnings.extend(imp.warnings)
        if len(scene.lights) > MAX_LIGHTS:
            fail(f"{where}.lights", f"the scene would have {len(scene.lights)} lights (at most {MAX_LIGHTS})")
        if len(scene.objects) > MAX_OBJECTS:
            fail(None, f"the scene would have {len(scene.objects)} objects (at most {MAX_OBJECTS})")
    scene.gltf = []


def _scene_extras(scene: Scene, raw: dict, path: Path, fail) -> None:
    """A file written by ``wgpu-illum export``: its scene's ambient, viewer mode and output back."""
    from wgpu_illum.scene.read import scene_from_dict
    scenes = raw.get("scenes") or [{}]
    kept = ours(scenes[raw.get("scene", 0) or 0] if isinstance(scenes, list) and scenes else {})
    if kept is None:
        return
    try:
        s = scene_from_dict({k: v for k, v in kept.items() if k in ("ambient", "viewer", "output")},
                            source=str(path))
    except InputError as e:
        fail("scenes.extras.wgpu_illum", e.message)
    scene.ambient, scene.viewer, scene.output = s.ambient, s.viewer, s.output


def scene_from_gltf(path: str | os.PathLike, *, camera: str | None = None, restrict_paths: bool = False,
                    validate: bool = True) -> Scene:
    """A whole-file glTF scene: every node, light and material; the camera ``camera`` (a name or
    index; the first camera when None), or a framing of the bounds when the file has none.  The
    output keeps 640 pixels of width and takes its height from the camera's aspect ratio."""
    path = Path(path)
    scene = Scene(source=str(path), base_dir=path.parent, restrict_paths=restrict_paths)
    scene.materials = {}

    def fail(field, message):
        raise InputError(str(path), field, message)
    imp = import_gltf(path.name, path, fail, shown=show_path(path))
    scene.objects, scene.materials, scene.lights = imp.objects, imp.materials, imp.lights
    scene.materials.setdefault("default", Material())
    scene.warnings = list(imp.warnings)
    if imp.cameras or camera is not None:
        scene.camera, aspect = pick_camera(imp, camera, lambda m: fail("--camera", m))
        if scene.camera.type == "orthographic":
            scene.viewer = "infinite"         # V is the view direction everywhere, as in a parallel projection
        if aspect:
            scene.output.height = max(1, round(scene.output.width / float(aspect)))
    else:
        scene.camera = Camera(eye=(0.0, 0.0, 1.0), target=(0.0, 0.0, 0.0), frame=True)
    _scene_extras(scene, imp.js, path, fail)
    if validate:
        scene.validate()
    return scene
