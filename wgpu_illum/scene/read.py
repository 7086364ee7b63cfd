"""Reading a scene from plain data (what TOML or JSON parse to) into the dataclasses of scene/model.py.

The fields a table may hold are the declaration's (scene/declaration.py: an unknown field is refused,
with "did you mean" for a near miss); how each is converted is the dataclass's type hint.  Types are
checked here, ranges by scene/validate.py.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import numbers
import os
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Literal, Union

from wgpu_illum.core.errors import InputError, did_you_mean
from wgpu_illum.core.text import fmt_value
from wgpu_illum.scene import declaration
from wgpu_illum.scene.declaration import PRIMITIVE_KINDS
from wgpu_illum.scene.model import Material, Primitive, Scene
from wgpu_illum.scene.validate import validate_scene
from wgpu_illum.scene.values import fmt_choices as _fmt_choices
from wgpu_illum.scene.values import is_number as _is_number
from wgpu_illum.scene.values import join as _join
from wgpu_illum.scene.values import key as _key
from wgpu_illum.scene.values import to_float as _to_float


def _fields_where(test) -> frozenset:
    return frozenset(f.name for s in declaration.SECTIONS.values() for f in s.fields if test(f.spec))


# Vector fields that are colours: a single number means grey.
_COLOUR_FIELDS = _fields_where(lambda s: isinstance(s, declaration.Vector) and s.colour)
# Vector fields that also take a single number (uniform scale).
_BROADCAST_FIELDS = _COLOUR_FIELDS | _fields_where(lambda s: isinstance(s, declaration.Scale))
# Vector fields that may be shorter (background [r, g, b]: alpha 1): their shortest length.
_SHORTER = {f.name: f.spec.n_min for s in declaration.SECTIONS.values() for f in s.fields
            if isinstance(f.spec, declaration.Vector) and f.spec.n_min}
# The tagged unions: the field that picks the dataclass.
_TAG = "type"

_TAG = "type"

_NoneType = type(None)


@functools.cache
def _schema(cls) -> dict:
    """``{field name: type}`` of a dataclass: the fields its section declares, typed by the dataclass."""
    hints = typing.get_type_hints(cls)
    return {name: hints[name] for name in declaration.field_names(cls.__name__)}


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
        if name in _SHORTER:
            return f"{_SHORTER[name]} or {n} numbers [r, g, b] or [r, g, b, a]"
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
            if set(members) == {int, str}:          # an integer or a word (the bake's bounces)
                return value if isinstance(value, str) else self.convert(value, int, path, name)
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
                # a field of another light type is a surer hint than a spelling close to one of this type's
                if other_fields and k in other_fields:
                    hint = f" ({k!r} is a field of {other_fields[k]})"
                else:
                    hint = did_you_mean(str(k), schema)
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
        owners: dict[str, list[str]] = {}
        for m in members:
            if m is not cls:
                for f in _schema(m):
                    owners.setdefault(f, []).append(_tag_of(m))
        others = {f: " and ".join(tags) + " lights" for f, tags in owners.items()}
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
        ok_lengths = (_SHORTER[name], n) if name in _SHORTER else (n,)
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

