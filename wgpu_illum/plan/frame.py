"""From a Scene to the arrays the GPU reads (and the reference re-reads): the frame plan.

Everything here is CPU work in float64 that ends in the structured arrays of ``layout.py``:
lights moved to eye space, per-object model-view and normal matrices, materials.  The renderer
uploads these bytes; the image-level reference (``reference/image.py``) shades from the very same
records, so both sides start from identical float32 inputs.

:func:`make_plan` works in two steps: :func:`load_assets` reads and checks every file the scene
names (meshes, images, environment maps) and generates light-map uvs, through an
:class:`~wgpu_illum.plan.assets.AssetCache`; the records are then built from what it loaded,
without touching a file.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, replace

import numpy as np

from wgpu_illum.core import camera as cam
from wgpu_illum.core.geometry import bounding_sphere
from wgpu_illum.core import layout
from wgpu_illum.core import enums
from wgpu_illum.core.constants import ATTEN_DENOM_MIN
from wgpu_illum.core.enums import ENV_COMBINES, LIGHTMAP_MODES, SPECULAR_MODELS, VIEWER_MODES, WRAP_MODES
from wgpu_illum.core.errors import InputError
from wgpu_illum.images.read import TEXEL_RANGES
from wgpu_illum.mesh.data import MAX_TRIANGLES, MeshData
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.framing import framed_camera
from wgpu_illum.plan.maps import BumpPlan, DisplacementPlan, EmissionMapPlan, EnvPlan, LightMapPlan, TexturePlan
from wgpu_illum.scene.model import DirectionalLight, Material, Scene, SpotLight
from wgpu_illum.scene.validate import raster_reflectances


@dataclass
class ObjectPlan:
    index: int
    name: str
    mesh: MeshData                 # winding already reversed for mirrored transforms
    mesh_key: tuple
    shading: str
    specular_model: str
    model_view: np.ndarray         # (4, 4) float64
    record: np.ndarray             # () Object record (float32 matrices as uploaded)
    model: np.ndarray | None = None   # (4, 4) float64 object -> world (the shadow rays' scene)
    culled: list = field(default_factory=list)       # light indices culled for this object
    auto_predicted: float | None = None   # shading = "auto": the predicted Gouraud error (auto.py)
    texture: TexturePlan | None = None    # base-colour map
    env: EnvPlan | None = None            # cube environment map
    bump: BumpPlan | None = None          # bump / normal map
    displace: DisplacementPlan | None = None   # displacement map (applied by the renderer)
    lightmap: LightMapPlan | None = None  # light map
    emission_map: EmissionMapPlan | None = None   # emission map (on the mesh uvs)
    cull_error: float = 0.0        # upper bound of what the culled lights could have added
    cull_back: bool = False        # draw with cull_mode "back" (exact for this object; see backface_cullable)
    # the ray tracer's (method = "raytrace"): mirror reflectance, transmittance, index of refraction
    k_r: np.ndarray = field(default_factory=lambda: np.zeros(3))
    k_t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ior: float = 1.5

    @property
    def mv32(self) -> np.ndarray:
        """The model-view as the GPU sees it (float32 values, row-major (4, 4))."""
        return self.record["model_view"].T.astype(np.float64)

    @property
    def nm32(self) -> np.ndarray:
        return self.record["normal_matrix"].T[:3, :3].astype(np.float64)


@dataclass
class FramePlan:
    width: int
    height: int
    samples: int
    background: tuple
    view: np.ndarray               # (4, 4) float64 world -> eye
    projection: np.ndarray         # (4, 4) float64
    frame: np.ndarray              # () Frame record
    lights: np.ndarray             # (k,) Light records
    objects: list = field(default_factory=list)
    light_indices: np.ndarray | None = None   # (sum of counts,) uint32 when light culling is on
    light_cull: float | None = None
    background_env: EnvPlan | None = None     # the environment drawn as the background
    camera: object = None                      # the scene's Camera as drawn (camera.frame resolved)
    method: str = "raster"                    # "raytrace": gpu/raytrace.py
    max_depth: int = 4                        # the ray tracer's bounces after the primary ray
    rt_samples: int = 1                       # the ray tracer's primary rays per pixel
    source: str | None = None                 # the scene's file (for messages)

    @property
    def light_kinds(self) -> set:
        return {int(k) for k in self.lights["kind"]}

    @property
    def shadow_lights(self) -> list[int]:
        """The indices of the lights that cast shadows (their records' shadow_samples > 0)."""
        return [i for i, n in enumerate(self.lights["shadow_samples"]) if int(n) > 0]

    @property
    def eye_to_world(self) -> np.ndarray:
        """(4, 4) float64: eye -> world as the GPU reads it (Frame.eye_to_world, float32 values)."""
        return self.frame["eye_to_world"].T.astype(np.float64)


def _rgb(v) -> np.ndarray:
    return np.broadcast_to(np.asarray(v, dtype=np.float64), (3,))


def cos_degrees(deg: float) -> float:
    """cos of an angle in degrees, exact at 0, 60, 90, 120 and 180 (math.cos(math.radians(90)) is
    6e-17, which would put a point on a 90-degree cone's rim outside the cone)."""
    exact = {0.0: 1.0, 60.0: 0.5, 90.0: 0.0, 120.0: -0.5, 180.0: -1.0}
    deg = float(deg)
    return exact.get(deg, math.cos(math.radians(deg)))


def shadow_fields(light) -> tuple[float, int]:
    """(radius, shadow_samples) of a light's record: (0, 0) without shadows (no ray is cast), one
    ray to a point or a directional light, shadow_samples rays to a sphere light (radius > 0)."""
    if not getattr(light, "shadows", False):
        return 0.0, 0
    radius = getattr(light, "radius", None)
    if radius is None:
        return 0.0, 1
    return float(radius), int(light.shadow_samples)


def light_records(scene: Scene, view: np.ndarray) -> np.ndarray:
    """The scene's lights as eye-space Light records (see layout.STRUCTS['Light'])."""
    recs = layout.zeros("Light", len(scene.lights))
    r3 = view[:3, :3]
    for i, light in enumerate(scene.lights):
        rec = recs[i]
        base = _rgb(light.color) * float(light.intensity)
        rec["diffuse"] = base if light.diffuse is None else _rgb(light.diffuse)
        rec["specular"] = base if light.specular is None else _rgb(light.specular)
        rec["ambient"] = _rgb(light.ambient)
        rec["attenuation"] = _rgb(light.attenuation)
        rec["cos_cutoff"] = -1.0
        rec["radius"], rec["shadow_samples"] = shadow_fields(light)
        if isinstance(light, DirectionalLight):
            rec["kind"] = enums.LIGHT_DIRECTIONAL
            d = r3 @ np.asarray(light.direction, dtype=np.float64)
            rec["direction"] = -d / np.linalg.norm(d)      # towards the light
            rec["attenuation"] = (1.0, 0.0, 0.0)
        else:
            rec["position"] = (view @ np.append(np.asarray(light.position, dtype=np.float64), 1.0))[:3]
            rec["kind"] = enums.LIGHT_POINT
            rec["range"] = 0.0 if light.range is None else float(light.range)   # 0: none
            if isinstance(light, SpotLight) and float(light.cutoff) < 180.0:
                d = r3 @ np.asarray(light.direction, dtype=np.float64)
                rec["kind"] = enums.LIGHT_SPOT
                rec["direction"] = d / np.linalg.norm(d)
                # cos(theta_l) in float64 on the CPU: WGSL's cos may be off by 4.9e-4
                rec["cos_cutoff"] = cos_degrees(light.cutoff)
                rec["spot_exponent"] = float(light.exponent)
    return recs


def material_record(m: Material) -> np.ndarray:
    rec = layout.zeros("Material")
    rec["k_a"], rec["k_d"], rec["k_s"] = _rgb(m.k_a), _rgb(m.k_d), _rgb(m.k_s)
    rec["emission"] = _rgb(m.emission)
    rec["n_s"] = float(m.n_s)
    rec["specular_model"] = SPECULAR_MODELS[m.specular_model]
    return rec


def pixels_per_triangle(obj: ObjectPlan, plan: "FramePlan") -> float:
    """A rough count of the pixels each of ``obj``'s drawn triangles covers: the screen rectangle
    around its projected bounding box, clipped to the frame, over its triangles (half of them
    where back faces are culled).  Where a corner lies behind the eye the whole frame counts.
    For speed choices only (the renderer's FLAT_MIN_PIXELS_PER_TRIANGLE), never for the image."""
    lo, hi = obj.mesh.bounds()
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    clip = corners @ (plan.projection @ obj.model_view).T
    w = clip[:, 3]
    if not np.all(np.isfinite(clip)) or np.any(w <= 1e-9 * max(float(np.abs(w).max()), 1e-300)):
        area = float(plan.width * plan.height)
    else:
        ndc = np.clip(clip[:, :2] / w[:, None], -1.0, 1.0)
        span = ndc.max(0) - ndc.min(0)
        area = float(span[0] * 0.5 * plan.width * span[1] * 0.5 * plan.height)
    triangles = obj.mesh.faces.shape[0] * (0.5 if obj.cull_back else 1.0)
    return area / max(triangles, 1.0)


def backface_cullable(orientation: int, mirrored: bool, displaced: bool, model_view: np.ndarray,
                      projection: np.ndarray, mesh: MeshData) -> bool:
    """Whether culling this object's back faces cannot change the image.

    True when (1) the mesh as drawn bounds a solid with its faces outward (``closed_orientation``
    is +1, or -1 where a mirroring transform reversed the winding on upload, so that eye space
    sees it outward again), (2) it is not displaced on the GPU (a displaced mesh need not stay
    closed), and (3) its bounding sphere lies wholly beyond the near plane, so near clipping never
    opens it.  Then every ray from the eye that meets a back face met a front face of the same
    mesh first (the eye is outside the solid), and that front face wins the depth test: dropping
    the back faces changes no pixel, except where a back face tied a front face at a silhouette
    (depth rounding), where it makes the front face win as it should.  A mesh that passes through
    itself with an inside-out part is the one closed case this does not cover."""
    if displaced or orientation != (-1 if mirrored else 1):
        return False
    c, r = bounding_sphere(mesh, model_view)
    near_z = -projection[2, 3] / projection[2, 2]       # the near plane z_ndc = 0, in eye space
    margin = 1e-5 * (abs(c[2]) + r)                     # the float32 vertex transform, generously
    return bool(np.isfinite(r) and c[2] + r + margin < near_z)


def cull_lights(obj: ObjectPlan, lights: np.ndarray, threshold: float) -> tuple[list, list, float]:
    """Which lights can reach ``obj`` by more than ``threshold`` (absolute, linear units).

    A point or spot light's contribution anywhere on the object is at most
    f_rad(d_min) (max k_d max I_diff + max k_s max I_spec + max k_a max I_amb), with d_min the
    distance from the light to the object's bounding sphere (N.L, the specular base and f_ang are
    <= 1).  A spotlight whose cone misses the bounding sphere (by a margin of 1e-4 rad against
    rounding) contributes exactly 0.  Directional lights are kept.  Returns (kept, culled,
    error bound = the sum of the culled lights' maxima)."""
    c, r = bounding_sphere(obj.mesh, obj.model_view)
    m = obj.record["material"]
    kept, culled, err = [], [], 0.0
    for i, l in enumerate(lights):
        if int(l["kind"]) == enums.LIGHT_DIRECTIONAL:
            kept.append(i)
            continue
        to = c - l["position"].astype(np.float64)
        dist = float(np.linalg.norm(to))
        if int(l["kind"]) == enums.LIGHT_SPOT and dist > r:
            axis = l["direction"].astype(np.float64)
            theta_c = math.acos(max(-1.0, min(1.0, float(np.dot(axis, to)) / dist / np.linalg.norm(axis))))
            beta = math.asin(min(r / dist, 1.0))
            if theta_c - beta > math.acos(max(-1.0, min(1.0, float(l["cos_cutoff"])))) + 1e-4:
                culled.append(i)
                continue
        d = max(dist - r, 0.0)
        a = l["attenuation"].astype(np.float64)
        f = 1.0 / max(a[0] + a[1] * d + a[2] * d * d, ATTEN_DENOM_MIN)
        top = f * (float(m["k_d"].max()) * float(l["diffuse"].max()) + float(m["k_s"].max()) * float(l["specular"].max())
                   + float(m["k_a"].max()) * float(l["ambient"].max()))
        if top < threshold:
            culled.append(i)
            err += top
        else:
            kept.append(i)
    return kept, culled, err


def adaptive_level(mesh: MeshData, mv: np.ndarray, proj: np.ndarray, w: int, h: int, tol: float, max_level: int) -> int:
    """The smallest subdivision level (<= max_level) at which every edge of the mesh, split into
    2^level, projects to at most ``tol`` pixels in this view (edges behind the eye count as
    their length at the near plane's scale).  One level per object keeps shared edges identical."""
    p = mesh.positions.astype(np.float64) @ mv[:3, :3].T + mv[:3, 3]
    clip = p @ proj[:3, :3].T + proj[:3, 3]
    wc = np.maximum(p @ proj[3, :3] + proj[3, 3], 1e-6) if proj[3, 2] != 0 else np.ones(len(p))
    win = np.stack([clip[:, 0] / wc * 0.5 * w, clip[:, 1] / wc * 0.5 * h], -1)
    f = mesh.faces.astype(np.int64)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    longest = float(np.linalg.norm(win[e[:, 0]] - win[e[:, 1]], axis=1).max()) if len(e) else 0.0
    level = 0
    while level < max_level and longest / (1 << level) > tol:
        level += 1
    return level


def uvmap_record(t, mesh: MeshData) -> tuple[str, np.ndarray]:
    """("mesh" | "intermediate", UvMapping record) of a Texture on a mesh.  mapping = "mesh" on a
    mesh without uvs falls back to a spherical mapping (centroid O-mapping) around the mesh's
    bounding-box centre."""
    from wgpu_illum.core.enums import OMAPS, SURFACES
    rec = layout.zeros("UvMapping")
    mapping, omap, center, axis, up, size, radius = t.mapping, t.omap, t.center, t.axis, t.up, t.size, t.radius
    if mapping == "mesh":
        if mesh.uvs is not None:
            return "mesh", rec
        lo, hi = mesh.bounds()
        mapping, omap, center = "spherical", "centroid", tuple((lo + hi) / 2)
        axis, up, radius = (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), float(max(np.linalg.norm(hi - lo) / 2, 1e-6))
    w = np.asarray(axis, np.float64)
    w /= np.linalg.norm(w)
    u = np.asarray(up, np.float64)
    u = u - np.dot(u, w) * w
    u /= np.linalg.norm(u)
    rec["center"], rec["axis_u"], rec["axis_v"], rec["axis_w"] = center, u, np.cross(w, u), w
    rec["size"], rec["radius"] = float(size), float(radius)
    rec["surface"] = SURFACES[{"planar": "plane", "cylindrical": "cylinder", "spherical": "sphere", "box": "box"}[mapping]]
    rec["omap"] = OMAPS[omap]
    return "intermediate", rec



# --------------------------------------------------------------------------------------------
# Loading: every file the scene names, checked, before any record is built
# --------------------------------------------------------------------------------------------

@dataclass
class ObjectAssets:
    """What one scene object takes from files, checked: its mesh as drawn (with light-map uvs
    where it has a light map) and its maps."""

    mesh: MeshData
    mesh_key: tuple
    mirrored: bool                 # its transform mirrors (the mesh's winding is reversed)
    model: np.ndarray              # (4, 4) float64 object -> world
    uvmap: np.ndarray | None = None           # the texture's UvMapping record
    texture: TexturePlan | None = None
    env: EnvPlan | None = None
    bump: BumpPlan | None = None
    displace: DisplacementPlan | None = None  # level: the largest allowed (adaptive: see make_plan)
    lightmap: LightMapPlan | None = None
    emission_map: EmissionMapPlan | None = None


def load_assets(scene: Scene, assets: AssetCache, max_texture: int = 16384) -> tuple[list[ObjectAssets], EnvPlan | None]:
    """Load and check every file ``scene`` names: each object's mesh and maps (in object order,
    see :func:`load_object_assets`), then the background environment.  Raises InputError on the
    first bad one."""
    objects = [load_object_assets(scene, i, obj, assets, max_texture) for i, obj in enumerate(scene.objects)]
    background = None
    if getattr(scene, "background_env", None) is not None:
        bkey, bfaces, beq = assets.cube(scene, scene.background_env, "background_env", max_texture)
        background = EnvPlan(bkey, bfaces, beq, int(scene.background_env.size))
    return objects, background


def load_object_assets(scene: Scene, i: int, obj, assets: AssetCache, max_texture: int) -> ObjectAssets:
    """Scene object ``i``'s mesh (light-map uvs generated by xatlas where its material has a light
    map) and maps, loaded and checked in a fixed order: mesh, light map, texture, displacement,
    bump, environment."""
    src = scene.source or "<scene>"
    t = obj.transform
    model = cam.transform_matrix(t)
    mirrored = bool(np.linalg.det(model[:3, :3]) < 0)
    mesh, key = assets.mesh(scene, i, obj, mirrored)
    material = scene.materials[obj.material]
    uvt = getattr(getattr(material, "texture", None), "uv_transform", None)
    if uvt is not None and mesh.uvs is not None:        # KHR_texture_transform: the uvs mapped once, here
        m = np.asarray(uvt, dtype=np.float64).reshape(2, 3)
        uvs = (mesh.uvs.astype(np.float64) @ m[:, :2].T + m[:, 2]).astype(np.float32)
        mesh = MeshData(mesh.positions, mesh.normals, mesh.faces, uvs, mesh.normals_from_file, mesh.uvs2)
        key = key + ("uv_transform", tuple(float(x) for x in uvt))
    a = ObjectAssets(mesh, key, mirrored, model)
    lm = getattr(material, "lightmap", None)
    if lm is not None and getattr(obj, "displacement", None) is not None:
        raise InputError(src, f"objects[{i}].displacement", f"a displacement map and a light map (material "
                         f"'{obj.material}') on one object are not supported together (the subdivided mesh "
                         "has no light-map uvs)")
    if lm is not None:
        a.mesh, a.mesh_key = assets.lightmap_mesh(key, mesh, src, f"objects[{i}]")
        lkey, limg = assets.image(scene, f"materials.{obj.material}.lightmap.path", lm)
        a.lightmap = LightMapPlan(lkey + (a.mesh_key, lm.margin),
                                  assets.dilated(lkey, limg, a.mesh_key, a.mesh, lm.margin), lm.mode)
    t = getattr(material, "texture", None)
    if t is not None:
        ikey, img = assets.image(scene, f"materials.{obj.material}.texture.path", t)
        uv, a.uvmap = uvmap_record(t, a.mesh)
        a.texture = TexturePlan(ikey, img, t.filter, t.modulate, uv, (WRAP_MODES[t.wrap[0]], WRAP_MODES[t.wrap[1]]))
    if getattr(obj, "displacement", None) is not None:
        a.displace = _load_displacement(scene, i, obj.displacement, a.mesh, assets)
    if getattr(material, "bump", None) is not None:
        a.bump = _load_bump(scene, i, obj, material.bump, a.mesh, assets)
    em = getattr(material, "emission_map", None)
    if em is not None:
        if a.mesh.uvs is None:
            raise InputError(src, f"materials.{obj.material}.emission_map", f"needs mesh uvs: objects[{i}]'s mesh "
                             "has none (primitives and glTF TEXCOORD_0 have them)")
        ekey, eimg = assets.image(scene, f"materials.{obj.material}.emission_map.path", em)
        a.emission_map = EmissionMapPlan(ekey, eimg, (WRAP_MODES[em.wrap[0]], WRAP_MODES[em.wrap[1]]))
    e = getattr(material, "env", None)
    if e is not None:
        if obj.shading != "phong":
            raise InputError(src, f"objects[{i}].shading", "an environment map needs shading = 'phong' "
                             f"(per-vertex reflections smear it; material '{obj.material}') (got {obj.shading!r})")
        ekey, faces, eq = assets.cube(scene, e, f"materials.{obj.material}.env", max_texture)
        a.env = EnvPlan(ekey, faces, eq, int(e.size))
    _check_multiplying_maps(src, obj.material, material, a, assets)
    return a


def _check_multiplying_maps(src: str, name: str, material: Material, a: ObjectAssets, assets: AssetCache) -> None:
    """The maps that multiply the lit colour (the base texture; a light map in "multiply" mode with
    its intensity; an environment with combine = "multiply") must together stay within the factor
    a base texel may have (images.read.TEXEL_RANGES["texture"]: the lit sum at every scene cap times
    it stays finite in f32), or the output could overflow to Inf."""
    factors = []
    if a.texture is not None:
        factors.append(("texture", assets.largest_colour(a.texture.key, a.texture.image)))
    if a.lightmap is not None and a.lightmap.mode == "multiply":
        factors.append(("light map x intensity",
                        assets.largest_colour(a.lightmap.key, a.lightmap.image) * float(material.lightmap.intensity)))
    if a.env is not None and material.env.combine == "multiply" and material.env.reflectivity > 0:
        img = a.env.faces if a.env.faces is not None else a.env.equirect
        factors.append(("environment", max(assets.largest_colour(a.env.key, img), 1.0)))
    budget = TEXEL_RANGES["texture"][1]
    product = float(np.prod([f for _, f in factors])) if factors else 1.0
    if product > budget:
        parts = " x ".join(f"{k} {v:.6g}" for k, v in factors)
        raise InputError(src, f"materials.{name}", f"the maps that multiply the lit colour reach {product:.6g} "
                         f"together ({parts}); at most {budget:g} keeps the output finite")


def _load_displacement(scene: Scene, i: int, dm, mesh: MeshData, assets: AssetCache) -> DisplacementPlan:
    """A displacement map's image, once the mesh has uvs and its largest level stays within
    MAX_TRIANGLES."""
    src = scene.source or "<scene>"
    if mesh.uvs is None:
        raise InputError(src, f"objects[{i}].displacement", "a displacement map needs mesh uvs, "
                         "and this mesh has none")
    n = 1 << int(dm.level)
    if mesh.faces.shape[0] * n * n > MAX_TRIANGLES:
        raise InputError(src, f"objects[{i}].displacement.level", f"{mesh.faces.shape[0]} triangles x 4^{dm.level} "
                         f"= {mesh.faces.shape[0] * n * n} exceeds {MAX_TRIANGLES} (lower the level)")
    dkey, dimg = assets.image(scene, f"objects[{i}].displacement.path", dm)
    return DisplacementPlan(dkey, dimg, float(dm.scale), int(dm.level))


def _load_bump(scene: Scene, i: int, obj, bm, mesh: MeshData, assets: AssetCache) -> BumpPlan:
    """A bump or normal map's image, once the object is Phong-shaded and its mesh has uvs."""
    src = scene.source or "<scene>"
    bfield = f"materials.{obj.material}.bump"
    if obj.shading != "phong":
        raise InputError(src, f"objects[{i}].shading", "a bump or normal map needs shading = 'phong' "
                         f"(a per-vertex normal perturbation is lost; material '{obj.material}') (got {obj.shading!r})")
    if mesh.uvs is None:
        raise InputError(src, f"objects[{i}].mesh", f"{bfield} needs mesh uvs to build the tangent "
                         "frame, and this mesh has none")
    bkey, bimg = assets.image(scene, f"{bfield}.path", bm)
    return BumpPlan(bkey, bimg, bm.kind)


# --------------------------------------------------------------------------------------------
# The plan: records from what load_assets loaded
# --------------------------------------------------------------------------------------------

def make_plan(scene: Scene, assets: AssetCache, max_texture: int = 16384, light_cull: float | None = None,
              cull_backfaces: bool = True) -> FramePlan:
    """Validate ``scene``, load its files (:func:`load_assets`) and turn it into GPU records.
    Raises InputError before any GPU work.
    cull_backfaces: let objects for which :func:`backface_cullable` holds draw front faces only.
    The two halves, :func:`prepare_scene` and :func:`assemble_plan`, are what plan/cache.py's
    PlanCache reuses apart."""
    scene, loaded, background = prepare_scene(scene, assets, max_texture)
    return assemble_plan(scene, loaded, background, assets, light_cull, cull_backfaces)


def prepare_scene(scene: Scene, assets: AssetCache, max_texture: int = 16384):
    """make_plan's first half: the scene validated (after its [[gltf]] imports), its raster
    reflectances and output size checked, its files loaded (:func:`load_assets`).  Returns
    (scene as planned, the objects' ObjectAssets, the background EnvPlan)."""
    if getattr(scene, "gltf", None):      # [[gltf]] imports of a scene built in code (load_scene expands its own)
        from wgpu_illum.scene.gltf import expand_imports
        scene = copy.deepcopy(scene)
        expand_imports(scene)
    scene.validate()
    raster_reflectances(scene)
    out = scene.output
    src = scene.source or "<scene>"
    for name in ("width", "height"):
        if getattr(out, name) > max_texture:
            raise InputError(src, f"output.{name}", f"must be <= {max_texture}, the device's maximum "
                             f"texture size (got {getattr(out, name)})")
    loaded, background = load_assets(scene, assets, max_texture)
    return scene, loaded, background


def assemble_plan(scene: Scene, loaded: list, background, assets: AssetCache, light_cull: float | None = None,
                  cull_backfaces: bool = True) -> FramePlan:
    """make_plan's second half: from a scene :func:`prepare_scene` checked and loaded, the camera
    (framed where camera.frame), the Frame record, the lights and each object's records."""
    src = scene.source or "<scene>"
    out = scene.output
    if getattr(scene.camera, "frame", False):
        scene = copy.copy(scene)
        scene.camera = framed_camera(scene.camera, out.width / out.height, [(a.mesh, a.model) for a in loaded])
    plan = _frame_plan(scene)
    plan.method, plan.source = scene.method, scene.source
    plan.max_depth, plan.rt_samples = int(scene.raytrace.max_depth), int(scene.raytrace.samples)
    plan.background_env = background
    for i, a in enumerate(loaded):
        plan.objects.append(_object_plan(scene, i, a, plan, assets, cull_backfaces))
    if light_cull is not None:
        if not (light_cull >= 0 and math.isfinite(light_cull)):
            raise InputError(src, "light_cull", f"must be a finite number >= 0 (got {light_cull})")
        plan.light_cull = float(light_cull)
        indices = []
        for o in plan.objects:
            kept, o.culled, o.cull_error = cull_lights(o, plan.lights, light_cull)
            o.record["light_offset"] = len(indices)
            o.record["light_count"] = len(kept)
            indices += kept
        plan.light_indices = np.asarray(indices + [0], dtype=np.uint32)
    return plan


def _frame_plan(scene: Scene) -> FramePlan:
    """The camera, the Frame record and the lights of ``scene``, with no objects yet."""
    out = scene.output
    c = scene.camera
    aspect = out.width / out.height
    view = cam.look_at(c.eye, c.target, c.up)
    if c.type == "orthographic":
        proj = cam.orthographic(c.height, aspect, c.near, c.far)
    else:
        proj = cam.perspective(c.fov_y, aspect, c.near, c.far)
    frame = layout.zeros("Frame")
    frame["projection"] = proj.T
    e2w = np.eye(4)
    e2w[:3, :3] = view[:3, :3].T                  # the inverse of the view's rotation
    e2w[:3, 3] = np.asarray(c.eye, dtype=np.float64)   # and the eye (look_at's view is rigid)
    frame["eye_to_world"] = e2w.T
    frame["ambient"] = _rgb(scene.ambient)
    frame["num_lights"] = len(scene.lights)
    frame["viewer"] = VIEWER_MODES[scene.viewer]
    return FramePlan(out.width, out.height, out.samples, tuple(out.background), view, proj, frame,
                     light_records(scene, view), camera=c)


def _object_plan(scene: Scene, i: int, a: ObjectAssets, plan: FramePlan, assets: AssetCache,
                 cull_backfaces: bool) -> ObjectPlan:
    """Scene object ``i`` as an ObjectPlan: its Object record, maps, shading and culling."""
    obj = scene.objects[i]
    mesh, key, proj = a.mesh, a.mesh_key, plan.projection
    mv = plan.view @ a.model                 # float64: large world coordinates cancel here
    rec = layout.zeros("Object")
    rec["model_view"] = mv.T
    nm = np.eye(4)
    nm[:3, :3] = cam.normal_matrix(mv)
    rec["normal_matrix"] = nm.T
    material = scene.materials[obj.material]
    rec["material"] = material_record(material)
    rec["object_id"] = i
    rec["num_vertices"] = mesh.positions.shape[0]
    rec["num_faces"] = mesh.faces.shape[0]
    op = ObjectPlan(i, obj.name or f"objects[{i}]", mesh, key, obj.shading, material.specular_model, mv, rec,
                    model=a.model, texture=a.texture, env=a.env, bump=a.bump, displace=a.displace, lightmap=a.lightmap,
                    emission_map=a.emission_map)
    op.k_r, op.k_t = _rgb(getattr(material, "k_r", 0.0)).copy(), _rgb(getattr(material, "k_t", 0.0)).copy()
    op.ior = float(getattr(material, "ior", 1.5))
    _map_records(rec, material, a)
    dm = getattr(obj, "displacement", None)
    if dm is not None and dm.adaptive:
        level = adaptive_level(mesh, mv, proj, plan.width, plan.height, float(dm.tolerance), a.displace.level)
        op.displace = replace(a.displace, level=level)
    if obj.shading == "auto":
        from wgpu_illum.plan.auto import DEFAULT_BUDGET, choose
        budget = getattr(scene, "auto_error", None)
        op.shading, op.auto_predicted = choose(op, plan.lights, plan.frame,
                                               DEFAULT_BUDGET if budget is None else float(budget),
                                               assets.spread(key, mesh))
    if cull_backfaces:
        op.cull_back = backface_cullable(assets.orientation(op.mesh_key, op.mesh), a.mirrored,
                                         op.displace is not None, mv, proj, op.mesh)
    return op


def _map_records(rec: np.ndarray, material: Material, a: ObjectAssets) -> None:
    """The Object record's fields of the material's light map, texture, bump and environment."""
    lm = getattr(material, "lightmap", None)
    if lm is not None:
        rec["lightmap_mode"] = LIGHTMAP_MODES[lm.mode]
        rec["lightmap_intensity"] = float(lm.intensity)
        rec["lightmap_no_diffuse"] = 0 if lm.lights_diffuse else 1
    if a.emission_map is not None:
        rec["emission_wrap_u"], rec["emission_wrap_v"] = a.emission_map.wrap
    if a.texture is not None:
        rec["uvmap"] = a.uvmap
        rec["tex_wrap_u"], rec["tex_wrap_v"] = a.texture.wrap
    if a.bump is not None:
        rec["bump_scale"] = float(material.bump.scale)
    if a.env is not None:
        e = material.env
        rec["env_combine"] = ENV_COMBINES[e.combine]
        rec["env_reflectivity"] = float(e.reflectivity)
        rec["env_refraction"] = float(e.refraction)
