// cubemap.wgsl - cube environment maps: face selection and lookup.     (shared: every stage includes it)
//
// A cube map is a texture_2d_array of 6 square layers, +X, -X, +Y, -Y, +Z, -Z, with Vulkan's face
// table (the major axis picks the face; ties go Z over Y over X, as lavapipe breaks them), and
// is filtered explicitly (bilinear within the face, clamped at its edges) so the float64 twin
// (wgpu_illum/reference/cubemap.py) can bound it.

#include "constants.wgsl"

// (face, s, t) of a direction: s, t in [0, 1] across the face (Vulkan "Cube Map Face Selection").
fn cube_face_st(d: vec3f) -> vec3f {
    let a = abs(d);
    var face: f32;
    var sc: f32;
    var tc: f32;
    var ma: f32;
    if a.z >= a.x && a.z >= a.y {
        face = select(5.0, 4.0, d.z >= 0.0);
        sc = select(-d.x, d.x, d.z >= 0.0);
        tc = -d.y;
        ma = a.z;
    } else if a.y >= a.x {
        face = select(3.0, 2.0, d.y >= 0.0);
        sc = d.x;
        tc = select(-d.z, d.z, d.y >= 0.0);
        ma = a.y;
    } else {
        face = select(1.0, 0.0, d.x >= 0.0);
        sc = select(d.z, -d.z, d.x >= 0.0);
        tc = -d.y;
        ma = a.x;
    }
    if !(ma > 0.0) {
        return vec3f(4.0, 0.5, 0.5);           // the zero vector: +Z's centre, as lavapipe does
    }
    return vec3f(face, 0.5 * (sc / ma + 1.0), 0.5 * (tc / ma + 1.0));
}

fn cube_texel(c: texture_2d_array<f32>, face: i32, ij: vec2i) -> vec4f {
    let n = i32(textureDimensions(c).x);
    return textureLoad(c, clamp(ij, vec2i(0), vec2i(n - 1)), face, 0);
}

// Bilinear lookup of direction d, clamped at the face's edges.
fn sample_cube(c: texture_2d_array<f32>, d: vec3f) -> vec4f {
    let fst = cube_face_st(d);
    let face = i32(fst.x);
    let n = f32(textureDimensions(c).x);
    let x = fst.yz * n - 0.5;
    let i = floor(x);
    let f = x - i;
    let ij = vec2i(i);
    let t00 = cube_texel(c, face, ij);
    let t10 = cube_texel(c, face, ij + vec2i(1, 0));
    let t01 = cube_texel(c, face, ij + vec2i(0, 1));
    let t11 = cube_texel(c, face, ij + vec2i(1, 1));
    return mix(mix(t00, t10, f.x), mix(t01, t11, f.x), f.y);
}

// The local colour combined with the environment colour (three.js's envmap combine modes).
fn env_combine(local: vec3f, env: vec3f, mode: u32, reflectivity: f32) -> vec3f {
    if mode == ENV_MIX {
        return mix(local, env, reflectivity);
    }
    if mode == ENV_ADD {
        return local + env * reflectivity;
    }
    return mix(local, local * env, reflectivity);
}

// The world-space lookup direction: R = reflect(-V, N), or refract(-V, N, eta) (total internal
// reflection gives 0, then the reflection is used).
fn env_direction(v: vec3f, n: vec3f, eta: f32, eye_to_world: mat3x3f) -> vec3f {
    var d = reflect(-v, n);
    if eta > 0.0 {
        let t = refract(-v, n, eta);
        d = select(d, t, dot(t, t) > 0.0);
    }
    return eye_to_world * d;
}
