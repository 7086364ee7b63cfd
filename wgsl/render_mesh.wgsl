// render_mesh.wgsl - the render passes: one vertex/fragment pair per shading mode, plus the
// visibility pass (object id, face id and barycentrics per pixel) that the image-level reference
// re-shades on the CPU.  Every pair positions vertices with the same clip_position(eye_position()).
#include "bindings_frame.wgsl"
#include "mesh_common.wgsl"

#if SHADING_PHONG
#include "light_loop.wgsl"

struct PhongVarying {
    @builtin(position) clip: vec4f,
    @location(0) position: vec3f,     // eye space
    @location(1) normal: vec3f,       // eye space, not normalised (renormalised per fragment)
}

@vertex
fn vs_phong(@builtin(vertex_index) i: u32) -> PhongVarying {
    let p = eye_position(fetch_position(i));
    return PhongVarying(clip_position(p), p, eye_normal(fetch_normal(i)));
}

// Phong shading: the model per fragment, with the interpolated normal renormalised.
@fragment
fn fs_phong(in: PhongVarying) -> @location(0) vec4f {
    let geometry = make_geometry(frame.viewer, in.position, in.normal);
    return vec4f(reflected_sum(shade(geometry, object.material)), 1.0);
}
#endif

#if SHADING_GOURAUD
@group(1) @binding(4) var<storage, read> colors: array<vec4f>;

struct GouraudVarying {
    @builtin(position) clip: vec4f,
    @location(0) color: vec4f,        // I from cs_shade_vertices, interpolated by the rasteriser
}

@vertex
fn vs_gouraud(@builtin(vertex_index) i: u32) -> GouraudVarying {
    return GouraudVarying(clip_position(eye_position(fetch_position(i))), colors[i]);
}

@fragment
fn fs_gouraud(in: GouraudVarying) -> @location(0) vec4f {
    return in.color;
}
#endif

#if SHADING_FLAT
@group(1) @binding(4) var<storage, read> colors: array<vec4f>;

struct FlatVarying {
    @builtin(position) clip: vec4f,
    @location(0) @interpolate(flat) color: vec4f,   // I of the face, from cs_shade_faces
}

// Non-indexed draw: vertex k is corner k % 3 of face k / 3.
@vertex
fn vs_flat(@builtin(vertex_index) k: u32) -> FlatVarying {
    let p = eye_position(fetch_position(indices[k]));
    return FlatVarying(clip_position(p), colors[k / 3u]);
}

@fragment
fn fs_flat(in: FlatVarying) -> @location(0) vec4f {
    return in.color;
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
