// render_mesh.wgsl - the render passes: one vertex/fragment pair per shading mode, plus the
// visibility pass (object id, face id and barycentrics per pixel) that the image-level reference
// re-shades on the CPU.  Every pair positions vertices with the same clip_position(eye_position()).
#include "bindings_frame.wgsl"
#include "mesh_common.wgsl"
#include "bindings/stored_colors.wgsl"
#include "bindings/shadow_lookup.wgsl"
#if RAYCAST
#include "raycast.wgsl"
#endif
#if VERTEX_LIGHTING
#include "shade_vertex.wgsl"
#endif

// One vertex of a mesh pass: its index, and with VERTEX_BUFFERS (gpu/pipelines.py: Pipelines.render)
// its object-space position and normal as vertex attributes, which the rasteriser's vertex fetch
// loads for a whole batch of vertices at once, instead of the shader pulling them lane by lane from
// the storage buffers (lavapipe, bench scene: measured in docs/raster-profile.md).  The values are
// the same floats either way.
struct MeshVertex {
    @builtin(vertex_index) index: u32,
#if VERTEX_BUFFERS
    @location(0) position: vec3f,
#if NEEDS_NORMALS
    @location(1) normal: vec3f,
#endif
#endif
}

fn vertex_position(v: MeshVertex) -> vec3f {
#if VERTEX_BUFFERS
    return v.position;
#else
    return fetch_position(v.index);
#endif
}

#if NEEDS_NORMALS
fn vertex_normal(v: MeshVertex) -> vec3f {
#if VERTEX_BUFFERS
    return v.normal;
#else
    return fetch_normal(v.index);
#endif
}
#endif

#if SHADING_PHONG
#include "light_loop.wgsl"
#include "phong_color.wgsl"
#if HAS_TEXTURE
#include "texture_fragment.wgsl"
#endif

struct PhongVarying {
#if SHADOW_GBUFFER
    // the deferred shadows' passes A and B must rasterise the same fragments at the same depth
    // (pass B tests "equal"): the same position computation in both modules
    @builtin(position) @invariant clip: vec4f,
#elif SHADOW_V_LOOKUP
    @builtin(position) @invariant clip: vec4f,
#else
    @builtin(position) clip: vec4f,
#endif
    @location(0) position: vec3f,     // eye space
    @location(1) normal: vec3f,       // eye space, not normalised (renormalised per fragment)
#if HAS_TEXTURE
    @location(2) uv: vec2f,           // mesh uvs (UV_MESH)
    @location(3) p_obj: vec3f,        // object space, for intermediate-surface mapping and the lod
    @location(4) n_obj: vec3f,
#endif
#if MESH_UV_VARYING
    @location(5) bump_uv: vec2f,      // mesh uvs (the bump and the emission map's)
#endif
#if HAS_BUMP
    @location(6) pu: vec3f,           // eye-space dP/du, dP/dv
    @location(7) pv: vec3f,
#endif
#if HAS_LIGHTMAP
    @location(8) uv2: vec2f,          // light-map uvs
#endif
#include "flat_varyings_fields.wgsl"
}

// FLAT_LIGHTS and FLAT_MATERIAL: the vertex stage reads the frame's light records (at most
// FLAT_LIGHTS_MAX), and the object's material with the frame's ambient, from their uniform buffers
// and hands them to the fragment stage as flat varyings; the fragment stage reads flat_lights
// (bindings_frame.wgsl: fixed_light), the material and flat_ambient instead of the buffers.  Why:
// llvmpipe (Mesa 22.3, lp_bld_nir_soa.c: emit_load_ubo and invocation_0_must_be_active) loads a
// uniform in a fragment shader lane by lane, with a bounds check per lane, even at a constant
// offset, since a fragment shader may run with lane 0 inactive; a vertex shader loads it once, and
// a flat input costs the fragment stage one broadcast per 4x4 block.  Flat inputs are not
// interpolated, so the values arrive bit for bit and the image is the same.  Chosen by
// gpu/pipelines.py (Pipelines.add_flat_varyings), which keeps the locations below the device's
// max-inter-stage-shader-variables.  The packing is here; wgpu_illum/gpu/varyings.py writes the
// locations, FLAT_LIGHTS_MAX, the fragment stage's copies (flat_lights, flat_material,
// flat_ambient) and the functions that fill them: store_flat_varyings, load_flat_varyings.
#if FLAT_LIGHTS

