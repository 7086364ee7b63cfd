"""The scene model: the dataclasses a scene file becomes, and what a Scene can do (validate, resolve paths, copy, write).

The same scene can be written as a file (see docs/scene-format.md) or built in Python::

    from wgpu_illum import Scene, Camera, PointLight, Material, Object, Primitive
    scene = Scene(camera=Camera(eye=(0, 1, 4)),
                  lights=[PointLight(position=(2, 3, 2))],
                  materials={"red": Material(k_d=(0.8, 0.1, 0.1))},
                  objects=[Object(primitive=Primitive("sphere"), material="red")])

All colours are linear RGB.  Angles are in degrees.  Lengths are in scene units.  Ranges and
allowed values are declared once, in scene/declaration.py (the Literal annotations below take
their choices from there); reading files is scene/read.py and scene/files.py, validation
scene/validate.py.
"""

from __future__ import annotations

import copy
import dataclasses
import numbers
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Union

from wgpu_illum.core.enums import COLORSPACES, NORMAL_MODES
from wgpu_illum.scene import paths, validate
from wgpu_illum.scene.declaration import (BAKE_MODES, BUMP_KINDS, CAMERA_TYPES, ENV_COMBINE_MODES, LIGHTMAP_MODES,
                                          NOT_IN_FILE, PRIMITIVE_KINDS, RENDER_METHODS, SHADING_MODES,
                                          SPECULAR_MODELS, TEXTURE_FILTERS,
                                          TEXTURE_MODULATES, UV_MAPPINGS, UV_OMAPS, VIEWER_MODES)
from wgpu_illum.scene.values import is_array

Vec3 = tuple[float, float, float]
Mat4 = tuple[float, float, float, float, float, float, float, float,
             float, float, float, float, float, float, float, float]


@dataclass
class Camera:
    """Perspective (``fov_y`` in degrees) or orthographic (``height``: the visible vertical extent)."""
    type: Literal[CAMERA_TYPES] = "perspective"
    eye: Vec3 = (0.0, 0.0, 5.0)
    target: Vec3 = (0.0, 0.0, 0.0)
    up: Vec3 = (0.0, 1.0, 0.0)
    fov_y: float = 45.0          # perspective only, (0, 180)
    height: float = 2.0          # orthographic only, > 0
    near: float = 0.1            # > 0 (perspective), < far
    far: float = 100.0
    frame: bool = False          # replace eye / target / near / far (orthographic: height) by a framing of the bounds


@dataclass
class _LightBase:
    color: Vec3 = (1.0, 1.0, 1.0)         # I_l (linear RGB), >= 0
    intensity: float = 1.0                # multiplies color, >= 0
    attenuation: Vec3 = (1.0, 0.0, 0.0)   # [a0, a1, a2] of f_rad = 1/(a0 + a1 d + a2 d^2); each >= 0, sum > 0
    ambient: Vec3 = (0.0, 0.0, 0.0)       # per-light ambient I_l,amb (OpenGL GL_AMBIENT), >= 0
    diffuse: Vec3 | None = None           # optional separate diffuse colour (GL_DIFFUSE); default color*intensity
    specular: Vec3 | None = None          # optional separate specular colour (GL_SPECULAR); default color*intensity
    shadows: bool = False                 # cast shadows: the visibility V_l multiplies the diffuse and specular terms


@dataclass
class _SphereLight:
    """What a point or spot light adds for soft shadows: a sphere of ``radius`` (None: a point)
    whose visibility is averaged over ``shadow_samples`` rays (wgsl/shadows.wgsl)."""
    radius: float | None = None           # > 0: a sphere light (soft shadows); None: a point
    shadow_samples: int = 16              # [1, 256] rays per shading point to a sphere light


@dataclass
class PointLight(_SphereLight, _LightBase):
    position: Vec3 = (0.0, 5.0, 5.0)
    type: Literal["point"] = "point"
    range: float | None = None            # glTF's range window: f_rad x clamp(1 - (d/range)^4, 0, 1)^2; None: none


