"""Numeric constants that Python and WGSL share, written once.

:func:`wgsl_constants` makes from them, and from the enumerations of :mod:`wgpu_illum.core.enums`,
the generated WGSL file ``constants.wgsl`` (``#include "constants.wgsl"``; see gpu/shaders.py), so
the shaders use the names below and the float64 twin, the plan and the GPU code import the same
values from here.  Also the cube map's face table, from which both the WGSL ``face_direction``
(``cube_faces.wgsl``) and the twin's are made.
"""

from __future__ import annotations

import math

from wgpu_illum.core.enums import WGSL_ENUMS

# Denominator floor of the radial attenuation: f_rad <= 1e6.  Keeps a light at the shaded point
# with a0 = 0 finite.
ATTEN_DENOM_MIN = 1e-6
# The overflow guard of safe_normalize and of the box mapping's ray: below f32's largest value.
F32_MAX_SAFE = 3.0e38
# Texture coordinates are clamped to +-2^22: beyond, f32 has no fractional texel position left.
UV_LIMIT = 4194304.0
# The floor of rho in the level of detail log2(rho).
LOD_RHO_MIN = 1e-30
INV_PI = 1.0 / math.pi
INV_TWO_PI = 1.0 / (2.0 * math.pi)
# Pipelines of scenes with up to this many lights (and no light culling) are compiled for their
# exact light count (wgsl/light_loop.wgsl: LIGHT_COUNT_FIXED), with the loop unrolled into this
# many slots (gpu/unrolled.py).
FIXED_LIGHT_COUNT_MAX = 8
# Invocations per workgroup of the one-dimensional compute entry points, and per side of the
# two-dimensional ones (mip levels, cube faces).
WORKGROUP_SIZE = 64
WORKGROUP_SIZE_2D = 8
# The sphere light's sample pattern (core/geometry.py disk_sample, wgsl/shadows.wgsl): sample i
# of n turns by i golden angles, 2 pi g radians with g = (3 - sqrt 5) / 2 turns.
GOLDEN_FRACTION = (3.0 - math.sqrt(5.0)) / 2.0
# Shadow rays to a directional light end here (wgsl/shadows.wgsl): "infinity" as a finite f32.
SHADOW_T_FAR = 1.0e30
# The most shadow rays per light and shading point (scene field shadow_samples).
SHADOW_SAMPLES_MAX = 256
# WebGPU's guaranteed maxComputeWorkgroupsPerDimension.
DISPATCH_GROUPS_MAX = 65535

