"""The one declaration of the scene file format: every section, its fields, what each allows, what it means.

From this table come the reader's field set (an unknown field is refused with "did you mean"), the
validator's ranges and allowed values (scene/validate.py), the field tables of docs/scene-format.md
and the JSON Schema (scene/schema.py, ``wgpu-illum schema``).  Defaults are the dataclasses' own
(scene/model.py).  What a single field cannot say - checks between fields, such as "target must
differ from eye" - is listed per section as ``cross`` (its doc text) and done by the named
cross-field checks of scene/validate.py.

Imports only the core (the choices shared with WGSL come from core/enums.py).
"""

from __future__ import annotations

from dataclasses import dataclass

from wgpu_illum.core import enums
from wgpu_illum.core.constants import SHADOW_SAMPLES_MAX
from wgpu_illum.core.enums import COLORSPACES, NORMAL_MODES

SHADING_MODES = ("flat", "gouraud", "phong", "auto")     # auto: Gouraud or Phong per object (plan/auto.py)
TEXTURE_FILTERS = ("nearest", "linear", "trilinear")
TEXTURE_WRAPS = tuple(enums.WRAP_MODES)
TEXTURE_MODULATES = ("kd", "kd+ka")
UV_MAPPINGS = ("mesh", "planar", "cylindrical", "spherical", "box")
UV_OMAPS = tuple(enums.OMAPS)
SPECULAR_MODELS = tuple(enums.SPECULAR_MODELS)
PRIMITIVE_KINDS = ("sphere", "plane", "box", "cylinder", "torus")
VIEWER_MODES = tuple(enums.VIEWER_MODES)
CAMERA_TYPES = ("perspective", "orthographic")
LIGHT_TYPES = tuple(enums.LIGHT_KINDS)
BUMP_KINDS = ("height", "normal")
LIGHTMAP_MODES = tuple(enums.LIGHTMAP_MODES)
ENV_COMBINE_MODES = tuple(enums.ENV_COMBINES)
MSAA_SAMPLES = (1, 4)
RENDER_METHODS = ("raster", "raytrace")
RAYTRACE_DEPTH_MAX = 16
RAYTRACE_SAMPLES_MAX = 256
IOR_MAX = 4.0
BAKE_MODES = ("indirect", "all")
MAX_BOUNCES = 64

MAX_IMAGE_SIZE = 16384
MAX_COORDINATE = 1e30
MIN_LENGTH = 1e-30
MAX_RADIANCE = 1e9
MAX_LIGHTS = 1024
MAX_OBJECTS = 4096
MAX_SHININESS = 10000.0
MAX_SPOT_EXPONENT = 1000.0
MAX_GLTF_IMPORTS = 64


# ------------------------------------------------------------------------------------------------
# What a field allows
# ------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Number:
    """A finite number in [lo, hi] (``lo_open``: > lo).  ``split``: one message per bound
    ("must be >= lo", "must be <= hi") instead of "must be in [lo, hi]"; ``also``: one more value
    allowed outside the interval (the spot cutoff's 180), ``also_note`` says what it means."""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    split: bool = False
    unit: str = ""
    also: float | None = None
    also_note: str = ""


@dataclass(frozen=True)
class Integer:
    """An integer in [lo, hi], or one of ``choices``; ``also``: one string allowed besides (the
    bake's bounces = "converge"), ``also_note`` says what it means."""
    lo: int | None = None
    hi: int | None = None
    choices: tuple = ()
    also: str | None = None
    also_note: str = ""


@dataclass(frozen=True)
class Vector:
    """``n`` finite numbers (``what`` names them), each in [lo, hi] when given; ``label`` starts the
    range message ("components must be in ...", with ``split`` the upper bound's; ``lo_label`` the lower's).  ``colour``: a single number means grey; ``n_min``:
    fewer numbers allowed (background [r, g, b] means alpha 1)."""
    n: int = 3
    what: str = "3 numbers [x, y, z]"
    lo: float | None = None
    hi: float | None = None
    split: bool = False
    label: str = "components"
    lo_label: str = ""
    colour: bool = False
    n_min: int | None = None