@dataclass
class DirectionalLight(_LightBase):
    direction: Vec3 = (0.0, -1.0, -1.0)   # the direction the light travels (from the light into the scene)
    type: Literal["directional"] = "directional"


@dataclass
class SpotLight(_SphereLight, _LightBase):
    position: Vec3 = (0.0, 5.0, 5.0)
    direction: Vec3 = (0.0, -1.0, -1.0)   # V_light: the cone axis, pointing away from the light
    cutoff: float = 30.0                  # theta_l in degrees, [0, 90] or exactly 180 (180 = no cone, as OpenGL)
    exponent: float = 0.0                 # a_l, >= 0
    type: Literal["spot"] = "spot"
    range: float | None = None            # as PointLight.range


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
    colorspace: Literal[COLORSPACES] = "auto"
    filter: Literal[TEXTURE_FILTERS] = "trilinear"
    wrap: list[str] = field(default_factory=lambda: ["repeat", "repeat"])   # [u, v]
    modulate: Literal[TEXTURE_MODULATES] = "kd+ka"
    mapping: Literal[UV_MAPPINGS] = "mesh"
    omap: Literal[UV_OMAPS] = "surface_normal"
    center: Vec3 = (0.0, 0.0, 0.0)
    axis: Vec3 = (0.0, 1.0, 0.0)
    up: Vec3 = (0.0, 0.0, 1.0)
    size: float = 1.0
    radius: float = 1.0
    uv_transform: tuple[float, float, float, float, float, float] | None = None   # mapping "mesh": [a, b, c, d, e, f]


@dataclass
class BumpMap:
    """A bump map (Blinn 1978): a height map h(u, v) perturbs the shading normal,
    N' = N + scale (h_u (N x P_v) - h_v (N x P_u)) / |N|, with P_u, P_v the surface's derivatives
    along the mesh uvs (per-vertex tangent frames from uvs and positions, not screen-space
    derivatives); or a tangent-space normal map (kind = "normal": N' = T n_x + B n_y + N n_z,
    n = 2 rgb - 1).  Needs mesh uvs; Phong shading only (a per-vertex perturbation is lost)."""
    path: str | Path = ""
    kind: Literal[BUMP_KINDS] = "height"
    scale: float = 1.0
    colorspace: Literal[COLORSPACES] = "linear"


@dataclass
class LightMap:
    """A light (illumination) map, as in Quake: baked light on a second uv set (the mesh's, or one
    generated with xatlas), looked up bilinearly per fragment in every shading mode.  mode
    "multiply": I' = I x intensity L (the shaded result times the map: texture x light map when
    the material's lighting is just its texture); "add": I' = I + intensity k_d L (baked light
    reflected by k_d; the base texture, if any, is not applied to it).  The map is dilated by `margin` texels around the charts so
    their edges do not bleed."""
    path: str | Path = ""
    mode: Literal[LIGHTMAP_MODES] = "multiply"
    intensity: float = 1.0
    colorspace: Literal[COLORSPACES] = "auto"
    margin: int = 2
    lights_diffuse: bool = True


@dataclass
class EmissionMap:
    """An emission map (glTF's emissiveTexture): the material's emission e becomes e E(uv) per
    fragment, on the mesh's uvs, bilinear on level 0, in every shading mode."""
    path: str | Path = ""
    colorspace: Literal[COLORSPACES] = "auto"
    wrap: list[str] = field(default_factory=lambda: ["repeat", "repeat"])   # [u, v]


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
    colorspace: Literal[COLORSPACES] = "auto"
    combine: Literal[ENV_COMBINE_MODES] = "mix"
    reflectivity: float = 1.0
    refraction: float = 0.0


