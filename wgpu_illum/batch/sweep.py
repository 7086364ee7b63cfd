"""Sweep files: a base scene and what varies from frame to frame, checked whole before any frame renders.

    scene = "../scenes/default.toml"   # relative to the sweep file, or an inline [scene] table
    [output]                           # optional: the base scene's output overridden (width, height,
    width = 640                        # samples, background) and format = "png" (default) | "exr"
    [[vary]]                           # several [[vary]] tables form a product, in file order
    field = "lights[1].cutoff"         # a scene field by its path (batch/fields.py)
    values = [10.0, 20.0, 30.0]        # or linspace = [start, stop, count]
    [[vary]]
    field = "camera.eye"
    frames = 120                       # an animation: keyframes [frame, value], interpolated
    keyframes = [[0, [0, 2, 6]], [119, [6, 2, 0]]]
    interpolation = "catmull-rom"      # or "linear" (default); batch/keyframes.py
    zip = true                         # joined element by element to the previous [[vary]] (same length)

Frames are numbered in the product's order, the last group changing fastest.  Every frame's scene
(the base with that frame's values) is built and validated here, by scene/read.py and
scene/validate.py, so a value out of a field's range or a cross-field check it breaks is refused
before anything renders, naming the frame, the field and the value.  A sweep has at most
``MAX_FRAMES`` frames: checking one frame's scene takes about 1.4 ms (default scene, one core), so
the check stays under 15 s at the cap; split larger runs into several sweeps.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from wgpu_illum.batch.fields import FieldPath, PathError, assign, resolve
from wgpu_illum.batch.keyframes import INTERPOLATIONS, interpolate
from wgpu_illum.core.errors import InputError, did_you_mean
from wgpu_illum.core.text import fmt_value
from wgpu_illum.mesh.primitives import make_primitive
from wgpu_illum.scene import declaration as d
from wgpu_illum.scene.files import read_scene_data
from wgpu_illum.scene.model import Scene
from wgpu_illum.scene.read import scene_from_dict
from wgpu_illum.scene.values import is_number

MAX_FRAMES = 10_000
FORMATS = ("png", "exr")
_TOP = ("scene", "output", "vary")
_VARY = ("field", "values", "linspace", "frames", "keyframes", "interpolation", "zip")
_SOURCES = ("values", "linspace", "keyframes")


@dataclass
class Axis:
    """One [[vary]] table: its field and the value at each of its steps."""
    path: FieldPath
    values: list
    zip: bool = False


@dataclass
class Frame:
    """One frame: its number, the varied values by field path, its scene, and ``key``, a hash of
    the frame's scene data and format (the manifest keeps it, so --resume skips only the same frame)."""
    index: int
    values: dict
    scene: Scene
    key: str


@dataclass
class Sweep:
    source: str
    base: dict                            # the base scene's plain data, [output] applied
    base_dir: Path | None
    format: str = "png"
    axes: list = field(default_factory=list)
    frames: list = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.frames)

    def file_name(self, index: int) -> str:
        return f"frame_{index:06d}.{self.format}"


def load_sweep(path, *, restrict_paths: bool = False) -> Sweep:
    """Read and check a sweep file (.toml or .json): every frame's scene built and validated."""
    path = Path(path)
    data = read_scene_data(path, "sweep")
    return sweep_from_dict(data, str(path), path.parent, restrict_paths=restrict_paths)


def sweep_from_dict(data: dict, source: str = "<sweep>", folder=None, *, restrict_paths: bool = False) -> Sweep:
    """A Sweep from plain data (a parsed sweep file; ``folder``: where a scene path is relative to).
    The ``scene`` may also be a Scene object or its plain data (from Python)."""
    for k in data:
        if k not in _TOP:
            raise InputError(source, str(k), "unknown field" + did_you_mean(str(k), _TOP))
    base, base_source, base_dir = _base_scene(data.get("scene"), source, Path(folder) if folder else None)
    fmt = "png"
    out = data.get("output", {})
    if not isinstance(out, dict):
        raise InputError(source, "output", f"expected a table (got {fmt_value(out)})")
    out = dict(out)
    if "format" in out:
        fmt = out.pop("format")
        if fmt not in FORMATS:
            raise InputError(source, "output.format", f"must be one of 'png', 'exr' (got {fmt_value(fmt)})")
    _build(base, base_source, base_dir, restrict_paths, source)       # the base scene as it is: its own file named
    base.setdefault("output", {})
    base["output"].update(out)
    try:                                                                # then with the sweep's [output]
        defaults = _build(base, base_source, base_dir, restrict_paths, source)
    except InputError as e:
        raise InputError(source, e.field, e.message) from None
    vary = data.get("vary", [])
    if not isinstance(vary, list):
        raise InputError(source, "vary", f"expected an array of tables (got {fmt_value(vary)})")
    axes = [_axis(t, f"vary[{i}]", base, source, i) for i, t in enumerate(vary)]
    sweep = Sweep(source, base, base_dir, fmt, axes)
    sweep.frames = _frames(sweep, defaults, base_source, restrict_paths)
    return sweep


