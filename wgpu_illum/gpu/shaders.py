"""Shader assembly: a small, strict ``#include`` / ``#if`` preprocessor over the files in ``wgsl/``.

The WGSL files stay valid-looking WGSL; these directives are understood, each alone on a line:

    #include "lighting.wgsl"     textual include, once per file (like #pragma once)
    #if NAME  /  #if !NAME       keep the lines up to the next #elif/#else/#endif when feature NAME
                                 is (not) set
    #elif NAME  /  #elif !NAME   ... else when NAME is (not) set
    #else / #endif

Features are a set of names chosen by the renderer from what the scene uses (``HAS_SPOT``,
``SPECULAR_BLINN``...), so that a scene without spotlights gets no spotlight code and a pipeline
binds only what its shader text uses (an ``override``-disabled branch would still "use" its
bindings).  Every name a directive tests, and every feature asked for, must be one of
:data:`FEATURES`: a misspelt name is an error naming the file and line, not a silently removed
block.  Any other line that starts with ``#`` is an error too.  The result carries a line map, so
a shader compile error is reported as ``wgsl/lighting.wgsl:42`` rather than a line of the
assembled text.

Some files are generated (:data:`GENERATED`): the structs (core/layout.py), the shared constants
and the cube face table (core/constants.py), the bind-group declarations (gpu/bindings.py), the
flat varyings (gpu/varyings.py) and the blocks repeated per fixed light slot (gpu/unrolled.py).
"""

from __future__ import annotations

import difflib
import importlib.resources
import re
from dataclasses import dataclass

from wgpu_illum.core import constants, layout
from wgpu_illum.gpu import bindings, unrolled, varyings

_INCLUDE = re.compile(r'^\s*#include\s+"([\w./-]+)"\s*$')
_COND = re.compile(r"^\s*#(if|elif)\s+(!?)(\w+)\s*$")
_ELSE = re.compile(r"^\s*#else\s*$")
_ENDIF = re.compile(r"^\s*#endif\s*$")
_DIRECTIVE = re.compile(r"^\s*#")

# Every name a directive may test and a pass may ask for.
FEATURES = frozenset({
    # which pass: render_mesh.wgsl's pairs and cs_shade_mesh.wgsl's entry points
    "SHADING_PHONG", "SHADING_GOURAUD", "SHADING_FLAT", "VISIBILITY",
    # the model: light kinds present, one specular model per pipeline (neither: chosen per material)
    "HAS_LIGHTS", "HAS_SPOT", "HAS_DIRECTIONAL", "SPECULAR_PHONG", "SPECULAR_BLINN",
    # a light with glTF's range window (lighting.wgsl range_window)
    "HAS_RANGE",
    # the light loop: per-object light lists, the uniform light array, the count fixed per pipeline
    "LIGHT_LIST", "LIGHTS_UNIFORM", "LIGHT_COUNT_FIXED",
    # flat varyings of the Phong pass (gpu/varyings.py): lights 0 .. FLAT_LIGHTS_MAX-1, the material
    "FLAT_LIGHTS", "FLAT_MATERIAL", *(f"FLAT_LIGHT_{i}" for i in range(varyings.FLAT_LIGHTS_MAX)),
    # mesh arrays, and the compute pass storing the terms apart for a texture
    "NEEDS_NORMALS", "NEEDS_INDICES", "SPLIT_TERMS",
    # render passes: positions and normals as vertex attributes; Gouraud lit in the vertex stage
    "VERTEX_BUFFERS", "VERTEX_LIGHTING",
    # maps: base-colour texture (its uvs, filter, k_a modulation), bump, light and environment maps
    "HAS_TEXTURE", "UV_MESH", "UV_INTERMEDIATE", "TEX_NEAREST", "TEX_BILINEAR", "TEX_TRILINEAR", "TEX_LUT",
    "MIP_R", "MIP_RG", "MIP_F16",
    "TEX_MODULATE_KA", "HAS_BUMP", "BUMP_NORMAL_MAP", "HAS_LIGHTMAP", "HAS_ENV",
    # ray casting against the scene (wgsl/raycast.wgsl, group 2); the Phong fragment stage's depth
    # test forced before it runs (it writes the cut-off counter, which would otherwise make it late)
    "RAYCAST", "EARLY_DEPTH_TEST",
    # the deferred shadows (gpu/passes.py encode_deferred_shading): pass A's shading inputs
    # (fs_phong_gbuffer), pass B's V_l read from the compute pass's texture instead of cast
    "SHADOW_GBUFFER", "SHADOW_V_LOOKUP",
    # the device's subgroup operations (device feature "subgroup"; cs_shadow_pixels.wgsl's ray lists)
    "SUBGROUPS",
    # the emission map (on the mesh uvs), and the Phong pass's mesh-uv varying (bump or emission map)
    "HAS_EMISSION_MAP", "MESH_UV_VARYING",
})

