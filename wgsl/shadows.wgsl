// shadows.wgsl - the visibility term V_l of a light with shadows.     (any stage, with RAYCAST)
//
//   V_l = 1 - occluded(o, L_w, SHADOW_T_FAR)                         directional light
//   V_l = 1 - occluded(o, e(c) - o, 1)                               point or spot light
//   V_l = (1/n) sum_i (1 - occluded(o, e(s_i) - o, 1))               sphere light (radius r, n rays)
//   e(s) = ray_offset(s, (o - s)/|o - s|): the ray's end moved off a surface through it, towards o
//   s_i = c + r (d_i.x e1 + d_i.y e2),  d_i = disk_sample(i, n),  w = (c - o)/|c - o|
//   o = ray_offset(P_w, N_w)
//
// in world space, where the scene's ray-casting structure is (wgsl/raycast.wgsl, group 2): the
// eye-space point, normal and light are moved by frame.eye_to_world (the view's inverse), so moving
// the camera or a light rebuilds nothing.  light_loop.wgsl's add_light multiplies the light's
// diffuse and specular terms by it, and casts only where they are > 0 (so spotlights cast only
// inside their cone, and nothing is cast for a surface facing away from the light).
// Needs the module-scope bindings `frame` (bindings_frame.wgsl) and `object` (its object_id: the
// counter of cut-off traversals, raycast.wgsl rc_unfinished, that gpu/shadows.py reads after the frame).
// lavapipe (llvmpipe's loop limiter) ends every loop of an invocation once 65535 iterations have
// run in all its loops together, silently: the sample loop and the traversal inside it must stay
// under that per fragment or vertex (measured: a 100000-trip loop stops at 65535; a 300 x 300 nest
// after 65092 inner trips).  The BVH keeps a ray to tens of steps; the brute-force traversal of
// 10k triangles ran out after 6 rays, counting 7 of 16 samples.
// Twin: wgpu_illum/reference/shadows.py.

#include "raycast.wgsl"

// The sphere light's sample pattern (defined once: core/geometry.py disk_sample, its twin): sample i
// of n on the unit disk, radius sqrt((i + 1/2)/n) (equal-area annuli), angle i golden angles
// reduced to [-pi, pi); n = 1 is the centre.
fn disk_sample(i: u32, n: u32) -> vec2f {
    if n <= 1u {
        return vec2f(0.0);
    }
    let rho = sqrt((f32(i) + 0.5) / f32(n));
    let phi = TWO_PI * (fract(f32(i) * GOLDEN_FRACTION + 0.5) - 0.5);
    return rho * vec2f(cos(phi), sin(phi));
}

// (e1, e2) with (e1, e2, w) orthonormal for a unit w: Duff et al. 2017, "Building an orthonormal
// basis, revisited" (s = +1 for w.z >= 0, else -1).
fn orthonormal_basis(w: vec3f) -> array<vec3f, 2> {
    let s = select(-1.0, 1.0, w.z >= 0.0);
    let a = -1.0 / (s + w.z);
    let b = w.x * w.y * a;
    return array<vec3f, 2>(vec3f(1.0 + s * w.x * w.x * a, s * b, -s * w.x), vec3f(b, s + w.y * w.y * a, -w.y));
}

// s_i = c + r (d.x e1 + d.y e2), d = disk_sample(i, n): sample i of n on the sphere light's disk
// facing the point (w: the unit direction from the point to the centre c).
fn light_sample_point(center: vec3f, radius: f32, w: vec3f, i: u32, n: u32) -> vec3f {
    let e = orthonormal_basis(w);
    let d = disk_sample(i, n);
    return center + radius * (d.x * e[0] + d.y * e[1]);
}

// The face the shadow rays leave, for skipping its own object's bottom level (raycast.wgsl RcSkip,
// mesh/occlusion.py: exact for an object certified RC_PLANAR, or convex with the flag that says
// this normal's sign is outward), set by the entry point before shade(): its geometric normal in
// eye space and that flag: RC_CONVEX where it was turned to the side of the vertex normals
// (render_mesh.wgsl fs_phong), RC_WOUND_OUT where it is the winding's (cs_shade_mesh.wgsl
// cs_shade_faces); at a vertex (cs_shade_vertices) its normal, RC_VERTEX_OUT where that is an
// outward supporting plane.  0: unknown (the ray tracer's hits), nothing is skipped.
var<private> shadow_face: vec3f = vec3f(0.0);
var<private> shadow_face_flag: u32 = 0u;

