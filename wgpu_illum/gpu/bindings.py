"""Bind-group layouts, declared once: the WGSL ``@group @binding var`` lines and the Python entries.

Each set of :data:`SETS` lists the bindings of one part of a shader (the frame's uniforms, one
object's buffers and maps, a conformance entry point's arrays).  From that one declaration this
module writes the WGSL declarations (the generated include ``bindings/<set>.wgsl``, each binding
under the ``#if`` lines of the features that use it, so a pipeline has no binding it does not use)
and the bind-group entries the Python side hands to ``create_bind_group`` (:func:`entries`, from
the same features), so no binding number is typed twice.  :data:`ENTRY_SETS` says which sets each
entry file includes.  Pipelines keep ``layout="auto"``: the visibility of each binding is the
stages whose code uses it.
"""

from __future__ import annotations

from dataclasses import dataclass

# space -> the WGSL var's address space and access ("" for textures and samplers)
_SPACES = {"uniform": "<uniform>", "storage": "<storage, read>", "storage_rw": "<storage, read_write>",
           "texture": "", "storage_texture": "", "sampler": ""}
_BUFFERS = ("uniform", "storage", "storage_rw")


@dataclass(frozen=True)
class Binding:
    group: int
    binding: int
    name: str
    space: str                   # a key of _SPACES
    type: str                    # the WGSL type
    when: tuple[str, ...] = ()   # features that must be set ("!NAME": must not be) for it to exist
    note: str = ""               # a comment for the WGSL line

    def wgsl(self) -> str:
        note = f"   // {self.note}" if self.note else ""
        return f"@group({self.group}) @binding({self.binding}) var{_SPACES[self.space]} {self.name}: {self.type};{note}"

    def kept(self, features) -> bool:
        return all((f[1:] not in features) if f.startswith("!") else (f in features) for f in self.when)


def _b(*args, **kw) -> Binding:
    return Binding(*args, **kw)


