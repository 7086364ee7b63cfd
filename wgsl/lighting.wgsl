// lighting.wgsl - the illumination model, written once.            (shared: every stage includes it)
//
//   I = emission + k_a I_a
//     + sum_l f_rad(d_l) f_ang(l) (k_a I_l,amb + I_l,diff + I_l,spec)
//
// Pure functions over values: no bindings, no derivatives, no implicit-LOD sampling, so the same
// code runs in the vertex, fragment and compute stages.  All vectors are in eye space.
// Every function has a float64 twin of the same name and argument order in
// wgpu_illum/reference/lighting.py; keep them term-by-term parallel.

#include "layout.wgsl"
#include "constants.wgsl"

// The light arriving at a point from one light.
struct IncidentLight {
    direction: vec3f,     // L: unit vector towards the light; zero when the light is at the point
    f_rad: f32,           // radial attenuation 1/(a0 + a1 d + a2 d^2) (1 for directional lights)
    f_ang: f32,           // spot factor (1 for point and directional lights)
    diffuse: vec3f,       // I_l for the diffuse term
    specular: vec3f,      // I_l for the specular term
    ambient: vec3f,       // I_l,amb
}

// Where and how a point is seen.
struct Geometry {
    position: vec3f,      // P, eye space
    normal: vec3f,        // N, unit, or zero for a degenerate normal
    view: vec3f,          // V, unit vector towards the viewer
}

struct ReflectedLight {
    ambient: vec3f,       // emission and ambient terms
    diffuse: vec3f,
    specular: vec3f,
}

// v / |v|, or the zero vector when v is zero or not finite-and-normalisable.
// Scaling by the largest component first keeps tiny vectors (|v|^2 below f32's normal range,
// which lavapipe flushes to zero) and huge ones (|v|^2 overflow) exact in direction.
fn safe_normalize(v: vec3f) -> vec3f {
    let m = max(max(abs(v.x), abs(v.y)), abs(v.z));
    if !(m > 0.0) || m > F32_MAX_SAFE {
        return vec3f(0.0);
    }
    let u = v / m;
    return u * inverseSqrt(dot(u, u));
}

// f_rad(d) = 1 / max(a0 + a1 d + a2 d^2, ATTEN_DENOM_MIN)
fn radial_attenuation(attenuation: vec3f, d: f32) -> f32 {
    let denom = attenuation.x + d * (attenuation.y + d * attenuation.z);
    return 1.0 / max(denom, ATTEN_DENOM_MIN);
}

// glTF's range window (KHR_lights_punctual's recommended falloff to 0 at the light's range),
// a factor of f_rad for point and spot lights; 1 without a range (light_range <= 0):
//   w(d) = clamp(1 - (d / light_range)^4, 0, 1)^2
fn range_window(light_range: f32, d: f32) -> f32 {
    let q = d / light_range;
    let q2 = q * q;
    let t = clamp(1.0 - q2 * q2, 0.0, 1.0);
    return select(t * t, 1.0, !(light_range > 0.0));      // select: see view_vector
}

// x^n for the specular and spot powers, with the cases WGSL leaves undefined decided:
//   x <= 0 -> 0 (for every n, n = 0 included: pow(0, 0) is 0 on lavapipe and 1 in NumPy; both
//   sides now say 0), x > 0 -> exp2(n log2 x) (so x^0 = 1 for x > 0).
fn specular_power(x: f32, n: f32) -> f32 {
    if !(x > 0.0) {
        return 0.0;
    }
    return exp2(n * log2(min(x, 1.0)));
}

// f_ang: 0 outside the cone (cos_alpha < cos_cutoff), cos_alpha^exponent inside, and exactly 1
// inside when exponent = 0 (even on the cone's 90-degree rim, where cos_alpha = 0).
fn spot_attenuation(cos_alpha: f32, cos_cutoff: f32, exponent: f32) -> f32 {
    if cos_alpha < cos_cutoff {
        return 0.0;
    }
    return select(specular_power(cos_alpha, exponent), 1.0, exponent == 0.0);   // select: see view_vector
}

// I_diff = k_d I_l max(N.L, 0)
fn diffuse_term(k_d: vec3f, light_color: vec3f, n_dot_l: f32) -> vec3f {
    return k_d * light_color * max(n_dot_l, 0.0);
}

// Phong: I_spec = k_s I_l (V.R)^n_s, R = 2(N.L)N - L; 0 when N.L <= 0 or V.R <= 0.
fn specular_phong(k_s: vec3f, light_color: vec3f, n: vec3f, l: vec3f, v: vec3f, n_s: f32) -> vec3f {
    let n_dot_l = dot(n, l);
    if !(n_dot_l > 0.0) {
        return vec3f(0.0);
    }
    let r = 2.0 * n_dot_l * n - l;
    return k_s * light_color * specular_power(dot(v, r), n_s);
}

