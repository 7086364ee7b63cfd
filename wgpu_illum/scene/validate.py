"""Validation of a scene (built in code or read from a file): every field against what scene/declaration.py
declares for it, then the cross-field checks that no single field can say.

The field checks are driven by the declaration (its spec classes: Number, Vector, Choice, ...); the
cross-field checks (``CROSS_FIELD_CHECKS``) are code, one named function each.  The first problem
found raises :class:`InputError` ``(source, field, message)``; the message gives the allowed range
and the value found.  Objects are recognised by their dataclass's name (the declaration's
``Section.cls``), so this module does not import the dataclasses (scene/model.py imports it).
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Mapping

from wgpu_illum.core.errors import InputError, did_you_mean
from wgpu_illum.core.text import fmt_number, fmt_value
from wgpu_illum.scene import declaration as d
from wgpu_illum.scene.paths import file_path_problem
from wgpu_illum.scene.values import fmt_choices, is_array, is_number, join, key, to_float


def _is_a(value, cls_name: str) -> bool:
    return any(c.__name__ == cls_name for c in type(value).__mro__)


def _cross(a, b) -> tuple:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


class _Validator:
    def __init__(self, source: str, scene=None):
        self.source = source
        self.scene_ = scene

    def fail(self, path: str, message: str):
        raise InputError(self.source, path or None, message)

    # -- values -----------------------------------------------------------------------------------
    def instance(self, value, names, path: str):
        names = (names,) if isinstance(names, str) else names
        if not any(_is_a(value, n) for n in names):
            self.fail(path, f"expected a {' or '.join(names)} (got {fmt_value(value)})")

    def number(self, value, path: str) -> float:
        if not is_number(value):
            self.fail(path, f"expected a number (got {fmt_value(value)})")
        x = to_float(value)
        if not math.isfinite(x):
            self.fail(path, f"must be finite (got {fmt_value(value)})")
        return x

    def integer(self, value, path: str, lo: int, hi: int) -> int:
        if not is_number(value) or not isinstance(value, numbers.Integral) or not lo <= value <= hi:
            self.fail(path, f"must be an integer in [{lo}, {hi}] (got {fmt_value(value)})")
        return int(value)

    def vector(self, value, n: int, path: str, what: str | None = None) -> tuple:
        if isinstance(value, (str, bytes, Mapping)) or not (
                isinstance(value, (list, tuple)) or is_array(value)) or len(value) != n \
                or not all(is_number(x) for x in list(value)):
            self.fail(path, f"expected {what or f'{n} numbers [x, y, z]'} (got {fmt_value(value)})")
        out = tuple(to_float(x) for x in list(value))
        if not all(math.isfinite(x) for x in out):
            self.fail(path, f"must be finite (got {fmt_value(value)})")
        return out

    def nonzero(self, value, path: str) -> tuple:
        v = self.vector(value, 3, path)
        if not any(v):
            self.fail(path, f"must be non-zero (got {fmt_value(v)})")
        return v

    def length(self, v: tuple, path: str, what: str = "length") -> float:
        """A direction: its length in [MIN_LENGTH, MAX_COORDINATE] (normalised in float64, a shorter
        or longer vector would underflow or overflow to a NaN direction)."""
        n = math.hypot(*v)
        if not d.MIN_LENGTH <= n <= d.MAX_COORDINATE:
            self.fail(path, f"{what} must be in [{fmt_number(d.MIN_LENGTH)}, {fmt_number(d.MAX_COORDINATE)}] "
                      f"(got {fmt_value(v)}, {what} {n:.3g})")
        return n

    def choice(self, value, choices, path: str):
        if not isinstance(value, str) or value not in choices:
            hint = did_you_mean(value, choices) if isinstance(value, str) else ""
            self.fail(path, f"must be one of {fmt_choices(choices)} (got {fmt_value(value)})" + hint)
        return value

    def file_path(self, value, path: str):
        """A path the scene refers to (scene/paths.py); in restricted mode, inside the scene's folder."""
        problem = file_path_problem(value)
        if problem:
            self.fail(path, problem)
        scene = self.scene_
        if scene is not None and getattr(scene, "restrict_paths", False):
            scene.resolve_path(os.fspath(value), field=path)

    def finite_everywhere(self, value, path: str):
        if is_number(value) and not math.isfinite(to_float(value)):
            self.fail(path, f"must be finite (got {fmt_value(value)})")
        if isinstance(value, (list, tuple)):
            for x in value:
                self.finite_everywhere(x, path)
        elif isinstance(value, Mapping):
            for k, x in value.items():
                self.finite_everywhere(x, f"{path}.{key(k)}")

    # -- the declaration's specs ------------------------------------------------------------------
    def check_number(self, spec: d.Number, value, path: str):
        x = self.number(value, path)
        lo, hi, got = spec.lo, spec.hi, f" (got {fmt_value(value)})"
        if spec.also is not None and x == spec.also:
            return
        below = lo is not None and (x <= lo if spec.lo_open else x < lo)
        above = hi is not None and x > hi
        if lo is not None and hi is not None and not spec.split:
            if below or above:
                also = f" or exactly {fmt_number(spec.also)} ({spec.also_note})" if spec.also is not None else ""
                self.fail(path, f"must be in {'(' if spec.lo_open else '['}{fmt_number(lo)}, {fmt_number(hi)}]{spec.unit}{also}{got}")
        elif below:
            self.fail(path, f"must be {'>' if spec.lo_open else '>='} {fmt_number(lo)}{spec.unit}{got}")
        elif above:
            self.fail(path, f"must be <= {fmt_number(hi)}{spec.unit}{got}")

    def check_integer(self, spec: d.Integer, value, path: str):
        if spec.also is not None:
            whole = is_number(value) and isinstance(value, numbers.Integral) and not isinstance(value, bool)
            if value != spec.also and not (whole and spec.lo <= value <= spec.hi):
                self.fail(path, f"must be an integer in [{spec.lo}, {spec.hi}] or {fmt_value(spec.also)} "
                          f"(got {fmt_value(value)})")
        elif spec.choices:
            if not is_number(value) or not isinstance(value, numbers.Integral) or value not in spec.choices:
                self.fail(path, f"must be {' or '.join(str(c) for c in spec.choices)} (got {fmt_value(value)})")
        else:
            self.integer(value, path, spec.lo, spec.hi)

    def check_vector(self, spec: d.Vector, value, path: str):
        v = self.vector(value, spec.n, path, spec.what)
        lo, hi = spec.lo, spec.hi
        if spec.split:
            if lo is not None and any(x < lo for x in v):
                label = f"{spec.lo_label} " if spec.lo_label else ""
                self.fail(path, f"{label}must be >= {fmt_number(lo)} (got {fmt_value(v)})")
            if hi is not None and any(x > hi for x in v):
                self.fail(path, f"{spec.label} must be <= {fmt_number(hi)} (got {fmt_value(v)})")
        elif lo is not None and any(not lo <= x <= hi for x in v):
            self.fail(path, f"{spec.label} must be in [{fmt_number(lo)}, {fmt_number(hi)}] (got {fmt_value(v)})")

    def check_scale(self, value, path: str):
        scale = self.vector(value, 3, path)
        if any(s == 0 for s in scale):
            self.fail(path, f"components must be non-zero; negative ones mirror (got {fmt_value(scale)})")
        if not all(d.MIN_LENGTH <= abs(s) <= d.MAX_COORDINATE for s in scale):
            self.fail(path, f"components must have a magnitude in [{fmt_number(d.MIN_LENGTH)}, "
                      f"{fmt_number(d.MAX_COORDINATE)}]; negative ones mirror (got {fmt_value(scale)})")

    def check_paths(self, spec: d.Path, value, path: str):
        if spec.n is None:
            self.file_path(value, path)
            return
        if not isinstance(value, (list, tuple)):
            self.fail(path, f"expected a list of {spec.what} (got {fmt_value(value)})")
        if len(value) != spec.n:
            self.fail(path, f"must list {spec.what} (got {len(value)})")
        for k, f in enumerate(value):
            self.file_path(f, f"{path}[{k}]")

    def check_choices(self, spec: d.Choices, value, path: str):
        if not isinstance(value, (tuple, list)) or len(value) != spec.n:
            self.fail(path, f"expected {spec.what}, each one of {fmt_choices(spec.choices)} (got {fmt_value(value)})")
        for k, w in enumerate(value):
            self.choice(w, spec.choices, f"{path}[{k}]")

    def check_tables(self, spec: d.Tables, value, path: str):
        if spec.named:
            if not isinstance(value, Mapping):
                self.fail(path, f"expected a dict of {spec.what} (got {fmt_value(value)})")
            for name, item in value.items():
                if not isinstance(name, str) or not name:
                    self.fail(path, f"material names must be non-empty strings (got {fmt_value(name)})")
                self.section(item, spec.section, f"{path}.{key(name)}")
            return
        if not isinstance(value, (list, tuple)):
            self.fail(path, f"expected a list of {spec.what} (got {fmt_value(value)})")
        if len(value) > spec.max_count:
            self.fail(path, f"at most {spec.max_count} {spec.what} are allowed (got {len(value)})")
        for i, item in enumerate(value):
            if spec.by_type:
                self.instance(item, tuple(d.SECTIONS[t].cls for t in spec.by_type), f"{path}[{i}]")
                kind = next(t for t in spec.by_type if _is_a(item, d.SECTIONS[t].cls))
                self.section(item, kind, f"{path}[{i}]")
            else:
                self.section(item, spec.section, f"{path}[{i}]")

    def check_primitive(self, spec: d.PrimitiveSpec, prim, path: str):
        self.instance(prim, "Primitive", path)
        self.choice(prim.kind, spec.kinds, f"{path}.kind")
        if not isinstance(prim.params, Mapping):
            self.fail(path, f"params must be a dict (got {fmt_value(prim.params)})")
        for k, v in prim.params.items():
            self.finite_everywhere(v, f"{path}.{key(k)}")

    def check(self, spec, value, path: str):
        """``value`` against one field's spec."""
        if isinstance(spec, d.Number):
            self.check_number(spec, value, path)
        elif isinstance(spec, d.Integer):
            self.check_integer(spec, value, path)
        elif isinstance(spec, d.Vector):
            self.check_vector(spec, value, path)
        elif isinstance(spec, d.Direction):
            self.length(self.nonzero(value, path), path)
        elif isinstance(spec, d.Scale):
            self.check_scale(value, path)
        elif isinstance(spec, d.Choice):
            self.choice(value, spec.choices, path)
        elif isinstance(spec, d.Choices):
            self.check_choices(spec, value, path)
        elif isinstance(spec, d.Path):
            self.check_paths(spec, value, path)
        elif isinstance(spec, d.Text):
            if not isinstance(value, str):
                self.fail(path, f"expected a string (got {fmt_value(value)})")
        elif isinstance(spec, d.Flag):
            if not isinstance(value, bool):
                self.fail(path, f"expected true or false (got {fmt_value(value)})")
        elif isinstance(spec, d.Table):
            self.section(value, spec.section, path)
        elif isinstance(spec, d.Tables):
            self.check_tables(spec, value, path)
        elif isinstance(spec, d.PrimitiveSpec):
            self.check_primitive(spec, value, path)
        else:
            raise TypeError(f"scene declaration: no check for {spec!r} ({path})")

    def section(self, value, name: str, path: str):
        """An object of section ``name``: its class, every declared field, then its cross-field checks."""
        sec = d.SECTIONS[name]
        self.instance(value, sec.cls, path)
        if sec.tag is not None and value.type != sec.tag:
            self.fail(join(path, "type"), f"must be {sec.tag!r} for a {type(value).__name__} "
                      f"(got {fmt_value(value.type)})")
        for f in sec.fields:
            v = getattr(value, f.name)
            if v is None and f.optional or isinstance(f.spec, d.Path) and f.spec.n and not v:
                continue                  # not given (an empty list of faces is not given either)
            self.check(f.spec, v, join(path, f.name))
        for check in CROSS_FIELD_CHECKS.get(name, ()):
            check(self, value, path)


