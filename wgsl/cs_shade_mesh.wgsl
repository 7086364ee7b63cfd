// cs_shade_mesh.wgsl - compute passes that evaluate the model once per vertex (Gouraud) or once
// per face (flat) and store the intensities for the render pass to interpolate or copy.
#include "bindings_frame.wgsl"
#include "mesh_common.wgsl"
#include "light_loop.wgsl"

@group(1) @binding(4) var<storage, read_write> colors: array<vec4f>;

#if SHADING_GOURAUD
// Gouraud: I at each vertex, from its (file or averaged) vertex normal.
@compute @workgroup_size(64)
fn cs_shade_vertices(@builtin(global_invocation_id) gid: vec3u) {
    let i = gid.x;
    if i >= object.num_vertices {
        return;
    }
    let p = eye_position(fetch_position(i));
    let geometry = make_geometry(frame.viewer, p, eye_normal(fetch_normal(i)));
    colors[i] = vec4f(reflected_sum(shade(geometry, object.material)), 1.0);
}
#endif

#if SHADING_FLAT
// Flat: I once per face, at its centroid, with its geometric normal (from the eye-space corner
// positions; the CPU reverses the winding of mirrored objects so the normal stays outward).
@compute @workgroup_size(64)
fn cs_shade_faces(@builtin(global_invocation_id) gid: vec3u) {
    let f = gid.x;
    if f >= object.num_faces {
        return;
    }
    let a = eye_position(fetch_position(indices[3u * f]));
    let b = eye_position(fetch_position(indices[3u * f + 1u]));
    let c = eye_position(fetch_position(indices[3u * f + 2u]));
    let centroid = (a + b + c) / 3.0;
    let geometry = make_geometry(frame.viewer, centroid, cross(b - a, c - a));
    colors[f] = vec4f(reflected_sum(shade(geometry, object.material)), 1.0);
}
#endif