// Blinn: I_spec = k_s I_l (N.H)^n_s, H = (L+V)/|L+V|; 0 when N.L <= 0, and when L = -V (H = 0).
fn specular_blinn(k_s: vec3f, light_color: vec3f, n: vec3f, l: vec3f, v: vec3f, n_s: f32) -> vec3f {
    let n_dot_l = dot(n, l);
    if !(n_dot_l > 0.0) {
        return vec3f(0.0);
    }
    let h = safe_normalize(l + v);
    return k_s * light_color * specular_power(dot(n, h), n_s);
}

// The specular base (V.R or N.H) that specular_phong / specular_blinn raise to n_s; for reports.
fn specular_base(model: u32, n: vec3f, l: vec3f, v: vec3f) -> f32 {
    if model == SPECULAR_PHONG {
        return dot(v, 2.0 * dot(n, l) * n - l);
    }
    return dot(n, safe_normalize(l + v));
}

fn specular_term(model: u32, k_s: vec3f, light_color: vec3f, n: vec3f, l: vec3f, v: vec3f, n_s: f32) -> vec3f {
#if SPECULAR_PHONG
    return specular_phong(k_s, light_color, n, l, v, n_s);
#else
#if SPECULAR_BLINN
    return specular_blinn(k_s, light_color, n, l, v, n_s);
#else
    // both models in one pipeline (the conformance entry point): chosen per material
    if model == SPECULAR_PHONG {
        return specular_phong(k_s, light_color, n, l, v, n_s);
    }
    return specular_blinn(k_s, light_color, n, l, v, n_s);
#endif
#endif
}

// Point light at light.position: L = (P_l - P)/d, d = |P_l - P|; f_rad(d), times
// range_window(light.range, d) with HAS_RANGE (a light with a range in the plan).
fn get_point_light(light: Light, p: vec3f) -> IncidentLight {
    let to_light = light.position - p;
    let d = length(to_light);
#if HAS_RANGE
    let f_rad = radial_attenuation(light.attenuation, d) * range_window(light.range, d);
#else
    let f_rad = radial_attenuation(light.attenuation, d);
#endif
    return IncidentLight(safe_normalize(to_light), f_rad, 1.0, light.diffuse, light.specular, light.ambient);
}

// Directional light: L = light.direction (towards the light), no attenuation, as OpenGL's w = 0.
fn get_directional_light(light: Light) -> IncidentLight {
    return IncidentLight(light.direction, 1.0, 1.0, light.diffuse, light.specular, light.ambient);
}

// Spot light: a point light times f_ang(V_obj . V_light), V_obj = -L the direction from the light
// to the point, V_light = light.direction the cone axis.  cos_cutoff = cos(theta_l) comes from the
// CPU in float64 (WGSL's cos may be off by 4.9e-4).
fn get_spot_light(light: Light, p: vec3f) -> IncidentLight {
    var incident = get_point_light(light, p);
    let cos_alpha = dot(-incident.direction, light.direction);
    incident.f_ang = spot_attenuation(cos_alpha, light.cos_cutoff, light.spot_exponent);
    return incident;
}

fn get_incident_light(light: Light, p: vec3f) -> IncidentLight {
#if HAS_SPOT
    if light.kind == LIGHT_SPOT {
        return get_spot_light(light, p);
    }
#endif
#if HAS_DIRECTIONAL
    if light.kind == LIGHT_DIRECTIONAL {
        return get_directional_light(light);
    }
#endif
    return get_point_light(light, p);
}

// One light's contribution: f_rad f_ang (k_a I_l,amb + k_d I_l max(N.L,0) + I_spec).
fn re_direct(incident: IncidentLight, geometry: Geometry, material: Material) -> ReflectedLight {
    let att = incident.f_rad * incident.f_ang;
    let n_dot_l = dot(geometry.normal, incident.direction);
    let diffuse = diffuse_term(material.k_d, incident.diffuse, n_dot_l);
    let specular = specular_term(material.specular_model, material.k_s, incident.specular,
                                 geometry.normal, incident.direction, geometry.view, material.n_s);
    return ReflectedLight(att * material.k_a * incident.ambient, att * diffuse, att * specular);
}

// emission + k_a I_a: the part of I that does not depend on any light.
fn ambient_emission(material: Material, ambient: vec3f) -> vec3f {
    return material.emission + material.k_a * ambient;
}

// V: towards the eye (local viewer, GL_LIGHT_MODEL_LOCAL_VIEWER = true) or the constant +z
// (infinite viewer, OpenGL's default).
fn view_vector(viewer: u32, p: vec3f) -> vec3f {
    // select, not if (here and in range_window, spot_attenuation): a branch on uniform values
    // alone in a vertex shader makes lavapipe (Mesa 22.3) inline those values and compile the
    // shader again on every draw that rebinds its uniform buffers (and keep every copy: 160 KiB a
    // frame); vs_gouraud lights vertices with these functions (VERTEX_LIGHTING).  Same values.
    return select(safe_normalize(-p), vec3f(0.0, 0.0, 1.0), viewer == VIEWER_INFINITE);
}

fn make_geometry(viewer: u32, p: vec3f, n: vec3f) -> Geometry {
    return Geometry(p, safe_normalize(n), view_vector(viewer, p));
}

fn reflected_sum(r: ReflectedLight) -> vec3f {
    return r.ambient + r.diffuse + r.specular;
}