@dataclass
class Material:
    k_a: Vec3 = (0.2, 0.2, 0.2)
    k_d: Vec3 = (0.8, 0.8, 0.8)
    k_s: Vec3 = (0.0, 0.0, 0.0)
    n_s: float = 32.0                     # shininess, [0, 10000]
    emission: Vec3 = (0.0, 0.0, 0.0)
    specular_model: Literal[SPECULAR_MODELS] = "blinn"
    texture: Texture | None = None       # base-colour map (see Texture)
    env: EnvMap | None = None            # cube environment map (see EnvMap)
    bump: BumpMap | None = None          # bump or normal map (see BumpMap)
    lightmap: LightMap | None = None     # light map (see LightMap)
    emission_map: EmissionMap | None = None   # multiplies emission (see EmissionMap)
    k_r: Vec3 = (0.0, 0.0, 0.0)          # mirror reflectance (method = "raytrace")
    k_t: Vec3 = (0.0, 0.0, 0.0)          # transmittance (method = "raytrace")
    ior: float = 1.5                      # index of refraction, [1, 4]


@dataclass
class Primitive:
    """A built-in mesh.  Parameters per kind (defaults in brackets):

    sphere: radius [1], segments [64] (around), rings [32] (pole to pole)
    plane: size [(2, 2)] (x, z extent; the plane is y = 0 facing +y), divisions [(1, 1)]
    box: size [(1, 1, 1)], divisions [1] per edge
    cylinder: radius [0.5], height [1] (along y, centred), segments [64], rings [1], caps [True]
    torus: major_radius [1], minor_radius [0.25], major_segments [64], minor_segments [32]
    """
    kind: Literal[PRIMITIVE_KINDS] = "sphere"
    params: dict = field(default_factory=dict)


@dataclass
class Transform:
    """Applied as M = T(translate) R(rotate) S(scale); rotate is XYZ Euler angles in degrees
    (rotation about x first, then y, then z, all about the fixed axes).  Scale may be non-uniform and
    negative (mirroring)."""
    translate: Vec3 = (0.0, 0.0, 0.0)
    rotate: Vec3 = (0.0, 0.0, 0.0)
    scale: Vec3 = (1.0, 1.0, 1.0)
    matrix: Mat4 | None = None            # row-major 4x4 affine; replaces translate, rotate, scale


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
    colorspace: Literal[COLORSPACES] = "linear"


@dataclass
class Object:
    mesh: str | Path | None = None        # a file trimesh reads; relative paths resolve against the scene file
    primitive: Primitive | None = None    # exactly one of mesh / primitive
    material: str = "default"
    shading: Literal[SHADING_MODES] = "phong"
    normals: Literal[NORMAL_MODES] = "file"
    transform: Transform = field(default_factory=Transform)
    name: str | None = None
    displacement: Displacement | None = None   # displacement map (see Displacement)
    part: tuple[float, float] | None = None    # glTF [mesh, primitive]: only that primitive of the file
    bake: bool = True                     # wgpu-illum bake writes this object's light map

    def __post_init__(self):
        if isinstance(self.primitive, str):       # the file format's shorthand: primitive = "sphere"
            self.primitive = Primitive(self.primitive)


@dataclass
class BakeSettings:
    """The scene's [bake] table (wgpu-illum bake, radiosity/run.py): bounces (0..64 or "converge":
    until the residual), light-map texels per unit, the residual that ends a bake, the mode
    ("indirect": interreflection only, lights stay live; "all": every diffuse term baked) and
    the gathering rays per texel."""
    bounces: int | str = "converge"
    resolution: float = 8.0
    residual: float = 1e-3
    mode: Literal[BAKE_MODES] = "indirect"
    rays: int = 64


@dataclass
class Output:
    width: int = 640                      # [1, device max texture size]
    height: int = 480
    background: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)  # linear RGBA
    samples: int = 1                      # MSAA: 1 or 4

    def __post_init__(self):
        bg = self.background
        if isinstance(bg, (list, tuple)) and len(bg) == 3:   # as in files: [r, g, b] means alpha 1
            self.background = (*bg, 1.0)


