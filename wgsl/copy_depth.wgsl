// copy_depth.wgsl - the deferred shadows' depth (the depth aspect of their depth32float-stencil8
// target, gpu/passes.py encode_deferred_shading) copied into the frame's depth32float target, for a
// frame that reads its depth back: a full-screen triangle writing each pixel's value as its depth
// (the same float: depth is written unchanged, and is in [0, 1]).  wgpu-py copies a texture to a
// buffer with aspect "all", which a depth-stencil texture refuses.
#include "bindings/copy_depth.wgsl"

@vertex
fn vs_copy_depth(@builtin(vertex_index) k: u32) -> @builtin(position) vec4f {
    let xy = vec2f(f32((k << 1u) & 2u), f32(k & 2u)) * 2.0 - 1.0;    // (-1,-1), (3,-1), (-1,3)
    return vec4f(xy, 0.0, 1.0);
}

@fragment
fn fs_copy_depth(@builtin(position) p: vec4f) -> @builtin(frag_depth) f32 {
    return textureLoad(depth_src, vec2u(p.xy), 0);
}
