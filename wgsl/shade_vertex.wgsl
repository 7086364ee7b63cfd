// shade_vertex.wgsl - the Gouraud intensity at a vertex, one function for the compute pass
// (cs_shade_mesh.wgsl: cs_shade_vertices) and the vertex stage (render_mesh.wgsl: vs_gouraud with
// VERTEX_LIGHTING), so that the two evaluate the same expressions on the same floats.
#include "mesh_common.wgsl"
#include "light_loop.wgsl"

// Without a texture: I.  With one (SPLIT_TERMS): the terms apart, emission left out, so the render
// pass can modulate the ambient and diffuse parts per fragment (render_mesh.wgsl: combine_split).
fn shading_material() -> Material {
    var m = lightmap_material(object.material);
#if SPLIT_TERMS
    m.emission = vec3f(0.0);
#endif
    return m;
}

// The reflected light at a vertex of object-space position p and normal n (file or averaged
// vertex normal), seen from frame.viewer.
fn shade_vertex(p: vec3f, n: vec3f) -> ReflectedLight {
    let geometry = make_geometry(frame.viewer, eye_position(p), eye_normal(n));
    return shade(geometry, shading_material());
}
