// cs_raytrace.wgsl - the Whitted ray tracer's shading pass (gpu/raytrace.py): one invocation per
// ray that hit this pass's object (group 1, the object set of mesh_common.wgsl), after the rays
// were cast (raycast.wgsl ray_closest through SceneBVH.cast).  At the hit:
//
//   P = sum_i b_i P_i, N = sum_i b_i N_i     (eye-space corners, as the Phong rasteriser interpolates)
//   I_local = shade(P, N, V)                 (light_loop.wgsl: the same model and, for the lights with
//                                             shadows, shadows.wgsl's V_l from rays to each light)
//   out = w I_local
//   reflected ray  r = d - 2 (d . N_f) N_f,                          weight w k_r
//   refracted ray  t = eta d + (eta c_i - sqrt(k)) N_f,              weight w k_t
//            eta = 1 / ior entering (d . N_g < 0), ior leaving;  c_i = -d . N_f;  k = 1 - eta^2 (1 - c_i^2)
//            k < 0: total internal reflection, the weight w k_t goes to the reflected ray
//   N_f: the shading normal turned against d; N_g: the geometric normal; each child starts at
//   ray_offset(P_w, +-N_g) on the side it leaves by (Waechter and Binder), in world space.
//
// V is view_vector(frame.viewer, P) for the primary rays (so max_depth = 0 is the Phong raster
// image) and -d for the others.  No recursion: the children are written out and the host casts
// them in the next wave (iterative weights).  Textures are sampled on level 0 (no ray
// differentials: a trilinear texture is bilinear here).  Twin: wgpu_illum/reference/raytrace.py.
#include "bindings_frame.wgsl"
#include "mesh_common.wgsl"
#include "light_loop.wgsl"
#include "phong_color.wgsl"
// (compiled with RAYCAST: light_loop.wgsl includes shadows.wgsl, and that raycast.wgsl)
#if HAS_TEXTURE
#include "texture_fragment.wgsl"
#endif

#include "bindings/rt_rays.wgsl"

// rt_params[0] = (rays, spawn children (0/1), -, -) as u32 bits, [1] = (k_r, ior), [2] = (k_t, -)
fn rt_count() -> u32 {
    return bitcast<u32>(rt_params[0].x);
}

// The hit as the rasteriser's varyings would give it: eye-space position and (unnormalised)
// normal, object-space position and normal, uvs, eye-space dP/du, dP/dv; and the geometric normal.
struct RtSurface {
    p: vec3f,
    n: vec3f,
    ng: vec3f,
    p_obj: vec3f,
    n_obj: vec3f,
    uv: vec2f,
    pu: vec3f,
    pv: vec3f,
    uv2: vec2f,
}

fn rt_surface(tri: u32, b1: f32, b2: f32) -> RtSurface {
    let b0 = 1.0 - b1 - b2;
    let i0 = indices[3u * tri];
    let i1 = indices[3u * tri + 1u];
    let i2 = indices[3u * tri + 2u];
    let v0 = fetch_position(i0);
    let v1 = fetch_position(i1);
    let v2 = fetch_position(i2);
    let e0 = eye_position(v0);
    let e1 = eye_position(v1);
    let e2 = eye_position(v2);
    var s: RtSurface;
    s.p = b0 * e0 + b1 * e1 + b2 * e2;
    s.n = b0 * eye_normal(fetch_normal(i0)) + b1 * eye_normal(fetch_normal(i1)) + b2 * eye_normal(fetch_normal(i2));
    s.ng = cross(e1 - e0, e2 - e0);
    s.p_obj = b0 * v0 + b1 * v1 + b2 * v2;
    s.n_obj = b0 * fetch_normal(i0) + b1 * fetch_normal(i1) + b2 * fetch_normal(i2);
#if UV_MESH
    s.uv = b0 * fetch_uv(i0) + b1 * fetch_uv(i1) + b2 * fetch_uv(i2);
#endif
#if HAS_BUMP
    s.pu = b0 * eye_vector(fetch_pu(i0)) + b1 * eye_vector(fetch_pu(i1)) + b2 * eye_vector(fetch_pu(i2));
    s.pv = b0 * eye_vector(fetch_pv(i0)) + b1 * eye_vector(fetch_pv(i1)) + b2 * eye_vector(fetch_pv(i2));
#endif
#if HAS_LIGHTMAP
    s.uv2 = b0 * fetch_uv2(i0) + b1 * fetch_uv2(i1) + b2 * fetch_uv2(i2);
#endif
    return s;
}

// The shading normal: the interpolated one, or bumped as fs_phong bumps it.
fn rt_shading_normal(s: RtSurface) -> vec3f {
#if HAS_BUMP
#if BUMP_NORMAL_MAP
    let rgb = sample_bilinear(bump_texture, object.bump_format, 0, s.uv, vec2u(WRAP_REPEAT, WRAP_REPEAT)).rgb;
    return normal_map_normal(s.n, s.pu, s.pv, rgb, object.bump_scale);
#else
    return bump_normal(s.n, s.pu, s.pv, height_gradient(bump_texture, object.bump_format, s.uv), object.bump_scale);
#endif
#else
    return s.n;
#endif
}