@dataclass
class GltfImport:
    """A glTF file pulled into a TOML/JSON scene when it is read (scene/gltf.py): its primitives
    as objects, its materials, and optionally its lights and one camera."""
    path: str | Path = ""
    lights: bool = False
    camera: str | None = None             # a camera's name or index ("0"); None: keep the scene's


@dataclass
class Raytrace:
    max_depth: int = 4                    # [0, 16] bounces after the primary ray
    samples: int = 1                      # [1, 256] stratified primary rays per pixel


@dataclass
class Scene:
    camera: Camera = field(default_factory=Camera)
    lights: list[Light] = field(default_factory=list)
    ambient: Vec3 = (0.0, 0.0, 0.0)       # global ambient I_a
    viewer: Literal[VIEWER_MODES] = "local"
    auto_error: float | None = None       # shading = "auto": Gouraud where its predicted error <= this (default 1/255)
    background_env: EnvMap | None = None  # draw this cube environment as the background (combine/reflectivity unused)
    materials: dict[str, Material] = field(default_factory=lambda: {"default": Material()})
    objects: list[Object] = field(default_factory=list)
    output: Output = field(default_factory=Output)
    gltf: list[GltfImport] = field(default_factory=list)   # expanded (and emptied) by load_scene; make_plan expands a copy
    method: Literal[RENDER_METHODS] = "raster"
    raytrace: Raytrace = field(default_factory=Raytrace)
    bake: BakeSettings | None = None      # [bake]: wgpu-illum bake's settings (the renderer ignores them)
    source: str | None = None             # the file it came from (for messages); None when built in code
    base_dir: Path | None = None          # relative mesh paths resolve against this
    restrict_paths: bool = False          # refuse paths that resolve outside base_dir (not a file field)
    warnings: list[str] = field(default_factory=list)   # lines about what a glTF import did not use (not a file field)

    def validate(self) -> None:
        """Check every range (see :func:`wgpu_illum.scene.validate.validate_scene`); raises :class:`InputError`."""
        validate.validate_scene(self)

    def resolve_path(self, p: str | os.PathLike, field: str | None = None) -> Path:
        """``p`` as a path: absolute paths (and ``~``) as given, relative ones against ``base_dir``
        (the scene file's folder), or the current directory when ``base_dir`` is None.

        With ``restrict_paths`` on, a path that resolves (after ``~``, ``..`` and symbolic links)
        outside that folder raises :class:`InputError` naming ``field`` (e.g. ``objects[0].mesh``);
        the path returned is then the resolved one.  ``~user`` for a user that does not exist is
        left as it is (a relative path).  See scene/paths.py (restricted mode)."""
        return paths.resolve_path(p, self.base_dir, self.restrict_paths, self.source, field)

    def with_overrides(self, width: int | None = None, height: int | None = None,
                       shading: str | None = None, samples: int | None = None,
                       method: str | None = None) -> "Scene":
        """A deep copy with the given output settings replaced; ``shading`` applies to every object;
        ``method``: "raster" or "raytrace".  Arguments left as None keep the scene's value.  The
        copy is not validated."""
        scene = copy.deepcopy(self)
        if method is not None:
            scene.method = method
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
# Writing
# ------------------------------------------------------------------------------------------------

def file_fields(cls) -> tuple[str, ...]:
    """A dataclass's fields that the file holds, in the dataclass's order."""
    skip = NOT_IN_FILE.get(cls.__name__, ())
    return tuple(f.name for f in dataclasses.fields(cls) if f.name not in skip)


def _plain(value):
    if isinstance(value, Primitive):
        return {"kind": value.kind, **_plain(value.params)}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        names = file_fields(type(value))
        out = {"type": value.type} if "type" in names else {}
        for name in names:
            v = getattr(value, name)
            if v is not None and name not in out:
                out[name] = _plain(v)
        return out
    if isinstance(value, Mapping):             # materials, Primitive.params: kept as they are
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)) or is_array(value):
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