SETS: dict[str, tuple[Binding, ...]] = {
    # group 0 of every mesh pass: the frame and its lights (bindings_frame.wgsl)
    "frame": (
        _b(0, 0, "frame", "uniform", "Frame"),
        _b(0, 1, "lights", "uniform", "array<Light, UNIFORM_LIGHTS_MAX>", ("HAS_LIGHTS", "LIGHTS_UNIFORM")),
        _b(0, 1, "lights", "storage", "array<Light>", ("HAS_LIGHTS", "!LIGHTS_UNIFORM")),
    ),
    # group 1 of every mesh pass: one object's uniforms, mesh arrays and maps (mesh_common.wgsl)
    "object": (
        _b(1, 0, "object", "uniform", "Object"),
        _b(1, 1, "positions", "storage", "array<f32>", ("!VERTEX_BUFFERS",)),
        _b(1, 2, "normals", "storage", "array<f32>", ("NEEDS_NORMALS", "!VERTEX_BUFFERS")),
        _b(1, 3, "indices", "storage", "array<u32>", ("NEEDS_INDICES",)),
        _b(1, 5, "uvs", "storage", "array<f32>", ("UV_MESH",)),
        _b(1, 6, "base_texture", "texture", "texture_2d<f32>", ("HAS_TEXTURE",)),
        _b(1, 7, "env_map", "texture", "texture_2d_array<f32>", ("HAS_ENV",)),
        _b(1, 8, "derivs", "storage", "array<f32>", ("HAS_BUMP",), "per-vertex dP/du, dP/dv (object space), tight f32 sextuples"),
        _b(1, 9, "bump_texture", "texture", "texture_2d<f32>", ("HAS_BUMP",)),
        _b(1, 10, "uvs2", "storage", "array<f32>", ("HAS_LIGHTMAP",)),
        _b(1, 11, "lightmap_texture", "texture", "texture_2d<f32>", ("HAS_LIGHTMAP",)),
        _b(1, 12, "base_mips", "texture", "texture_2d<f32>", ("HAS_TEXTURE", "TEX_TRILINEAR"),
           "the base texture's mip levels 1.. (linear floats)"),
        _b(1, 13, "map_lut", "storage", "array<f32>", ("HAS_TEXTURE", "TEX_LUT"),
           "the base texture's code table: colour, then alpha"),
        _b(1, 14, "emission_texture", "texture", "texture_2d<f32>", ("HAS_EMISSION_MAP",)),
    ),
    # the Gouraud/flat intensities: read by the render pass (render_mesh.wgsl; not with
    # VERTEX_LIGHTING, which lights Gouraud vertices there), written by the compute pass (cs_shade_mesh.wgsl)
    "stored_colors": (_b(1, 4, "colors", "storage", "array<vec4f>", ("!SHADING_PHONG", "!VISIBILITY", "!VERTEX_LIGHTING")),),
    "shaded_colors": (_b(1, 4, "colors", "storage_rw", "array<vec4f>"),),
    "background": (
        _b(0, 0, "frame", "uniform", "Frame"),
        _b(0, 1, "env_map", "texture", "texture_2d_array<f32>"),
    ),
    "shade_points": (
        _b(1, 0, "points", "storage", "array<ShadePoint>"),
        _b(1, 1, "materials", "storage", "array<Material>"),
        _b(1, 2, "terms", "storage_rw", "array<ShadeTerms>"),
    ),
    "displace": (
        _b(0, 0, "params", "uniform", "DisplaceParams"),
        _b(0, 1, "positions", "storage", "array<f32>"),
        _b(0, 2, "normals", "storage", "array<f32>"),
        _b(0, 3, "uvs", "storage", "array<f32>"),
        _b(0, 4, "derivs", "storage", "array<f32>"),
        _b(0, 5, "indices", "storage", "array<u32>"),
        _b(0, 6, "height", "texture", "texture_2d<f32>"),
        _b(0, 7, "out_vertices", "storage_rw", "array<f32>", note="p (3), n (3), uv (2)"),
    ),
    # one mip level from the previous one: the destination has the image's channels (grey: MIP_R,
    # grey + alpha: MIP_RG, else RGBA), float32 or f16 (MIP_F16); the source is level 0 (codes
    # through map_lut with TEX_LUT) or a mip level
    "mipmap": (
        _b(0, 0, "src", "texture", "texture_2d<f32>"),
        *(_b(0, 1, "dst", "storage_texture", f"texture_storage_2d<{c}{bits}float, write>", when + (f16,))
          for c, when in (("r", ("MIP_R",)), ("rg", ("MIP_RG",)), ("rgba", ("!MIP_R", "!MIP_RG")))
          for bits, f16 in (("32", "!MIP_F16"), ("16", "MIP_F16"))),
        _b(0, 2, "map_lut", "storage", "array<f32>", ("TEX_LUT",)),
    ),
    "equirect": (
        _b(0, 0, "src", "texture", "texture_2d<f32>"),
        _b(0, 1, "dst", "storage_texture", "texture_storage_2d_array<rgba32float, write>"),
    ),
    "sample_texture": (
        _b(0, 0, "tex", "texture", "texture_2d<f32>"),
        _b(0, 1, "queries", "storage", "array<vec4f>"),
        _b(0, 2, "results", "storage_rw", "array<vec4f>"),
        _b(0, 3, "tex_mips", "texture", "texture_2d<f32>", note="levels 1.. (a 1x1 stand-in without)"),
        _b(0, 4, "map_lut", "storage", "array<f32>", ("TEX_LUT",)),
    ),
    # group 2 of any pass that casts rays (wgsl/raycast.wgsl, feature RAYCAST): the scene's
    # instances, BVH nodes and triangles (gpu/raycast.py SceneBVH) and the counters of cut-off
    # traversals; the records in textures (texel fetches, not storage loads: core/constants.py
    # RC_TEX_WIDTH says why) and one storage buffer, so a mesh pass stays within WebGPU's eight per stage
    "raycast": (
        _b(2, 0, "rc_params", "uniform", "RcParams", ("RAYCAST",)),
        _b(2, 1, "rc_nodes", "texture", "texture_2d<u32>", ("RAYCAST",),
           "instances, top level, bottom levels: 4 texels per record (core/layout.py RcParams), f32 bits"),
        _b(2, 2, "rc_tris", "texture", "texture_2d<u32>", ("RAYCAST",),
           "object space, 3 texels per triangle, f32 bits; v0.w: the triangle's index in its object"),
        _b(2, 3, "rc_unfinished", "storage_rw", "array<atomic<u32>>", ("RAYCAST",),
           "traversals cut off by lavapipe's loop limit: one counter per object the rays left from, then SceneBVH.cast's"),
    ),
    # the deferred shadows (gpu/passes.py encode_deferred_shading): pass A's shading inputs and
    # the V_l the compute pass casts from them (cs_shadow_pixels.wgsl), one layer per light slot
    "shadow_pixels": (
        _b(1, 0, "gb_position", "texture", "texture_2d<f32>", note="(P eye space, object id)"),
        _b(1, 1, "gb_normal", "texture", "texture_2d<f32>", note="(N, 1 where a Phong fragment is)"),
        _b(1, 2, "gb_face", "texture", "texture_2d<f32>", note="(shadow face, its flag)"),
        _b(1, 3, "shadow_v", "storage_texture", "texture_storage_2d_array<r32float, write>"),
        _b(1, 4, "shadow_rays", "storage_texture", "texture_storage_2d_array<r32uint, write>",
           note="per light slot: the pixels to cast from (cs_shadow_list)"),
        _b(1, 7, "shadow_rays_in", "texture", "texture_2d_array<u32>", note="the same, read by cs_shadow_cast"),
        _b(1, 5, "shadow_counts", "storage_rw", "array<atomic<u32>>",
           note="per light slot: pass C2's dispatch (x, 1, 1), the number of rays"),
        _b(1, 6, "shadow_lights", "texture", "texture_2d<u32>", note="the Light records, a row of 6 texels each"),
    ),
    # ... read by pass B (fs_phong with SHADOW_V_LOOKUP, which casts nothing: group 2's ray-casting
    # bindings are unused there, so the pipeline's group 2 is this alone)
    "shadow_lookup": (
        _b(2, 8, "shadow_v_in", "texture", "texture_2d_array<f32>", ("SHADOW_V_LOOKUP",)),
    ),
    # ... their depth, copied into the frame's depth target (copy_depth.wgsl)
    "copy_depth": (_b(0, 0, "depth_src", "texture", "texture_depth_2d"),),
    # the rays of cs_raycast.wgsl (SceneBVH.cast)
    "raycast_rays": (
        _b(0, 0, "rays", "texture", "texture_2d<u32>", note="ray i: texels 2i, 2i + 1 (origin, t_max), (direction, 0), f32 bits"),
        _b(0, 1, "hits", "storage_texture", "texture_storage_2d<rgba32uint, write>",
           note="ray i's RayRecord: texels 2i, 2i + 1 (a texel store is a vector scatter on lavapipe, a storage store a loop over lanes)"),
    ),
    # the Whitted ray tracer's shading pass (cs_raytrace.wgsl, gpu/raytrace.py), group 3; its
    # parameters in storage, not a uniform: cs_rt_shade branches on them, and lavapipe (Mesa 22.3)
    # inlines uniform values a large shader branches on (a compile per new value) and crashed
    # there once the lights left the uniform array (docs/raycast-profile.md "The ray tracer's pass")
    "rt_rays": (
        _b(3, 0, "rt_params", "storage", "array<vec4f, 3>", note="(count, spawn), (k_r, ior), (k_t, -)"),
        _b(3, 1, "rt_in", "storage", "array<vec4f>", note="3 per ray: (d_eye, tri), (w, b1), (b2, flags)"),
        _b(3, 2, "rt_out", "storage_rw", "array<vec4f>", note="7 per ray: w I_local, reflected and refracted child"),
    ),
    # its escaping rays (cs_rt_background.wgsl)
    "rt_background": (
        _b(0, 0, "env_map", "texture", "texture_2d_array<f32>"),
        _b(0, 1, "rt_miss_in", "storage", "array<vec4f>", note="(dir_world, 0), (weight, 0) per ray"),
        _b(0, 2, "rt_miss_out", "storage_rw", "array<vec4f>"),
    ),
    "ray_offset_points": (
        _b(0, 0, "offset_pn", "storage", "array<vec4f>", note="p, n interleaved"),
        _b(0, 1, "offset_points", "storage_rw", "array<vec4f>"),
    ),
    "uvmap_points": (
        _b(0, 0, "mapping", "uniform", "UvMapping"),
        _b(0, 1, "pn", "storage", "array<vec4f>", note="P, N interleaved"),
        _b(0, 2, "uvs", "storage_rw", "array<vec4f>", note="(u, v, face or 0, 0)"),
    ),
}