// I_local at the hit, as fs_phong computes it (texture on level 0, environment and light map).
fn rt_local(s: RtSurface, geometry: Geometry) -> vec3f {
    var material = object.material;
#if HAS_TEXTURE
#if UV_INTERMEDIATE
    let uv = intermediate_uv(object.uvmap, s.p_obj, s.n_obj);
#else
    let uv = s.uv;
#endif
    material = textured_material(material, base_color_level0(uv).rgb);
#endif
#if UV_MESH
    let mesh_uv = s.uv;
#else
    let mesh_uv = vec2f(0.0);
#endif
    return phong_color(geometry, material, mesh_uv, s.uv2);
}

// Snell's law for the unit direction d at the unit normal n_f (n_f . d <= 0) with eta = n1 / n2:
// t = eta d + (eta c - sqrt(k)) n_f, c = -n_f . d, k = 1 - eta^2 (1 - c^2); (0, 0, 0) when k < 0
// (total internal reflection).  Twin: refract_dir.
fn refract_dir(d: vec3f, n_f: vec3f, eta: f32) -> vec3f {
    let c = -dot(n_f, d);
    let k = 1.0 - eta * eta * (1.0 - c * c);
    if k < 0.0 {
        return vec3f(0.0);
    }
    return eta * d + (eta * c - sqrt(k)) * n_f;
}

// r = d - 2 (d . n) n.  Twin: reflect_dir.
fn reflect_dir(d: vec3f, n: vec3f) -> vec3f {
    return d - 2.0 * dot(d, n) * n;
}

fn rt_write_child(base: u32, origin: vec3f, dir: vec3f, weight: vec3f) {
    rt_out[base] = vec4f(origin, 0.0);
    rt_out[base + 1u] = vec4f(dir, 0.0);
    rt_out[base + 2u] = vec4f(weight, 0.0);
}

// rt_in, 3 vec4 per ray: (d_eye, triangle bits), (weight, b1), (b2, flags bits: 1 = primary, -, -)
// rt_out, 7 vec4 per ray: (w I_local, 0), then the reflected and the refracted child, each
// (origin_world, 0), (dir_world, 0), (weight, 0); weight 0: no child.
@compute @workgroup_size(WORKGROUP_SIZE)
fn cs_rt_shade(@builtin(global_invocation_id) gid: vec3u) {
    let i = gid.x;
    if i >= rt_count() {
        return;
    }
    let a = rt_in[3u * i];
    let w = rt_in[3u * i + 1u];
    let c = rt_in[3u * i + 2u];
    let primary = (bitcast<u32>(c.y) & 1u) != 0u;
    let d = safe_normalize(a.xyz);
    let s = rt_surface(bitcast<u32>(a.w), w.w, c.x);
    var geometry = make_geometry(frame.viewer, s.p, rt_shading_normal(s));
    if !primary {
        geometry.view = -d;
    }
    let o = 7u * i;
    rt_out[o] = vec4f(w.xyz * rt_local(s, geometry), 0.0);
    var w_r = vec3f(0.0);
    var w_t = vec3f(0.0);
    var dir_r = vec3f(0.0);
    var dir_t = vec3f(0.0);
    let k_r = rt_params[1].xyz;
    let k_t = rt_params[2].xyz;
    if bitcast<u32>(rt_params[0].y) != 0u && any(k_r + k_t > vec3f(0.0)) {
        let entering = dot(d, s.ng) < 0.0;
        let n_f = select(-geometry.normal, geometry.normal, dot(d, geometry.normal) < 0.0);
        dir_r = reflect_dir(d, n_f);
        w_r = w.xyz * k_r;
        if any(k_t > vec3f(0.0)) {
            let ior = rt_params[1].w;
            dir_t = refract_dir(d, n_f, select(ior, 1.0 / ior, entering));
            if all(dir_t == vec3f(0.0)) {
                w_r += w.xyz * k_t;
            } else {
                w_t = w.xyz * k_t;
            }
        }
    }
    // world space: the children's origins on each side of the surface, their directions
    let m = frame.eye_to_world;
    let p_w = (m * vec4f(s.p, 1.0)).xyz;
    let ng_w = safe_normalize((m * vec4f(s.ng, 0.0)).xyz);
    let out_side = select(-ng_w, ng_w, dot(d, s.ng) < 0.0);     // the side the ray came from
    rt_write_child(o + 1u, ray_offset(p_w, out_side), (m * vec4f(dir_r, 0.0)).xyz, w_r);
    rt_write_child(o + 4u, ray_offset(p_w, -out_side), (m * vec4f(dir_t, 0.0)).xyz, w_t);
}