def _base_scene(scene, source: str, folder: Path | None) -> tuple[dict, str, Path | None]:
    """(plain data, its source name, the folder its paths are relative to)."""
    if scene is None:
        raise InputError(source, "scene", "missing: a scene file path or an inline [scene] table")
    if isinstance(scene, Scene):
        return scene.to_dict(), scene.source or source, scene.base_dir
    if isinstance(scene, str):
        p = Path(scene).expanduser()
        if not p.is_absolute() and folder is not None:
            p = folder / p
        return read_scene_data(p), str(p), p.parent
    if isinstance(scene, dict):
        return copy.deepcopy(scene), source, folder
    raise InputError(source, "scene", f"expected a file path or a table (got {fmt_value(scene)})")


def _build(data: dict, base_source: str, base_dir, restrict: bool, source: str, frame: int | None = None,
           values: dict | None = None) -> Scene:
    """The scene of ``data``, validated; for a frame, an InputError names the sweep, the frame and its values."""
    try:
        return scene_from_dict(data, source=base_source, base_dir=base_dir, validate=True, restrict_paths=restrict)
    except InputError as e:
        if frame is None:
            raise
        what = ", ".join(f"{k} = {fmt_value(v, 40)}" for k, v in values.items())
        raise InputError(source, None, f"frame {frame} ({what}): {e.field + ': ' if e.field else ''}"
                         f"{e.message}") from None


def _axis(t, where: str, base: dict, source: str, i: int) -> Axis:
    if not isinstance(t, dict):
        raise InputError(source, where, f"expected a table (got {fmt_value(t)})")
    for k in t:
        if k not in _VARY:
            raise InputError(source, f"{where}.{k}", "unknown field" + did_you_mean(str(k), _VARY))
    if "field" not in t:
        raise InputError(source, f"{where}.field", "missing: the scene field to vary, such as \"camera.eye\"")
    try:
        path = resolve(t["field"], base)
    except PathError as e:
        raise InputError(source, f"{where}.field", str(e)) from None
    given = [k for k in _SOURCES if k in t]
    if len(given) != 1:
        raise InputError(source, where, "give exactly one of values, linspace, keyframes"
                         + (f" (got {', '.join(given)})" if given else ""))
    zipped = t.get("zip", False)
    if not isinstance(zipped, bool):
        raise InputError(source, f"{where}.zip", f"expected true or false (got {fmt_value(zipped)})")
    if zipped and i == 0:
        raise InputError(source, f"{where}.zip", "the first [[vary]] has nothing before it to zip with")
    if given[0] != "keyframes":
        for k in ("frames", "interpolation"):
            if k in t:
                raise InputError(source, f"{where}.{k}", "only with keyframes")
    values = {"values": _values, "linspace": _linspace, "keyframes": _keyframes}[given[0]](t, where, source)
    return Axis(path, values, zipped)


def _count(n, where: str, source: str, what: str) -> int:
    if not (isinstance(n, int) and not isinstance(n, bool)) or not 1 <= n <= MAX_FRAMES:
        raise InputError(source, where, f"{what} must be an integer in [1, {MAX_FRAMES}] (got {fmt_value(n)})")
    return n


def _values(t, where, source) -> list:
    v = t["values"]
    if not isinstance(v, list) or not v:
        raise InputError(source, f"{where}.values", f"expected a non-empty array (got {fmt_value(v)})")
    _count(len(v), f"{where}.values", source, "the number of values")
    return list(v)


def _linspace(t, where, source) -> list:
    v = t["linspace"]
    if not (isinstance(v, list) and len(v) == 3 and all(is_number(x) for x in v)
            and all(math.isfinite(x) for x in v[:2])):
        raise InputError(source, f"{where}.linspace", f"expected [start, stop, count] (got {fmt_value(v)})")
    n = _count(v[2], f"{where}.linspace", source, "count")
    a, b = float(v[0]), float(v[1])
    return [a + (b - a) * k / (n - 1) if n > 1 else a for k in range(n)]


def _keyframes(t, where, source) -> list:
    if "frames" not in t:
        raise InputError(source, f"{where}.frames", "missing: the number of frames the keyframes span")
    frames = _count(t["frames"], f"{where}.frames", source, "frames")
    method = t.get("interpolation", "linear")
    if method not in INTERPOLATIONS:
        raise InputError(source, f"{where}.interpolation", "must be one of 'linear', 'catmull-rom' (got "
                         f"{fmt_value(method)})" + did_you_mean(str(method), INTERPOLATIONS))
    keys = t["keyframes"]
    if not isinstance(keys, list) or not keys:
        raise InputError(source, f"{where}.keyframes", f"expected an array of [frame, value] (got {fmt_value(keys)})")
    shape = None
    for k, kf in enumerate(keys):
        here = f"{where}.keyframes[{k}]"
        if not (isinstance(kf, list) and len(kf) == 2 and is_number(kf[0]) and math.isfinite(kf[0])):
            raise InputError(source, here, f"expected [frame, value] (got {fmt_value(kf)})")
        v = kf[1]
        vec = v if isinstance(v, list) else [v]
        if not vec or not all(is_number(x) and math.isfinite(x) for x in vec):
            raise InputError(source, here, f"the value must be a number or an array of numbers (got {fmt_value(v)})")
        this = len(vec) if isinstance(v, list) else None
        if k and this != shape:
            raise InputError(source, here, "every keyframe's value must have the shape of the first's")
        if k and kf[0] <= keys[k - 1][0]:
            raise InputError(source, here, f"keyframe frames must increase (got {fmt_value(kf[0])} after "
                             f"{fmt_value(keys[k - 1][0])})")
        shape = this
    return interpolate([kf[0] for kf in keys], [kf[1] for kf in keys], frames, method)


