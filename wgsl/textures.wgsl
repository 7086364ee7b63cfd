// textures.wgsl - texture lookups with explicit filtering.              (shared: every stage includes it)
//
// Filtering is done here with textureLoad and float arithmetic, not by the sampler hardware: the
// result is then specified to WGSL's arithmetic accuracy (Vulkan lets hardware filtering quantise
// its weights to as little as 4 bits) and the same in every stage, so the float64 twin in
// wgpu_illum/reference/texture.py can bound it.  Texel (i, j) has its centre at ((i + 0.5) / W,
// (j + 0.5) / H), v down.  Level 0 keeps the image's stored precision and channel count
// (gpu/textures.py): `fmt`, the texel format word (core/constants.py TEXEL_*), says how a texel
// decodes; levels 1.. are linear floats in a second texture, `mips` (level k is its level k - 1).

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

// A stored texel v's linear values, channel by channel: with TEXEL_LUT, code c of each channel
// (c = round(v (2^bits - 1)) for a unorm format, v itself for codes held as floats) through the
// file's table, map_lut[c] for colour, map_lut[n + c] for alpha (the second channel of grey + alpha,
// the fourth of RGBA); floats as they are.  The table holds each code's float32 value (sRGB decoded
// in float64 on the CPU), so a level-0 texel is bit-identical to a float32 decode of the file.
fn texel_value(v: vec4f, fmt: u32) -> vec4f {
#if TEX_LUT
    if (fmt & TEXEL_LUT) != 0u {
        let wide = (fmt & TEXEL_CODES16) != 0u;
        let n = select(256u, 65536u, wide);
        let scale = select(select(255.0, 65535.0, wide), 1.0, (fmt & TEXEL_CODES_FLOAT) != 0u);
        let c = min(vec4u(round(clamp(v, vec4f(0.0), vec4f(65535.0)) * scale)), vec4u(n - 1u));
        let nc = (fmt & TEXEL_CHANNELS) + 1u;
        let alpha_y = select(0u, n, nc == 2u);
        let alpha_w = select(0u, n, nc == 4u);
        return vec4f(map_lut[c.x], map_lut[alpha_y + c.y], map_lut[c.z], map_lut[alpha_w + c.w]);
    }
#endif
    return v;
}

// RGBA of a texel's stored channels: grey to RGB, alpha 1 where the image has none.
fn texel_rgba(v: vec4f, fmt: u32) -> vec4f {
    let nc = (fmt & TEXEL_CHANNELS) + 1u;
    if nc == 1u {
        return vec4f(v.xxx, 1.0);
    }
    if nc == 2u {
        return vec4f(v.xxx, v.y);
    }
    if nc == 3u {
        return vec4f(v.xyz, 1.0);
    }
    return v;
}

fn texel(t: texture_2d<f32>, fmt: u32, level: i32, ij: vec2i, wrap: vec2u) -> vec4f {
    let size = level_size(t, level);
    let v = textureLoad(t, vec2i(wrap_index(ij.x, size.x, wrap.x), wrap_index(ij.y, size.y, wrap.y)), level);
    return texel_rgba(texel_value(v, fmt), fmt);
}

// Nearest: the texel containing uv.
fn sample_nearest(t: texture_2d<f32>, fmt: u32, level: i32, uv: vec2f, wrap: vec2u) -> vec4f {
    let size = vec2f(level_size(t, level));
    let x = clamp(uv, vec2f(-UV_LIMIT), vec2f(UV_LIMIT)) * size;
    return texel(t, fmt, level, vec2i(floor(x)), wrap);
}

// Bilinear: x = uv * size - 0.5, the four texels around x weighted by its fractional part.
fn sample_bilinear(t: texture_2d<f32>, fmt: u32, level: i32, uv: vec2f, wrap: vec2u) -> vec4f {
    let size = vec2f(level_size(t, level));
    let x = clamp(uv, vec2f(-UV_LIMIT), vec2f(UV_LIMIT)) * size - 0.5;
    let i = floor(x);
    let f = x - i;
    let ij = vec2i(i);
    let t00 = texel(t, fmt, level, ij, wrap);
    let t10 = texel(t, fmt, level, ij + vec2i(1, 0), wrap);
    let t01 = texel(t, fmt, level, ij + vec2i(0, 1), wrap);
    let t11 = texel(t, fmt, level, ij + vec2i(1, 1), wrap);
    return mix(mix(t00, t10, f.x), mix(t01, t11, f.x), f.y);
}

// The last mip level of a chain whose level 0 is t: floor(log2(max(W, H))) (core/texels.py).
fn last_level(t: texture_2d<f32>) -> i32 {
    let size = textureDimensions(t, 0);
    return i32(firstLeadingBit(max(size.x, size.y)));
}

// Bilinear in mip level `level`: level 0 from t, level k >= 1 from mips' level k - 1 (linear
// floats with level 0's channels).
fn sample_level(t: texture_2d<f32>, mips: texture_2d<f32>, fmt: u32, level: i32, uv: vec2f, wrap: vec2u) -> vec4f {
    if level == 0 {
        return sample_bilinear(t, fmt, 0, uv, wrap);
    }
    return sample_bilinear(mips, fmt & TEXEL_CHANNELS, level - 1, uv, wrap);
}

// Trilinear: bilinear in the two mip levels around lod, mixed by its fractional part.
// lod < 0 (magnification) uses level 0; lod beyond the last level, the last level.
fn sample_trilinear(t: texture_2d<f32>, mips: texture_2d<f32>, fmt: u32, lod: f32, uv: vec2f, wrap: vec2u) -> vec4f {
    let last = f32(last_level(t));
    let l = clamp(lod, 0.0, last);
    let l0 = floor(l);
    let l1 = min(l0 + 1.0, last);
    let a = sample_level(t, mips, fmt, i32(l0), uv, wrap);
    let b = sample_level(t, mips, fmt, i32(l1), uv, wrap);
    return mix(a, b, l - l0);
}

// The level of detail for a footprint: log2 of the longer of the uv derivatives in texels
// (the OpenGL/Vulkan rho = max(|d(uv)/dx|, |d(uv)/dy|) scaled by the level-0 size).
fn mip_lod(duv_dx: vec2f, duv_dy: vec2f, size: vec2f) -> f32 {
    let rho = max(length(duv_dx * size), length(duv_dy * size));
    return log2(max(rho, LOD_RHO_MIN));
}
