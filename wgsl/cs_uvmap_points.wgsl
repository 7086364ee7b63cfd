// cs_uvmap_points.wgsl - intermediate_uv on arrays of (P, N), for conformance against the twin.
#include "uvmap.wgsl"

@group(0) @binding(0) var<uniform> mapping: UvMapping;
@group(0) @binding(1) var<storage, read> pn: array<vec4f>;          // P, N interleaved
@group(0) @binding(2) var<storage, read_write> uvs: array<vec4f>;   // (u, v, face or 0, 0)

@compute @workgroup_size(64)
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
