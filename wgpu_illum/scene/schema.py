"""The scene format's JSON Schema (draft 2020-12) and the field tables of docs/scene-format.md, both made
from the one declaration (scene/declaration.py) and the dataclasses' defaults (scene/model.py).

    wgpu-illum schema                                        # the JSON Schema, for editors
    python -m wgpu_illum.scene.schema --write-doc docs/scene-format.md   # regenerate the doc's tables

The schema says what one field allows (types, ranges, choices, unknown fields, exactly one of mesh /
primitive); the cross-field checks it cannot say (scene/validate.py: target != eye, up not parallel
to the view, perspective-only ranges, a0 + a1 + a2 > 0, material references, vector lengths) and
NaN (not a JSON number) are left to the validator.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
from pathlib import Path as FilePath

from wgpu_illum.scene import declaration as d
from wgpu_illum.scene import model

# ------------------------------------------------------------------------------------------------
# JSON Schema
# ------------------------------------------------------------------------------------------------

def _number(lo=None, hi=None, lo_open=False) -> dict:
    out = {"type": "number"}
    if lo is not None:
        out["exclusiveMinimum" if lo_open else "minimum"] = lo
    if hi is not None:
        out["maximum"] = hi
    return out


def _array(items: dict, n: int, n_min: int | None = None) -> dict:
    return {"type": "array", "items": items, "minItems": n_min or n, "maxItems": n}


def _spec_schema(spec) -> dict:
    """The JSON Schema of one field's spec."""
    if isinstance(spec, d.Number):
        out = _number(spec.lo, spec.hi, spec.lo_open)
        return {"anyOf": [out, {"const": spec.also}]} if spec.also is not None else out
    if isinstance(spec, d.Integer):
        if spec.choices:
            return {"type": "integer", "enum": list(spec.choices)}
        out = {"type": "integer", "minimum": spec.lo, "maximum": spec.hi}
        return {"anyOf": [out, {"const": spec.also}]} if spec.also is not None else out
    if isinstance(spec, d.Vector):
        item = _number(spec.lo, spec.hi)
        vec = _array(item, spec.n, spec.n_min)
        return {"anyOf": [item, vec]} if spec.colour else vec
    if isinstance(spec, d.Direction):
        return {**_array(_number(-d.MAX_COORDINATE, d.MAX_COORDINATE), 3), "not": {"items": {"const": 0}}}
    if isinstance(spec, d.Scale):
        item = {**_number(-d.MAX_COORDINATE, d.MAX_COORDINATE),     # |s| >= MIN_LENGTH (0 included)
                "not": {"exclusiveMinimum": -d.MIN_LENGTH, "exclusiveMaximum": d.MIN_LENGTH}}
        return {"anyOf": [item, _array(item, 3)]}
    if isinstance(spec, d.Choice):
        return {"enum": list(spec.choices)}
    if isinstance(spec, d.Choices):
        return _array({"enum": list(spec.choices)}, spec.n)
    if isinstance(spec, d.Path):
        path = {"type": "string", "minLength": 1, "pattern": "^[^\\x00]*$"}    # no NUL
        if spec.n:                        # an empty list: not given
            return {"anyOf": [_array(path, spec.n), {"type": "array", "maxItems": 0}]}
        return path
    if isinstance(spec, d.Text):
        return {"type": "string"}
    if isinstance(spec, d.Flag):
        return {"type": "boolean"}
    if isinstance(spec, d.Table):
        return {"$ref": f"#/$defs/{spec.section}"}
    if isinstance(spec, d.Tables):
        if spec.named:
            return {"type": "object", "propertyNames": {"minLength": 1},
                    "additionalProperties": {"$ref": f"#/$defs/{spec.section}"}}
        items = ({"oneOf": [{"$ref": f"#/$defs/{t}"} for t in spec.by_type]} if spec.by_type
                 else {"$ref": f"#/$defs/{spec.section}"})
        return {"type": "array", "items": items, "maxItems": spec.max_count}
    if isinstance(spec, d.PrimitiveSpec):
        kinds = {"enum": list(spec.kinds)}
        return {"anyOf": [kinds, {"type": "object", "required": ["kind"], "properties": {"kind": kinds}}]}
    raise TypeError(f"scene declaration: no schema for {spec!r}")


def _json_default(value):
    """A default as JSON data: tuples as arrays; tables (dataclasses, dicts) left to their sections."""
    if isinstance(value, tuple | list):
        return [_json_default(v) for v in value]
    return None if dataclasses.is_dataclass(value) or isinstance(value, dict) else value


