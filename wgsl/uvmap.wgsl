// uvmap.wgsl - two-part (intermediate-surface) texture mapping, Bier and Sloan 1986.
// (shared: every stage includes it)
//
// S-mapping: the texture on a simple surface (plane, cylinder, sphere, box) with its own frame.
// O-mapping: which point of that surface a surface point P (normal N) takes its texel from:
//   OMAP_OBJECT_NORMAL   the ray P + t N meets the surface (falls back to the surface normal where
//                        the ray misses: parallel to a plane, pointing off a cylinder or sphere)
//   OMAP_SURFACE_NORMAL  the surface point whose normal passes through P (orthographic onto a
//                        plane or the box's dominant face, radial onto a cylinder or sphere)
//   OMAP_CENTROID        the ray from the surface's centre through P (for a plane: as the normal)
// Coordinates are object space; q = P - center in the (u, v, w) frame.  Twin:
// wgpu_illum/reference/uvmap.py, function for function.

#include "layout.wgsl"
#include "constants.wgsl"

fn to_local(m: UvMapping, v: vec3f) -> vec3f {
    return vec3f(dot(v, m.axis_u), dot(v, m.axis_v), dot(v, m.axis_w));
}

// The largest t >= 0 with |o + t d| = r (a sphere), or -1 if there is none.
fn ray_sphere(o: vec3f, d: vec3f, r: f32) -> f32 {
    let a = dot(d, d);
    let b = dot(o, d);
    let c = dot(o, o) - r * r;
    let disc = b * b - a * c;
    if !(a > 0.0) || disc < 0.0 {
        return -1.0;
    }
    let t = (-b + sqrt(disc)) / a;
    return select(-1.0, t, t >= 0.0);
}

// The same in the plane: a cylinder around w.
fn ray_circle(o: vec2f, d: vec2f, r: f32) -> f32 {
    return ray_sphere(vec3f(o, 0.0), vec3f(d, 0.0), r);
}

// The box face of a local direction: 0..5 = +u, -u, +v, -v, +w, -w (ties: w over v over u, as
// cube maps break them).
fn box_face(q: vec3f) -> u32 {
    let a = abs(q);
    if a.z >= a.x && a.z >= a.y {
        return select(5u, 4u, q.z >= 0.0);
    }
    if a.y >= a.x {
        return select(3u, 2u, q.y >= 0.0);
    }
    return select(1u, 0u, q.x >= 0.0);
}

// Texture coordinates on box face `face` of the point q on (or projected to) it: the two other
// axes, each face seen from outside with v down.
fn box_uv(face: u32, q: vec3f, size: f32) -> vec2f {
    var st: vec2f;
    switch face {
        case 0u: { st = vec2f(-q.y, -q.z); }
        case 1u: { st = vec2f(q.y, -q.z); }
        case 2u: { st = vec2f(q.x, -q.z); }
        case 3u: { st = vec2f(-q.x, -q.z); }
        case 4u: { st = vec2f(q.x, -q.y); }
        default: { st = vec2f(-q.x, -q.y); }
    }
    return st / size + 0.5;
}

// The point of the intermediate surface (local coordinates) that P maps to.
fn surface_point(m: UvMapping, p: vec3f, n: vec3f) -> vec3f {
    let q = to_local(m, p - m.center);
    let d = to_local(m, n);
    if m.surface == SURFACE_PLANE {
        if m.omap == OMAP_OBJECT_NORMAL && abs(d.z) > 0.0 {
            return q - (q.z / d.z) * d;
        }
        return vec3f(q.xy, 0.0);
    }
    if m.surface == SURFACE_CYLINDER {
        if m.omap == OMAP_OBJECT_NORMAL {
            let t = ray_circle(q.xy, d.xy, m.radius);
            if t >= 0.0 {
                return q + t * d;
            }
        }
        if m.omap == OMAP_CENTROID {
            let r = length(q.xy);
            if r > 0.0 {
                return q * (m.radius / r);
            }
        }
        return q;                                   // radial: angle and height of q itself
    }
    if m.surface == SURFACE_SPHERE {
        if m.omap == OMAP_OBJECT_NORMAL {
            let t = ray_sphere(q, d, m.radius);
            if t >= 0.0 {
                return q + t * d;
            }
        }
        return q;                                   // radial (normal and centroid agree)
    }
    // box, half side `radius`
    if m.omap == OMAP_OBJECT_NORMAL {
        // the exit point of the ray through the box (slabs), or the dominant face if it misses
        let inv = 1.0 / d;
        let t1 = (vec3f(m.radius) - q) * inv;
        let t2 = (vec3f(-m.radius) - q) * inv;
        let tmax = min(min(max(t1.x, t2.x), max(t1.y, t2.y)), max(t1.z, t2.z));
        if tmax >= 0.0 && tmax < F32_MAX_SAFE {
            return q + tmax * d;
        }
    }
    if m.omap == OMAP_CENTROID {
        let a = max(max(abs(q.x), abs(q.y)), abs(q.z));
        if a > 0.0 {
            return q * (m.radius / a);
        }
    }
    return q;
}

// uv of a point of the intermediate surface (local coordinates).
fn surface_uv(m: UvMapping, s: vec3f) -> vec2f {
    if m.surface == SURFACE_PLANE {
        return vec2f(s.x, -s.y) / m.size + 0.5;
    }
    if m.surface == SURFACE_CYLINDER {
        return vec2f(atan2(s.y, s.x) * INV_TWO_PI + 0.5, 0.5 - s.z / m.size);
    }
    if m.surface == SURFACE_SPHERE {
        let r = length(s);
        let c = clamp(select(0.0, s.z / r, r > 0.0), -1.0, 1.0);
        return vec2f(atan2(s.y, s.x) * INV_TWO_PI + 0.5, acos(c) * INV_PI);
    }
    return box_uv(box_face(s), s, m.size);
}

fn intermediate_uv(m: UvMapping, p: vec3f, n: vec3f) -> vec2f {
    return surface_uv(m, surface_point(m, p, n));
}