# ------------------------------------------------------------------------------------------------
# Cross-field checks (declared in words as Section.cross / Section.one_of)
# ------------------------------------------------------------------------------------------------

def camera_view(v: _Validator, cam, path: str):
    """target - eye finite, non-zero and of a length in [MIN_LENGTH, MAX_COORDINATE]; up not parallel to it."""
    eye, target, up = (tuple(to_float(x) for x in list(getattr(cam, n))) for n in ("eye", "target", "up"))
    dv = tuple(t - e for t, e in zip(target, eye))
    if not all(math.isfinite(x) for x in dv):
        v.fail(f"{path}.target", f"target - eye must be finite (got {fmt_value(dv)})")
    if not any(dv):
        v.fail(f"{path}.target", f"must differ from {path}.eye (both are {fmt_value(eye)})")
    if math.hypot(*_cross(up, dv)) <= 1e-9 * math.hypot(*up) * math.hypot(*dv):
        v.fail(f"{path}.up", f"must not be parallel to target - eye (got up {fmt_value(up)}, "
               f"target - eye {fmt_value(dv)})")
    v.length(dv, f"{path}.target", "distance from the eye")


def camera_projection(v: _Validator, cam, path: str):
    """Perspective: fov_y in (0, 180) (and >= MIN_LENGTH), near > 0; orthographic: height in
    [MIN_LENGTH, MAX_COORDINATE]; far > near."""
    if cam.type == "perspective":
        fov_y = to_float(cam.fov_y)
        if not 0 < fov_y < 180:
            v.fail(f"{path}.fov_y", f"must be in (0, 180) degrees (got {fmt_value(cam.fov_y)})")
        if fov_y < d.MIN_LENGTH:
            v.fail(f"{path}.fov_y", f"must be in [{fmt_number(d.MIN_LENGTH)}, 180) degrees (got {fmt_value(cam.fov_y)})")
        if to_float(cam.near) <= 0:
            v.fail(f"{path}.near", f"must be > 0 for a perspective camera (got {fmt_value(cam.near)})")
    else:
        height = to_float(cam.height)
        if height <= 0:
            v.fail(f"{path}.height", f"must be > 0 for an orthographic camera (got {fmt_value(cam.height)})")
        if not d.MIN_LENGTH <= height <= d.MAX_COORDINATE:
            v.fail(f"{path}.height", f"must be in [{fmt_number(d.MIN_LENGTH)}, {fmt_number(d.MAX_COORDINATE)}] "
                   f"(got {fmt_value(cam.height)})")
    if not to_float(cam.far) > to_float(cam.near):
        v.fail(f"{path}.far", f"must be > near (got far {fmt_value(cam.far)}, near {fmt_value(cam.near)})")