def default_of(cls_name: str, field: str):
    """A field's default as the dataclass gives it (None: none, or a table)."""
    for f in dataclasses.fields(getattr(model, cls_name)):
        if f.name == field:
            if f.default is not dataclasses.MISSING:
                return f.default
            return f.default_factory() if f.default_factory is not dataclasses.MISSING else None
    raise KeyError(f"{cls_name}.{field}")


def _given(f: d.Field) -> dict:
    """Field ``f`` is given: present and not null (a list: not empty)."""
    present = {"not": {"type": "null"}}
    if isinstance(f.spec, d.Path) and f.spec.n:
        present = {"type": "array", "minItems": 1}
    return {"required": [f.name], "properties": {f.name: present}}


def section_schema(name: str) -> dict:
    sec = d.SECTIONS[name]
    props = {}
    for f in sec.fields:
        s = _spec_schema(f.spec)
        if f.optional:
            s = {"anyOf": [s, {"type": "null"}]}
        if f.meaning:
            s["description"] = f.meaning
        default = _json_default(default_of(sec.cls, f.name))
        if default is not None and not isinstance(f.spec, (d.Table, d.Tables)):
            s["default"] = default
        if sec.tag is not None and f.name == "type":
            s = {"const": sec.tag, "description": f.meaning}
        props[f.name] = s
    out = {"type": "object", "properties": props, "additionalProperties": False}
    if sec.tag is not None:
        out["required"] = ["type"]
    if sec.one_of:
        out["oneOf"] = [_given(f) for f in sec.fields if f.name in sec.one_of]
    return out


