"""The scene model: dataclasses, and (below) loading them from TOML or JSON files.

The same scene can be written as a file (see docs/scene-format.md) or built in Python::

    from wgpu_illum import Scene, Camera, PointLight, Material, Object, Primitive
    scene = Scene(camera=Camera(eye=(0, 1, 4)),
                  lights=[PointLight(position=(2, 3, 2))],
                  materials={"red": Material(k_d=(0.8, 0.1, 0.1))},
                  objects=[Object(primitive=Primitive("sphere"), material="red")])

All colours are linear RGB.  Angles are in degrees.  Lengths are in scene units.

Hostile input
-------------
Loading never runs code from the file (TOML / JSON only: no pickle, no eval) and every problem is
an :class:`~wgpu_illum.core.errors.InputError` with a one-line message.  Besides the ranges of each
field (see :func:`validate_scene`), the loader enforces:

* the scene file must be a regular file (not a folder, a FIFO or a device: those are refused
  without reading, so a FIFO cannot block the loader) of at most ``MAX_SCENE_BYTES`` (16 MiB);
* at most ``MAX_NESTING`` (32) levels of arrays and tables (a legitimate scene needs 5);
* at most ``MAX_LIGHTS`` (1024) lights and ``MAX_OBJECTS`` (4096) objects;
* a mesh path must be a non-empty string without NUL characters that the file system can encode;
* positions (``camera.eye``, ``camera.target``, light ``position``, ``transform.translate``) have
  components in [-1e30, 1e30], ``transform.scale`` components magnitudes in [1e-30, 1e30], and
  directions (light ``direction``, ``camera.up``, ``target - eye``) lengths in [1e-30, 1e30]: the
  plan composes them in float64 and the GPU reads float32, so larger values would overflow and a
  shorter direction would normalise to NaN; likewise ``camera.near`` / ``far`` in [-1e30, 1e30],
  ``camera.height`` (orthographic) in [1e-30, 1e30], ``camera.fov_y`` >= 1e-30 degrees and
  attenuation coefficients <= 1e30;
* colours (light ``color`` / ``ambient`` / ``diffuse`` / ``specular``, material ``k_a`` / ``k_d`` /
  ``k_s`` / ``emission``, the global ``ambient``, ``output.background``) have components <= 1e9 and
  a light's ``intensity`` is <= 1e9, so that every term of the model (at most 1e9 x 1e18 x 1e6 for
  the attenuation floor, summed over 1024 lights) stays finite in float32.

Restricted mode (``load_scene(path, restrict_paths=True)``, for services that render scenes they
did not write): every file the scene refers to must resolve - after ``~``, ``..`` and symbolic
links - to a path inside the scene file's folder (``base_dir``; the current folder for a scene built
in code); anything else, absolute paths included, is refused with ``objects[i].mesh: path outside
the scene folder not allowed in restricted mode: ...``.  The flag is not a field of the file (a
file cannot switch it off); it is kept on the Scene as ``restrict_paths`` and applied by
:meth:`Scene.resolve_path` and by validation.  The check runs when the scene is validated and again
when a path is resolved; a file swapped for a link between that check and the read is not caught.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import json
import math
import numbers
import os
import re
import stat
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Union

from wgpu_illum.core.enums import COLORSPACES, NORMAL_MODES
from wgpu_illum.core.errors import InputError, did_you_mean
from wgpu_illum.core.text import fmt_number, fmt_value, one_line

Vec3 = tuple[float, float, float]

SHADING_MODES = ("flat", "gouraud", "phong", "auto")     # auto: Gouraud or Phong per object (auto.py)
TEXTURE_FILTERS = ("nearest", "linear", "trilinear")
TEXTURE_WRAPS = ("repeat", "clamp", "mirror")
TEXTURE_MODULATES = ("kd", "kd+ka")
UV_MAPPINGS = ("mesh", "planar", "cylindrical", "spherical", "box")
UV_OMAPS = ("object_normal", "surface_normal", "centroid")
SPECULAR_MODELS = ("phong", "blinn")
PRIMITIVE_KINDS = ("sphere", "plane", "box", "cylinder", "torus")
VIEWER_MODES = ("local", "infinite")


@dataclass
class Camera:
    """Perspective (``fov_y`` in degrees) or orthographic (``height``: the visible vertical extent)."""
    type: Literal["perspective", "orthographic"] = "perspective"
    eye: Vec3 = (0.0, 0.0, 5.0)
    target: Vec3 = (0.0, 0.0, 0.0)
    up: Vec3 = (0.0, 1.0, 0.0)
    fov_y: float = 45.0          # perspective only, (0, 180)
    height: float = 2.0          # orthographic only, > 0
    near: float = 0.1            # > 0 (perspective), < far
    far: float = 100.0


@dataclass
class _LightBase:
    color: Vec3 = (1.0, 1.0, 1.0)         # I_l (linear RGB), >= 0
    intensity: float = 1.0                # multiplies color, >= 0
    attenuation: Vec3 = (1.0, 0.0, 0.0)   # [a0, a1, a2] of f_rad = 1/(a0 + a1 d + a2 d^2); each >= 0, sum > 0
    ambient: Vec3 = (0.0, 0.0, 0.0)       # per-light ambient I_l,amb (OpenGL GL_AMBIENT), >= 0
    diffuse: Vec3 | None = None           # optional separate diffuse colour (GL_DIFFUSE); default color*intensity
    specular: Vec3 | None = None          # optional separate specular colour (GL_SPECULAR); default color*intensity


@dataclass
class PointLight(_LightBase):
    position: Vec3 = (0.0, 5.0, 5.0)
    type: Literal["point"] = "point"


@dataclass
class DirectionalLight(_LightBase):
    direction: Vec3 = (0.0, -1.0, -1.0)   # the direction the light travels (from the light into the scene)
    type: Literal["directional"] = "directional"


@dataclass
class SpotLight(_LightBase):
    position: Vec3 = (0.0, 5.0, 5.0)
    direction: Vec3 = (0.0, -1.0, -1.0)   # V_light: the cone axis, pointing away from the light
    cutoff: float = 30.0                  # theta_l in degrees, [0, 90] or exactly 180 (180 = no cone, as OpenGL)
    exponent: float = 0.0                 # a_l, >= 0
    type: Literal["spot"] = "spot"


Light = Union[PointLight, DirectionalLight, SpotLight]


@dataclass
class Texture:
    """A base-colour map: multiplies k_d (and k_a with modulate = "kd+ka") per fragment.

    mapping "mesh" uses the mesh's uvs (a mesh without uvs falls back to "spherical" around its
    bounding box centre); the others generate uvs on the GPU from an intermediate surface (plane,
    cylinder, sphere, box) with its frame (center, axis = its w axis: the cylinder's and sphere's
    axis, the plane's normal; up: the u axis is made from it), size (one texture tile: the plane's
    and box's side, the cylinder's height) and radius (cylinder, sphere, and the box's half side),
    and the O-mapping omap that picks the surface point."""
    path: str | Path = ""
    colorspace: Literal["auto", "srgb", "linear"] = "auto"
    filter: Literal["nearest", "linear", "trilinear"] = "trilinear"
    wrap: list[str] = field(default_factory=lambda: ["repeat", "repeat"])   # [u, v]
    modulate: Literal["kd", "kd+ka"] = "kd+ka"
    mapping: Literal["mesh", "planar", "cylindrical", "spherical", "box"] = "mesh"
    omap: Literal["object_normal", "surface_normal", "centroid"] = "surface_normal"
    center: Vec3 = (0.0, 0.0, 0.0)
    axis: Vec3 = (0.0, 1.0, 0.0)
    up: Vec3 = (0.0, 0.0, 1.0)
    size: float = 1.0
    radius: float = 1.0


@dataclass
class BumpMap:
    """A bump map (Blinn 1978): a height map h(u, v) perturbs the shading normal,
    N' = N + scale (h_u (N x P_v) - h_v (N x P_u)) / |N|, with P_u, P_v the surface's derivatives
    along the mesh uvs (per-vertex tangent frames from uvs and positions, not screen-space
    derivatives); or a tangent-space normal map (kind = "normal": N' = T n_x + B n_y + N n_z,
    n = 2 rgb - 1).  Needs mesh uvs; Phong shading only (a per-vertex perturbation is lost)."""
    path: str | Path = ""
    kind: Literal["height", "normal"] = "height"
    scale: float = 1.0
    colorspace: Literal["auto", "srgb", "linear"] = "linear"


@dataclass
class LightMap:
    """A light (illumination) map, as in Quake: baked light on a second uv set (the mesh's, or one
    generated with xatlas), looked up bilinearly per fragment in every shading mode.  mode
    "multiply": I' = I x intensity L (the shaded result times the map: texture x light map when
    the material's lighting is just its texture); "add": I' = I + intensity k_d L (baked light
    reflected by k_d; the base texture, if any, is not applied to it).  The map is dilated by `margin` texels around the charts so
    their edges do not bleed."""
    path: str | Path = ""
    mode: Literal["multiply", "add"] = "multiply"
    intensity: float = 1.0
    colorspace: Literal["auto", "srgb", "linear"] = "auto"
    margin: int = 2


@dataclass
class EnvMap:
    """A cube environment (reflection) map, looked up per fragment with R = reflect(-V, N) in world
    space (or the refracted ray when refraction > 0: the index ratio eta), combined with the local
    model by multiply (mix(I, I env, r)), mix (mix(I, env, r)) or add (I + r env), r = reflectivity.
    Give six square faces (+X, -X, +Y, -Y, +Z, -Z) or one equirectangular image (converted to a
    cube of `size` on the GPU).  Phong shading only (a per-vertex reflection would smear it)."""
    faces: list[str] = field(default_factory=list)
    equirect: str | Path | None = None
    cross: str | Path | None = None       # a horizontal (4:3) or vertical (3:4) cross of the six faces
    size: int = 256
    colorspace: Literal["auto", "srgb", "linear"] = "auto"
    combine: Literal["multiply", "mix", "add"] = "mix"
    reflectivity: float = 1.0
    refraction: float = 0.0


@dataclass
class Material:
    k_a: Vec3 = (0.2, 0.2, 0.2)
    k_d: Vec3 = (0.8, 0.8, 0.8)
    k_s: Vec3 = (0.0, 0.0, 0.0)
    n_s: float = 32.0                     # shininess, [0, 10000]
    emission: Vec3 = (0.0, 0.0, 0.0)
    specular_model: Literal["phong", "blinn"] = "blinn"
    texture: Texture | None = None       # base-colour map (see Texture)
    env: EnvMap | None = None            # cube environment map (see EnvMap)
    bump: BumpMap | None = None          # bump or normal map (see BumpMap)
    lightmap: LightMap | None = None     # light map (see LightMap)


@dataclass
class Primitive:
    """A built-in mesh.  Parameters per kind (defaults in brackets):

    sphere: radius [1], segments [64] (around), rings [32] (pole to pole)
    plane: size [(2, 2)] (x, z extent; the plane is y = 0 facing +y), divisions [(1, 1)]
    box: size [(1, 1, 1)], divisions [1] per edge
    cylinder: radius [0.5], height [1] (along y, centred), segments [64], rings [1], caps [True]
    torus: major_radius [1], minor_radius [0.25], major_segments [64], minor_segments [32]
    """
    kind: Literal["sphere", "plane", "box", "cylinder", "torus"] = "sphere"
    params: dict = field(default_factory=dict)


@dataclass
class Transform:
    """Applied as M = T(translate) R(rotate) S(scale); rotate is XYZ Euler angles in degrees
    (rotation about x first, then y, then z, all about the fixed axes).  Scale may be non-uniform and
    negative (mirroring)."""
    translate: Vec3 = (0.0, 0.0, 0.0)
    rotate: Vec3 = (0.0, 0.0, 0.0)
    scale: Vec3 = (1.0, 1.0, 1.0)


@dataclass
class Displacement:
    """Displacement mapping: every triangle is subdivided into 4^level triangles on the GPU (a
    compute pass), the new vertices move along the interpolated normal by scale * h(uv) (h: the
    height map's red channel, bilinear), and the normals are recomputed from the displaced
    surface.  Shared edges subdivide identically (no cracks); the silhouette changes, unlike a
    bump map.  Needs mesh uvs; renders with any shading mode."""
    path: str | Path = ""
    scale: float = 0.1
    level: int = 3                        # 0..6 (with adaptive: the largest level allowed)
    adaptive: bool = False                # the smallest level whose edges project below `tolerance`
    tolerance: float = 2.0                # pixels, for adaptive
    colorspace: Literal["auto", "srgb", "linear"] = "linear"


@dataclass
class Object:
    mesh: str | Path | None = None        # a file trimesh reads; relative paths resolve against the scene file
    primitive: Primitive | None = None    # exactly one of mesh / primitive
    material: str = "default"
    shading: Literal["flat", "gouraud", "phong", "auto"] = "phong"
    normals: Literal["file", "uniform", "angle", "area"] = "file"
    transform: Transform = field(default_factory=Transform)
    name: str | None = None
    displacement: Displacement | None = None   # displacement map (see Displacement)


@dataclass
class Output:
    width: int = 640                      # [1, device max texture size]
    height: int = 480
    background: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)  # linear RGBA
    samples: int = 1                      # MSAA: 1 or 4


@dataclass
class Scene:
    camera: Camera = field(default_factory=Camera)
    lights: list = field(default_factory=list)
    ambient: Vec3 = (0.0, 0.0, 0.0)       # global ambient I_a
    viewer: Literal["local", "infinite"] = "local"
    auto_error: float | None = None       # shading = "auto": Gouraud where its predicted error <= this (default 1/255)
    background_env: EnvMap | None = None  # draw this cube environment as the background (combine/reflectivity unused)
    materials: dict = field(default_factory=lambda: {"default": Material()})
    objects: list = field(default_factory=list)
    output: Output = field(default_factory=Output)
    source: str | None = None             # the file it came from (for messages); None when built in code
    base_dir: Path | None = None          # relative mesh paths resolve against this
    restrict_paths: bool = False          # refuse paths that resolve outside base_dir (not a file field)

    def validate(self) -> None:
        """Check every range (see :func:`validate_scene`); raises :class:`InputError`."""
        validate_scene(self)

    def resolve_path(self, p: str | os.PathLike, field: str | None = None) -> Path:
        """``p`` as a path: absolute paths (and ``~``) as given, relative ones against ``base_dir``
        (the scene file's folder), or the current directory when ``base_dir`` is None.

        With ``restrict_paths`` on, a path that resolves (after ``~``, ``..`` and symbolic links)
        outside that folder raises :class:`InputError` naming ``field`` (e.g. ``objects[0].mesh``);
        the path returned is then the resolved one.  ``~user`` for a user that does not exist is
        left as it is (a relative path)."""
        path = Path(p)
        try:
            path = path.expanduser()
        except RuntimeError:              # "~nosuchuser/...": no home directory to expand to
            pass
        folder = self.base_dir if self.base_dir is not None else Path.cwd()
        if not path.is_absolute():
            path = folder / path
        if not self.restrict_paths:
            return path
        real, root = Path(os.path.realpath(path)), Path(os.path.realpath(folder))
        if not real.is_relative_to(root):
            raise InputError(self.source or "<scene>", field,
                             f"path outside the scene folder not allowed in restricted mode: "
                             f"{fmt_value(os.fspath(p), 200)} resolves to {fmt_value(str(real), 200)}, outside "
                             f"{fmt_value(str(root), 200)}")
        return real

    def with_overrides(self, width: int | None = None, height: int | None = None,
                       shading: str | None = None, samples: int | None = None) -> "Scene":
        """A deep copy with the given output settings replaced; ``shading`` applies to every object.
        Arguments left as None keep the scene's value.  The copy is not validated."""
        scene = copy.deepcopy(self)
        if width is not None:
            scene.output.width = width
        if height is not None:
            scene.output.height = height
        if samples is not None:
            scene.output.samples = samples
        if shading is not None:
            for obj in scene.objects:
                obj.shading = shading
        return scene

    def to_dict(self) -> dict:
        """The scene as plain data (see :func:`scene_to_dict`)."""
        return scene_to_dict(self)


# ------------------------------------------------------------------------------------------------
# Formatting for messages
# ------------------------------------------------------------------------------------------------

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _key(name) -> str:
    """A table key as the file spells it: bare when it can be, else quoted (TOML = JSON quoting)."""
    name = str(name)
    return name if _BARE_KEY.fullmatch(name) else json.dumps(name)


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name






def _fmt_choices(choices) -> str:
    return ", ".join(repr(c) for c in choices)


def _is_array(v) -> bool:
    shape = getattr(v, "shape", None)
    return isinstance(shape, tuple) and len(shape) == 1


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and type(v).__name__ != "bool_"


def _to_float(v) -> float:
    try:
        return float(v)
    except OverflowError:             # an integer too big for a float
        return math.inf if v > 0 else -math.inf


# ------------------------------------------------------------------------------------------------
# The schema: taken from the dataclasses above
# ------------------------------------------------------------------------------------------------

# Fields that are not part of the file format.
_NOT_IN_FILE = {"Scene": ("source", "base_dir", "restrict_paths")}

# Fields whose annotation is a bare container: what the file holds in them.
_FIELD_TYPES = {
    ("Scene", "lights"): list[Light],
    ("Scene", "materials"): dict[str, Material],
    ("Scene", "objects"): list[Object],
}

# Vec3 fields that are colours: a single number means grey.
_COLOUR_FIELDS = frozenset({"color", "ambient", "diffuse", "specular", "k_a", "k_d", "k_s", "emission"})
# Vec3 fields that also take a single number (uniform scale).
_BROADCAST_FIELDS = _COLOUR_FIELDS | {"scale"}
# The tagged unions: the field that picks the dataclass.
_TAG = "type"

_NoneType = type(None)


@functools.cache
def _schema(cls) -> dict:
    """``{field name: type}`` of a dataclass, as the file sees it."""
    hints = typing.get_type_hints(cls)
    skip = _NOT_IN_FILE.get(cls.__name__, ())
    return {f.name: _FIELD_TYPES.get((cls.__name__, f.name), hints[f.name])
            for f in dataclasses.fields(cls) if f.name not in skip}


def _tag_of(cls) -> str:
    return typing.get_args(_schema(cls)[_TAG])[0]


def _is_union(tp) -> bool:
    return typing.get_origin(tp) in (Union, types.UnionType)


def _describe(tp, name: str = "") -> str:
    """The expected type, in words, for "expected ..."."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if _is_union(tp):
        members = [a for a in args if a is not _NoneType]
        if all(dataclasses.is_dataclass(m) for m in members) and len(members) > 1:
            return f"a table with {_TAG} = " + " | ".join(repr(_tag_of(m)) for m in members)
        if set(members) <= {str, Path}:
            return "a string (a file path)"
        if members == [Primitive]:
            return "a table with kind = " + " | ".join(repr(k) for k in PRIMITIVE_KINDS) + " (or a kind name)"
        return " or ".join(_describe(m, name) for m in members)
    if dataclasses.is_dataclass(tp):
        return "a table"
    if origin is tuple:
        n = len(args)
        if name == "background":
            return "3 or 4 numbers [r, g, b] or [r, g, b, a]"
        comps = "[r, g, b]" if name in _COLOUR_FIELDS else "[x, y, z]" if n == 3 else ""
        vec = f"{n} numbers {comps}".rstrip()
        if name in _COLOUR_FIELDS:
            return f"a colour: a number (grey) or {vec}"
        if name in _BROADCAST_FIELDS:
            return f"a number or {vec}"
        return vec
    if origin is list:
        return "an array of tables" if dataclasses.is_dataclass(args[0]) or _is_union(args[0]) else "an array"
    if origin is dict:
        return "a table of tables" if dataclasses.is_dataclass(args[1]) else "a table"
    if origin is Literal:
        return "one of " + _fmt_choices(args)
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false"}.get(
        tp, getattr(tp, "__name__", str(tp)))


class _Reader:
    """Turns plain data (from TOML or JSON) into the dataclasses, driven by their type hints."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, message: str):
        raise InputError(self.source, path or None, message)

    def expected(self, value, tp, path: str, name: str):
        self.fail(path, f"expected {_describe(tp, name)} (got {fmt_value(value)})")

    # -- dispatch ---------------------------------------------------------------------------------
    def convert(self, value, tp, path: str, name: str):
        origin, args = typing.get_origin(tp), typing.get_args(tp)
        if tp is Primitive or (_is_union(tp) and Primitive in args):
            if value is None and _NoneType in args:
                return None
            return self.primitive(value, path)
        if dataclasses.is_dataclass(tp):
            return self.dataclass(value, tp, path)
        if _is_union(tp):
            if value is None and _NoneType in args:
                return None
            members = [a for a in args if a is not _NoneType]
            if len(members) > 1 and all(dataclasses.is_dataclass(m) for m in members):
                return self.tagged(value, members, path)
            if set(members) <= {str, Path}:
                if not isinstance(value, str):
                    self.expected(value, tp, path, name)
                return value
            if len(members) == 1:
                return self.convert(value, members[0], path, name)
            raise TypeError(f"scene schema: no reader for {tp!r} ({path})")
        if origin is Literal:
            return self.choice(value, args, path)
        if origin is tuple:
            return self.vector(value, tp, path, name)
        if origin is list:
            if not isinstance(value, list):
                self.expected(value, tp, path, name)
            return [self.convert(v, args[0], f"{path}[{i}]", name) for i, v in enumerate(value)]
        if origin is dict:
            if not isinstance(value, Mapping):
                self.expected(value, tp, path, name)
            return {k: self.convert(v, args[1], _join(path, _key(k)), name) for k, v in value.items()}
        if tp is float:
            if not _is_number(value):
                self.expected(value, tp, path, name)
            return _to_float(value)
        if tp is int:
            if isinstance(value, float) and math.isfinite(value) and value.is_integer():
                return int(value)
            if not _is_number(value) or not isinstance(value, numbers.Integral):
                self.expected(value, tp, path, name)
            return int(value)
        if tp is str:
            if not isinstance(value, str):
                self.expected(value, tp, path, name)
            return value
        if tp is bool:
            if not isinstance(value, bool):
                self.expected(value, tp, path, name)
            return value
        raise TypeError(f"scene schema: no reader for {tp!r} ({path})")

    # -- the cases --------------------------------------------------------------------------------
    def table(self, value, path: str, what: str = "a table") -> Mapping:
        if not isinstance(value, Mapping):
            self.fail(path, f"expected {what} (got {fmt_value(value)})")
        return value

    def dataclass(self, value, cls, path: str, other_fields: dict | None = None):
        value = self.table(value, path)
        schema = _schema(cls)
        kwargs = {}
        for k, v in value.items():
            if k not in schema:
                hint = did_you_mean(str(k), schema)
                if not hint and other_fields and k in other_fields:
                    hint = f" ({k!r} is a field of {other_fields[k]})"
                self.fail(_join(path, _key(k)), "unknown field" + hint)
            kwargs[k] = self.convert(v, schema[k], _join(path, k), k)
        return cls(**kwargs)

    def tagged(self, value, members, path: str):
        value = self.table(value, path, f"a table with {_TAG} = "
                           + " | ".join(repr(_tag_of(m)) for m in members))
        by_tag = {_tag_of(m): m for m in members}
        if _TAG not in value:
            self.fail(_join(path, _TAG), f"missing (must be one of {_fmt_choices(by_tag)})")
        tag = self.choice(value[_TAG], tuple(by_tag), _join(path, _TAG))
        cls = by_tag[tag]
        others = {}
        for m in members:
            if m is not cls:
                for f in _schema(m):
                    others.setdefault(f, f"{_tag_of(m)} lights")
        return self.dataclass(value, cls, path, others)

    def primitive(self, value, path: str) -> Primitive:
        if isinstance(value, str):
            return Primitive(kind=self.choice(value, PRIMITIVE_KINDS, _join(path, "kind")))
        value = self.table(value, path, _describe(Primitive | None))
        if "kind" not in value:
            self.fail(_join(path, "kind"), f"missing (must be one of {_fmt_choices(PRIMITIVE_KINDS)})")
        kind = self.choice(value["kind"], PRIMITIVE_KINDS, _join(path, "kind"))
        params = {k: copy.deepcopy(v) for k, v in value.items() if k != "kind"}
        return Primitive(kind=kind, params=params)

    def choice(self, value, choices, path: str):
        if not isinstance(value, str):
            self.fail(path, f"expected one of {_fmt_choices(choices)} (got {fmt_value(value)})")
        if value not in choices:
            self.fail(path, f"must be one of {_fmt_choices(choices)} (got {fmt_value(value)})"
                      + did_you_mean(value, choices))
        return value

    def vector(self, value, tp, path: str, name: str) -> tuple:
        n = len(typing.get_args(tp))
        if name in _BROADCAST_FIELDS and _is_number(value):
            return (_to_float(value),) * n
        ok_lengths = (3, 4) if name == "background" else (n,)
        if not isinstance(value, (list, tuple)) or len(value) not in ok_lengths \
                or not all(_is_number(x) for x in value):
            self.expected(value, tp, path, name)
        out = tuple(_to_float(x) for x in value)
        if len(out) < n:                         # background [r, g, b]: alpha 1
            out = out + (1.0,)
        return out


MAX_NESTING = 32


def _check_nesting(data, source: str, limit: int = MAX_NESTING) -> None:
    """InputError when arrays and tables nest more than ``limit`` levels (walked without
    recursion, so any depth the parser produced is safe to check)."""
    stack = [(data, 0, "")]
    while stack:
        node, depth, path = stack.pop()
        if isinstance(node, Mapping):
            items = ((_join(path, _key(k)), v) for k, v in node.items())
        elif isinstance(node, (list, tuple)):
            items = ((f"{path}[{i}]", v) for i, v in enumerate(node))
        else:
            continue
        if depth >= limit:
            shown = path if len(path) <= 60 else path[:57] + "..."
            raise InputError(source, shown or None, f"nested too deeply: at most {limit} levels of "
                             f"arrays and tables are allowed")
        for p, v in items:
            if isinstance(v, (Mapping, list, tuple)):
                stack.append((v, depth + 1, p))


def scene_from_dict(data: Mapping, source: str = "<scene>", base_dir: str | os.PathLike | None = None,
                    *, validate: bool = False, restrict_paths: bool = False) -> Scene:
    """Build a :class:`Scene` from plain data as read from a TOML or JSON scene file.

    The layout is that of the dataclasses (see docs/scene-format.md).  Unknown fields and values of
    the wrong type raise :class:`InputError` naming ``source`` and the dotted field path.  Ranges
    are checked by :func:`validate_scene` (here only when ``validate`` is true).  If no material
    named ``"default"`` is defined, ``Material()`` is added under that name.  ``restrict_paths``:
    see :meth:`Scene.resolve_path` (restricted mode).
    """
    reader = _Reader(source)
    _check_nesting(reader.table(data, "", "a table at the top level"), source)
    scene = reader.dataclass(data, Scene, "")
    if "default" not in scene.materials:
        scene.materials["default"] = Material()
    scene.source = source
    scene.base_dir = Path(base_dir) if base_dir is not None else None
    scene.restrict_paths = bool(restrict_paths)
    if validate:
        validate_scene(scene)
    return scene


# ------------------------------------------------------------------------------------------------
# Files
# ------------------------------------------------------------------------------------------------

_SUFFIXES = (".toml", ".json")
_TOML_POSITION = re.compile(r"^(?P<msg>.*?)\s*\(at line (?P<line>\d+), column (?P<col>\d+)\)\s*$", re.S)
_TOML_AT_END = re.compile(r"^(?P<msg>.*?)\s*\(at end of document\)\s*$", re.S)




def _value_error(e: ValueError) -> str:
    m = re.search(r"Exceeds the limit \((\d+) digits\)", str(e))
    if m:
        return f"an integer literal has more than {m.group(1)} digits"
    return one_line(e)


def _json_object(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKey(k)
        out[k] = v
    return out


class _DuplicateKey(Exception):
    pass


def _parse(text: str, suffix: str, source: str):
    if suffix == ".toml":
        try:
            return tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            m = _TOML_POSITION.match(str(e))
            if m:
                raise InputError(source, None, f"TOML syntax error at line {m['line']}, column "
                                 f"{m['col']}: {one_line(m['msg'])}") from None
            m = _TOML_AT_END.match(str(e))
            if m:
                line = text.count("\n") + 1
                col = len(text) - (text.rfind("\n") + 1) + 1
                raise InputError(source, None, f"TOML syntax error at line {line}, column {col} "
                                 f"(end of file): {one_line(m['msg'])}") from None
            raise InputError(source, None, f"TOML syntax error: {one_line(e)}") from None
        except RecursionError:
            raise InputError(source, None, "TOML syntax error: nested too deeply") from None
        except ValueError as e:           # e.g. an integer literal with too many digits
            raise InputError(source, None, f"TOML error: {_value_error(e)}") from None
    try:
        return json.loads(text, object_pairs_hook=_json_object)
    except json.JSONDecodeError as e:
        raise InputError(source, None, f"JSON syntax error at line {e.lineno}, column {e.colno}: "
                         f"{one_line(e.msg)}") from None
    except _DuplicateKey as e:
        raise InputError(source, None, f"JSON error: duplicate key {e.args[0]!r}") from None
    except RecursionError:
        raise InputError(source, None, "JSON syntax error: nested too deeply") from None
    except ValueError as e:               # e.g. an integer literal with too many digits
        raise InputError(source, None, f"JSON error: {_value_error(e)}") from None


MAX_SCENE_BYTES = 16 * 2**20


def _read_scene_bytes(path: Path, source: str) -> bytes:
    """The file's bytes: a regular file of at most MAX_SCENE_BYTES.  Opened non-blocking, so a
    FIFO is refused instead of waited on; a folder, device or socket is refused before reading."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise InputError(source, None, "file not found") from None
    except IsADirectoryError:
        raise InputError(source, None, "is a directory, not a scene file") from None
    except (OSError, ValueError) as e:          # ValueError: a NUL in the name
        raise InputError(source, None, f"cannot read: {one_line(getattr(e, 'strerror', None) or e)}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise InputError(source, None, "is a directory, not a scene file")
        if not stat.S_ISREG(st.st_mode):
            kind = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode)
                    or stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode) else "special")
            raise InputError(source, None, f"not a regular file ({kind})")
        if st.st_size > MAX_SCENE_BYTES:
            raise InputError(source, None, f"file too large: {st.st_size} bytes (at most "
                             f"{MAX_SCENE_BYTES} bytes)")
        chunks, size = [], 0
        while size <= MAX_SCENE_BYTES:
            chunk = os.read(fd, min(1 << 20, MAX_SCENE_BYTES + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > MAX_SCENE_BYTES:
            raise InputError(source, None, f"file too large: more than {MAX_SCENE_BYTES} bytes")
        return b"".join(chunks)
    except OSError as e:
        raise InputError(source, None, f"cannot read: {one_line(e.strerror or e)}") from None
    finally:
        os.close(fd)


def load_scene(path: str | os.PathLike, *, validate: bool = True, restrict_paths: bool = False) -> Scene:
    """Read a scene file (``.toml`` or ``.json``, by extension) into a :class:`Scene`.

    Every problem with the file (missing, not a regular file, larger than 16 MiB, unreadable, not
    UTF-8, a syntax error, nested too deeply, an unknown field, a wrong type and, when ``validate``
    is true, a value out of range) raises :class:`InputError` whose message is one line naming the
    file and the field.  ``restrict_paths``: refuse mesh paths that resolve outside the scene
    file's folder (see the module docstring, "Restricted mode").
    """
    path = Path(path)
    source = str(path)
    suffix = path.suffix.lower()
    if suffix not in _SUFFIXES:
        what = f"'{path.suffix}'" if path.suffix else "(no extension)"
        raise InputError(source, None, f"unsupported scene format {what} (use .toml or .json)")
    raw = _read_scene_bytes(path, source)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = raw[: e.start].count(b"\n") + 1
        col = e.start - (raw.rfind(b"\n", 0, e.start) + 1) + 1
        raise InputError(source, None, f"not valid UTF-8: byte 0x{raw[e.start]:02x} at line {line}, "
                         f"column {col}") from None
    data = _parse(text, suffix, source)
    if not isinstance(data, dict):
        raise InputError(source, None, f"expected a table at the top level (got {fmt_value(data)})")
    return scene_from_dict(data, source=source, base_dir=path.parent, validate=validate,
                           restrict_paths=restrict_paths)


# ------------------------------------------------------------------------------------------------
# Writing
# ------------------------------------------------------------------------------------------------

def _plain(value):
    if isinstance(value, Primitive):
        return {"kind": value.kind, **_plain(value.params)}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {}
        if _TAG in _schema(type(value)):
            out[_TAG] = getattr(value, _TAG)
        for name in _schema(type(value)):
            v = getattr(value, name)
            if v is not None and name not in out:
                out[name] = _plain(v)
        return out
    if isinstance(value, Mapping):             # materials, Primitive.params: kept as they are
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)) or _is_array(value):
        return [_plain(v) for v in list(value)]
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, bool):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    return value


def scene_to_dict(scene: Scene) -> dict:
    """The scene as plain data (dicts, lists, str, float, int, bool) in the file layout: JSON- and
    TOML-ready, and ``scene_from_dict(scene_to_dict(s))`` equals ``s`` (up to ``source`` and
    ``base_dir``, and tuples in ``Primitive.params`` becoming lists).  Dataclass fields that are
    None (``mesh``, ``primitive``, ``name``, a light's ``diffuse`` / ``specular``) are left out."""
    return _plain(scene)


# ------------------------------------------------------------------------------------------------
# Validation
# ------------------------------------------------------------------------------------------------

MAX_IMAGE_SIZE = 16384
MAX_COORDINATE = 1e30
MIN_LENGTH = 1e-30
MAX_RADIANCE = 1e9
MAX_LIGHTS = 1024
MAX_OBJECTS = 4096
MAX_SHININESS = 10000.0
MAX_SPOT_EXPONENT = 1000.0
MSAA_SAMPLES = (1, 4)
CAMERA_TYPES = ("perspective", "orthographic")


class _Validator:
    def __init__(self, source: str, scene: "Scene | None" = None):
        self.source = source
        self.scene_ = scene

    def fail(self, path: str, message: str):
        raise InputError(self.source, path or None, message)

    def instance(self, value, cls, path: str):
        if not isinstance(value, cls):
            names = cls.__name__ if isinstance(cls, type) else " or ".join(c.__name__ for c in cls)
            self.fail(path, f"expected a {names} (got {fmt_value(value)})")

    def number(self, value, path: str) -> float:
        if not _is_number(value):
            self.fail(path, f"expected a number (got {fmt_value(value)})")
        x = _to_float(value)
        if not math.isfinite(x):
            self.fail(path, f"must be finite (got {fmt_value(value)})")
        return x

    def integer(self, value, path: str, lo: int, hi: int) -> int:
        if not _is_number(value) or not isinstance(value, numbers.Integral):
            self.fail(path, f"must be an integer in [{lo}, {hi}] (got {fmt_value(value)})")
        if not lo <= value <= hi:
            self.fail(path, f"must be an integer in [{lo}, {hi}] (got {fmt_value(value)})")
        return int(value)

    def vector(self, value, n: int, path: str, what: str | None = None) -> tuple:
        if isinstance(value, (str, bytes, Mapping)) or not (
                isinstance(value, (list, tuple)) or _is_array(value)) or len(value) != n \
                or not all(_is_number(x) for x in list(value)):
            self.fail(path, f"expected {what or f'{n} numbers [x, y, z]'} (got {fmt_value(value)})")
        out = tuple(_to_float(x) for x in list(value))
        if not all(math.isfinite(x) for x in out):
            self.fail(path, f"must be finite (got {fmt_value(value)})")
        return out

    def colour(self, value, path: str, n: int = 3) -> tuple:
        what = "4 numbers [r, g, b, a]" if n == 4 else "3 numbers [r, g, b]"
        c = self.vector(value, n, path, what)
        if any(x < 0 for x in c):
            self.fail(path, f"must be >= 0 (got {fmt_value(c)})")
        if any(x > MAX_RADIANCE for x in c):
            self.fail(path, f"components must be <= {fmt_number(MAX_RADIANCE)} (got {fmt_value(c)})")
        return c

    def nonneg(self, value, path: str) -> float:
        x = self.number(value, path)
        if x < 0:
            self.fail(path, f"must be >= 0 (got {fmt_value(value)})")
        return x

    def in_range(self, value, path: str, lo: float, hi: float) -> float:
        x = self.number(value, path)
        if not lo <= x <= hi:
            self.fail(path, f"must be in [{fmt_number(lo)}, {fmt_number(hi)}] (got {fmt_value(value)})")
        return x

    def nonzero(self, value, path: str) -> tuple:
        v = self.vector(value, 3, path)
        if not any(v):
            self.fail(path, f"must be non-zero (got {fmt_value(v)})")
        return v

    def coordinates(self, v: tuple, path: str) -> tuple:
        """A position: every component in [-MAX_COORDINATE, MAX_COORDINATE] (composed with the
        camera in float64, it must still fit the GPU's float32)."""
        if any(abs(x) > MAX_COORDINATE for x in v):
            self.fail(path, f"components must be in [-{fmt_number(MAX_COORDINATE)}, {fmt_number(MAX_COORDINATE)}] "
                      f"(got {fmt_value(v)})")
        return v

    def length(self, v: tuple, path: str, what: str = "length") -> float:
        """A direction: its length in [MIN_LENGTH, MAX_COORDINATE] (normalised in float64, a shorter
        or longer vector would underflow or overflow to a NaN direction)."""
        n = math.hypot(*v)
        if not MIN_LENGTH <= n <= MAX_COORDINATE:
            self.fail(path, f"{what} must be in [{fmt_number(MIN_LENGTH)}, {fmt_number(MAX_COORDINATE)}] "
                      f"(got {fmt_value(v)}, {what} {n:.3g})")
        return n

    def choice(self, value, choices, path: str):
        if not isinstance(value, str) or value not in choices:
            hint = did_you_mean(value, choices) if isinstance(value, str) else ""
            self.fail(path, f"must be one of {_fmt_choices(choices)} (got {fmt_value(value)})" + hint)
        return value

    # -- sections ---------------------------------------------------------------------------------
    def scene(self, scene: Scene):
        self.instance(scene, Scene, "")
        self.colour(scene.ambient, "ambient")
        self.choice(scene.viewer, VIEWER_MODES, "viewer")
        if scene.background_env is not None:
            self.envmap(scene.background_env, "background_env")
        if scene.auto_error is not None:
            e = self.number(scene.auto_error, "auto_error")
            if not (e >= 0):
                self.fail("auto_error", f"must be >= 0 (got {fmt_value(scene.auto_error)})")
        self.camera(scene.camera, "camera")
        self.output(scene.output, "output")
        if not isinstance(scene.lights, (list, tuple)):
            self.fail("lights", f"expected a list of lights (got {fmt_value(scene.lights)})")
        if len(scene.lights) > MAX_LIGHTS:
            self.fail("lights", f"at most {MAX_LIGHTS} lights are allowed (got {len(scene.lights)})")
        for i, light in enumerate(scene.lights):
            self.light(light, f"lights[{i}]")
        if not isinstance(scene.materials, Mapping):
            self.fail("materials", f"expected a dict of materials (got {fmt_value(scene.materials)})")
        for name, material in scene.materials.items():
            if not isinstance(name, str) or not name:
                self.fail("materials", f"material names must be non-empty strings (got {fmt_value(name)})")
            self.material(material, f"materials.{_key(name)}")
        if not isinstance(scene.objects, (list, tuple)):
            self.fail("objects", f"expected a list of objects (got {fmt_value(scene.objects)})")
        if len(scene.objects) > MAX_OBJECTS:
            self.fail("objects", f"at most {MAX_OBJECTS} objects are allowed (got {len(scene.objects)})")
        for i, obj in enumerate(scene.objects):
            self.object(obj, f"objects[{i}]", scene.materials)

    def camera(self, cam: Camera, path: str):
        self.instance(cam, Camera, path)
        self.choice(cam.type, CAMERA_TYPES, f"{path}.type")
        eye = self.vector(cam.eye, 3, f"{path}.eye")
        target = self.vector(cam.target, 3, f"{path}.target")
        up = self.nonzero(cam.up, f"{path}.up")
        fov_y = self.number(cam.fov_y, f"{path}.fov_y")
        height = self.number(cam.height, f"{path}.height")
        near = self.number(cam.near, f"{path}.near")
        far = self.number(cam.far, f"{path}.far")
        d = tuple(t - e for t, e in zip(target, eye))
        if not all(math.isfinite(x) for x in d):
            self.fail(f"{path}.target", f"target - eye must be finite (got {fmt_value(d)})")
        if not any(d):
            self.fail(f"{path}.target", f"must differ from {path}.eye (both are {fmt_value(eye)})")
        cross = (up[1] * d[2] - up[2] * d[1], up[2] * d[0] - up[0] * d[2], up[0] * d[1] - up[1] * d[0])
        if math.hypot(*cross) <= 1e-9 * math.hypot(*up) * math.hypot(*d):
            self.fail(f"{path}.up", f"must not be parallel to target - eye (got up {fmt_value(up)}, "
                      f"target - eye {fmt_value(d)})")
        if cam.type == "perspective":
            if not 0 < fov_y < 180:
                self.fail(f"{path}.fov_y", f"must be in (0, 180) degrees (got {fmt_value(cam.fov_y)})")
            if fov_y < MIN_LENGTH:
                self.fail(f"{path}.fov_y", f"must be in [{fmt_number(MIN_LENGTH)}, 180) degrees (got {fmt_value(cam.fov_y)})")
            if near <= 0:
                self.fail(f"{path}.near", f"must be > 0 for a perspective camera (got {fmt_value(cam.near)})")
        else:
            if height <= 0:
                self.fail(f"{path}.height", f"must be > 0 for an orthographic camera (got {fmt_value(cam.height)})")
            if not MIN_LENGTH <= height <= MAX_COORDINATE:
                self.fail(f"{path}.height", f"must be in [{fmt_number(MIN_LENGTH)}, {fmt_number(MAX_COORDINATE)}] "
                          f"(got {fmt_value(cam.height)})")
        for name, value in (("near", near), ("far", far)):
            if abs(value) > MAX_COORDINATE:
                self.fail(f"{path}.{name}", f"must be in [-{fmt_number(MAX_COORDINATE)}, {fmt_number(MAX_COORDINATE)}] "
                          f"(got {fmt_value(value)})")
        if not far > near:
            self.fail(f"{path}.far", f"must be > near (got far {fmt_value(cam.far)}, near {fmt_value(cam.near)})")
        self.coordinates(eye, f"{path}.eye")
        self.coordinates(target, f"{path}.target")
        self.length(d, f"{path}.target", "distance from the eye")
        self.length(up, f"{path}.up")

    def output(self, out: Output, path: str):
        self.instance(out, Output, path)
        self.integer(out.width, f"{path}.width", 1, MAX_IMAGE_SIZE)
        self.integer(out.height, f"{path}.height", 1, MAX_IMAGE_SIZE)
        if not _is_number(out.samples) or not isinstance(out.samples, numbers.Integral) \
                or out.samples not in MSAA_SAMPLES:
            self.fail(f"{path}.samples", f"must be 1 or 4 (got {fmt_value(out.samples)})")
        self.colour(out.background, f"{path}.background", 4)

    def light(self, light, path: str):
        self.instance(light, (PointLight, DirectionalLight, SpotLight), path)
        tag = _tag_of(type(light))
        if light.type != tag:
            self.fail(f"{path}.type", f"must be {tag!r} for a {type(light).__name__} (got {fmt_value(light.type)})")
        self.colour(light.color, f"{path}.color")
        if self.nonneg(light.intensity, f"{path}.intensity") > MAX_RADIANCE:
            self.fail(f"{path}.intensity", f"must be <= {fmt_number(MAX_RADIANCE)} (got {fmt_value(light.intensity)})")
        self.colour(light.ambient, f"{path}.ambient")
        for name in ("diffuse", "specular"):
            if getattr(light, name) is not None:
                self.colour(getattr(light, name), f"{path}.{name}")
        att = self.vector(light.attenuation, 3, f"{path}.attenuation", "3 numbers [a0, a1, a2]")
        if any(a < 0 for a in att) or not sum(att) > 0:
            self.fail(f"{path}.attenuation",
                      f"a0, a1, a2 must be >= 0 with a0 + a1 + a2 > 0 (got {fmt_value(att)})")
        if any(a > MAX_COORDINATE for a in att):
            self.fail(f"{path}.attenuation", f"a0, a1, a2 must be <= {fmt_number(MAX_COORDINATE)} (got {fmt_value(att)})")
        if isinstance(light, (PointLight, SpotLight)):
            self.coordinates(self.vector(light.position, 3, f"{path}.position"), f"{path}.position")
        if isinstance(light, (DirectionalLight, SpotLight)):
            self.length(self.nonzero(light.direction, f"{path}.direction"), f"{path}.direction")
        if isinstance(light, SpotLight):
            cutoff = self.number(light.cutoff, f"{path}.cutoff")
            if not (0 <= cutoff <= 90 or cutoff == 180):
                self.fail(f"{path}.cutoff", f"must be in [0, 90] degrees or exactly 180 (no cone) "
                          f"(got {fmt_value(light.cutoff)})")
            self.in_range(light.exponent, f"{path}.exponent", 0, MAX_SPOT_EXPONENT)

    def material(self, m: Material, path: str):
        self.instance(m, Material, path)
        for name in ("k_a", "k_d", "k_s", "emission"):
            self.colour(getattr(m, name), f"{path}.{name}")
        self.in_range(m.n_s, f"{path}.n_s", 0, MAX_SHININESS)
        self.choice(m.specular_model, SPECULAR_MODELS, f"{path}.specular_model")
        if m.texture is not None:
            self.texture(m.texture, f"{path}.texture")
        if m.lightmap is not None:
            lp = f"{path}.lightmap"
            self.instance(m.lightmap, LightMap, lp)
            self.file_path(m.lightmap.path, f"{lp}.path")
            self.choice(m.lightmap.mode, ("multiply", "add"), f"{lp}.mode")
            self.in_range(m.lightmap.intensity, f"{lp}.intensity", 0, 1e6)
            self.choice(m.lightmap.colorspace, COLORSPACES, f"{lp}.colorspace")
            mg = m.lightmap.margin
            if not isinstance(mg, int) or isinstance(mg, bool) or not 0 <= mg <= 64:
                self.fail(f"{lp}.margin", f"must be an integer in [0, 64] (got {fmt_value(mg)})")
        if m.bump is not None:
            bp = f"{path}.bump"
            self.instance(m.bump, BumpMap, bp)
            self.file_path(m.bump.path, f"{bp}.path")
            self.choice(m.bump.kind, ("height", "normal"), f"{bp}.kind")
            self.in_range(m.bump.scale, f"{bp}.scale", -1e6, 1e6)
            self.choice(m.bump.colorspace, COLORSPACES, f"{bp}.colorspace")
        if m.env is not None:
            self.envmap(m.env, f"{path}.env")

    def envmap(self, e, ep: str):
        if True:
            self.instance(e, EnvMap, ep)
            given = [k for k, v in (("faces", bool(e.faces)), ("equirect", e.equirect is not None),
                                    ("cross", e.cross is not None)) if v]
            if len(given) != 1:
                self.fail(ep, "give exactly one of faces (6 images) / equirect / cross "
                          f"(got {', '.join(given) if given else 'none'})")
            if e.faces:
                if len(e.faces) != 6:
                    self.fail(f"{ep}.faces", f"must list 6 images +X, -X, +Y, -Y, +Z, -Z (got {len(e.faces)})")
                for k, f in enumerate(e.faces):
                    self.file_path(f, f"{ep}.faces[{k}]")
            elif e.equirect is not None:
                self.file_path(e.equirect, f"{ep}.equirect")
            else:
                self.file_path(e.cross, f"{ep}.cross")
            if not isinstance(e.size, int) or isinstance(e.size, bool) or not 1 <= e.size <= 4096:
                self.fail(f"{ep}.size", f"must be an integer in [1, 4096] (got {fmt_value(e.size)})")
            self.choice(e.colorspace, COLORSPACES, f"{ep}.colorspace")
            self.choice(e.combine, ("multiply", "mix", "add"), f"{ep}.combine")
            self.in_range(e.reflectivity, f"{ep}.reflectivity", 0, 1)
            self.in_range(e.refraction, f"{ep}.refraction", 0, 10)

    def texture(self, t: Texture, path: str):
        self.instance(t, Texture, path)
        self.file_path(t.path, f"{path}.path")
        self.choice(t.colorspace, COLORSPACES, f"{path}.colorspace")
        self.choice(t.filter, TEXTURE_FILTERS, f"{path}.filter")
        if not isinstance(t.wrap, (tuple, list)) or len(t.wrap) != 2:
            self.fail(f"{path}.wrap", f"expected 2 wrap modes [u, v], each one of {_fmt_choices(TEXTURE_WRAPS)} (got {fmt_value(t.wrap)})")
        for k, w in enumerate(t.wrap):
            self.choice(w, TEXTURE_WRAPS, f"{path}.wrap[{k}]")
        self.choice(t.modulate, TEXTURE_MODULATES, f"{path}.modulate")
        self.choice(t.mapping, UV_MAPPINGS, f"{path}.mapping")
        self.choice(t.omap, UV_OMAPS, f"{path}.omap")
        self.coordinates(self.vector(t.center, 3, f"{path}.center"), f"{path}.center")
        a = self.nonzero(t.axis, f"{path}.axis")
        u = self.nonzero(t.up, f"{path}.up")
        self.length(a, f"{path}.axis")
        self.length(u, f"{path}.up")
        cross = (a[1] * u[2] - a[2] * u[1], a[2] * u[0] - a[0] * u[2], a[0] * u[1] - a[1] * u[0])
        if math.hypot(*cross) <= 1e-6 * math.hypot(*a) * math.hypot(*u):
            self.fail(f"{path}.up", f"must not be parallel to axis (got up {fmt_value(t.up)}, axis {fmt_value(t.axis)})")
        for name in ("size", "radius"):
            v = self.number(getattr(t, name), f"{path}.{name}")
            if not (v > 0):
                self.fail(f"{path}.{name}", f"must be > 0 (got {fmt_value(getattr(t, name))})")

    def object(self, obj: Object, path: str, materials: Mapping):
        self.instance(obj, Object, path)
        if obj.name is not None and not isinstance(obj.name, str):
            self.fail(f"{path}.name", f"expected a string (got {fmt_value(obj.name)})")
        if (obj.mesh is None) == (obj.primitive is None):
            got = "neither" if obj.mesh is None else "both"
            self.fail(path, f"exactly one of mesh / primitive must be given (got {got})")
        if obj.mesh is not None:
            self.file_path(obj.mesh, f"{path}.mesh")
        else:
            self.primitive(obj.primitive, f"{path}.primitive")
        if not isinstance(obj.material, str) or obj.material not in materials:
            hint = did_you_mean(obj.material, [str(k) for k in materials]) if isinstance(obj.material, str) else ""
            defined = _fmt_choices(materials) if materials else "none"
            self.fail(f"{path}.material", f"no material named {fmt_value(obj.material)} "
                      f"(defined: {defined})" + hint)
        self.choice(obj.shading, SHADING_MODES, f"{path}.shading")
        if obj.displacement is not None:
            dp = f"{path}.displacement"
            self.instance(obj.displacement, Displacement, dp)
            self.file_path(obj.displacement.path, f"{dp}.path")
            self.in_range(obj.displacement.scale, f"{dp}.scale", -1e6, 1e6)
            lv = obj.displacement.level
            if not isinstance(lv, int) or isinstance(lv, bool) or not 0 <= lv <= 6:
                self.fail(f"{dp}.level", f"must be an integer in [0, 6] (got {fmt_value(lv)})")
            if not isinstance(obj.displacement.adaptive, bool):
                self.fail(f"{dp}.adaptive", f"expected true or false (got {fmt_value(obj.displacement.adaptive)})")
            tol = self.number(obj.displacement.tolerance, f"{dp}.tolerance")
            if not tol > 0:
                self.fail(f"{dp}.tolerance", f"must be > 0 pixels (got {fmt_value(obj.displacement.tolerance)})")
            self.choice(obj.displacement.colorspace, COLORSPACES, f"{dp}.colorspace")
        self.choice(obj.normals, NORMAL_MODES, f"{path}.normals")
        self.transform(obj.transform, f"{path}.transform")

    def file_path(self, value, path: str):
        """A path the scene refers to: a non-empty str / PathLike without NUL that the file system
        can encode; in restricted mode, inside the scene's folder."""
        if not isinstance(value, (str, os.PathLike)):
            self.fail(path, f"expected a non-empty file path (got {fmt_value(value)})")
        text = os.fspath(value)
        if not isinstance(text, str) or not text:
            self.fail(path, f"expected a non-empty file path (got {fmt_value(value)})")
        if "\0" in text:
            self.fail(path, f"a file path must not contain a NUL character (got {fmt_value(text)})")
        try:
            os.fsencode(text)
        except UnicodeEncodeError:
            self.fail(path, f"not a valid file name: it cannot be encoded for the file system "
                      f"(got {fmt_value(text)})")
        scene = self.scene_
        if scene is not None and getattr(scene, "restrict_paths", False):
            scene.resolve_path(text, field=path)

    def primitive(self, prim: Primitive, path: str):
        self.instance(prim, Primitive, path)
        self.choice(prim.kind, PRIMITIVE_KINDS, f"{path}.kind")
        if not isinstance(prim.params, Mapping):
            self.fail(path, f"params must be a dict (got {fmt_value(prim.params)})")
        for k, v in prim.params.items():
            self.finite_everywhere(v, f"{path}.{_key(k)}")

    def finite_everywhere(self, value, path: str):
        if _is_number(value) and not math.isfinite(_to_float(value)):
            self.fail(path, f"must be finite (got {fmt_value(value)})")
        if isinstance(value, (list, tuple)):
            for x in value:
                self.finite_everywhere(x, path)
        elif isinstance(value, Mapping):
            for k, x in value.items():
                self.finite_everywhere(x, f"{path}.{_key(k)}")

    def transform(self, t: Transform, path: str):
        self.instance(t, Transform, path)
        translate = self.vector(t.translate, 3, f"{path}.translate")
        self.vector(t.rotate, 3, f"{path}.rotate", "3 numbers [x, y, z] (degrees)")
        scale = self.vector(t.scale, 3, f"{path}.scale")
        if any(s == 0 for s in scale):
            self.fail(f"{path}.scale", f"components must be non-zero; negative ones mirror (got {fmt_value(scale)})")
        if not all(MIN_LENGTH <= abs(s) <= MAX_COORDINATE for s in scale):
            self.fail(f"{path}.scale", f"components must have a magnitude in [{fmt_number(MIN_LENGTH)}, "
                      f"{fmt_number(MAX_COORDINATE)}]; negative ones mirror (got {fmt_value(scale)})")
        self.coordinates(translate, f"{path}.translate")


def validate_scene(scene: Scene) -> None:
    """Check a scene (built in code or loaded) against every range in docs/scene-format.md.

    Raises :class:`InputError` ``(scene.source or "<scene>", field, message)`` for the first
    problem found; the field is spelled as in the file (``lights[2].cutoff``,
    ``materials.red.n_s``) and the message gives the allowed range and the value found.
    """
    source = getattr(scene, "source", None) or "<scene>"
    _Validator(source, scene if isinstance(scene, Scene) else None).scene(scene)