def light_attenuation(v: _Validator, light, path: str):
    """a0 + a1 + a2 > 0 (each is >= 0 by the field check): f_rad must be finite at every distance."""
    att = tuple(to_float(a) for a in light.attenuation)
    if not sum(att) > 0:
        v.fail(f"{path}.attenuation", f"a0, a1, a2 must be >= 0 with a0 + a1 + a2 > 0 (got {fmt_value(att)})")


def texture_frame(v: _Validator, t, path: str):
    """up not parallel to axis (the u axis is made from it)."""
    a, u = (tuple(to_float(x) for x in list(getattr(t, n))) for n in ("axis", "up"))
    if math.hypot(*_cross(a, u)) <= 1e-6 * math.hypot(*a) * math.hypot(*u):
        v.fail(f"{path}.up", f"must not be parallel to axis (got up {fmt_value(t.up)}, axis {fmt_value(t.axis)})")


def texture_uv_transform(v: _Validator, t, path: str):
    """uv_transform only with mapping = "mesh" (the generated mappings make their own uvs)."""
    if t.uv_transform is not None and t.mapping != "mesh":
        v.fail(f"{path}.uv_transform", f"needs mapping = 'mesh' (got mapping {fmt_value(t.mapping)})")


def _given(obj, names) -> list[str]:
    return [n for n in names if getattr(obj, n) not in (None, [], ())]


