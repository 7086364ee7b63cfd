// render_mesh.wgsl - the render passes: one vertex/fragment pair per shading mode, plus the
// visibility pass (object id, face id and barycentrics per pixel) that the image-level reference
// re-shades on the CPU.  Every pair positions vertices with the same clip_position(eye_position()).
#include "bindings_frame.wgsl"
#include "mesh_common.wgsl"

#if SHADING_PHONG
#include "light_loop.wgsl"
#if HAS_TEXTURE
#include "texture_fragment.wgsl"
#endif

struct PhongVarying {
    @builtin(position) clip: vec4f,
    @location(0) position: vec3f,     // eye space
    @location(1) normal: vec3f,       // eye space, not normalised (renormalised per fragment)
#if HAS_TEXTURE
    @location(2) uv: vec2f,           // mesh uvs (UV_MESH)
    @location(3) p_obj: vec3f,        // object space, for intermediate-surface mapping and the lod
    @location(4) n_obj: vec3f,
#endif
#if HAS_BUMP
    @location(5) bump_uv: vec2f,      // mesh uvs
    @location(6) pu: vec3f,           // eye-space dP/du, dP/dv
    @location(7) pv: vec3f,
#endif
#if HAS_LIGHTMAP
    @location(8) uv2: vec2f,          // light-map uvs
#endif
}

@vertex
fn vs_phong(@builtin(vertex_index) i: u32) -> PhongVarying {
    let p = eye_position(fetch_position(i));
    var out: PhongVarying;
    out.clip = clip_position(p);
    out.position = p;
    out.normal = eye_normal(fetch_normal(i));
#if HAS_TEXTURE
    out.p_obj = fetch_position(i);
    out.n_obj = fetch_normal(i);
    out.uv = vertex_uv(i);
#endif
#if HAS_BUMP
    out.bump_uv = fetch_uv(i);
    out.pu = eye_vector(fetch_pu(i));
    out.pv = eye_vector(fetch_pv(i));
#endif
#if HAS_LIGHTMAP
    out.uv2 = fetch_uv2(i);
#endif
    return out;
}

// Phong shading: the model per fragment, with the interpolated normal renormalised.
@fragment
fn fs_phong(in: PhongVarying) -> @location(0) vec4f {
#if HAS_BUMP
#if BUMP_NORMAL_MAP
    let rgb = sample_bilinear(bump_texture, 0, in.bump_uv, vec2u(WRAP_REPEAT, WRAP_REPEAT)).rgb;
    let shading_normal = normal_map_normal(in.normal, in.pu, in.pv, rgb, object.bump_scale);
#else
    let grad = height_gradient(bump_texture, in.bump_uv);
    let shading_normal = bump_normal(in.normal, in.pu, in.pv, grad, object.bump_scale);
#endif
    let geometry = make_geometry(frame.viewer, in.position, shading_normal);
#else
    let geometry = make_geometry(frame.viewer, in.position, in.normal);
#endif
    var material = object.material;
#if HAS_TEXTURE
    let tex = base_color(fragment_uv(in.uv, in.p_obj, in.n_obj), in.p_obj);
    material = textured_material(material, tex.rgb);
#endif
    var color = reflected_sum(shade(geometry, material));
#if HAS_ENV
    let e2w = mat3x3f(frame.eye_to_world[0].xyz, frame.eye_to_world[1].xyz, frame.eye_to_world[2].xyz);
    let env = sample_cube(env_map, env_direction(geometry.view, geometry.normal, object.env_refraction, e2w));
    color = env_combine(color, env.rgb, object.env_combine, object.env_reflectivity);
#endif
#if HAS_LIGHTMAP
    color = apply_lightmap(color, object.material.k_d, in.uv2);
#endif
    return vec4f(color, 1.0);
}
#endif

#if HAS_TEXTURE
#if !SHADING_PHONG
#include "texture_fragment.wgsl"
#endif
fn vertex_uv(i: u32) -> vec2f {
#if UV_MESH
    return fetch_uv(i);
#else
    return vec2f(0.0);
#endif
}

// uv of a fragment: the interpolated mesh uv, or the intermediate surface's, computed here per
// fragment from the interpolated object-space position and normal (so nothing is interpolated
// across a cylinder's or sphere's seam or a box's face change).
fn fragment_uv(uv: vec2f, p_obj: vec3f, n_obj: vec3f) -> vec2f {
#if UV_INTERMEDIATE
    return intermediate_uv(object.uvmap, p_obj, n_obj);
#else
    return uv;
#endif
}

