// cs_raycast.wgsl - one ray per invocation through raycast.wgsl (gpu/raycast.py SceneBVH.cast:
// the conformance suite and the bench).  Ray i: texels 2i, 2i + 1 of `rays` = (origin, t_max),
// (dir, 0); its RayRecord (core/layout.py) into texels 2i, 2i + 1 of `hits`, both RC_TEX_WIDTH a
// row as raycast.wgsl's records.  Textures, not storage buffers: lavapipe loads and stores
// storage lane by lane (65536 rays' two loads and two stores: 8.4 ms against 1.8 ms with
// textures, docs/raycast-profile.md).  Invocations past the last ray (the last workgroup's) read
// the zero padding and write past the rays' texels, which SceneBVH.cast does not read.
// OCCLUDED (a pipeline constant): ray_occluded, only `hit` written; otherwise ray_closest.
// Both write the traversal's steps (RAY_UNFINISHED: its loop was ended; SceneBVH.cast raises).
#include "raycast.wgsl"

#include "bindings/raycast_rays.wgsl"

override OCCLUDED: bool = false;

fn cs_texel(a: u32) -> vec2u {
    return vec2u(a & (RC_TEX_WIDTH - 1u), a >> RC_TEX_SHIFT);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn cs_raycast(@builtin(global_invocation_id) gid: vec3u) {
    let i = gid.x;
    if 2u * i >= RC_TEX_WIDTH * textureDimensions(hits).y {
        return;
    }
    let a = bitcast<vec4f>(textureLoad(rays, cs_texel(2u * i), 0));
    let d = bitcast<vec4f>(textureLoad(rays, cs_texel(2u * i + 1u), 0)).xyz;
    if OCCLUDED {
        let o = rc_trace(a.xyz, d, a.w, true, RC_SKIP_NONE);      // ray_occluded, with its steps
        textureStore(hits, cs_texel(2u * i), vec4u(0u, u32(o.hit), 0u, 0u));
        textureStore(hits, cs_texel(2u * i + 1u), vec4u(0u, 0u, o.steps, 0u));
        return;
    }
    let h = ray_closest(a.xyz, d, a.w);
    textureStore(hits, cs_texel(2u * i), vec4u(bitcast<u32>(select(0.0, h.t, h.hit)), u32(h.hit), h.object, h.triangle));
    textureStore(hits, cs_texel(2u * i + 1u), vec4u(bitcast<u32>(h.b1), bitcast<u32>(h.b2), h.steps, 0u));
}
