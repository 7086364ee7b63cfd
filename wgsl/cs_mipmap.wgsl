// cs_mipmap.wgsl - one mip level from the previous one, on the GPU: an exact box filter over the
// source footprint of each destination texel (2x2 texels for even sizes; up to 3x3 with
// fractional weights for odd ones, so odd sizes do not shift the image).  The source's texels are
// decoded by texel_value (textures.wgsl: level 0's codes through the file's table), channel by
// channel as stored (no grey expansion: the destination has the image's channels).
// Twin: downsample() in wgpu_illum/reference/texture.py.
#include "textures.wgsl"

override SRC_FORMAT: u32 = TEXEL_LINEAR_RGBA;   // the source's texel format word (core/constants.py TEXEL_*)

#include "bindings/mipmap.wgsl"

// In units of 1/dsize source texels, destination texel x covers [x S, (x + 1) S) of the source
// (S the source size) and source texel i covers [i D, (i + 1) D) (D the destination size): the
// overlaps are integers, so the box weights are exact and the filter is a weighted sum divided
// once by S_x S_y.
fn overlap(i: u32, lo: u32, hi: u32, d: u32) -> u32 {
    let a = max(i * d, lo);
    let b = min((i + 1u) * d, hi);
    return select(0u, b - a, b > a);
}

// x rounded to the nearest f16 value, ties to even, in f32 arithmetic, so that an f16 level stores
// it exactly (a device's own f32 -> f16 conversion may truncate instead: lavapipe's storage writes
// do, measured): with x = f 2^e (frexp, |f| in [0.5, 1)) f16 keeps 11 significant bits, a spacing
// of 2^(e - 11), down to the subnormal spacing 2^-24 (e <= -13).  Texels here are below f16's
// largest value (65504): base textures take [0, 256].  Twin: round_f16 in reference/texture.py.
fn round_f16(x: vec4f) -> vec4f {
    let e = max(frexp(x).exp, vec4i(-13));
    return ldexp(round(ldexp(x, 11 - e)), e - 11);
}

@compute @workgroup_size(WORKGROUP_SIZE_2D, WORKGROUP_SIZE_2D)
fn cs_downsample(@builtin(global_invocation_id) gid: vec3u) {
    let dsize = textureDimensions(dst);
    if gid.x >= dsize.x || gid.y >= dsize.y {
        return;
    }
    let ssize = textureDimensions(src);
    let lo = gid.xy * ssize;
    let hi = (gid.xy + 1u) * ssize;
    var acc = vec4f(0.0);
    for (var j = lo.y / dsize.y; j * dsize.y < hi.y; j++) {
        let wy = f32(overlap(j, lo.y, hi.y, dsize.y));
        for (var i = lo.x / dsize.x; i * dsize.x < hi.x; i++) {
            let wx = f32(overlap(i, lo.x, hi.x, dsize.x));
            acc += (wx * wy) * texel_value(textureLoad(src, vec2u(i, j), 0), SRC_FORMAT);
        }
    }
    let mean = acc / (f32(ssize.x) * f32(ssize.y));
#if MIP_F16
    textureStore(dst, vec2i(gid.xy), round_f16(mean));
#else
    textureStore(dst, vec2i(gid.xy), mean);
#endif
}
