// textures.wgsl - texture lookups with explicit filtering.              (shared: every stage includes it)
//
// Filtering is done here with textureLoad and float arithmetic, not by the sampler hardware: the
// result is then specified to WGSL's arithmetic accuracy (Vulkan lets hardware filtering quantise
// its weights to as little as 4 bits) and the same in every stage, so the float64 twin in
// wgpu_illum/reference/texture.py can bound it.  Textures are linear rgba32float (sRGB images are
// decoded on the CPU); texel (i, j) has its centre at ((i + 0.5) / W, (j + 0.5) / H), v down.

#include "constants.wgsl"

// The texel index i of an axis of n texels under a wrap mode.
fn wrap_index(i: i32, n: i32, mode: u32) -> i32 {
    if mode == WRAP_CLAMP {
        return clamp(i, 0, n - 1);
    }
    if mode == WRAP_MIRROR {
        let p = 2 * n;
        var k = i % p;
        if k < 0 {
            k += p;
        }
        return select(k, p - 1 - k, k >= n);
    }
    var k = i % n;
    if k < 0 {
        k += n;
    }
    return k;
}

// The size of mip level `level`: max(1, size0 >> level), as WebGPU defines it.  (Computed, not
// queried: textureDimensions(t, level) with a level that varies across invocations returns lane
// 0's answer on lavapipe - measured, see tests/maps/test_textures.py.)
fn level_size(t: texture_2d<f32>, level: i32) -> vec2i {
    return max(vec2i(1), vec2i(textureDimensions(t, 0)) >> vec2u(u32(level)));
}

fn texel(t: texture_2d<f32>, level: i32, ij: vec2i, wrap: vec2u) -> vec4f {
    let size = level_size(t, level);
    return textureLoad(t, vec2i(wrap_index(ij.x, size.x, wrap.x), wrap_index(ij.y, size.y, wrap.y)), level);
}

// Nearest: the texel containing uv.
fn sample_nearest(t: texture_2d<f32>, level: i32, uv: vec2f, wrap: vec2u) -> vec4f {
    let size = vec2f(level_size(t, level));
    let x = clamp(uv, vec2f(-UV_LIMIT), vec2f(UV_LIMIT)) * size;
    return texel(t, level, vec2i(floor(x)), wrap);
}

// Bilinear: x = uv * size - 0.5, the four texels around x weighted by its fractional part.
fn sample_bilinear(t: texture_2d<f32>, level: i32, uv: vec2f, wrap: vec2u) -> vec4f {
    let size = vec2f(level_size(t, level));
    let x = clamp(uv, vec2f(-UV_LIMIT), vec2f(UV_LIMIT)) * size - 0.5;
    let i = floor(x);
    let f = x - i;
    let ij = vec2i(i);
    let t00 = texel(t, level, ij, wrap);
    let t10 = texel(t, level, ij + vec2i(1, 0), wrap);
    let t01 = texel(t, level, ij + vec2i(0, 1), wrap);
    let t11 = texel(t, level, ij + vec2i(1, 1), wrap);
    return mix(mix(t00, t10, f.x), mix(t01, t11, f.x), f.y);
}

// Trilinear: bilinear in the two mip levels around lod, mixed by its fractional part.
// lod < 0 (magnification) uses level 0; lod beyond the last level, the last level.
fn sample_trilinear(t: texture_2d<f32>, lod: f32, uv: vec2f, wrap: vec2u) -> vec4f {
    let last = f32(textureNumLevels(t) - 1u);
    let l = clamp(lod, 0.0, last);
    let l0 = floor(l);
    let l1 = min(l0 + 1.0, last);
    let a = sample_bilinear(t, i32(l0), uv, wrap);
    let b = sample_bilinear(t, i32(l1), uv, wrap);
    return mix(a, b, l - l0);
}

// The level of detail for a footprint: log2 of the longer of the uv derivatives in texels
// (the OpenGL/Vulkan rho = max(|d(uv)/dx|, |d(uv)/dy|) scaled by the level-0 size).
fn mip_lod(duv_dx: vec2f, duv_dy: vec2f, size: vec2f) -> f32 {
    let rho = max(length(duv_dx * size), length(duv_dy * size));
    return log2(max(rho, LOD_RHO_MIN));
}
