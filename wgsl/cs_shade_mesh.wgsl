// cs_shade_mesh.wgsl - compute passes that evaluate the model once per vertex (Gouraud) or once
// per face (flat) and store the intensities for the render pass to interpolate or copy.
#include "bindings_frame.wgsl"
#include "mesh_common.wgsl"
#include "light_loop.wgsl"
#include "shade_vertex.wgsl"

#include "bindings/shaded_colors.wgsl"
#if RAYCAST
#include "raycast.wgsl"
#endif

fn store_shading(k: u32, r: ReflectedLight) {
#if SPLIT_TERMS
    colors[3u * k] = vec4f(r.ambient, 1.0);
    colors[3u * k + 1u] = vec4f(r.diffuse, 1.0);
    colors[3u * k + 2u] = vec4f(r.specular, 1.0);
#else
    colors[k] = vec4f(reflected_sum(r), 1.0);
#endif
}

#if SHADING_GOURAUD
// Gouraud: I at each vertex, from its (file or averaged) vertex normal.
@compute @workgroup_size(WORKGROUP_SIZE)
fn cs_shade_vertices(@builtin(global_invocation_id) gid: vec3u) {
    let i = gid.x;
    if i >= object.num_vertices {
        return;
    }
#if RAYCAST
    set_shadow_face(eye_normal(fetch_normal(i)), RC_VERTEX_OUT);   // a supporting plane where RC_VERTEX_OUT holds
#endif
    store_shading(i, shade_vertex(fetch_position(i), fetch_normal(i)));
}
#endif

#if SHADING_FLAT
// Flat: I once per face, at its centroid, with its geometric normal (from the eye-space corner
// positions; the CPU reverses the winding of mirrored objects so the normal stays outward).
@compute @workgroup_size(WORKGROUP_SIZE)
fn cs_shade_faces(@builtin(global_invocation_id) gid: vec3u) {
    let f = gid.x;
    if f >= object.num_faces {
        return;
    }
    let a = eye_position(fetch_position(indices[3u * f]));
    let b = eye_position(fetch_position(indices[3u * f + 1u]));
    let c = eye_position(fetch_position(indices[3u * f + 2u]));
    let centroid = (a + b + c) / 3.0;
#if RAYCAST
    set_shadow_face(cross(b - a, c - a), RC_WOUND_OUT);      // outward where RC_WOUND_OUT holds
#endif
    let geometry = make_geometry(frame.viewer, centroid, cross(b - a, c - a));
    store_shading(f, shade(geometry, shading_material()));
}
#endif