# the sets each entry file includes (directly or through its includes)
ENTRY_SETS: dict[str, tuple[str, ...]] = {
    "render_mesh.wgsl": ("frame", "object", "stored_colors", "raycast", "shadow_lookup"),
    "cs_shadow_pixels.wgsl": ("raycast", "shadow_pixels"),
    "copy_depth.wgsl": ("copy_depth",),
    "cs_shade_mesh.wgsl": ("frame", "object", "shaded_colors", "raycast"),
    "cs_raycast.wgsl": ("raycast_rays", "raycast"),
    "cs_ray_offset.wgsl": ("ray_offset_points", "raycast"),
    "cs_raytrace.wgsl": ("frame", "object", "raycast", "rt_rays"),
    "cs_rt_background.wgsl": ("rt_background",),
    "cs_shade_points.wgsl": ("frame", "shade_points"),
    "render_background.wgsl": ("background",),
    "cs_displace.wgsl": ("displace",),
    "cs_mipmap.wgsl": ("mipmap",),
    "cs_equirect_to_cube.wgsl": ("equirect",),
    "cs_sample_texture.wgsl": ("sample_texture",),
    "cs_uvmap_points.wgsl": ("uvmap_points",),
}


def include_name(set_name: str) -> str:
    """The generated include of a set."""
    return f"bindings/{set_name}.wgsl"


