"""Scene files: reading a TOML or JSON scene file safely (load_scene), before scene/read.py turns it into a Scene.

Hostile input
-------------
Loading never runs code from the file (TOML / JSON only: no pickle, no eval) and every problem is
an :class:`~wgpu_illum.core.errors.InputError` with a one-line message.  Besides the ranges of each
field (scene/declaration.py, checked by scene/validate.py), the loader enforces:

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

Restricted mode (``restrict_paths=True``): see scene/paths.py.
"""

from __future__ import annotations

import json
import os
import re
import tomllib
from pathlib import Path

from wgpu_illum.core.errors import InputError
from wgpu_illum.core.paths import FileRefused, read_regular_file
from wgpu_illum.core.text import fmt_value, one_line
from wgpu_illum.scene.model import Scene
from wgpu_illum.scene.read import scene_from_dict

_SUFFIXES = (".toml", ".json")
_GLTF_SUFFIXES = (".gltf", ".glb")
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
    """The file's bytes: a regular file of at most MAX_SCENE_BYTES (core/paths.py
    ``read_regular_file``: opened non-blocking, so a FIFO is refused instead of waited on; a folder,
    device or socket is refused before reading), or the InputError that says why not."""
    try:
        return read_regular_file(path, MAX_SCENE_BYTES)
    except FileRefused as e:
        if e.kind == "missing":
            why = "file not found"
        elif e.kind == "folder":
            why = "is a directory, not a scene file"
        elif e.kind == "size":
            why = (f"file too large: {e.size} bytes (at most {MAX_SCENE_BYTES} bytes)" if e.size is not None
                   else f"file too large: more than {MAX_SCENE_BYTES} bytes")
        elif e.kind == "special":
            why = str(e)
        else:
            why = f"cannot read: {e}"
        raise InputError(source, None, why) from None


def parse_scene_bytes(raw: bytes, suffix: str, source: str) -> dict:
    """A scene file's bytes (UTF-8, an optional BOM) parsed as TOML or JSON (``suffix``) to the plain
    top-level table; InputError for bad UTF-8, a syntax error or a top level that is not a table."""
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
    return data


def load_scene(path: str | os.PathLike, *, validate: bool = True, restrict_paths: bool = False,
               camera: str | None = None) -> Scene:
    """Read a scene file (``.toml`` or ``.json``, by extension; or a whole ``.gltf`` / ``.glb``
    scene, see scene/gltf.py, whose camera ``camera`` names or numbers) into a :class:`Scene`.

    Every problem with the file (missing, not a regular file, larger than 16 MiB, unreadable, not
    UTF-8, a syntax error, nested too deeply, an unknown field, a wrong type and, when ``validate``
    is true, a value out of range) raises :class:`InputError` whose message is one line naming the
    file and the field.  ``restrict_paths``: refuse mesh paths that resolve outside the scene
    file's folder (restricted mode: see scene/paths.py).
    """
    path = Path(path)
    source = str(path)
    if path.suffix.lower() in _GLTF_SUFFIXES:
        from wgpu_illum.scene.gltf import scene_from_gltf
        return scene_from_gltf(path, camera=camera, restrict_paths=restrict_paths, validate=validate)
    data = read_scene_data(path, formats=".toml, .json, .gltf or .glb")
    if camera is not None:
        raise InputError(source, "--camera", "picks a camera of a .gltf / .glb scene only (a TOML or JSON "
                         "scene takes one with gltf[i].camera)")
    scene = scene_from_dict(data, source=source, base_dir=path.parent, validate=validate and "gltf" not in data,
                            restrict_paths=restrict_paths)
    if scene.gltf:                        # [[gltf]]: the files' objects, materials, lights, camera added here
        from wgpu_illum.scene.gltf import expand_imports
        if validate:
            scene.validate()              # the tables as written, before any glTF file is read
        expand_imports(scene)
        if validate:
            scene.validate()
    return scene


def read_scene_data(path: str | os.PathLike, what: str = "scene", formats: str = ".toml or .json") -> dict:
    """A ``.toml`` or ``.json`` file's top-level table, with every file check of :func:`load_scene`
    (regular file, size, UTF-8, syntax); ``what`` names the kind of file and ``formats`` the
    extensions the caller takes, in the format message."""
    path = Path(path)
    source = str(path)
    suffix = path.suffix.lower()
    if suffix not in _SUFFIXES:
        shown = f"'{path.suffix}'" if path.suffix else "(no extension)"
        raise InputError(source, None, f"unsupported {what} format {shown} (use {formats})")
    return parse_scene_bytes(_read_scene_bytes(path, source), suffix, source)