@dataclass(frozen=True)
class Direction:
    """3 numbers, not all zero, of length in [MIN_LENGTH, MAX_COORDINATE]."""


@dataclass(frozen=True)
class Scale:
    """A number (uniform) or 3 numbers, each non-zero with a magnitude in [MIN_LENGTH, MAX_COORDINATE]."""


@dataclass(frozen=True)
class Choice:
    choices: tuple


@dataclass(frozen=True)
class Choices:
    """``n`` values, each one of ``choices``."""
    choices: tuple
    n: int
    what: str


@dataclass(frozen=True)
class Path:
    """A non-empty file path (see scene/paths.py); ``n``: a list of exactly ``n`` of them."""
    n: int | None = None
    what: str = ""


@dataclass(frozen=True)
class Text:
    """Any string."""


@dataclass(frozen=True)
class Flag:
    """true or false."""


@dataclass(frozen=True)
class Table:
    """A nested section (by its key in SECTIONS)."""
    section: str


@dataclass(frozen=True)
class Tables:
    """An array of sections (``by_type``: the light sections, picked by their ``type``) of at most
    ``max_count``, or (``named``) a table of named sections."""
    section: str | None = None
    by_type: tuple = ()
    max_count: int | None = None
    what: str = ""
    named: bool = False


@dataclass(frozen=True)
class PrimitiveSpec:
    """A kind name, or a table with ``kind`` and that kind's parameters (checked by the mesh module)."""
    kinds: tuple = PRIMITIVE_KINDS


Spec = (Number | Integer | Vector | Direction | Scale | Choice | Choices | Path | Text | Flag | Table | Tables
        | PrimitiveSpec)


@dataclass(frozen=True)
class Field:
    """One field: its name, what it allows, and its documentation.  ``optional``: may be absent
    (None) with no default value; ``allowed``: extra text for the doc's "Allowed" column (the
    cross-field part of it); ``type_doc`` / ``default_doc``: the doc's wording where the generated
    one would not say it."""
    name: str
    spec: Spec
    meaning: str = ""
    optional: bool = False
    allowed: str = ""
    type_doc: str = ""
    default_doc: str = ""


@dataclass(frozen=True)
class Section:
    """A table of the file and the dataclass it becomes.  ``one_of``: exactly one of these fields
    must be given; ``cross``: the cross-field checks (scene/validate.py), in words; ``tag``: the
    ``type`` value of a light section."""
    cls: str
    fields: tuple
    one_of: tuple = ()
    cross: tuple = ()
    tag: str | None = None


_COLOUR = Vector(what="3 numbers [r, g, b]", lo=0, hi=MAX_RADIANCE, split=True, colour=True)
_POSITION = Vector(lo=-MAX_COORDINATE, hi=MAX_COORDINATE)
_COLORSPACE = Choice(COLORSPACES)
_AS_TEXTURES = "as for textures"


def _colour(name: str, meaning: str, **kw) -> Field:
    return Field(name, _COLOUR, meaning, **kw)