GENERATED = {"layout.wgsl": layout.wgsl_structs, "constants.wgsl": constants.wgsl_constants,
             "cube_faces.wgsl": constants.wgsl_cube_faces,
             "flat_varyings_fields.wgsl": varyings.fields_wgsl, "flat_varyings_copy.wgsl": varyings.copy_wgsl,
             "fixed_light_kinds.wgsl": unrolled.light_kinds_wgsl, "fixed_light_slots.wgsl": unrolled.light_slots_wgsl,
             "shadow_list_slots.wgsl": unrolled.shadow_list_slots_wgsl,
             **{bindings.include_name(s): (lambda s=s: bindings.wgsl(s)) for s in bindings.SETS}}


class ShaderSourceError(RuntimeError):
    """A malformed shader source: unknown feature or directive, unbalanced #if, recursive include."""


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


def _unknown(name: str) -> str:
    close = difflib.get_close_matches(name, sorted(FEATURES), n=1)
    return f"unknown feature {name!r}" + (f" (did you mean {close[0]!r}?)" if close else "") + \
        " - the known ones are gpu/shaders.py FEATURES"


@dataclass
class _Branch:
    """One open #if: whether its current branch is kept, whether any branch was, where it began."""
    active: bool
    taken: bool
    line: int
    after_else: bool = False


def _directive(line: str, where: str, frames: list[_Branch], n: int, features: frozenset) -> bool:
    """Apply a conditional directive to ``frames``; False if ``line`` is none."""
    if m := _COND.match(line):
        kind, neg, feat = m.groups()
        if feat not in FEATURES:
            raise ShaderSourceError(f"{where}: #{kind} {neg}{feat}: {_unknown(feat)}")
        value = (feat in features) != bool(neg)
        if kind == "if":
            frames.append(_Branch(value, value, n))
            return True
        if not frames or frames[-1].after_else:
            raise ShaderSourceError(f"{where}: #elif {'after #else' if frames else 'without #if'}")
        top = frames[-1]
        top.active = value and not top.taken
        top.taken = top.taken or value
        return True
    if _ELSE.match(line):
        if not frames or frames[-1].after_else:
            raise ShaderSourceError(f"{where}: #else {'after #else' if frames else 'without #if'}")
        top = frames[-1]
        top.active, top.taken, top.after_else = not top.taken, True, True
        return True
    if _ENDIF.match(line):
        if not frames:
            raise ShaderSourceError(f"{where}: #endif without #if")
        frames.pop()
        return True
    return False


def assemble(entry: str, features=()) -> ShaderSource:
    """Assemble ``wgsl/<entry>`` with its includes, keeping the ``#if`` blocks ``features`` enable."""
    features = frozenset(features)
    if unknown := sorted(features - FEATURES):
        raise ShaderSourceError(f"wgsl/{entry}: {_unknown(unknown[0])}")
    out: list[str] = []
    line_map: list[tuple[str, int]] = []
    seen: set[str] = set()

    def emit(name: str, stack: tuple[str, ...]):
        if name in seen:
            return
        if name in stack:
            raise ShaderSourceError(f"wgsl/{name}: recursive #include via {' -> '.join(stack)}")
        seen.add(name)
        frames: list[_Branch] = []
        for n, line in enumerate(read_source(name).splitlines(), start=1):
            where = f"wgsl/{name}:{n}"
            if _directive(line, where, frames, n, features):
                continue
            include = _INCLUDE.match(line)
            if not include and _DIRECTIVE.match(line):
                raise ShaderSourceError(f"{where}: unknown directive {line.strip()!r}")
            if not all(f.active for f in frames):
                continue
            if include:
                emit(include.group(1), stack + (name,))
                continue
            out.append(line)
            line_map.append((name, n))
        if frames:
            raise ShaderSourceError(f"wgsl/{name}:{frames[-1].line}: #if without #endif")

    emit(entry, ())
    return ShaderSource("\n".join(out) + "\n", line_map, features)