// Gouraud and flat with a texture: the compute pass stored the terms apart (SPLIT_TERMS) so the
// texture can modulate k_a and k_d per fragment: I = emission + t_a A + t D + S.
fn combine_split(amb: vec3f, dif: vec3f, spe: vec3f, tex: vec3f) -> vec4f {
#if TEX_MODULATE_KA
    let a = amb * tex;
#else
    let a = amb;
#endif
    return vec4f(object.material.emission + a + dif * tex + spe, 1.0);
}
#endif
#if !SHADING_PHONG
#if !VISIBILITY
// Gouraud and flat share one varying layout and one fragment: the intensity the compute pass stored
// (per vertex, interpolated; or per face, flat), or with a texture its split terms, then the
// per-fragment maps.
@group(1) @binding(4) var<storage, read> colors: array<vec4f>;

struct StoredVarying {
    @builtin(position) clip: vec4f,
#if SHADING_FLAT
    @location(0) @interpolate(flat) color: vec4f,   // I of the face, from cs_shade_faces
#else
    @location(0) color: vec4f,        // I from cs_shade_vertices, interpolated by the rasteriser
#endif
#if HAS_TEXTURE
#if SHADING_FLAT
    @location(1) @interpolate(flat) diffuse: vec3f,
    @location(2) @interpolate(flat) specular: vec3f,
#else
    @location(1) diffuse: vec3f,      // SPLIT_TERMS: color holds A (no emission), these D and S
    @location(2) specular: vec3f,
#endif
    @location(3) uv: vec2f,
    @location(4) p_obj: vec3f,
    @location(5) n_obj: vec3f,
#endif
#if HAS_LIGHTMAP
    @location(6) uv2: vec2f,
#endif
}

// Vertex i of the mesh, shaded with entry k of the colour buffer (k = i for Gouraud, the face for flat).
fn stored_vertex(i: u32, k: u32) -> StoredVarying {
    var out: StoredVarying;
    out.clip = clip_position(eye_position(fetch_position(i)));
#if HAS_TEXTURE
    out.color = colors[3u * k];
    out.diffuse = colors[3u * k + 1u].xyz;
    out.specular = colors[3u * k + 2u].xyz;
    out.uv = vertex_uv(i);
    out.p_obj = fetch_position(i);
    out.n_obj = fetch_normal(i);
#else
    out.color = colors[k];
#endif
#if HAS_LIGHTMAP
    out.uv2 = fetch_uv2(i);
#endif
    return out;
}

fn stored_fragment(in: StoredVarying) -> vec4f {
    var c = in.color;
#if HAS_TEXTURE
    let tex = base_color(fragment_uv(in.uv, in.p_obj, in.n_obj), in.p_obj);
    c = combine_split(in.color.xyz, in.diffuse, in.specular, tex.rgb);
#endif
#if HAS_LIGHTMAP
    c = vec4f(apply_lightmap(c.xyz, object.material.k_d, in.uv2), 1.0);
#endif
    return c;
}
#endif
#endif

#if SHADING_GOURAUD
@vertex
fn vs_gouraud(@builtin(vertex_index) i: u32) -> StoredVarying {
    return stored_vertex(i, i);
}

@fragment
fn fs_gouraud(in: StoredVarying) -> @location(0) vec4f {
    return stored_fragment(in);
}
#endif

#if SHADING_FLAT
// Non-indexed draw: vertex k is corner k % 3 of face k / 3.
@vertex
fn vs_flat(@builtin(vertex_index) k: u32) -> StoredVarying {
    return stored_vertex(indices[k], k / 3u);
}

@fragment
fn fs_flat(in: StoredVarying) -> @location(0) vec4f {
    return stored_fragment(in);
}
#endif

#if VISIBILITY
struct VisibilityVarying {
    @builtin(position) clip: vec4f,
    @location(0) @interpolate(flat) face: u32,
    @location(1) barycentric: vec2f,            // (b1, b2); b0 = 1 - b1 - b2; perspective-correct
}

@vertex
fn vs_visibility(@builtin(vertex_index) k: u32) -> VisibilityVarying {
    let p = eye_position(fetch_position(indices[k]));
    let corner = k % 3u;
    let bary = vec2f(select(0.0, 1.0, corner == 1u), select(0.0, 1.0, corner == 2u));
    return VisibilityVarying(clip_position(p), k / 3u, bary);
}

// (object id + 1, face id, b1 bits, b2 bits); 0 in the first channel means background.
@fragment
fn fs_visibility(in: VisibilityVarying) -> @location(0) vec4u {
    return vec4u(object.object_id + 1u, in.face, bitcast<u32>(in.barycentric.x),
                 bitcast<u32>(in.barycentric.y));
}
#endif
