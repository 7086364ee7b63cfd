// cs_sample_texture.wgsl - texture lookups on arrays of (u, v, lod), for conformance against the
// float64 twin (wgpu_illum/reference/texture.py) at identical inputs.
#include "textures.wgsl"

override WRAP_U: u32 = 0u;
override WRAP_V: u32 = 0u;
override FILTER: u32 = 1u;          // 0 nearest (level 0), 1 bilinear (level 0), 2 trilinear (lod)

@group(0) @binding(0) var tex: texture_2d<f32>;
@group(0) @binding(1) var<storage, read> queries: array<vec4f>;
@group(0) @binding(2) var<storage, read_write> results: array<vec4f>;

@compute @workgroup_size(64)
fn cs_sample_texture(@builtin(global_invocation_id) gid: vec3u) {
    let i = gid.x;
    if i >= arrayLength(&queries) {
        return;
    }
    let q = queries[i];
    let wrap = vec2u(WRAP_U, WRAP_V);
    var c: vec4f;
    if FILTER == 0u {
        c = sample_nearest(tex, 0, q.xy, wrap);
    } else if FILTER == 1u {
        c = sample_bilinear(tex, 0, q.xy, wrap);
    } else {
        c = sample_trilinear(tex, q.z, q.xy, wrap);
    }
    results[i] = c;
}
