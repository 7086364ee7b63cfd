// mesh_common.wgsl - group 1: one object's uniforms and mesh arrays, and fetch/transform helpers.
// (shared: vertex and compute stages)
//
// Positions and normals are tight f32 triples (an array<vec3f> would have a 16-byte stride).
#include "layout.wgsl"
#include "constants.wgsl"

// object, positions, and what the features use of normals, indices, uvs, the maps, derivs and
// uvs2 (declared in wgpu_illum/gpu/bindings.py, set "object")
#include "bindings/object.wgsl"

// The material the lights shade this object with: k_d = 0 where its light map holds the lights'
// diffuse light (lightmap_no_diffuse: a baked map of wgpu-illum bake's mode "all"); the map's own
// term (apply_lightmap) still reflects by object.material.k_d.
// Twin: reference/image.py shading_material.
fn lightmap_material(m: Material) -> Material {
    var r = m;
    if object.lightmap_no_diffuse != 0u {
        r.k_d = vec3f(0.0);
    }
    return r;
}

#if UV_MESH
fn fetch_uv(i: u32) -> vec2f {
    return vec2f(uvs[2u * i], uvs[2u * i + 1u]);
}
#endif
#if HAS_TEXTURE
#include "textures.wgsl"
#else
#if HAS_BUMP
#include "textures.wgsl"
#endif
#endif
#if UV_INTERMEDIATE
#include "uvmap.wgsl"
#endif
#if HAS_BUMP
// derivs: per-vertex surface derivatives dP/du, dP/dv (object space), tight f32 sextuples
fn fetch_pu(i: u32) -> vec3f {
    return vec3f(derivs[6u * i], derivs[6u * i + 1u], derivs[6u * i + 2u]);
}

fn fetch_pv(i: u32) -> vec3f {
    return vec3f(derivs[6u * i + 3u], derivs[6u * i + 4u], derivs[6u * i + 5u]);
}

// Tangent vectors move with the surface: by the model-view itself, not the normal matrix.
fn eye_vector(v: vec3f) -> vec3f {
    return (object.model_view * vec4f(v, 0.0)).xyz;
}
#include "bump.wgsl"
#endif
#if HAS_LIGHTMAP
#include "textures.wgsl"

fn fetch_uv2(i: u32) -> vec2f {
    return vec2f(uvs2[2u * i], uvs2[2u * i + 1u]);
}

// Light map (fragment): "multiply" I x intensity L, "add" I + intensity k_d L.
// Bilinear on level 0, clamped; the map was dilated around its charts on the CPU.
fn apply_lightmap(color: vec3f, base: vec3f, uv2: vec2f) -> vec3f {
    let l = sample_bilinear(lightmap_texture, object.lightmap_format, 0, uv2, vec2u(WRAP_CLAMP, WRAP_CLAMP)).rgb * object.lightmap_intensity;
    if object.lightmap_mode == LIGHTMAP_MULTIPLY {
        return color * l;
    }
    return color + base * l;
}
#endif
#if HAS_EMISSION_MAP
#include "textures.wgsl"

// Emission map (fragment, on the mesh's uvs): the material's emission e becomes e E(uv), glTF's
// emissiveFactor x emissiveTexture, by adding what the shaded colour lacks:
//   I' = I + e (E - 1)
// Bilinear on level 0, the map's own wraps (object.emission_wrap_u / _v) and texel format
// (object.emission_format: a grey map is grey, not red).
fn apply_emission_map(color: vec3f, emission: vec3f, uv: vec2f) -> vec3f {
    let wrap = vec2u(object.emission_wrap_u, object.emission_wrap_v);
    let e = sample_bilinear(emission_texture, object.emission_format, 0, uv, wrap).rgb;
    return color + emission * (e - vec3f(1.0));
}
#endif
#if HAS_ENV
#include "cubemap.wgsl"
#endif

// (a render pass with VERTEX_BUFFERS takes them as vertex attributes: render_mesh.wgsl MeshVertex)
#if !VERTEX_BUFFERS
fn fetch_position(i: u32) -> vec3f {
    return vec3f(positions[3u * i], positions[3u * i + 1u], positions[3u * i + 2u]);
}

#if NEEDS_NORMALS
fn fetch_normal(i: u32) -> vec3f {
    return vec3f(normals[3u * i], normals[3u * i + 1u], normals[3u * i + 2u]);
}
#endif
#endif

// Object space -> eye space.  model_view is composed on the CPU in float64, so large world
// coordinates cancel there and the shader only sees camera-relative values.
fn eye_position(p: vec3f) -> vec3f {
    return (object.model_view * vec4f(p, 1.0)).xyz;
}

// Normals by the inverse transpose of the model-view (non-uniform and mirroring scales).
fn eye_normal(n: vec3f) -> vec3f {
    return mat3x3f(object.normal_matrix[0].xyz, object.normal_matrix[1].xyz,
                   object.normal_matrix[2].xyz) * n;
}

fn clip_position(p_eye: vec3f) -> vec4f {
    return frame.projection * vec4f(p_eye, 1.0);
}
