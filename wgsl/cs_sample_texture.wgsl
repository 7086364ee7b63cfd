// cs_sample_texture.wgsl - texture lookups on arrays of (u, v, lod), for conformance against the
// float64 twin (wgpu_illum/reference/texture.py) at identical inputs.
#include "textures.wgsl"

override WRAP_U: u32 = 0u;
override WRAP_V: u32 = 0u;
override FILTER: u32 = FILTER_BILINEAR;   // FILTER_NEAREST, _BILINEAR (both level 0), _TRILINEAR (lod)
override TEX_FORMAT: u32 = TEXEL_LINEAR_RGBA;   // the texel format word (core/constants.py TEXEL_*)

#include "bindings/sample_texture.wgsl"

@compute @workgroup_size(WORKGROUP_SIZE)
fn cs_sample_texture(@builtin(global_invocation_id) gid: vec3u) {
    let i = gid.x;
    if i >= arrayLength(&queries) {
        return;
    }
    let q = queries[i];
    let wrap = vec2u(WRAP_U, WRAP_V);
    var c: vec4f;
    if FILTER == FILTER_NEAREST {
        c = sample_nearest(tex, TEX_FORMAT, 0, q.xy, wrap);
    } else if FILTER == FILTER_BILINEAR {
        c = sample_bilinear(tex, TEX_FORMAT, 0, q.xy, wrap);
    } else {
        c = sample_trilinear(tex, tex_mips, TEX_FORMAT, q.z, q.xy, wrap);
    }
    results[i] = c;
}
