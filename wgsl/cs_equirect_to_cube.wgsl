// cs_equirect_to_cube.wgsl - an equirectangular (lat-long) image to the six faces of a cube map,
// on the GPU.  u = atan2(x, -z) / 2pi + 1/2 (longitude, 0 at -z), v = acos(y) / pi (latitude, 0
// up); bilinear, u wrapping, v clamped.  Twin: equirect_to_cube in wgpu_illum/reference/cubemap.py.

#include "bindings/equirect.wgsl"

#include "constants.wgsl"
#include "cube_faces.wgsl"

fn src_texel(ij: vec2i) -> vec4f {
    let size = vec2i(textureDimensions(src));
    let x = ((ij.x % size.x) + size.x) % size.x;
    return textureLoad(src, vec2i(x, clamp(ij.y, 0, size.y - 1)), 0);
}

@compute @workgroup_size(WORKGROUP_SIZE_2D, WORKGROUP_SIZE_2D)
fn cs_equirect_to_cube(@builtin(global_invocation_id) gid: vec3u) {
    let n = textureDimensions(dst).x;
    if gid.x >= n || gid.y >= n {
        return;
    }
    let s = (f32(gid.x) + 0.5) / f32(n) * 2.0 - 1.0;
    let t = (f32(gid.y) + 0.5) / f32(n) * 2.0 - 1.0;
    // (a face direction has one component +-1: never zero, so plain normalize is safe here)
    let d = normalize(face_direction(gid.z, s, t));
    let u = atan2(d.x, -d.z) * INV_TWO_PI + 0.5;
    let v = acos(clamp(d.y, -1.0, 1.0)) * INV_PI;
    let size = vec2f(textureDimensions(src));
    let x = vec2f(u, v) * size - 0.5;
    let i = floor(x);
    let f = x - i;
    let ij = vec2i(i);
    let c = mix(mix(src_texel(ij), src_texel(ij + vec2i(1, 0)), f.x),
                mix(src_texel(ij + vec2i(0, 1)), src_texel(ij + vec2i(1, 1)), f.x), f.y);
    textureStore(dst, vec2i(gid.xy), gid.z, c);
}