def wgsl(set_name: str) -> str:
    """The WGSL declarations of a set, each under the #if lines of its features."""
    out = [f"// generated by wgpu_illum/gpu/bindings.py (set {set_name!r}) - do not edit"]
    for b in SETS[set_name]:
        out += [f"#if {f}" for f in b.when] + [b.wgsl()] + ["#endif"] * len(b.when)
    return "\n".join(out) + "\n"


def declared(entry: str, group: int, features=()) -> list[Binding]:
    """The bindings of ``group`` that ``wgsl/<entry>`` assembled with ``features`` declares."""
    features = frozenset(features)
    return [b for s in ENTRY_SETS[entry] for b in SETS[s] if b.group == group and b.kept(features)]


# the bindings the deferred shadows' pass A (render_mesh.wgsl fs_phong_gbuffer: feature
# SHADOW_GBUFFER) leaves unused of what its module declares: the maps only fs_phong's colour
# reads, and the lights where the vertex stage does not hand them on as flat varyings
# (layout="auto" has no place for an unused binding)
GBUFFER_UNUSED = frozenset({"base_texture", "base_mips", "map_lut", "env_map", "lightmap_texture", "emission_texture"})


def unused_bindings(features) -> frozenset:
    """The declared bindings a pass with ``features`` does not use (GBUFFER_UNUSED, "lights")."""
    if "SHADOW_GBUFFER" not in features:
        return frozenset()
    return GBUFFER_UNUSED | (frozenset() if "FLAT_LIGHTS" in features else {"lights"})


def entries(entry: str, group: int, features, resources: dict, only=None) -> list[dict]:
    """The bind-group entries of ``group`` for a pipeline of ``wgsl/<entry>`` with ``features``
    (less its :func:`unused_bindings`).  ``resources``: binding name -> a buffer (bound whole), a
    buffer resource dict (``{"buffer": b, "offset": ..., "size": ...}``) or a texture view; names
    the features leave out may be missing or None.  ``only``: the names an entry point uses, where
    it uses fewer than its file declares (cs_shadow_pixels.wgsl's two)."""
    unused = unused_bindings(features)
    return _resolve([b for b in declared(entry, group, features) if b.name not in unused
                     and (only is None or b.name in only)], resources)


def set_entries(set_name: str, features, resources: dict) -> list[dict]:
    """The bind-group entries of set ``set_name`` alone with ``features`` (a group that one set
    fills, such as "raycast"), from ``resources`` as for :func:`entries`."""
    features = frozenset(features)
    return _resolve([b for b in SETS[set_name] if b.kept(features)], resources)


def _resolve(declared_bindings, resources: dict) -> list[dict]:
    out = []
    for b in declared_bindings:
        r = resources[b.name]
        if b.space in _BUFFERS and not isinstance(r, dict):
            r = {"buffer": r}
        out.append({"binding": b.binding, "resource": r})
    return out
