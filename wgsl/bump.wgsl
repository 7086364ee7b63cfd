// bump.wgsl - bump and normal maps.                                     (shared: every stage includes it)
//
// Blinn 1978: with P_u, P_v the surface's derivatives along the uvs and h the height map,
//   N' = N + s scale (h_u (N x P_v) - h_v (N x P_u)) / |N|,
// s = +-1 the orientation of (P_u x P_v) against N (so a mirrored uv layout does not invert the
// bumps).  h_u, h_v are central differences of bilinear lookups one texel apart.  A tangent-space
// normal map gives N' = T n_x + B n_y + N n_z, n = 2 rgb - 1, with T = P_u made orthogonal to N
// and B = s (N x T).  Twin: wgpu_illum/reference/bump.py.

#include "lighting.wgsl"
#include "textures.wgsl"

fn height_gradient(t: texture_2d<f32>, fmt: u32, uv: vec2f) -> vec2f {
    let size = vec2f(textureDimensions(t, 0));
    let du = vec2f(1.0 / size.x, 0.0);
    let dv = vec2f(0.0, 1.0 / size.y);
    let wrap = vec2u(WRAP_REPEAT, WRAP_REPEAT);
    let hu = sample_bilinear(t, fmt, 0, uv + du, wrap).x - sample_bilinear(t, fmt, 0, uv - du, wrap).x;
    let hv = sample_bilinear(t, fmt, 0, uv + dv, wrap).x - sample_bilinear(t, fmt, 0, uv - dv, wrap).x;
    return vec2f(hu, hv) * size * 0.5;
}

fn bump_normal(n: vec3f, pu: vec3f, pv: vec3f, grad: vec2f, scale: f32) -> vec3f {
    let len = length(n);
    if !(len > 0.0) {
        return n;
    }
    let s = select(-1.0, 1.0, dot(cross(pu, pv), n) >= 0.0);
    return n + (s * scale) * (grad.x * cross(n, pv) - grad.y * cross(n, pu)) / len;
}

fn normal_map_normal(n: vec3f, pu: vec3f, pv: vec3f, rgb: vec3f, scale: f32) -> vec3f {
    let nn = safe_normalize(n);
    let t = safe_normalize(pu - dot(pu, nn) * nn);
    let s = select(-1.0, 1.0, dot(cross(pu, pv), nn) >= 0.0);
    let b = s * cross(nn, t);
    let m = 2.0 * rgb - 1.0;
    return t * (m.x * scale) + b * (m.y * scale) + nn * m.z;
}