// A Light record as five vec4 (its kind aside: the pipeline fixes it, fixed_light_kind).
fn flat_light_varyings(l: Light) -> array<vec4f, 5> {
    return array<vec4f, 5>(vec4f(l.position, l.cos_cutoff), vec4f(l.direction, l.spot_exponent),
                           vec4f(l.diffuse, l.attenuation.x), vec4f(l.specular, l.attenuation.y),
                           vec4f(l.ambient, l.attenuation.z));
}

// The inverse of flat_light_varyings.
fn light_from_varyings(v: array<vec4f, 5>) -> Light {
    var l: Light;
    l.position = v[0].xyz;
    l.cos_cutoff = v[0].w;
    l.direction = v[1].xyz;
    l.spot_exponent = v[1].w;
    l.diffuse = v[2].xyz;
    l.specular = v[3].xyz;
    l.ambient = v[4].xyz;
    l.attenuation = vec3f(v[2].w, v[3].w, v[4].w);
    return l;
}
#endif

#if FLAT_MATERIAL
// A Material record (its specular_model aside: the pipeline fixes the model, SPECULAR_PHONG or
// SPECULAR_BLINN) and the frame's ambient I_a as four vec4.
fn flat_material_varyings(m: Material, ambient: vec3f) -> array<vec4f, 4> {
    return array<vec4f, 4>(vec4f(m.k_a, m.n_s), vec4f(m.k_d, ambient.x), vec4f(m.k_s, ambient.y),
                           vec4f(m.emission, ambient.z));
}

// The material of flat_material_varyings (specular_model from the buffer: no pass reads it).
fn material_from_varyings(v: array<vec4f, 4>) -> Material {
    var m = Material(v[0].xyz, v[0].w, v[1].xyz, 0u, v[2].xyz, 0.0, v[3].xyz, 0.0);
    m.specular_model = object.material.specular_model;
    return m;
}

// The frame's ambient of flat_material_varyings.
fn ambient_from_varyings(v: array<vec4f, 4>) -> vec3f {
    return vec3f(v[1].w, v[2].w, v[3].w);
}
#endif

#include "flat_varyings_copy.wgsl"

@vertex
fn vs_phong(v: MeshVertex) -> PhongVarying {
    let i = v.index;
    let p = eye_position(vertex_position(v));
    var out: PhongVarying;
    out.clip = clip_position(p);
    out.position = p;
    out.normal = eye_normal(vertex_normal(v));
    store_flat_varyings(&out);
#if HAS_TEXTURE
    out.p_obj = vertex_position(v);
    out.n_obj = vertex_normal(v);
    out.uv = vertex_uv(i);
#endif
#if MESH_UV_VARYING
    out.bump_uv = fetch_uv(i);
#endif
#if HAS_BUMP
    out.pu = eye_vector(fetch_pu(i));
    out.pv = eye_vector(fetch_pv(i));
#endif
#if HAS_LIGHTMAP
    out.uv2 = fetch_uv2(i);
#endif
    return out;
}

// The fragment's shading inputs, P and N after bump mapping (make_geometry), and with RAYCAST its
// shadow face (set_shadow_face): shared by fs_phong and, for the deferred shadows, fs_phong_gbuffer.
fn phong_geometry(in: PhongVarying) -> Geometry {
#if RAYCAST
    // the fragment's triangle's plane: the position's derivatives within a 2x2 quad come from
    // one triangle (helper invocations interpolate its plane too); oriented by the vertex normals
    let g = cross(dpdx(in.position), dpdy(in.position));
    set_shadow_face(select(g, -g, dot(g, in.normal) < 0.0), RC_CONVEX);
#endif
#if HAS_BUMP
#if BUMP_NORMAL_MAP
    let rgb = sample_bilinear(bump_texture, object.bump_format, 0, in.bump_uv, vec2u(WRAP_REPEAT, WRAP_REPEAT)).rgb;
    let shading_normal = normal_map_normal(in.normal, in.pu, in.pv, rgb, object.bump_scale);
#else
    let grad = height_gradient(bump_texture, object.bump_format, in.bump_uv);
    let shading_normal = bump_normal(in.normal, in.pu, in.pv, grad, object.bump_scale);
#endif
    return make_geometry(frame.viewer, in.position, shading_normal);
#else
    return make_geometry(frame.viewer, in.position, in.normal);
#endif
}

#if SHADOW_V_LOOKUP
// Deferred shadows, pass B (gpu/passes.py encode_deferred_shading): V_l of the light in fixed slot
// shadow_slot (set by fixed_light, bindings_frame.wgsl) at this fragment's pixel, as the compute
// pass cs_shadow_pixels cast it from pass A's P, N and face at that pixel (the same fragment: pass B
// tests depth equal and the stencil lets the first such fragment through).  Called by
// shadows.wgsl apply_shadow in place of shadow_visibility.
var<private> shadow_pixel: vec2u = vec2u(0u);