# Ray casting (wgsl/raycast.wgsl, reference/raycast.py).  The origin offset of Waechter and
# Binder (Ray Tracing Gems, ch. 6): a point is moved along the normal by RAY_OFFSET_INT_SCALE * n
# units in the last place of each coordinate; within RAY_OFFSET_ORIGIN of 0, where ulps are tiny,
# by RAY_OFFSET_FLOAT_SCALE * n instead.
RAY_OFFSET_ORIGIN = 1.0 / 32.0
RAY_OFFSET_FLOAT_SCALE = 1.0 / 65536.0
RAY_OFFSET_INT_SCALE = 256.0
# The traversal stack's entries (wgsl/raycast.wgsl), for the top level's depth plus the deepest
# bottom level's: mesh/bvh.py builds no deeper than asked (falling back to a balanced tree) and
# gpu/raycast.py checks the sum, so the stack cannot overflow.  WGSL zero-fills it for every ray;
# on lavapipe its size does not show (24, 32 and 64 entries measured within this shared machine's
# noise of each other; 32 and 40 too: docs/raycast-profile.md).  A bottom level may take
# RAY_STACK_MAX - RAY_TOP_DEPTH_MIN = 58 entries: its 4-wide nodes push up to 3 each and cover two
# levels of the binary tree, so gpu/raycast.py builds that at most 38 deep (3 x 19 = 57 entries);
# the one-triangle leaves' radix tree over 1.3M triangles is 30 deep (a balanced fallback, 21
# deep, would cost a second build: 1.5 s instead of 1.2 s).
RAY_STACK_MAX = 64
RAY_TOP_DEPTH_MIN = 6
# The BVH's records live in two 2D textures of rgba32uint (gpu/raycast.py SceneBVH, wgsl/raycast.wgsl
# rc_node_at, rc_tri_at), RC_TEX_WIDTH texels a row: vec4 address a is texel (a mod W, a div W).
# Why textures and not storage buffers: on lavapipe a storage-buffer load with per-lane addresses
# is a scalar loop over the 8 lanes with a bounds test each (gallivm lp_bld_nir_soa.c
# emit_load_mem), a texel fetch one vector gather: 3.5 against 28 ns a dependent random vec4 load
# in cache, 23 against 58 ns from 16 MB (benchmarks/texel_loads.py; docs/raycast-profile.md).
RC_TEX_SHIFT = 12
RC_TEX_WIDTH = 1 << RC_TEX_SHIFT
# RayHit.steps of a traversal whose loop was ended from outside (wgsl/raycast.wgsl rc_trace).
# Lavapipe ends loops after 65535 back edges without a word, counted over all the loops of the 8
# invocations of a SIMD lane group together (measured: docs/raycast-profile.md), so one long
# traversal ends its 7 neighbours' too, each with a partial answer.  Every finished traversal
# leaves its loop by a return; falling out of the loop can only be that, so it is marked.
RAY_UNFINISHED = 0xFFFFFFFF
# An instance's flags (the record's first info word, wgsl/raycast.wgsl RcSkip): what mesh/occlusion.py
# proved of the object's triangles, so that a ray leaving its surface may skip its bottom level.
# RC_CONVEX: closed and convex, with vertex normals that tell outside from inside; RC_PLANAR: flat;
# RC_WOUND_OUT: closed and convex, its triangles wound outward in world space; RC_VERTEX_OUT:
# closed and convex, every vertex normal an outward supporting normal at its vertex.
RC_CONVEX = 1
RC_PLANAR = 2
RC_WOUND_OUT = 4
RC_VERTEX_OUT = 8
# The slab test's slack (Ize 2013, "Robust BVH ray traversal"): the exit distance times
# 1 + 2 gamma_3, gamma_3 = 3u / (1 - 3u), u = 2^-24, so rounding never loses a box the ray touches.
RAY_BOX_SLACK = 1.0 + 2.0 * (3.0 * 2.0 ** -24) / (1.0 - 3.0 * 2.0 ** -24)
# The t_max of a ray to infinity (a directional light's shadow ray): large and finite.
RAY_T_FAR = 3.0e38
# A texture's texel format word (gpu/textures.py, wgsl/textures.wgsl texel_value): its stored
# channel count less one (bits 0-1); TEXEL_LUT: the texels are integer codes, mapped through the
# file's table (images.read.code_table: 2^8 or, with TEXEL_CODES16, 2^16 colour entries, then as
# many alpha ones); the codes are unorm values (code / (2^bits - 1)), or with TEXEL_CODES_FLOAT
# the codes themselves held as floats (16-bit images on a device without 16-bit norm formats).
TEXEL_CHANNELS = 3
TEXEL_LUT = 4
TEXEL_CODES16 = 8
TEXEL_CODES_FLOAT = 16
# The format word of linear float RGBA (bump, displacement and light maps, mip levels 1.. of RGBA).
TEXEL_LINEAR_RGBA = 3

