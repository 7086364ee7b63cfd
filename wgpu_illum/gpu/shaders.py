"""Shader assembly: a tiny ``#include`` / ``#if`` preprocessor over the files in ``wgsl/``.

The WGSL files stay valid-looking WGSL; three directives are understood, each alone on a line:

    #include "lighting.wgsl"     textual include, once per file (like #pragma once)
    #if NAME  /  #if !NAME       keep the lines up to #else/#endif when feature NAME is (not) set
    #else / #endif

Features are a set of names chosen by the renderer from what the scene uses (``HAS_SPOT``,
``SPECULAR_BLINN``...), so that a scene without spotlights gets no spotlight code and a pipeline
binds only what its shader text uses (an ``override``-disabled branch would still "use" its
bindings).  The result carries a line map, so a shader compile error is reported as
``wgsl/lighting.wgsl:42`` rather than a line of the assembled text.
"""

from __future__ import annotations

import importlib.resources
import re
from dataclasses import dataclass

from wgpu_illum.core import layout
from wgpu_illum.gpu import varyings

_INCLUDE = re.compile(r'^\s*#include\s+"([\w./-]+)"\s*$')
_IF = re.compile(r"^\s*#if\s+(!?)(\w+)\s*$")
_ELSE = re.compile(r"^\s*#else\s*$")
_ENDIF = re.compile(r"^\s*#endif\s*$")

GENERATED = {"layout.wgsl": layout.wgsl_structs, "flat_varyings_fields.wgsl": varyings.fields_wgsl,
             "flat_varyings_copy.wgsl": varyings.copy_wgsl}


def read_source(name: str) -> str:
    if name in GENERATED:
        return GENERATED[name]()
    return importlib.resources.files("wgpu_illum.wgsl").joinpath(name).read_text()


@dataclass
class ShaderSource:
    code: str
    line_map: list[tuple[str, int]]      # assembled line (0-based) -> (file, 1-based line)
    features: frozenset[str]

    def locate(self, line: int) -> str:
        """'file:line' of a 1-based line of the assembled code."""
        if 1 <= line <= len(self.line_map):
            f, n = self.line_map[line - 1]
            return f"wgsl/{f}:{n}"
        return f"<assembled>:{line}"


def assemble(entry: str, features=()) -> ShaderSource:
    """Assemble ``wgsl/<entry>`` with its includes, keeping the ``#if`` blocks ``features`` enable."""
    features = frozenset(features)
    out: list[str] = []
    line_map: list[tuple[str, int]] = []
    seen: set[str] = set()

    def emit(name: str, stack: tuple[str, ...]):
        if name in seen:
            return
        if name in stack:
            raise RuntimeError(f"wgsl/{name}: recursive #include via {' -> '.join(stack)}")
        seen.add(name)
        active = [True]          # one entry per open #if; a line is kept when all are True
        depth_lines = []
        for n, line in enumerate(read_source(name).splitlines(), start=1):
            if m := _IF.match(line):
                neg, feat = m.groups()
                active.append((feat in features) != bool(neg))
                depth_lines.append(n)
                continue
            if _ELSE.match(line):
                if len(active) == 1:
                    raise RuntimeError(f"wgsl/{name}:{n}: #else without #if")
                active[-1] = not active[-1]
                continue
            if _ENDIF.match(line):
                if len(active) == 1:
                    raise RuntimeError(f"wgsl/{name}:{n}: #endif without #if")
                active.pop()
                depth_lines.pop()
                continue
            if not all(active):
                continue
            if m := _INCLUDE.match(line):
                emit(m.group(1), stack + (name,))
                continue
            out.append(line)
            line_map.append((name, n))
        if len(active) != 1:
            raise RuntimeError(f"wgsl/{name}:{depth_lines[-1]}: #if without #endif")

    emit(entry, ())
    return ShaderSource("\n".join(out) + "\n", line_map, features)
