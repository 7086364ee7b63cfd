// raycast.wgsl - rays against the scene's triangles, for any stage: ray_occluded (any hit with t
// in (0, t_max)), ray_closest (the nearest such hit), ray_offset (a robust origin on a surface).
// Bindings: the set "raycast" (group 2, feature RAYCAST; gpu/bindings.py), filled by
// gpu/raycast.py SceneBVH.  Twins: wgpu_illum/reference/raycast.py, function for function.
//
// Each object is an instance: the ray is taken into object space by its world_to_object matrix
// (the direction is not renormalised, so t is the same parameter in both spaces) and tested
// against the object's triangles there.
#include "layout.wgsl"
#include "constants.wgsl"
#include "bindings/raycast.wgsl"

struct RayHit {
    t: f32,
    hit: bool,
    object: u32,        // index into SceneBVH's objects
    triangle: u32,      // index into that object's triangles
    b1: f32,            // barycentric of vertex 1
    b2: f32,            // barycentric of vertex 2
}

// Waechter and Binder (Ray Tracing Gems, ch. 6), per component:
//   p' = p + RAY_OFFSET_FLOAT_SCALE n                       if |p| < RAY_OFFSET_ORIGIN
//   p' = float(int(p) + sign(p) trunc(RAY_OFFSET_INT_SCALE n))   otherwise (int(): the bits)
// n: the geometric normal on the side the ray leaves by.  Twin: ray_offset.
fn ray_offset(p: vec3f, n: vec3f) -> vec3f {
    let of_i = vec3i(RAY_OFFSET_INT_SCALE * n);
    let p_i = bitcast<vec3f>(bitcast<vec3i>(p) + select(of_i, -of_i, p < vec3f(0.0)));
    return select(p_i, p + RAY_OFFSET_FLOAT_SCALE * n, abs(p) < vec3f(RAY_OFFSET_ORIGIN));
}

// The watertight test's per-ray set-up (Woop, Benthin and Wald 2013): kz the dimension of the
// direction's largest |d|, (kx, ky) the others in the order that keeps the winding (swapped when
// d_kz < 0), and the shear S = (d_kx / d_kz, d_ky / d_kz, 1 / d_kz) that takes d to (0, 0, 1).
// Twin: ray_shear.
struct RayShear {
    kx: u32,
    ky: u32,
    kz: u32,
    s: vec3f,
}

fn ray_shear(d: vec3f) -> RayShear {
    let a = abs(d);
    var kz = 2u;
    if a.x >= a.y && a.x >= a.z {
        kz = 0u;
    } else if a.y >= a.z {
        kz = 1u;
    }
    var kx = (kz + 1u) % 3u;
    var ky = (kx + 1u) % 3u;
    if d[kz] < 0.0 {
        let k = kx;
        kx = ky;
        ky = k;
    }
    return RayShear(kx, ky, kz, vec3f(d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]));
}

// A vertex in the ray's sheared frame: P = v - o;  (P_kx - S_x P_kz, P_ky - S_y P_kz, S_z P_kz).
// Twin: shear_vertex.
fn shear_vertex(v: vec3f, o: vec3f, r: RayShear) -> vec3f {
    let p = v - o;
    return vec3f(p[r.kx] - r.s.x * p[r.kz], p[r.ky] - r.s.y * p[r.kz], r.s.z * p[r.kz]);
}

// The 2D edge function e(p, q) = p_x q_y - p_y q_x, always evaluated with the lexicographically
// smaller end first (e(q, p) = -e(p, q) exactly then), so the two triangles of a shared edge get
// bit-for-bit opposite values whatever the compiler fuses: no ray passes between them.
// Twin: edge_function.
fn edge_function(p: vec3f, q: vec3f) -> f32 {
    if p.x < q.x || (p.x == q.x && p.y < q.y) {
        return p.x * q.y - p.y * q.x;
    }
    return -(q.x * p.y - q.y * p.x);
}

// The watertight ray-triangle test on sheared vertices a, b, c:
//   U = e(c, b), V = e(a, c), W = e(b, a);  inside iff U, V, W share a sign (zero counts as
//   either); det = U + V + W != 0;  t = (U a_z + V b_z + W c_z) / det;  b1 = V / det, b2 = W / det.
// Both windings hit.  Twin: triangle_hit.
struct TriangleHit {
    hit: bool,
    t: f32,
    b1: f32,
    b2: f32,
}

fn triangle_hit(a: vec3f, b: vec3f, c: vec3f) -> TriangleHit {
    let u = edge_function(c, b);
    let v = edge_function(a, c);
    let w = edge_function(b, a);
    let det = u + v + w;
    if ((u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0)) || det == 0.0 {
        return TriangleHit(false, 0.0, 0.0, 0.0);
    }
    let inv = 1.0 / det;
    return TriangleHit(true, (u * a.z + v * b.z + w * c.z) * inv, v * inv, w * inv);
}

// Triangle k of the triangle array against a ray (o, shear) in its object's space.
fn rc_triangle(k: u32, o: vec3f, r: RayShear) -> TriangleHit {
    return triangle_hit(shear_vertex(rc_tris[3u * k].xyz, o, r), shear_vertex(rc_tris[3u * k + 1u].xyz, o, r),
                        shear_vertex(rc_tris[3u * k + 2u].xyz, o, r));
}

// The scene's triangles against a ray: the nearest hit with t in (0, t_max), or with any_hit the
// first found (hit = false: none).  Each instance takes the ray into its object space.
fn rc_trace(origin: vec3f, dir: vec3f, t_max: f32, any_hit: bool) -> RayHit {
    var best = RayHit(t_max, false, 0u, 0u, 0.0, 0.0);
    for (var i = 0u; i < rc_params.num_instances; i++) {
        let inst = rc_instances[i];
        let o = (inst.world_to_object * vec4f(origin, 1.0)).xyz;
        let r = ray_shear((inst.world_to_object * vec4f(dir, 0.0)).xyz);
        for (var k = inst.tri_offset; k < inst.tri_offset + inst.tri_count; k++) {
            let h = rc_triangle(k, o, r);
            if h.hit && h.t > 0.0 && h.t < best.t {
                best = RayHit(h.t, true, inst.object, bitcast<u32>(rc_tris[3u * k].w), h.b1, h.b2);
                if any_hit {
                    return best;
                }
            }
        }
    }
    return best;
}

// The nearest hit with t in (0, t_max) over the objects' triangles (hit = false: none).
// Twin: ray_closest.
fn ray_closest(origin: vec3f, dir: vec3f, t_max: f32) -> RayHit {
    return rc_trace(origin, dir, t_max, false);
}

// Whether any triangle is hit with t in (0, t_max).  Twin: ray_occluded.
fn ray_occluded(origin: vec3f, dir: vec3f, t_max: f32) -> bool {
    return rc_trace(origin, dir, t_max, true).hit;
}