def json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a scene file (TOML or JSON: the same data)."""
    defs = {k: section_schema(k) for k in d.SECTIONS if k not in ("scene", "light")}
    root = section_schema("scene")
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": "wgpu-illum scene",
            "description": "A wgpu-illum scene file (TOML or JSON), see docs/scene-format.md. Cross-field "
                           "checks (e.g. camera target != eye, a0 + a1 + a2 > 0, material references) are "
                           "done by the loader, not by this schema.",
            **root, "$defs": defs}


# ------------------------------------------------------------------------------------------------
# The doc's tables
# ------------------------------------------------------------------------------------------------

def _num(x) -> str:
    """A number as the doc writes it: 16384, 0.5, 1e30, -1e-30."""
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e5:
        x = int(x)
    if isinstance(x, int):
        return str(x)
    if abs(x) >= 1e5 or abs(x) < 1e-3:
        mant, exp = f"{x:.0e}".split("e")
        return f"{mant}e{int(exp)}"
    return repr(x)


def _toml_value(v) -> str:
    if v is None:
        return "none"
    if isinstance(v, bool):
        return f"`{'true' if v else 'false'}`"
    if isinstance(v, (int, float)):
        return f"`{_num(v)}`"
    if isinstance(v, str):
        return f"`{json.dumps(v)}`"
    if isinstance(v, (list, tuple)):
        return "`[" + ", ".join(_toml_value(x).strip("`") for x in v) + "]`"
    return ""


def _interval(lo, hi, lo_open=False) -> str:
    if lo is not None and hi is not None:
        return f"{'(' if lo_open else '['}{_num(lo)}, {_num(hi)}]"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {_num(lo)}"
    return f"<= {_num(hi)}" if hi is not None else ""


def _choices(choices) -> str:
    return ", ".join(f"`{json.dumps(c)}`" for c in choices)


def _type_doc(spec) -> str:
    if isinstance(spec, d.Vector):
        return "colour" if spec.colour else "3-vector" if spec.n == 3 else f"{spec.n} numbers"
    if isinstance(spec, (d.Path, d.Choices)) and getattr(spec, "n", None):
        return f"{spec.n} strings"
    return {d.Number: "number", d.Integer: "integer", d.Direction: "3-vector", d.Scale: "3-vector or number",
            d.Choice: "string", d.Path: "string (file path)", d.Text: "string", d.Flag: "boolean",
            d.Table: "table", d.PrimitiveSpec: "table or string"}.get(type(spec)) or (
        "table of tables" if spec.named else "array of tables")


def _allowed_doc(spec) -> str:
    if isinstance(spec, d.Number):
        text = _interval(spec.lo, spec.hi, spec.lo_open) + spec.unit
        return text + (f", or exactly `{_num(spec.also)}` ({spec.also_note})" if spec.also is not None else "")
    if isinstance(spec, d.Integer):
        if spec.choices:
            return " or ".join(f"`{c}`" for c in spec.choices)
        also = f", or `\"{spec.also}\"` ({spec.also_note})" if spec.also is not None else ""
        return _interval(spec.lo, spec.hi) + also
    if isinstance(spec, d.Vector):
        return f"each {'in ' if spec.hi is not None and spec.lo is not None else ''}" \
               f"{_interval(spec.lo, spec.hi)}" if spec.lo is not None or spec.hi is not None else "finite"
    if isinstance(spec, d.Direction):
        return f"non-zero, length in [{_num(d.MIN_LENGTH)}, {_num(d.MAX_COORDINATE)}]"
    if isinstance(spec, d.Scale):
        return f"every component non-zero, magnitude in [{_num(d.MIN_LENGTH)}, {_num(d.MAX_COORDINATE)}]"
    if isinstance(spec, d.Choice):
        return _choices(spec.choices)
    if isinstance(spec, d.Choices):
        return "each " + _choices(spec.choices)
    if isinstance(spec, d.Tables):
        return f"at most {spec.max_count}" if spec.max_count else ""
    return ""


def _cell(text: str) -> str:
    return text.replace("|", "\\|") if "\\|" not in text else text


def doc_table(name: str, skip: tuple = ()) -> str:
    """The markdown table of section ``name`` (without the fields in ``skip``)."""
    sec = d.SECTIONS[name]
    rows = ["| Field | Type | Default | Allowed | Meaning |", "|---|---|---|---|---|"]
    for f in sec.fields:
        if f.name in skip:
            continue
        default = f.default_doc or _toml_value(default_of(sec.cls, f.name))
        allowed = [a for a in (_allowed_doc(f.spec),
                               f"exactly one of {' / '.join(f'`{n}`' for n in sec.one_of)}"
                               if f.name in sec.one_of else "", f.allowed) if a]
        rows.append(f"| `{f.name}` | {f.type_doc or _type_doc(f.spec)} | {default} | {_cell('; '.join(allowed))} "
                    f"| {f.meaning} |".replace("|  |", "| |"))
    if sec.cross and name not in ("point", "directional", "spot"):
        rows.append("")
        rows.append("Cross-field checks: " + "; ".join(sec.cross) + ".")
    return "\n".join(rows)


_LIGHT_FIELDS = ("type",) + tuple(f.name for f in d.SECTIONS["light"].fields)

#: The generated blocks of docs/scene-format.md: block name -> (section, fields left out).
DOC_TABLES = {
    "scene": ("scene", ()), "output": ("output", ()), "raytrace": ("raytrace", ()), "camera": ("camera", ()), "light": ("light", ()),
    "point": ("point", _LIGHT_FIELDS), "directional": ("directional", _LIGHT_FIELDS),
    "spot": ("spot", _LIGHT_FIELDS), "material": ("material", ()), "texture": ("texture", ()),
    "bump": ("bump", ()), "lightmap": ("lightmap", ()), "emission_map": ("emission_map", ()), "env": ("env", ()), "object": ("object", ()),
    "displacement": ("displacement", ()), "transform": ("transform", ()), "gltf": ("gltf", ()), "bake": ("bake", ()),
}

_BLOCK = re.compile(r"^(<!-- generated: (?P<name>\w+) \(python -m wgpu_illum\.scene\.schema --write-doc\) -->\n)"
                    r"(?:(?!<!--).*\n)*?(<!-- end generated -->)$", re.M)


def update_doc(text: str) -> str:
    """``text`` (docs/scene-format.md) with every generated block rewritten from the declaration."""
    def block(m):
        section, skip = DOC_TABLES[m["name"]]
        return m.group(1) + doc_table(section, skip) + "\n" + m.group(3)
    return _BLOCK.sub(block, text)


def doc_blocks(text: str) -> list[str]:
    """The names of the generated blocks in ``text``."""
    return [m["name"] for m in _BLOCK.finditer(text)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write-doc", type=FilePath, help="rewrite the generated tables of this markdown file")
    args = ap.parse_args(argv)
    if args.write_doc:
        text = args.write_doc.read_text(encoding="utf-8")
        args.write_doc.write_text(update_doc(text), encoding="utf-8")
        print(f"{len(doc_blocks(text))} tables written to {args.write_doc}")
    else:
        print(json.dumps(json_schema(), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