def _groups(axes: list) -> list[list[Axis]]:
    groups: list[list[Axis]] = []
    for a in axes:
        if a.zip:
            groups[-1].append(a)
        else:
            groups.append([a])
    return groups


def frame_count(sweep: Sweep, source: str | None = None) -> int:
    """The number of frames of ``sweep.axes``, after checking that zipped axes have equal lengths."""
    n = 1
    for i, g in enumerate(_groups(sweep.axes)):
        lengths = {len(a.values) for a in g}
        if len(lengths) > 1:
            raise InputError(source or sweep.source, f"vary ({g[0].path.text} zipped with {g[1].path.text})",
                             f"zipped [[vary]] tables must have the same number of values (got "
                             f"{', '.join(str(len(a.values)) for a in g)})")
        n *= lengths.pop()
    return n


def frame_key(data: dict, fmt: str) -> str:
    """A hash of a frame's scene data and format (16 hex digits)."""
    text = json.dumps({"scene": data, "format": fmt}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _frames(sweep: Sweep, defaults: Scene, base_source: str, restrict: bool) -> list[Frame]:
    n = frame_count(sweep)
    if n > MAX_FRAMES:
        raise InputError(sweep.source, "vary", f"the sweep has {n} frames; at most {MAX_FRAMES} (split it into "
                         "several sweeps)")
    groups = _groups(sweep.axes)
    primitives = sorted({a.path.steps[1] for a in sweep.axes if isinstance(a.path.spec, d.PrimitiveSpec)})
    checked: set = set()
    frames = []
    for index, combo in enumerate(itertools.product(*(range(len(g[0].values)) for g in groups))):
        data = copy.deepcopy(sweep.base)
        values = {}
        for g, step in zip(groups, combo):
            for a in g:
                v = a.values[step]
                assign(data, a.path, copy.deepcopy(v), defaults)
                values[a.path.text] = v
        scene = _build(data, base_source, sweep.base_dir, restrict, sweep.source, index, values)
        _check_primitives(scene, primitives, checked, sweep.source, index, values)
        frames.append(Frame(index, values, scene, frame_key(data, sweep.format)))
    return frames


def _check_primitives(scene: Scene, objects: list, checked: set, source: str, index: int, values: dict) -> None:
    """A varied primitive's parameters, checked by building it (mesh/primitives.py) once per distinct
    parameter set: the declaration does not list a primitive's parameters."""
    for i in objects:
        prim = scene.objects[i].primitive
        key = (prim.kind, json.dumps(prim.params, sort_keys=True, default=str))
        if key in checked:
            continue
        try:
            make_primitive(prim.kind, prim.params, source=scene.source, field=f"objects[{i}].primitive")
        except InputError as e:
            what = ", ".join(f"{k} = {fmt_value(v, 40)}" for k, v in values.items())
            raise InputError(source, None, f"frame {index} ({what}): {e.field}: {e.message}") from None
        checked.add(key)


def sweep_of_scenes(scenes, fmt: str = "png") -> Sweep:
    """A Sweep whose frames are the given Scenes, in order (render_many's list of scenes)."""
    frames = []
    for i, s in enumerate(scenes):
        if not isinstance(s, Scene):
            raise InputError("<api>", f"scenes[{i}]", f"expected a Scene (got {type(s).__name__})")
        frames.append(Frame(i, {}, s, frame_key(s.to_dict(), fmt)))
    if len(frames) > MAX_FRAMES:
        raise InputError("<api>", "scenes", f"{len(frames)} scenes; at most {MAX_FRAMES}")
    return Sweep("<scenes>", {}, None, fmt, [], frames)


def as_sweep(scenes_or_sweep, *, restrict_paths: bool = False) -> Sweep:
    """A Sweep, a sweep file path, a sweep's plain data, or an iterable of Scenes, as a Sweep."""
    if isinstance(scenes_or_sweep, Sweep):
        return scenes_or_sweep
    if isinstance(scenes_or_sweep, (str, os.PathLike)):
        return load_sweep(scenes_or_sweep, restrict_paths=restrict_paths)
    if isinstance(scenes_or_sweep, dict):
        return sweep_from_dict(scenes_or_sweep, restrict_paths=restrict_paths)
    if isinstance(scenes_or_sweep, Scene):
        return sweep_of_scenes([scenes_or_sweep])
    return sweep_of_scenes(list(scenes_or_sweep))