def env_one_source(v: _Validator, e, path: str):
    """Exactly one of faces / equirect / cross."""
    given = _given(e, d.SECTIONS["env"].one_of)
    if len(given) != 1:
        v.fail(path, "give exactly one of faces (6 images) / equirect / cross "
               f"(got {', '.join(given) if given else 'none'})")


def object_one_shape(v: _Validator, obj, path: str):
    """Exactly one of mesh / primitive."""
    given = _given(obj, d.SECTIONS["object"].one_of)
    if len(given) != 1:
        v.fail(path, f"exactly one of mesh / primitive must be given (got {'neither' if not given else 'both'})")


def object_material(v: _Validator, obj, path: str):
    """The material an object names is a key of the scene's materials."""
    materials = v.scene_.materials if v.scene_ is not None else {}
    if obj.material not in materials:
        defined = fmt_choices(materials) if materials else "none"
        v.fail(f"{path}.material", f"no material named {fmt_value(obj.material)} (defined: {defined})"
               + did_you_mean(obj.material, [str(k) for k in materials]))


def object_part(v: _Validator, obj, path: str):
    """part: whole numbers, and only with a .gltf / .glb mesh file."""
    if obj.part is None:
        return
    if not all(float(x).is_integer() for x in obj.part):
        v.fail(f"{path}.part", f"must be 2 whole numbers [mesh, primitive] (got {fmt_value(obj.part)})")
    if obj.mesh is None or not str(os.fspath(obj.mesh)).lower().endswith((".gltf", ".glb")):
        v.fail(f"{path}.part", f"needs a .gltf or .glb mesh file (got mesh {fmt_value(obj.mesh)})")