_LIGHT = (
    _colour("color", "the light's colour I_l"),
    Field("intensity", Number(0, MAX_RADIANCE, split=True), "multiplies `color`"),
    Field("attenuation", Vector(what="3 numbers [a0, a1, a2]", lo=0, hi=MAX_COORDINATE, split=True,
                                label="a0, a1, a2", lo_label="a0, a1, a2"),
          "radial attenuation f_rad(d) = 1 / (a0 + a1 d + a2 d^2) (OpenGL's constant, linear, quadratic "
          "attenuation); d in scene units", allowed="a0 + a1 + a2 > 0", type_doc="3 numbers `[a0, a1, a2]`",
          default_doc="`[1, 0, 0]` (none)"),
    _colour("ambient", "the light's ambient part I_l,amb (OpenGL `GL_AMBIENT`), times k_a, f_rad and f_ang; "
            "not scaled by `intensity`"),
    _colour("diffuse", "I_l,diff, a separate diffuse colour (OpenGL `GL_DIFFUSE`); when given it replaces "
            "`color` x `intensity` for the diffuse term", optional=True, default_doc="`color` x `intensity`"),
    _colour("specular", "I_l,spec, a separate specular colour (OpenGL `GL_SPECULAR`); when given it replaces "
            "`color` x `intensity` for the specular term", optional=True, default_doc="`color` x `intensity`"),
)
_LIGHT = _LIGHT + (
    Field("shadows", Flag(), "cast shadows: each shaded point's visibility V_l of the light (a ray cast against "
          "every object of the scene) multiplies f_rad f_ang (I_diff + I_spec); ambient and emission are not "
          "shadowed. Per fragment for Phong objects, per vertex for Gouraud (the classic per-vertex shadow, with "
          "its artefacts), per face for flat; directional lights cast rays to infinity, spotlights only inside "
          "their cone"),
)
_SPHERE_LIGHT = (
    Field("radius", Number(0, MAX_COORDINATE, lo_open=True, split=True), "with `shadows`: a sphere light of this "
          "radius, for soft shadows: V_l is the fraction of `shadow_samples` rays, to a fixed stratified pattern on "
          "the disk of the sphere facing the point (core/geometry.py: disk_sample), that reach it. The shading "
          "itself stays the point light's", optional=True, default_doc="none (a point: hard shadows)"),
    Field("shadow_samples", Integer(1, SHADOW_SAMPLES_MAX), "rays per shaded point to a sphere light (`radius`); "
          "a point light casts one"),
)
_TYPE = Field("type", Choice(LIGHT_TYPES), "the kind of light (required)")
_POSITION_FIELD = Field("position", _POSITION, "world-space position")
_ATTENUATION_CHECK = "a0 + a1 + a2 > 0"
_RANGE_FIELD = Field("range", Number(0, MAX_COORDINATE, lo_open=True),
                     "glTF's range (KHR_lights_punctual): f_rad is multiplied by the window "
                     "clamp(1 - (d / range)^4, 0, 1)^2, which falls smoothly to 0 at d = range",
                     optional=True, default_doc="none (no window)")

