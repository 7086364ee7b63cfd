"""GPU data layouts, defined once.

Each struct is a list of ``(field, wgsl_type)`` pairs.  From that one definition this module makes
both the NumPy structured dtype (with WGSL's alignment and padding rules, so that
``array.tobytes()`` is exactly what the shader reads) and the WGSL ``struct`` text that
``shaders.py`` prepends to every shader as ``#include "layout.wgsl"`` (a generated file).  The CPU
and GPU layouts therefore cannot drift apart (the pygfx ``array_from_shadertype`` idea).
"""

from __future__ import annotations

import numpy as np

# wgsl type -> (numpy base, shape, align, size)   (WGSL spec, "Alignment and Size")
_SCALARS = {
    "f32": (np.float32, (), 4, 4),
    "u32": (np.uint32, (), 4, 4),
    "i32": (np.int32, (), 4, 4),
    "vec2f": (np.float32, (2,), 8, 8),
    "vec3f": (np.float32, (3,), 16, 12),
    "vec4f": (np.float32, (4,), 16, 16),
    "vec4u": (np.uint32, (4,), 16, 16),
    "mat4x4f": (np.float32, (4, 4), 16, 64),   # column-major: dtype field [c][r]
}


# All vectors of the lighting structs are in eye space (camera at the origin looking down -z).
STRUCTS: dict[str, list[tuple[str, str]]] = {
    # One light.  direction: for a directional light the unit vector *towards* the light (L);
    # for a spot, the unit cone axis V_light (pointing away from the light).  range: glTF's
    # range window (lighting.wgsl range_window, feature HAS_RANGE); 0 = none.  Shadows
    # (wgsl/shadows.wgsl): shadow_samples = 0 casts none (every record of a scene without
    # shadows is byte for byte what it was before they existed); radius > 0 makes a point or spot
    # light a sphere light whose visibility is averaged over shadow_samples rays.
    "Light": [
        ("position", "vec3f"), ("kind", "u32"),
        ("direction", "vec3f"), ("cos_cutoff", "f32"),
        ("diffuse", "vec3f"), ("spot_exponent", "f32"),
        ("specular", "vec3f"), ("radius", "f32"),
        ("ambient", "vec3f"), ("shadow_samples", "u32"),
        ("attenuation", "vec3f"), ("range", "f32"),
    ],
    "Material": [
        ("k_a", "vec3f"), ("n_s", "f32"),
        ("k_d", "vec3f"), ("specular_model", "u32"),
        ("k_s", "vec3f"), ("_pad0", "f32"),
        ("emission", "vec3f"), ("_pad1", "f32"),
    ],
    "Frame": [
        ("projection", "mat4x4f"),
        ("ambient", "vec3f"), ("num_lights", "u32"),
        ("viewer", "u32"), ("_pad0", "u32"), ("_pad1", "u32"), ("_pad2", "u32"),
        # eye -> world, the view's inverse (rigid: rotation and the eye's world position):
        # environment lookups use its upper 3x3, shadow rays (wgsl/shadows.wgsl) the whole affine
        ("eye_to_world", "mat4x4f"),
    ],
    # An intermediate surface for two-part texture mapping (wgsl/uvmap.wgsl), in object space:
    # an orthonormal frame (axis_u, axis_v, axis_w) at `center`; w is the cylinder's and sphere's
    # axis and the plane's normal.  size: the surface's extent for one texture tile (plane and box:
    # side; cylinder: height); radius: the cylinder's and sphere's radius, the box's half side.
    "UvMapping": [
        ("center", "vec3f"), ("size", "f32"),
        ("axis_u", "vec3f"), ("surface", "u32"),
        ("axis_v", "vec3f"), ("omap", "u32"),
        ("axis_w", "vec3f"), ("radius", "f32"),
    ],
    # Per object: model-view (object -> eye) and the normal matrix, the inverse transpose of the
    # model-view's upper 3x3, stored as the first three columns of a mat4x4f.
    "Object": [
        ("model_view", "mat4x4f"),
        ("normal_matrix", "mat4x4f"),
        ("material", "Material"),
        ("object_id", "u32"), ("num_vertices", "u32"), ("num_faces", "u32"), ("_pad0", "u32"),
        # this object's lights when light culling is on (feature LIGHT_LIST): the light buffer's
        # records [offset, offset + count), copies of plan.lights[plan.light_indices[offset ..]]
        ("light_offset", "u32"), ("light_count", "u32"), ("_pad1", "u32"), ("_pad2", "u32"),
        # base-colour texture (feature HAS_TEXTURE): wrap modes (core/enums.py WRAP_MODES), its texel
        # format word (core/constants.py TEXEL_*; set by gpu/resources.py from the uploaded texture) and, for
        # UV_INTERMEDIATE, the intermediate surface (object space)
        ("tex_wrap_u", "u32"), ("tex_wrap_v", "u32"), ("tex_format", "u32"), ("_pad4", "u32"),
        ("uvmap", "UvMapping"),
        # environment map (feature HAS_ENV): ENV_COMBINES mode, reflectivity, refraction ratio
        # (0: reflection)
        ("env_combine", "u32"), ("env_reflectivity", "f32"), ("env_refraction", "f32"), ("bump_scale", "f32"),
        # light map (feature HAS_LIGHTMAP): core/enums.py LIGHTMAP_MODES; intensity
        ("lightmap_mode", "u32"), ("lightmap_intensity", "f32"),
        # the texel format words (core/constants.py TEXEL_*) of the bump and light maps (set by
        # gpu/resources.py from the uploaded textures)
        ("bump_format", "u32"), ("lightmap_format", "u32"),
        # the emission map (feature HAS_EMISSION_MAP): its wrap modes and texel format word
        # (and, for the light map, 1: the lights' diffuse term is left out, the map holds it)
        ("emission_wrap_u", "u32"), ("emission_wrap_v", "u32"), ("emission_format", "u32"), ("lightmap_no_diffuse", "u32"),
    ],
    # One shading point of the conformance entry point cs_shade_points.  light = 0xffffffff: all
    # lights summed; otherwise only that light (and ambient/emission).
    "ShadePoint": [
        ("position", "vec3f"), ("material", "u32"),
        ("normal", "vec3f"), ("light", "u32"),
    ],
    # Its result, term by term.
    "ShadeTerms": [
        ("total", "vec4f"),
        ("ambient", "vec4f"),       # emission + k_a I_a + sum of attenuated per-light ambient
        ("diffuse", "vec4f"),       # sum of attenuated k_d I_d max(N.L, 0)
        ("specular", "vec4f"),      # sum of attenuated specular terms
        ("factors", "vec4f"),       # (f_rad, f_ang, N.L, specular base V.R or N.H) of `light`
    ],
    # Ray casting (wgsl/raycast.wgsl, gpu/raycast.py): the scene's counts.  rc_nodes holds, in
    # records of four vec4f, the instances [0, num_instances) (one per object: the rows of its
    # world -> object matrix, then (flags, tri_count, node_offset, object) as u32 bits, flags the
    # RC_CONVEX / RC_PLANAR of mesh/occlusion.py; the
    # ray is moved, not the triangles, so moving an object rewrites only these records and the
    # top level), the top level's nodes from tlas_root, then every object's bottom level (compact
    # 4-wide records of three vec4f from a record boundary, mesh/bvh.py compact_wide).
    "RcParams": [
        # balls: the first of the instances' ball records (one per instance slot, after the top
        # level: (world centre, inscribed radius), (circumscribed radius, 0, 0, 0); gpu/raycast.py)
        ("num_instances", "u32"), ("tlas_root", "u32"), ("balls", "u32"), ("_pad1", "u32"),
    ],
    # One ray's answer (cs_raycast.wgsl): t, hit (0/1), the object's index and the triangle's
    # index in that object's triangle array, the barycentrics of its vertices 1 and 2, and the
    # traversal's loop iterations (RAY_UNFINISHED: its loop was ended from outside).
    "RayRecord": [
        ("t", "f32"), ("hit", "u32"), ("object", "u32"), ("triangle", "u32"),
        ("b1", "f32"), ("b2", "f32"), ("steps", "u32"), ("_pad1", "u32"),
    ],
}

