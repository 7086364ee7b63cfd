// cs_displace.wgsl - displacement mapping: every triangle subdivided uniformly into n^2 triangles
// (n = 2^level), the new vertices moved along the interpolated normal by scale * h(uv), and their
// normals recomputed from the displaced surface's derivatives (Blinn's perturbation, now of the
// geometry): N' = N + scale (h_u (N x P_v) - h_v (N x P_u)) / |N|.
//
// No cracks: a vertex on an edge is interpolated from the edge's two ends in a canonical order
// (lower vertex index first), so the two triangles sharing the edge compute the same bits.
// Twin: displace() in wgpu_illum/reference/displace.py.
#include "textures.wgsl"
#include "bump.wgsl"

struct DisplaceParams {
    n: u32,                 // segments per edge
    num_faces: u32,
    scale: f32,
    _pad: u32,
}

override HEIGHT_FORMAT: u32 = TEXEL_LINEAR_RGBA;   // the height map's texel format word (core/constants.py TEXEL_*)

#include "bindings/displace.wgsl"


fn pos(a: u32) -> vec3f { return vec3f(positions[3u * a], positions[3u * a + 1u], positions[3u * a + 2u]); }
fn nrm(a: u32) -> vec3f { return vec3f(normals[3u * a], normals[3u * a + 1u], normals[3u * a + 2u]); }
fn tex(a: u32) -> vec2f { return vec2f(uvs[2u * a], uvs[2u * a + 1u]); }
fn dpu(a: u32) -> vec3f { return vec3f(derivs[6u * a], derivs[6u * a + 1u], derivs[6u * a + 2u]); }
fn dpv(a: u32) -> vec3f { return vec3f(derivs[6u * a + 3u], derivs[6u * a + 4u], derivs[6u * a + 5u]); }

struct Corner {
    p: vec3f,
    n: vec3f,
    uv: vec2f,
    pu: vec3f,
    pv: vec3f,
}

fn corner(a: u32) -> Corner {
    return Corner(pos(a), nrm(a), tex(a), dpu(a), dpv(a));
}

// a + t (b - a), with a the lower vertex index (the canonical order of a shared edge)
fn lerp_corner(a: Corner, b: Corner, t: f32) -> Corner {
    return Corner(a.p + t * (b.p - a.p), a.n + t * (b.n - a.n), a.uv + t * (b.uv - a.uv),
                  a.pu + t * (b.pu - a.pu), a.pv + t * (b.pv - a.pv));
}

fn edge_point(ia: u32, ib: u32, k: u32, n: u32) -> Corner {
    // the point k/n of the way from ia to ib, computed from the lower index; the ends exactly
    // (a + 1 (b - a) need not round to b, and corners are shared by every edge around them)
    if k == 0u {
        return corner(ia);
    }
    if k == n {
        return corner(ib);
    }
    if ia < ib {
        return lerp_corner(corner(ia), corner(ib), f32(k) / f32(n));
    }
    return lerp_corner(corner(ib), corner(ia), f32(n - k) / f32(n));
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn cs_displace(@builtin(global_invocation_id) gid: vec3u) {
    let n = params.n;
    let per_face = (n + 1u) * (n + 2u) / 2u;
    let v = gid.x;
    if v >= params.num_faces * per_face {
        return;
    }
    let f = v / per_face;
    var k = v % per_face;
    // row j (0..n) holds n + 1 - j points i = 0..n-j: barycentrics (1 - (i + j)/n, i/n, j/n)
    var j = 0u;
    loop {
        let row = n + 1u - j;
        if k < row {
            break;
        }
        k -= row;
        j += 1u;
    }
    let i = k;
    let i0 = indices[3u * f];
    let i1 = indices[3u * f + 1u];
    let i2 = indices[3u * f + 2u];
    var c: Corner;
    if j == 0u {
        c = edge_point(i0, i1, i, n);                   // edge 0-1
    } else if i == 0u {
        c = edge_point(i0, i2, j, n);                   // edge 0-2
    } else if i + j == n {
        c = edge_point(i1, i2, j, n);                   // edge 1-2
    } else {
        let a = corner(i0);
        let b = corner(i1);
        let d = corner(i2);
        let wb = f32(i) / f32(n);
        let wd = f32(j) / f32(n);
        let wa = 1.0 - wb - wd;
        c = Corner(wa * a.p + wb * b.p + wd * d.p, wa * a.n + wb * b.n + wd * d.n, wa * a.uv + wb * b.uv + wd * d.uv,
                   wa * a.pu + wb * b.pu + wd * d.pu, wa * a.pv + wb * b.pv + wd * d.pv);
    }
    let wrap = vec2u(WRAP_REPEAT, WRAP_REPEAT);
    let h = sample_bilinear(height, HEIGHT_FORMAT, 0, c.uv, wrap).x;
    let nn = safe_normalize(c.n);
    let p = c.p + (params.scale * h) * nn;
    let grad = height_gradient(height, HEIGHT_FORMAT, c.uv);
    let normal = bump_normal(c.n, c.pu, c.pv, grad, params.scale);
    let o = 8u * v;
    out_vertices[o] = p.x;
    out_vertices[o + 1u] = p.y;
    out_vertices[o + 2u] = p.z;
    out_vertices[o + 3u] = normal.x;
    out_vertices[o + 4u] = normal.y;
    out_vertices[o + 5u] = normal.z;
    out_vertices[o + 6u] = c.uv.x;
    out_vertices[o + 7u] = c.uv.y;
}
