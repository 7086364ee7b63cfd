"""Field paths of a sweep (``lights[1].cutoff``, ``materials.gold.n_s``, ``camera.eye[0]``): checked
against the scene declaration and the base scene, then assigned in a frame's plain scene data.

A path is a chain of the declaration's fields (scene/declaration.py): a nested section by name
(``camera``, ``objects[2].transform``), an array of sections by index (``lights[1]``, which must
exist in the base scene; a light's fields are those of its ``type`` there), a named section by key
(``materials.gold``, a key of the base scene), and ends at a value field, optionally one component
of a vector (``camera.eye[1]``), or a primitive's parameter (``objects[0].primitive.radius``).  An
unknown name is refused with "did you mean"; the values themselves are checked on each frame's
whole scene by scene/validate.py (batch/sweep.py).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

from wgpu_illum.core.errors import did_you_mean
from wgpu_illum.scene import declaration as d
from wgpu_illum.scene.values import join

_PART = re.compile(r"(?P<name>[^.\[\]]+)(?P<idx>(?:\[\d+\])*)")
_INDEX = re.compile(r"\[(\d+)\]")


class PathError(ValueError):
    """A field path that the declaration or the base scene does not have (the message says why)."""


@dataclass(frozen=True)
class FieldPath:
    """A checked path: ``steps`` are the keys and indices into the scene's plain data; ``component``
    the vector component it sets (None: the whole value); ``spec`` what the field allows."""
    text: str
    steps: tuple
    component: int | None
    spec: object


def _parts(text: str) -> list[tuple[str, list[int]]]:
    if not isinstance(text, str) or not text:
        raise PathError("expected a field path such as \"lights[1].cutoff\"")
    out = []
    for raw in text.split("."):
        m = _PART.fullmatch(raw)
        if not m:
            raise PathError(f"cannot read the field path {text!r} (expected names and [index]es joined by '.')")
        out.append((m["name"], [int(i) for i in _INDEX.findall(m["idx"])]))
    return out


def _no_index(idx: list, here: str) -> None:
    if idx:
        raise PathError(f"{here} is not an array: it takes no [index]")


def resolve(text: str, base: Mapping) -> FieldPath:
    """The path ``text`` checked against the declaration and the ``base`` scene's plain data;
    PathError (unknown field with "did you mean", missing array element or named table) otherwise."""
    parts = _parts(text)
    section, node, steps, prefix = d.SECTIONS["scene"], base, [], ""
    i = 0
    while i < len(parts):
        name, idx = parts[i]
        field = next((f for f in section.fields if f.name == name), None)
        if field is None:
            where = f"in {prefix}" if prefix else "at the top level"
            raise PathError(f"unknown field {name!r} {where}" + did_you_mean(name, [f.name for f in section.fields]))
        spec, here = field.spec, join(prefix, name)
        child = node.get(name) if isinstance(node, Mapping) else None
        steps.append(name)
        last = i == len(parts) - 1
        if isinstance(spec, d.Table):
            _no_index(idx, here)
            section, node, prefix = d.SECTIONS[spec.section], child if isinstance(child, Mapping) else {}, here
        elif isinstance(spec, d.Tables) and spec.named:
            _no_index(idx, here)
            if last:
                raise PathError(f"{here} is a table of named {spec.what}: name one, as in {here}.NAME.FIELD")
            i += 1
            key, idx = parts[i]
            keys = list(child) if isinstance(child, Mapping) else []
            if key not in keys:
                raise PathError(f"the base scene has no {key!r} in {here}" + did_you_mean(key, keys))
            _no_index(idx, join(here, key))
            steps.append(key)
            section, node, prefix = d.SECTIONS[spec.section], child[key], join(here, key)
        elif isinstance(spec, d.Tables):
            items = child if isinstance(child, list) else []
            if len(idx) != 1:
                raise PathError(f"{here} is an array of {spec.what}: give one index, as in {here}[0]")
            if idx[0] >= len(items):
                raise PathError(f"{here}[{idx[0]}]: the base scene has {len(items)} {spec.what}")
            steps.append(idx[0])
            node, prefix = items[idx[0]], f"{here}[{idx[0]}]"
            section = d.SECTIONS[spec.section or node.get("type")]
        elif isinstance(spec, d.PrimitiveSpec):
            _no_index(idx, here)
            if i < len(parts) - 2 or (i == len(parts) - 2 and parts[-1][1]):
                raise PathError(f"{here} takes one parameter name after it, as in {here}.radius")
            if not last:
                steps.append(parts[-1][0])
            return FieldPath(text, tuple(steps), None, spec)
        else:
            if not last:
                raise PathError(f"{here} is a value, not a table: nothing can follow it")
            component = None
            if idx:
                n = spec.n if isinstance(spec, (d.Vector, d.Choices)) else 3 if isinstance(
                    spec, (d.Direction, d.Scale)) else 0
                if not n or len(idx) != 1 or idx[0] >= n:
                    raise PathError(f"{here} has no component {''.join(f'[{k}]' for k in idx)}"
                                    + (f" (it has {n}: [0] to [{n - 1}])" if n else " (it is not a vector)"))
                component = idx[0]
            return FieldPath(text, tuple(steps), component, spec)
        i += 1
    raise PathError(f"{text} is a table: name one of its fields, as in {text}.{section.fields[0].name}")


def current(scene, steps) -> object:
    """The value at ``steps`` of a built Scene (defaults filled in): attributes, keys and indices."""
    v = scene
    for s in steps:
        v = v[s] if isinstance(s, int) or isinstance(v, Mapping) else getattr(v, s)
    return v


def assign(data: dict, path: FieldPath, value, defaults) -> None:
    """Set ``path`` to ``value`` in the plain scene ``data`` (tables on the way created as needed);
    a component takes the rest of the vector from ``data`` or, where absent, from the Scene
    ``defaults`` (the base scene built)."""
    node = data
    steps = path.steps
    for k, s in enumerate(steps[:-1]):
        if isinstance(s, int):
            node = node[s]
            continue
        nxt = node.get(s)
        if isinstance(nxt, str) and isinstance(path.spec, d.PrimitiveSpec):
            nxt = {"kind": nxt}               # primitive = "sphere" -> a table, to take a parameter
        if nxt is None:
            nxt = {}
        node[s] = nxt
        node = nxt
    last = steps[-1]
    if path.component is None:
        node[last] = value
        return
    vec = node.get(last) if isinstance(node, Mapping) else None
    if vec is None:
        vec = current(defaults, steps)
    n = path.spec.n if isinstance(path.spec, (d.Vector, d.Choices)) else 3
    vec = [vec] * n if not isinstance(vec, (list, tuple)) else list(vec)
    vec += [1.0] * (n - len(vec))             # background [r, g, b]: alpha 1
    vec[path.component] = value
    node[last] = vec