fn deferred_visibility() -> f32 {
    return textureLoad(shadow_v_in, shadow_pixel, shadow_slot, 0).x;
}
#endif

// Phong shading: the model per fragment, with the interpolated normal renormalised.  With
// EARLY_DEPTH_TEST (shadows: the storage write of raycast.wgsl's cut-off counter would make the
// depth test late, so every hidden fragment would cast its rays) the test runs first: the same
// image, as the stage neither discards nor writes depth.
@fragment
#if EARLY_DEPTH_TEST
@early_depth_test(force)
#endif
fn fs_phong(in: PhongVarying) -> @location(0) vec4f {
    load_flat_varyings(in);
#if SHADOW_V_LOOKUP
    shadow_pixel = vec2u(in.clip.xy);
#endif
    let geometry = phong_geometry(in);
#if FLAT_MATERIAL
    var material = flat_material;
#else
    var material = object.material;
#endif
#if HAS_TEXTURE
    let tex = base_color(fragment_uv(in.uv, in.p_obj, in.n_obj), in.p_obj);
    material = textured_material(material, tex.rgb);
#endif
#if HAS_LIGHTMAP
    let uv2 = in.uv2;
#else
    let uv2 = vec2f(0.0);
#endif
#if MESH_UV_VARYING
    let mesh_uv = in.bump_uv;
#else
    let mesh_uv = vec2f(0.0);
#endif
    return vec4f(phong_color(geometry, material, mesh_uv, uv2), 1.0);
}

#if SHADOW_GBUFFER
// Deferred shadows, pass A: the shading inputs fs_phong would shade with, as float32 (exact):
// (P, object id), (N, 1: a Phong fragment; the cleared 0 elsewhere), (shadow face, its flag).
// The ids and flags as small floats, not bit patterns (those would be denormals, which lavapipe
// flushes).  cs_shadow_pixels.wgsl casts the rays from them.
struct PhongGBuffer {
    @location(0) position: vec4f,
    @location(1) normal: vec4f,
    @location(2) face: vec4f,
}

@fragment
fn fs_phong_gbuffer(in: PhongVarying) -> PhongGBuffer {
    load_flat_varyings(in);
    let geometry = phong_geometry(in);
    return PhongGBuffer(vec4f(geometry.position, f32(object.object_id)), vec4f(geometry.normal, 1.0),
                        vec4f(shadow_face, f32(shadow_face_flag)));
}
#endif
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
// per-fragment maps; `colors`: bindings/stored_colors.wgsl.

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
#if HAS_EMISSION_MAP
    @location(7) emission_uv: vec2f,
#endif
}

// Vertex ``v`` of the mesh, at index i, shaded with entry k of the colour buffer (k = i for Gouraud,
// the face for flat), or with VERTEX_LIGHTING (Gouraud without a texture) lit here, by the same
// shade_vertex as cs_shade_vertices: one pass, no colour buffer.
fn stored_vertex(v: MeshVertex, i: u32, k: u32) -> StoredVarying {
    var out: StoredVarying;
    out.clip = clip_position(eye_position(vertex_position(v)));
#if HAS_TEXTURE
    out.color = colors[3u * k];
    out.diffuse = colors[3u * k + 1u].xyz;
    out.specular = colors[3u * k + 2u].xyz;
    out.uv = vertex_uv(i);
    out.p_obj = vertex_position(v);
    out.n_obj = vertex_normal(v);
#else
#if VERTEX_LIGHTING
    out.color = vec4f(reflected_sum(shade_vertex(vertex_position(v), vertex_normal(v))), 1.0);
#else
    out.color = colors[k];
#endif
#endif
#if HAS_LIGHTMAP
    out.uv2 = fetch_uv2(i);
#endif
#if HAS_EMISSION_MAP
    out.emission_uv = fetch_uv(i);
#endif
    return out;
}

fn stored_fragment(in: StoredVarying) -> vec4f {
    var c = in.color;
#if HAS_TEXTURE
    let tex = base_color(fragment_uv(in.uv, in.p_obj, in.n_obj), in.p_obj);
    c = combine_split(in.color.xyz, in.diffuse, in.specular, tex.rgb);
#endif
#if HAS_EMISSION_MAP
    c = vec4f(apply_emission_map(c.xyz, object.material.emission, in.emission_uv), 1.0);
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
fn vs_gouraud(v: MeshVertex) -> StoredVarying {
    return stored_vertex(v, v.index, v.index);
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
    let i = indices[k];
    return stored_vertex(MeshVertex(i), i, k / 3u);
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