def transform_matrix(v: _Validator, t, path: str):
    """matrix: last row [0, 0, 0, 1], an invertible 3x3 part (|det| >= MIN_LENGTH), and the other
    fields at their defaults."""
    if t.matrix is None:
        return
    m = [to_float(x) for x in t.matrix]
    if m[12:] != [0.0, 0.0, 0.0, 1.0]:
        v.fail(f"{path}.matrix", f"last row must be [0, 0, 0, 1] (an affine matrix) (got {fmt_value(m[12:])})")
    a = [m[0:3], m[4:7], m[8:11]]
    det = (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
           + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]))
    if not abs(det) >= d.MIN_LENGTH:
        v.fail(f"{path}.matrix", f"must be invertible: |det| of its 3x3 part >= {fmt_number(d.MIN_LENGTH)} "
               f"(got {fmt_number(det)})")
    scale = tuple(t.scale) if isinstance(t.scale, (list, tuple)) else (t.scale,) * 3
    if tuple(t.translate) != (0, 0, 0) or tuple(t.rotate) != (0, 0, 0) or scale != (1, 1, 1):
        v.fail(f"{path}.matrix", "replaces translate, rotate and scale: leave those at their defaults")


def raster_reflectances(scene) -> None:
    """k_r and k_t only with method = "raytrace": the rasteriser has no reflected or refracted
    rays, so a material that asks for them is refused rather than drawn without them.  Run by
    plan/frame.py make_plan (after any method override), not at load: `--method raytrace` may be
    what makes a file's k_r legal."""
    if scene.method == "raytrace":
        return
    for name, m in scene.materials.items():
        for f in ("k_r", "k_t"):
            v = getattr(m, f)
            if any(to_float(x) != 0 for x in (v if is_array(v) or isinstance(v, (list, tuple)) else [v])):
                raise InputError(getattr(scene, "source", None) or "<scene>", f"materials.{name}.{f}",
                                 f"must be 0 with method = \"raster\" (only the ray tracer reflects and refracts: "
                                 f"method = \"raytrace\"; got {fmt_value(getattr(m, f))})")


#: Section -> its cross-field checks, run after the section's field checks.
CROSS_FIELD_CHECKS = {
    "camera": (camera_view, camera_projection),
    "point": (light_attenuation,), "directional": (light_attenuation,), "spot": (light_attenuation,),
    "texture": (texture_frame, texture_uv_transform),
    "env": (env_one_source,),
    "object": (object_one_shape, object_material, object_part),
    "transform": (transform_matrix,),
}


def validate_scene(scene) -> None:
    """Check a scene (built in code or loaded) against every range in docs/scene-format.md.

    Raises :class:`InputError` ``(scene.source or "<scene>", field, message)`` for the first
    problem found; the field is spelled as in the file (``lights[2].cutoff``,
    ``materials.red.n_s``) and the message gives the allowed range and the value found.
    """
    source = getattr(scene, "source", None) or "<scene>"
    v = _Validator(source, scene if _is_a(scene, "Scene") else None)
    v.section(scene, "scene", "")


def validate_scene_field(scene, name: str) -> None:
    """Field ``name`` of the scene section (e.g. "camera") checked exactly as validate_scene checks
    it, with the same messages; plan/cache.py's PlanCache checks a changed camera this way when
    every other field equals that of a scene validated before (the camera's checks read the camera
    only: its fields and camera_view, camera_projection)."""
    source = getattr(scene, "source", None) or "<scene>"
    v = _Validator(source, scene if _is_a(scene, "Scene") else None)
    spec = next(f for f in d.SECTIONS["scene"].fields if f.name == name)
    v.check(spec.spec, getattr(scene, name), join("", name))