#: Every section of the file, by key: "scene" is the top level; "light" the fields every light
#: type has, "point" / "directional" / "spot" what each adds.
SECTIONS: dict[str, Section] = {
    "scene": Section("Scene", (
        _colour("ambient", "global ambient light I_a (OpenGL `GL_LIGHT_MODEL_AMBIENT`)"),
        Field("viewer", Choice(VIEWER_MODES),
              "`\"local\"`: V points from P to the eye (`GL_LIGHT_MODEL_LOCAL_VIEWER` = true). `\"infinite\"`: "
              "V is the constant +z of eye space (OpenGL's default; cheaper, highlights do not move across "
              "flat faces)"),
        Field("background_env", Table("env"),
              "draw this cube map as the background, along each pixel's view ray (combine, reflectivity and "
              "refraction are not used)", optional=True),
        Field("auto_error", Number(0), "for objects with `shading = \"auto\"`: the error budget (linear units) a "
              "Gouraud object must stay under by the estimate of `wgpu_illum/plan/auto.py`, else it is drawn "
              "Phong", optional=True, default_doc="`1/255`"),
        Field("method", Choice(RENDER_METHODS), "`\"raster\"`: the rasteriser (every shading mode); `\"raytrace\"`: "
              "a Whitted ray tracer in compute (gpu/raytrace.py): the model of `shading = \"phong\"` at each ray's "
              "hit, shadow rays for the lights with `shadows`, mirror reflection (`k_r`) and refraction (`k_t`, "
              "`ior`) to `raytrace.max_depth`, the background for rays that escape"),
        Field("raytrace", Table("raytrace"), "the ray tracer's settings (`method = \"raytrace\"`)",
              default_doc="see below"),
        Field("output", Table("output"), "image size, background, MSAA", default_doc="see below"),
        Field("camera", Table("camera"), "the view", default_doc="see below"),
        Field("lights", Tables(by_type=("point", "directional", "spot"), max_count=MAX_LIGHTS, what="lights"),
              "the light sources, in order", default_doc="`[]` (no lights)"),
        Field("materials", Tables("material", named=True, what="materials"),
              "named materials; `default` is added when not given", default_doc="`{default = {}}`"),
        Field("objects", Tables("object", max_count=MAX_OBJECTS, what="objects"), "the things drawn",
              default_doc="`[]`"),
        Field("gltf", Tables("gltf", max_count=MAX_GLTF_IMPORTS, what="glTF imports"),
              "glTF files pulled in as objects (and, when asked, lights and a camera) when the file is read; "
              "see docs/gltf.md", default_doc="`[]`"),
        Field("bake", Table("bake"), "light-map baking (`wgpu-illum bake`), see below; the renderer ignores it",
              optional=True),
    )),
    "gltf": Section("GltfImport", (
        Field("path", Path(), "a `.gltf` or `.glb` file, relative to the scene file's folder; its buffers and "
              "images through the same path rules", default_doc="required"),
        Field("lights", Flag(), "also add its `KHR_lights_punctual` lights"),
        Field("camera", Text(), "also take this camera (a name, or an index such as `\"0\"`) as the scene's "
              "camera", optional=True, default_doc="none (the scene's camera)"),
    )),
    "output": Section("Output", (
        Field("width", Integer(1, MAX_IMAGE_SIZE), "image width in pixels",
              allowed="and the device's max texture size"),
        Field("height", Integer(1, MAX_IMAGE_SIZE), "image height in pixels",
              allowed="and the device's max texture size"),
        Field("background", Vector(4, "4 numbers [r, g, b, a]", 0, MAX_RADIANCE, split=True, n_min=3),
              "linear RGBA of pixels no object covers; with 3 numbers alpha is 1", type_doc="3 or 4 numbers"),
        Field("samples", Integer(choices=MSAA_SAMPLES), "MSAA samples per pixel (1 = no anti-aliasing)"),
    )),
    "raytrace": Section("Raytrace", (
        Field("max_depth", Integer(0, RAYTRACE_DEPTH_MAX), "bounces after the primary ray: a hit spawns a "
              "reflected ray (weight `k_r`) and a refracted one (weight `k_t`) while fewer than this many "
              "bounces led to it; 0: the primary hit only"),
        Field("samples", Integer(1, RAYTRACE_SAMPLES_MAX), "primary rays per pixel, averaged: 1 through the "
              "pixel centre; more stratified (one per row and column of an s x s grid of the pixel, jittered "
              "with a fixed seed: the same image each time). Escaping rays see `background_env` if given, else "
              "`output.background`"),
    )),
    "camera": Section("Camera", (
        Field("type", Choice(CAMERA_TYPES), "the projection"),
        Field("eye", _POSITION, "camera position (world space)", allowed="!= `target`"),
        Field("target", _POSITION, "the point looked at (centre of the image)", allowed="!= `eye`"),
        Field("up", Direction(), "which way is up in the image (need not be perpendicular to the view "
              "direction)", allowed="not parallel to `target - eye`"),
        Field("fov_y", Number(), "full vertical field of view; the horizontal one follows from width / height",
              allowed="(0, 180) degrees, perspective only", type_doc="number, degrees"),
        Field("height", Number(), "visible vertical extent in scene units; the width follows from the aspect "
              "ratio", allowed="[1e-30, 1e30], orthographic only"),
        Field("near", Number(-MAX_COORDINATE, MAX_COORDINATE), "distance from the eye to the near clipping "
              "plane", allowed="> 0 for perspective; < `far`"),
        Field("far", Number(-MAX_COORDINATE, MAX_COORDINATE), "distance to the far clipping plane",
              allowed="> `near`"),
        Field("frame", Flag(), "frame the scene's bounds: the view direction (target - eye) and `up` are kept, "
              "`target` becomes the centre of the objects' bounding sphere, the eye moves back until the "
              "sphere fits the field of view (orthographic: `height` fits it), and near / far enclose it"),
    ), cross=("`target` != `eye`, at a distance in [1e-30, 1e30]", "`up` not parallel to `target - eye`",
              "perspective: `fov_y` in (0, 180) degrees and `near` > 0",
              "orthographic: `height` in [1e-30, 1e30]", "`far` > `near`")),
    "light": Section("_LightBase", _LIGHT, cross=(_ATTENUATION_CHECK,)),
    "point": Section("PointLight", (_TYPE, *_LIGHT, _POSITION_FIELD, _RANGE_FIELD, *_SPHERE_LIGHT),
                     cross=(_ATTENUATION_CHECK,), tag="point"),
    "directional": Section("DirectionalLight", (
        _TYPE, *_LIGHT,
        Field("direction", Direction(), "the direction the light *travels* (from the light into the scene); "
              "L = -direction / \\|direction\\|. Need not be unit length"),
    ), cross=(_ATTENUATION_CHECK,), tag="directional"),
    "spot": Section("SpotLight", (
        _TYPE, *_LIGHT, _POSITION_FIELD,
        Field("direction", Direction(), "V_light, the cone axis, pointing away from the light. Need not be "
              "unit length"),
        Field("cutoff", Number(0, 90, unit=" degrees", also=180, also_note="no cone"),
              "theta_l, the half-angle of the cone: points with cos(alpha) = V_obj . V_light < cos(theta_l) get "
              "f_ang = 0. `180` means no cone: f_ang = 1 everywhere and `exponent` is ignored, as in OpenGL "
              "(the light acts as a point light)", type_doc="number, degrees"),
        Field("exponent", Number(0, MAX_SPOT_EXPONENT), "a_l: f_ang = (V_obj . V_light)^a_l inside the cone; 0 "
              "gives a hard-edged cone of uniform brightness, larger values concentrate the light towards the "
              "axis"),
        _RANGE_FIELD,
        *_SPHERE_LIGHT,
    ), cross=(_ATTENUATION_CHECK,), tag="spot"),
    "material": Section("Material", (
        _colour("k_a", "ambient reflectance: multiplies I_a and every I_l,amb"),
        _colour("k_d", "diffuse (Lambert) reflectance"),
        _colour("k_s", "specular reflectance (0: no highlight)"),
        Field("n_s", Number(0, MAX_SHININESS), "shininess, the specular exponent n_s; larger is a smaller, "
              "sharper highlight. Note that a Blinn-Phong highlight needs about 4x the Phong exponent to look "
              "the same size"),
        _colour("emission", "light the surface emits itself, added unlit (it does not illuminate other objects)"),
        Field("specular_model", Choice(SPECULAR_MODELS), "`\"phong\"`: (R . V)^n_s; `\"blinn\"`: Blinn-Phong "
              "(N . H)^n_s (OpenGL's model)"),
        _colour("k_r", "mirror reflectance: the weight of the reflected ray (`method = \"raytrace\"` only)"),
        _colour("k_t", "transmittance: the weight of the refracted ray (`method = \"raytrace\"` only); where "
                "Snell's law has no solution (total internal reflection) it goes to the reflected ray"),
        Field("ior", Number(1, IOR_MAX), "index of refraction of the object's inside (outside: 1); a ray "
              "entering bends by 1/ior, one leaving by ior (`method = \"raytrace\"`)"),
        Field("texture", Table("texture"), "a base-colour map, see below", optional=True),
        Field("env", Table("env"), "a cube environment map, see below", optional=True),
        Field("bump", Table("bump"), "a bump or normal map, see below", optional=True),
        Field("lightmap", Table("lightmap"), "a light map, see below", optional=True),
        Field("emission_map", Table("emission_map"), "an emission map (glTF's emissiveTexture), see below",
              optional=True),
    )),
    "texture": Section("Texture", (
        Field("path", Path(), "relative to the scene file's folder; size checked from the header (each side <= "
              "the device's maximum texture size)", allowed="PNG, JPEG, EXR, HDR (what OpenImageIO reads)",
              default_doc="required"),
        Field("colorspace", _COLORSPACE, "`\"auto\"`: 8/16-bit PNG/JPEG (and files tagged sRGB) are decoded "
              "from sRGB to linear, EXR/HDR are linear"),
        Field("filter", Choice(TEXTURE_FILTERS), "nearest texel, bilinear on level 0, or trilinear between mip "
              "levels (built on the GPU by a compute pass)"),
        Field("wrap", Choices(TEXTURE_WRAPS, 2, "2 wrap modes [u, v]"), "u and v addressing"),
        Field("modulate", Choice(TEXTURE_MODULATES), "which reflectances the texture multiplies"),
        Field("mapping", Choice(UV_MAPPINGS), "`\"mesh\"`: the mesh's uvs (primitives have them; a mesh without "
              "uvs falls back to a spherical mapping around its bounding box); the others generate uvs on the "
              "GPU, per fragment, from an intermediate surface (two-part mapping)"),
        Field("omap", Choice(UV_OMAPS), "which surface point a point P takes its texel from: along P's normal, "
              "along the intermediate surface's normal (orthographic for plane and box, radial for cylinder "
              "and sphere), or on the ray from the surface's centre through P"),
        Field("center", _POSITION, "the intermediate surface's centre, object space"),
        Field("axis", Direction(), "its w axis: the cylinder's and sphere's axis, the plane's normal"),
        Field("up", Direction(), "the u axis is `up` made perpendicular to `axis`; v = axis x u",
              allowed="not parallel to `axis`"),
        Field("size", Number(0, lo_open=True), "one texture tile: the plane's and the box's side, the "
              "cylinder's height"),
        Field("radius", Number(0, lo_open=True), "the cylinder's and sphere's radius, the box's half side (used "
              "by `object_normal` and `centroid`)"),
        Field("uv_transform", Vector(6, "6 numbers [a, b, c, d, e, f]", lo=-MAX_COORDINATE, hi=MAX_COORDINATE),
              "`mapping = \"mesh\"`: an affine map of the mesh's uvs, u' = a u + b v + c, v' = d u + e v + f "
              "(glTF's `KHR_texture_transform`); the object's bump map reads the same uvs", optional=True,
              allowed="`mapping = \"mesh\"`"),
    ), cross=("`up` not parallel to `axis`", "`uv_transform` only with `mapping = \"mesh\"`")),
    "bump": Section("BumpMap", (
        Field("path", Path(), "the height map (its red channel) or the normal map", default_doc="required"),
        Field("kind", Choice(BUMP_KINDS), "a height map or a tangent-space normal map"),
        Field("scale", Number(-1e6, 1e6), "the height's scale in uv-parameter units (height maps); the "
              "tangential part's scale (normal maps)"),
        Field("colorspace", _COLORSPACE, "heights and normals are data: linear by default"),
    )),
    "lightmap": Section("LightMap", (
        Field("path", Path(), "the light map (linear EXR/HDR, or sRGB PNG decoded to linear)",
              default_doc="required"),
        Field("mode", Choice(LIGHTMAP_MODES), "multiply: I' = I x intensity L (with k_a = 1 and an ambient of 1 "
              "the floor shows texture x light map, Quake's rule); add: I' = I + intensity k_d L"),
        Field("intensity", Number(0, 1e6), "scales the map"),
        Field("colorspace", _COLORSPACE, _AS_TEXTURES),
        Field("margin", Integer(0, 64), "dilation, in texels"),
        Field("lights_diffuse", Flag(), "`false`: the lights' diffuse term is left out on this object, the map "
              "holding its diffuse light (what `wgpu-illum bake` writes in mode `\"all\"`; the lights still give "
              "their specular and ambient terms, and their diffuse light to every other object)"),
    )),
    "emission_map": Section("EmissionMap", (
        Field("path", Path(), "the map; `emission` x its texel is the emission at each fragment (glTF's "
              "emissiveFactor x emissiveTexture), on the mesh's uvs, bilinear on level 0, in every shading mode",
              allowed="a mesh with uvs", default_doc="required"),
        Field("colorspace", _COLORSPACE, _AS_TEXTURES),
        Field("wrap", Choices(TEXTURE_WRAPS, 2, "2 wrap modes [u, v]"), "u and v addressing"),
    )),
    "env": Section("EnvMap", (
        Field("faces", Path(6, "6 images +X, -X, +Y, -Y, +Z, -Z"), "the cube's faces +X, -X, +Y, -Y, +Z, -Z "
              "(Vulkan's face table: the major axis of the direction picks the face, ties Z over Y over X)",
              allowed="square, all the same size", type_doc="6 strings", default_doc="none"),
        Field("equirect", Path(), "an equirectangular (lat-long) image, u = atan2(x, -z)/2pi + 1/2, v = "
              "acos(y)/pi, converted to a cube on the GPU (a compute pass)", optional=True),
        Field("cross", Path(), "a horizontal cross (row 1: -X +Z +X -Z; +Y above +Z, -Y below) or a vertical "
              "one (column 1: +Y, +Z, -Y, -Z with -Z rotated 180 degrees; -X and +X beside +Z); each cell as "
              "the face table sees it", optional=True, allowed="4:3 or 3:4 with square cells"),
        Field("size", Integer(1, 4096), "the cube's face size when converting `equirect`"),
        Field("colorspace", _COLORSPACE, _AS_TEXTURES),
        Field("combine", Choice(ENV_COMBINE_MODES), "multiply: mix(I, I env, r); mix: mix(I, env, r); add: "
              "I + r env"),
        Field("reflectivity", Number(0, 1), "r"),
        Field("refraction", Number(0, 10), "0: reflection; else the index ratio eta of refract(-V, N, eta) "
              "(total internal reflection falls back to the reflection)"),
    ), one_of=("faces", "equirect", "cross")),
    "object": Section("Object", (
        Field("mesh", Path(), "a mesh file trimesh can read (`.obj`, `.ply`, `.stl`, `.off`, `.glb`, ...). A "
              "relative path is relative to the **folder of the scene file** (not the current directory); `~` "
              "is expanded", optional=True),
        Field("primitive", PrimitiveSpec(), "a built-in mesh, see below", optional=True,
              type_doc="table or string"),
        Field("material", Text(), "the material's name", allowed="a key of `materials`"),
        Field("shading", Choice(SHADING_MODES), "where the model is evaluated: `\"flat\"` once per triangle "
              "(face normal), `\"gouraud\"` per vertex with the colour interpolated, `\"phong\"` per pixel with "
              "the normal interpolated; `\"auto\"`: Gouraud where its predicted interpolation error (specular "
              "lobe against the normals' spread, the terminator, the highlight's jump) is within `auto_error`, "
              "else Phong", allowed="`\"phong\"` with a bump or environment map"),
        Field("normals", Choice(NORMAL_MODES), "vertex normals: `\"file\"` uses the normals stored in the mesh "
              "file (or those a primitive is generated with); the others recompute them as the average of the "
              "adjacent face normals, weighted equally (`\"uniform\"`), by the face's angle at the vertex "
              "(`\"angle\"`) or by face area (`\"area\"`)"),
        Field("transform", Table("transform"), "placement in the world", default_doc="identity"),
        Field("name", Text(), "a label for messages and reports", optional=True),
        Field("displacement", Table("displacement"), "a displacement map, see below", optional=True),
        Field("part", Vector(2, "2 integers [mesh, primitive]", lo=0, hi=2**31 - 1),
              "a glTF `mesh` only: draw just primitive `part[1]` of the file's mesh `part[0]`, in its own frame "
              "(what a glTF import makes, one object per primitive)", optional=True,
              allowed="whole numbers; `mesh` a .gltf or .glb file"),
        Field("bake", Flag(), "`wgpu-illum bake` writes a light map for this object (every object takes part in "
              "the bake as geometry either way)"),
    ), one_of=("mesh", "primitive"), cross=("`material` names a key of `materials`",
                                            "`part`: whole numbers, with a .gltf / .glb `mesh`")),
    "transform": Section("Transform", (
        Field("translate", _POSITION, "translation in scene units"),
        Field("rotate", Vector(what="3 numbers [x, y, z] (degrees)"), "XYZ Euler angles: rotate about the x "
              "axis by `rotate[0]` first, then about y by `rotate[1]`, then about z by `rotate[2]`, all about "
              "the **fixed** (world) axes, so R = Rz Ry Rx. Positive angles rotate counter-clockwise looking "
              "down the axis towards the origin (right-handed)", type_doc="3-vector, degrees"),
        Field("scale", Scale(), "per-axis scale; a single number is a uniform scale. Negative components mirror "
              "the object"),
        Field("matrix", Vector(16, "16 numbers (4 rows of 4)", lo=-MAX_COORDINATE, hi=MAX_COORDINATE),
              "a 4x4 affine matrix, row by row, that replaces translate, rotate and scale (glTF node matrices "
              "with their shear)", optional=True,
              allowed="last row [0, 0, 0, 1]; invertible; translate, rotate and scale left at their defaults"),
    ), cross=("`matrix`: affine, invertible, and only with the default translate / rotate / scale",)),
    "bake": Section("BakeSettings", (
        Field("bounces", Integer(0, MAX_BOUNCES, also="converge", also_note="until `residual`"),
              "interreflection steps after the direct light (0: direct light only)", type_doc="integer or string"),
        Field("resolution", Number(0, 1024, lo_open=True, split=True), "light-map texels per scene unit along the surface "
              "(each map's side between 4 and 4096)"),
        Field("residual", Number(0, 1), "stop when the last bounce added less than this share of the light "
              "(the unshot energy)"),
        Field("mode", Choice(BAKE_MODES), "`\"indirect\"`: bake the interreflected light only and keep the lights "
              "live (highlights, Gouraud/Phong direct light); `\"all\"`: bake the direct diffuse light too (with "
              "ray-cast shadows); the baked objects' light maps then have `lights_diffuse = false` (the lights "
              "give them only their specular and ambient terms), objects with `bake = false` keep the lights' "
              "diffuse light"),
        Field("rays", Integer(16, 4096), "gathering rays per texel (rounded up to a multiple of 16)"),
    )),
    "displacement": Section("Displacement", (
        Field("path", Path(), "the height map", default_doc="required"),
        Field("scale", Number(-1e6, 1e6), "displacement per unit height, in object units"),
        Field("level", Integer(0, 6), "subdivision level: each edge split into 2^level (the maximum, with "
              "`adaptive`)", allowed="at most 4,194,240 triangles after subdivision"),
        Field("adaptive", Flag(), "choose the level from the view (see above)"),
        Field("tolerance", Number(0, lo_open=True, unit=" pixels"), "pixels, for `adaptive`"),
        Field("colorspace", _COLORSPACE, ""),
    )),
}

#: Dataclass fields that are not part of the file format.
NOT_IN_FILE = {"Scene": ("source", "base_dir", "restrict_paths", "warnings")}

_BY_CLASS = {s.cls: s for s in SECTIONS.values()}


def section_of(cls_name: str) -> Section:
    """The section a dataclass (by name) is read from."""
    return _BY_CLASS[cls_name]


def field_names(cls_name: str) -> tuple[str, ...]:
    """The fields a section of the file may hold, in declaration order."""
    return tuple(f.name for f in _BY_CLASS[cls_name].fields)