ALL_LIGHTS = 0xFFFFFFFF
# The uniform light array's length (wgsl/bindings_frame.wgsl: LIGHTS_UNIFORM): as many Light
# records as WebGPU's guaranteed 64 KiB uniform binding holds; emitted as a WGSL const below.
UNIFORM_BINDING_BYTES = 65536


def _info(t: str):
    if t in _SCALARS:
        return _SCALARS[t]
    if t in STRUCTS:
        dt = dtype(t)
        return dt, (), struct_align(t), dt.itemsize
    raise KeyError(t)


def struct_align(name: str) -> int:
    return max(_info(t)[2] for _, t in STRUCTS[name])


def _roundup(x: int, a: int) -> int:
    return (x + a - 1) // a * a


_DTYPES: dict[str, np.dtype] = {}


def dtype(name: str) -> np.dtype:
    """The NumPy dtype of struct ``name``, with WGSL offsets and the struct's rounded-up size."""
    if name in _DTYPES:
        return _DTYPES[name]
    names, formats, offsets = [], [], []
    off = 0
    for fname, t in STRUCTS[name]:
        base, shape, align, size = _info(t)
        off = _roundup(off, align)
        names.append(fname)
        if t == "mat4x4f":
            formats.append((base, (4, 4)))
        elif shape:
            formats.append((base, shape))
        else:
            formats.append(base)
        offsets.append(off)
        off += size
    itemsize = _roundup(off, struct_align(name))
    dt = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": itemsize})
    _DTYPES[name] = dt
    return dt


def zeros(name: str, n: int | None = None) -> np.ndarray:
    return np.zeros(() if n is None else (n,), dtype=dtype(name))


def wgsl_structs() -> str:
    """The WGSL text of every struct (the generated file "layout.wgsl")."""
    out = ["// Generated by wgpu_illum/core/layout.py - do not edit; the NumPy dtypes come from the same table.\n"]
    for name, fields in STRUCTS.items():
        out.append(f"struct {name} {{\n")
        for fname, t in fields:
            out.append(f"    {fname}: {t},\n")
        out.append("}\n\n")
    out.append(f"const ALL_LIGHTS: u32 = 0x{ALL_LIGHTS:x}u;\n")
    out.append(f"const UNIFORM_LIGHTS_MAX: u32 = {uniform_lights_max()}u;\n")
    return "".join(out)


def uniform_lights_max() -> int:
    """Light records in the uniform light array: UNIFORM_BINDING_BYTES // sizeof(Light)."""
    return UNIFORM_BINDING_BYTES // dtype("Light").itemsize