fn set_shadow_face(g: vec3f, outward_flag: u32) {
    shadow_face = g;
    shadow_face_flag = outward_flag;
}

// The skip of one shadow ray o + t dir from the surface point p (world space, n: shadow_face there):
// shadow_face_flag where it leaves outwards from an origin outside the face's plane (n.dir > 0, n.(o - p) > 0),
// RC_PLANAR where dir and o lie on one side of it; the counter slot is this pass's object.
fn shadow_skip(n: vec3f, o: vec3f, p: vec3f, dir: vec3f) -> RcSkip {
    let a = dot(n, dir);
    let b = dot(n, o - p);
    let outwards = a > 0.0 && b > 0.0;
    let one_side = outwards || (a < 0.0 && b < 0.0);
    return RcSkip(object.object_id, select(0u, shadow_face_flag, outwards) | select(0u, RC_PLANAR, one_side));
}

// V_l at the eye-space point p with the unit normal n (see the top of this file).  One loop and
// one ray_occluded call for every case (a point light is the sphere light of one sample at its
// centre, disk_sample(0, 1) = 0; a directional light one ray along L_w): lavapipe runs every side of
// a branch under a lane mask and inlines each call, so three call sites cost three traversals.
fn shadow_visibility(light: Light, p: vec3f, n: vec3f) -> f32 {
    let m = frame.eye_to_world;
    let p_w = (m * vec4f(p, 1.0)).xyz;
    let o = ray_offset(p_w, (m * vec4f(n, 0.0)).xyz);
    let face = (m * vec4f(shadow_face, 0.0)).xyz;
    let directional = light.kind == LIGHT_DIRECTIONAL;
    let c = (m * vec4f(light.position, 1.0)).xyz;
    let l_w = (m * vec4f(light.direction, 0.0)).xyz;
    let count = select(max(light.shadow_samples, 1u), 1u, directional);
    let w = safe_normalize(c - o);   // 0 for a light centre at the ray origin: a finite basis (orthonormal_basis)
    var visible = 0u;
    var i = 0u;
    for (; i < count; i++) {
        // a point light's one sample is its centre, even where w is undefined (the light at the point)
        let s = select(light_sample_point(c, light.radius, w, i, count), c, light.radius == 0.0);
        // the far end moved off any surface through it as the origin is (ray_offset along the ray,
        // back towards o): a light exactly on a surface is not shadowed by that surface
        let e = ray_offset(s, safe_normalize(o - s));
        let dir = select(e - o, l_w, directional);
        let h = rc_trace(o, dir, select(1.0, SHADOW_T_FAR, directional), true, shadow_skip(face, o, p_w, dir));
        visible += select(1u, 0u, h.hit);        // (ray_occluded, with the skip)
    }
    if i < count {
        rc_cut_off(object.object_id);   // lavapipe's loop limit ended the sample loop (its only other exit)
    }
    return f32(visible) / f32(count);
}

// One light's ReflectedLight with its diffuse and specular terms, f_rad f_ang (I_diff + I_spec),
// times V_l when the light casts shadows; rays are cast only where those terms are > 0.
fn apply_shadow(r: ReflectedLight, light: Light, geometry: Geometry) -> ReflectedLight {
    if light.shadow_samples == 0u || !any(r.diffuse + r.specular > vec3f(0.0)) {
        return r;
    }
#if SHADOW_V_LOOKUP
    // deferred (render_mesh.wgsl deferred_visibility): this shadow_visibility, cast for this
    // pixel's fragment by the compute pass cs_shadow_pixels.wgsl
    let v = deferred_visibility();
#else
    let v = shadow_visibility(light, geometry.position, geometry.normal);
#endif
    return ReflectedLight(r.ambient, v * r.diffuse, v * r.specular);
}
