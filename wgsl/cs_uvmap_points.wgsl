// cs_uvmap_points.wgsl - intermediate_uv on arrays of (P, N), for conformance against the twin.
#include "uvmap.wgsl"

#include "bindings/uvmap_points.wgsl"

@compute @workgroup_size(WORKGROUP_SIZE)
fn cs_uvmap_points(@builtin(global_invocation_id) gid: vec3u) {
    let i = gid.x;
    if 2u * i + 1u >= arrayLength(&pn) {
        return;
    }
    let p = pn[2u * i].xyz;
    let n = pn[2u * i + 1u].xyz;
    let s = surface_point(mapping, p, n);
    uvs[i] = vec4f(surface_uv(mapping, s), f32(box_face(s)), 0.0);
}