# (name, WGSL type, value) of every constant emitted into constants.wgsl besides the enumerations
WGSL_VALUES = (
    ("ATTEN_DENOM_MIN", "f32", ATTEN_DENOM_MIN), ("F32_MAX_SAFE", "f32", F32_MAX_SAFE),
    ("UV_LIMIT", "f32", UV_LIMIT), ("LOD_RHO_MIN", "f32", LOD_RHO_MIN),
    ("INV_PI", "f32", INV_PI), ("INV_TWO_PI", "f32", INV_TWO_PI),
    ("FIXED_LIGHT_COUNT_MAX", "u32", FIXED_LIGHT_COUNT_MAX),
    ("GOLDEN_FRACTION", "f32", GOLDEN_FRACTION), ("TWO_PI", "f32", 2.0 * math.pi), ("SHADOW_T_FAR", "f32", SHADOW_T_FAR),
    ("WORKGROUP_SIZE", "u32", WORKGROUP_SIZE), ("WORKGROUP_SIZE_2D", "u32", WORKGROUP_SIZE_2D),
    ("RAY_OFFSET_ORIGIN", "f32", RAY_OFFSET_ORIGIN), ("RAY_OFFSET_FLOAT_SCALE", "f32", RAY_OFFSET_FLOAT_SCALE),
    ("RAY_OFFSET_INT_SCALE", "f32", RAY_OFFSET_INT_SCALE), ("RAY_T_FAR", "f32", RAY_T_FAR),
    ("RAY_STACK_MAX", "u32", RAY_STACK_MAX), ("RAY_UNFINISHED", "u32", RAY_UNFINISHED), ("RAY_BOX_SLACK", "f32", RAY_BOX_SLACK),
    ("RC_TEX_SHIFT", "u32", RC_TEX_SHIFT), ("RC_TEX_WIDTH", "u32", RC_TEX_WIDTH),
    ("RC_CONVEX", "u32", RC_CONVEX), ("RC_PLANAR", "u32", RC_PLANAR), ("RC_WOUND_OUT", "u32", RC_WOUND_OUT),
    ("RC_VERTEX_OUT", "u32", RC_VERTEX_OUT),
    ("TEXEL_CHANNELS", "u32", TEXEL_CHANNELS), ("TEXEL_LUT", "u32", TEXEL_LUT),
    ("TEXEL_CODES16", "u32", TEXEL_CODES16), ("TEXEL_CODES_FLOAT", "u32", TEXEL_CODES_FLOAT),
    ("TEXEL_LINEAR_RGBA", "u32", TEXEL_LINEAR_RGBA),
)

# The cube map's faces +X, -X, +Y, -Y, +Z, -Z: the (unnormalised) direction through face
# coordinates (s, t) in [-1, 1], each component "1", "-1", "s", "-s", "t" or "-t" (Vulkan's "Cube
# Map Face Selection" table, inverted).  wgsl/cubemap.wgsl's cube_face_st is its inverse.
CUBE_FACE_DIRECTIONS = (("1", "-t", "-s"), ("-1", "-t", "s"), ("s", "1", "t"),
                        ("s", "-1", "-t"), ("s", "-t", "1"), ("-s", "-t", "-1"))


def workgroups(n: int, size: int = WORKGROUP_SIZE) -> int:
    """Workgroups of ``size`` invocations that cover ``n`` items."""
    return (n + size - 1) // size


def _literal(t: str, v) -> str:
    if t == "u32":
        return f"{int(v)}u"
    text = repr(float(v))           # the shortest decimal that reads back as the same float64
    return text if ("." in text or "e" in text) else text + ".0"


def wgsl_constants() -> str:
    """The WGSL text of every shared constant and enumeration (the generated file "constants.wgsl")."""
    out = ["// Generated by wgpu_illum/core/constants.py from core/enums.py and core/constants.py - do not edit.\n"]
    for prefix, table in WGSL_ENUMS:
        for name, value in table.items():
            out.append(f"const {prefix}_{name.upper()}: u32 = {value}u;\n")
    for name, t, value in WGSL_VALUES:
        out.append(f"const {name}: {t} = {_literal(t, value)};\n")
    return "".join(out)


def wgsl_cube_faces() -> str:
    """WGSL ``face_direction(face, s, t)`` from CUBE_FACE_DIRECTIONS (the file "cube_faces.wgsl")."""
    def comp(c: str) -> str:
        return {"1": "1.0", "-1": "-1.0"}.get(c, c)
    out = ["// Generated by wgpu_illum/core/constants.py (CUBE_FACE_DIRECTIONS) - do not edit.",
           "fn face_direction(face: u32, s: f32, t: f32) -> vec3f {", "    switch face {"]
    last = len(CUBE_FACE_DIRECTIONS) - 1
    for k, d in enumerate(CUBE_FACE_DIRECTIONS):
        label = "default" if k == last else f"case {k}u"
        out.append(f"        {label}: {{ return vec3f({', '.join(comp(c) for c in d)}); }}")
    out += ["    }", "}"]
    return "\n".join(out) + "\n"
