// raycast.wgsl - rays against the scene's triangles, for any stage: ray_occluded (any hit with t
// in (0, t_max)), ray_closest (the nearest such hit), ray_offset (a robust origin on a surface).
// Bindings: the set "raycast" (group 2, feature RAYCAST; gpu/bindings.py), filled by
// gpu/raycast.py SceneBVH.  Twins: wgpu_illum/reference/raycast.py, function for function.
//
// A two-level BVH (gpu/raycast.py, mesh/bvh.py): the top level's leaves are the objects'
// instances; each takes the ray into object space by its world -> object matrix (the direction
// is not renormalised, so t is the same parameter in both spaces) and traverses its own bottom
// level, whose leaves are triangles.
#include "layout.wgsl"
#include "constants.wgsl"
#include "bindings/raycast.wgsl"

// The records' texels (gpu/raycast.py SceneBVH): vec4 address a of rc_nodes or rc_tris is texel
// (a mod RC_TEX_WIDTH, a div RC_TEX_WIDTH), four f32 as u32 bits.  Textures, not storage buffers:
// lavapipe fetches a texel for 8 lanes as one gather but loads storage lane by lane, each with a
// bounds test (core/constants.py RC_TEX_WIDTH; docs/raycast-profile.md).
fn rc_node_at(a: u32) -> vec4f {
    return bitcast<vec4f>(textureLoad(rc_nodes, vec2u(a & (RC_TEX_WIDTH - 1u), a >> RC_TEX_SHIFT), 0));
}

fn rc_tri_at(a: u32) -> vec4f {
    return bitcast<vec4f>(textureLoad(rc_tris, vec2u(a & (RC_TEX_WIDTH - 1u), a >> RC_TEX_SHIFT), 0));
}

struct RayHit {
    t: f32,
    hit: bool,
    object: u32,        // index into SceneBVH's objects
    triangle: u32,      // index into that object's triangles
    b1: f32,            // barycentric of vertex 1
    b2: f32,            // barycentric of vertex 2
    steps: u32,         // the traversal's loop iterations; RAY_UNFINISHED: ended from outside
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
// Kept as the three rows of the map P -> (P_kx - S_x P_kz, P_ky - S_y P_kz, S_z P_kz): rows of
// unit vectors e_k and zeros, so each dot product rounds exactly as that formula does (the
// products by 0 and 1 are exact) without indexing a vector by a variable.  Twin: ray_shear.
struct RayShear {
    r0: vec3f,
    r1: vec3f,
    r2: vec3f,
}

fn rc_axis(k: u32) -> vec3f {
    return vec3f(f32(k == 0u), f32(k == 1u), f32(k == 2u));
}

fn ray_shear(d: vec3f) -> RayShear {
    let a = abs(d);
    var kz = 2u;
    if a.x >= a.y && a.x >= a.z {
        kz = 0u;
    } else if a.y >= a.z {
        kz = 1u;
    }
    let ez = rc_axis(kz);
    let dz = dot(ez, d);
    let swap = dz < 0.0;
    let ex = rc_axis(select((kz + 1u) % 3u, (kz + 2u) % 3u, swap));
    let ey = rc_axis(select((kz + 2u) % 3u, (kz + 1u) % 3u, swap));
    let sx = dot(ex, d) / dz;
    let sy = dot(ey, d) / dz;
    return RayShear(ex - sx * ez, ey - sy * ez, (1.0 / dz) * ez);
}

// A vertex in the ray's sheared frame: P = v - o;  (P_kx - S_x P_kz, P_ky - S_y P_kz, S_z P_kz).
// Twin: shear_vertex.
fn shear_vertex(v: vec3f, o: vec3f, r: RayShear) -> vec3f {
    let p = v - o;
    return vec3f(dot(r.r0, p), dot(r.r1, p), dot(r.r2, p));
}

// The 2D edge function e(p, q) = p_x q_y - p_y q_x, always evaluated with the lexicographically
// smaller end first (e(q, p) = -e(p, q) exactly then), so the two triangles of a shared edge get
// bit-for-bit opposite values whatever the compiler fuses: no ray passes between them.
// Twin: edge_function.
fn edge_function(p: vec3f, q: vec3f) -> f32 {
    return select(-(q.x * p.y - q.y * p.x), p.x * q.y - p.y * q.x, p.x < q.x || (p.x == q.x && p.y < q.y));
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
    let miss = ((u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0)) || det == 0.0;
    let inv = 1.0 / det;
    return TriangleHit(!miss, select((u * a.z + v * b.z + w * c.z) * inv, 0.0, miss), select(v * inv, 0.0, miss), select(w * inv, 0.0, miss));
}

// Triangle k of the triangle array against a ray (o, shear) in its object's space.
fn rc_triangle(k: u32, o: vec3f, r: RayShear) -> TriangleHit {
    return triangle_hit(shear_vertex(rc_tri_at(3u * k).xyz, o, r), shear_vertex(rc_tri_at(3u * k + 1u).xyz, o, r),
                        shear_vertex(rc_tri_at(3u * k + 2u).xyz, o, r));
}

// 1 / d, with components below 1e-30 in size replaced by 1e30 (no 0 * inf = NaN in the slab test).
fn rc_inv_dir(d: vec3f) -> vec3f {
    return select(1.0 / d, vec3f(1e30), abs(d) < vec3f(1e-30));
}

// The slab test (Kay and Kajiya) made robust (Ize 2013): with t0 = (lo - o) / d, t1 = (hi - o) / d,
//   t_near = max(min(t0, t1), 0),  t_far = min(max(t0, t1), t_max) (1 + 2 gamma_3);
// the box is hit iff t_near <= t_far.  Returns t_near, or -1 for a miss.  Twin: box_entry.
fn rc_box(lo: vec3f, hi: vec3f, o: vec3f, inv: vec3f, t_max: f32) -> f32 {
    let t0 = (lo - o) * inv;
    let t1 = (hi - o) * inv;
    let a = min(t0, t1);
    let b = max(t0, t1);
    let t_near = max(max(a.x, a.y), max(a.z, 0.0));
    let t_far = min(min(b.x, b.y), min(b.z, t_max)) * RAY_BOX_SLACK;
    return select(-1.0, t_near, t_near <= t_far);
}

// A node record's two children (rc_node_at(4 node) .. rc_node_at(4 node + 3): (left lo, index), (left hi,
// count), (right lo, index), (right hi, count)) against a ray: each child's entry t (-1: missed
// or none), index and count (count > 0: a leaf's first entry and count; count = 0: an inner
// node's record; index = count = 0: no child).
struct RcNode {
    t: vec2f,
    index: vec2u,
    count: vec2u,
}

fn rc_node(node: u32, o: vec3f, inv: vec3f, t_max: f32) -> RcNode {
    let a = rc_node_at(4u * node);
    let b = rc_node_at(4u * node + 1u);
    let c = rc_node_at(4u * node + 2u);
    let d = rc_node_at(4u * node + 3u);
    let index = vec2u(bitcast<u32>(a.w), bitcast<u32>(c.w));
    let count = vec2u(bitcast<u32>(b.w), bitcast<u32>(d.w));
    let none = (index == vec2u(0u)) & (count == vec2u(0u));
    let t = vec2f(rc_box(a.xyz, b.xyz, o, inv, t_max), rc_box(c.xyz, d.xyz, o, inv, t_max));
    return RcNode(select(t, vec2f(-1.0), none), index, count);
}

// Instance k (a record of rc_nodes): its world -> object rows and (flags, tri_count,
// node_offset, object); flags: RC_CONVEX, RC_PLANAR (mesh/occlusion.py decides them on the CPU).
struct RcInstance {
    r0: vec4f,
    r1: vec4f,
    r2: vec4f,
    info: vec4u,
}

fn rc_instance(k: u32) -> RcInstance {
    return RcInstance(rc_node_at(4u * k), rc_node_at(4u * k + 1u), rc_node_at(4u * k + 2u), bitcast<vec4u>(rc_node_at(4u * k + 3u)));
}

// Where a ray comes from: the object it leaves (its counter of cut-off traversals in rc_unfinished;
// 0xffffffff: none, SceneBVH.cast's rays, the array's last counter) and which of that object's
// instance flags let this ray skip its bottom level, because the ray cannot hit it
// (mesh/occlusion.py derives why each is exact; the caller decides per ray: shadows.wgsl):
// RC_CONVEX (core/constants.py): a closed convex mesh, skippable for a ray that leaves its surface outwards;
// RC_PLANAR: a flat one, skippable for a ray that leaves it on the side its origin lies.
struct RcSkip {
    object: u32,
    mask: u32,
}

const RC_SKIP_NONE = RcSkip(0xffffffffu, 0u);

// The segment o + t d, t in [0, t_max], against a world-space ball: the squared distance of its
// nearest point from the centre c.
fn rc_ball_distance2(c: vec3f, o: vec3f, d: vec3f, t_max: f32) -> f32 {
    let oc = c - o;
    let t = clamp(dot(oc, d) / dot(d, d), 0.0, t_max);
    let q = oc - t * d;
    return dot(q, q);
}

// Whether the traversal passes over the top-level target `node` (an instance, tagged RC_INSTANCE)
// without entering its bottom level, because the answer is known (gpu/raycast.py writes the balls,
// mesh/occlusion.py derives them):
//   skip names it (the ray leaves that object where it cannot hit it);
//   the segment misses the object's circumscribed ball (world centre c, radius R: every triangle
//     lies inside it), by more than the rounding slack s = 2^-16 (|c - o| + R);
//   any_hit, and the object is certified closed and convex (inscribed radius r > 0, the ball
//     inside it): the segment passes within r - s of c and one of its ends lies outside the
//     circumscribed ball, so it goes from outside the convex body into it and must cross its
//     surface at some t in (0, t_max), which the watertight traversal finds: *best becomes that
//     hit, with t = -1 so that every box rejects what is left on the stack.
fn rc_passed(node: u32, skip: RcSkip, o: vec3f, d: vec3f, t_max: f32, any_hit: bool, best: ptr<function, RayHit>) -> bool {
    let slot = node & ~RC_INSTANCE;
    let info = bitcast<vec4u>(rc_node_at(4u * slot + 3u));
    if (info.w == skip.object && (info.x & skip.mask) != 0u) || (*best).t < 0.0 {
        return true;
    }
    let ball = rc_node_at(4u * (rc_params.balls + slot));
    let r_out = rc_node_at(4u * (rc_params.balls + slot) + 1u).x;
    let s = exp2(-16.0) * (length(ball.xyz - o) + r_out);
    let dist2 = rc_ball_distance2(ball.xyz, o, d, t_max);
    if dist2 > (r_out + s) * (r_out + s) {
        return true;
    }
    let end = ball.xyz - (o + t_max * d);
    let outside = max(dot(ball.xyz - o, ball.xyz - o), dot(end, end)) > (r_out + s) * (r_out + s);
    if any_hit && ball.w > s && dist2 < (ball.w - s) * (ball.w - s) && outside {
        *best = RayHit(-1.0, true, info.w, 0u, 0.0, 0.0, (*best).steps);
        return true;
    }
    return false;
}

// A bottom level's node: a compact 4-wide record of three vec4 at vec4 address `a` of rc_nodes
// (mesh/bvh.py compact_wide; Ylitie, Karras and Laine 2017 reduced to 4 children):
// (p, exponents and kinds), (qlo.x, qhi.x, qlo.y, qhi.y), (qlo.z, qhi.z, child base, leaf base),
// the q one byte a child.  Child c's box is p + q s, s = 2^(e - 127) per axis: q s is exact and
// the sum rounds once, as mesh/bvh.py checks on the CPU, so the decoded box contains the child's
// box.  Kinds, 2 bits a child: 0 none, 1 inner (the r-th inner child's record at child base +
// 3 r), 2 leaf (the r-th leaf is triangle leaf base + r).  The four slab tests are rc_box's
// operations as vec4 operations (each child's t as rc_box would give on the decoded box).  Why
// compact and wide: on lavapipe the storage loads dominate a traversal step (two extra vec4
// loads a node cost 15%), and this record holds four children in 48 bytes where a binary record
// spends 64 on two (1.46-2.01x over the binary records, docs/raycast-profile.md).
struct RcNode4 {
    t: vec4f,
    index: vec4u,
    count: vec4u,
}

fn rc_bytes(w: u32) -> vec4f {
    return vec4f((vec4u(w) >> vec4u(0u, 8u, 16u, 24u)) & vec4u(0xFFu));
}

fn rc_node4(a: u32, o: vec3f, inv: vec3f, t_max: f32) -> RcNode4 {   // a: a vec4 address
    let h = rc_node_at(a);
    let qa = bitcast<vec4u>(rc_node_at(a + 1u));
    let qb = bitcast<vec4u>(rc_node_at(a + 2u));
    let eb = bitcast<u32>(h.w);
    let s = bitcast<vec3f>((vec3u(eb, eb >> 8u, eb >> 16u) & vec3u(0xFFu)) << vec3u(23u));
    let kind = (vec4u(eb >> 24u) >> vec4u(0u, 2u, 4u, 6u)) & vec4u(3u);
    let inner = vec4u(kind == vec4u(1u));
    let count = vec4u(kind == vec4u(2u));
    let r_inner = vec4u(0u, inner.x, inner.x + inner.y, inner.x + inner.y + inner.z);
    let r_leaf = vec4u(0u, count.x, count.x + count.y, count.x + count.y + count.z);
    let index = select(qb.w + r_leaf, qb.z + 3u * r_inner, inner == vec4u(1u));
    let x0 = (h.x + rc_bytes(qa.x) * s.x - o.x) * inv.x;
    let x1 = (h.x + rc_bytes(qa.y) * s.x - o.x) * inv.x;
    let y0 = (h.y + rc_bytes(qa.z) * s.y - o.y) * inv.y;
    let y1 = (h.y + rc_bytes(qa.w) * s.y - o.y) * inv.y;
    let z0 = (h.z + rc_bytes(qb.x) * s.z - o.z) * inv.z;
    let z1 = (h.z + rc_bytes(qb.y) * s.z - o.z) * inv.z;
    let t_near = max(max(min(x0, x1), min(y0, y1)), max(min(z0, z1), vec4f(0.0)));
    let t_far = min(min(max(x0, x1), max(y0, y1)), min(max(z0, z1), vec4f(t_max))) * RAY_BOX_SLACK;
    let none = kind == vec4u(0u);
    return RcNode4(select(vec4f(-1.0), t_near, (t_near <= t_far) & !none), index, count);
}

// The triangles of a wide node's entered leaf children (child 0's [index, index + count), then
// child 1's, ...) against the object-space ray, in one loop (on lavapipe a loop runs for as long
// as its longest lane, so one loop over all leaves beats a loop each: 1.06-1.10x measured for
// two, docs/raycast-profile.md): *best updated; true when any_hit found one.
fn rc_leaves(n: RcNode4, inst: RcInstance, o: vec3f, r: RayShear, best: ptr<function, RayHit>, any_hit: bool) -> bool {
    let c = select(vec4u(0u), n.count, n.t >= vec4f(0.0));
    let e1 = c.x;
    let e2 = e1 + c.y;
    let e3 = e2 + c.z;
    var j = 0u;
    for (; j < e3 + c.w; j++) {
        let k = select(select(select(n.index.w + (j - e3), n.index.z + (j - e2), j < e3), n.index.y + (j - e1), j < e2),
                       n.index.x + j, j < e1);
        let h = rc_triangle(k, o, r);
        if h.hit && h.t > 0.0 && h.t < (*best).t {
            *best = RayHit(h.t, true, inst.info.w, bitcast<u32>(rc_tri_at(3u * k).w), h.b1, h.b2, (*best).steps);
            if any_hit {
                return true;
            }
        }
    }
    if j < e3 + c.w {               // ended by lavapipe's loop limit (no other exit): rc_trace marks it
        (*best).steps = RAY_UNFINISHED;
        return true;
    }
    return false;
}

// A wide node's inner children that the ray still enters once its leaves are tested (t_near
// within the nearest hit so far, with rc_box's slack: a child's children lie in its box, so
// their t_near is no smaller and none of them would be entered; the cut changes no answer),
// nearest first: (t_near bits, record) pairs, sorted by a five-exchange network; a missed or
// leaf child gets key RC_NO_KEY.  t_near >= 0, so its bits order as the floats do.
const RC_NO_KEY: u32 = 0xFFFFFFFFu;

fn rc_exchange(a: ptr<function, vec2u>, b: ptr<function, vec2u>) {
    let x = *a;
    let y = *b;
    let swap = y.x < x.x;
    *a = select(x, y, swap);
    *b = select(y, x, swap);
}

// Where the traversal goes after a node: its entered children that are inner nodes or, in the
// top level, leaves (each one instance, tagged RC_INSTANCE), the nearer first.
const RC_INSTANCE: u32 = 0x80000000u;

struct RcTargets {
    near: u32,
    far: u32,
    count: u32,
}

fn rc_targets(n: RcNode, top: bool) -> RcTargets {
    let go = (n.t >= vec2f(0.0)) & ((n.count == vec2u(0u)) | vec2<bool>(top));
    let id = select(n.index, n.index | vec2u(RC_INSTANCE), (n.count > vec2u(0u)) & vec2<bool>(top));
    if go.x && go.y {
        let left_first = n.t.x <= n.t.y;
        return RcTargets(select(id.y, id.x, left_first), select(id.x, id.y, left_first), 2u);
    }
    return RcTargets(select(id.y, id.x, go.x), 0u, u32(go.x || go.y));
}

// The farther target of two onto the stack (rc_trace's depth bound keeps size < RAY_STACK_MAX).
fn rc_push(stack: ptr<private, array<u32, RAY_STACK_MAX>>, size: ptr<function, u32>, next: RcTargets) {
    if next.count == 2u {
        (*stack)[min(*size, RAY_STACK_MAX - 1u)] = next.far;
        *size += 1u;
    }
}

// rc_trace's stack, one per invocation: a WGSL function variable is zeroed each time its
// declaration runs (naga: an OpConstantNull initialiser), which on lavapipe is RAY_STACK_MAX
// stores per lane on every call, masked lanes included, so a fragment with two lights' shadow
// rays zeroed it twice; a private array is zeroed once per invocation.  Exact: rc_trace reads
// only entries below `size`, each written by this call before (CPU time of the shadowed bench
// frame 110 -> 79 ms, docs/raycast-profile.md "Shadow overhead").
var<private> rc_stack: array<u32, RAY_STACK_MAX>;

// The scene against a ray, the two levels in two nested loops over one stack: the top level's
// leaves are instances (one each); entering one takes the ray into its object space and runs the
// inner loop over its bottom level on top of the stack (from `base`), whose leaves are triangles.
// Push the farther target, descend into the nearer, pop when none is left.  (Two loops: the hot
// inner one carries no top-level work; 1.01-1.06x measured against one loop for both,
// docs/raycast-profile.md.)  Depth: a top-level node pushes at most one entry, a bottom-level
// (4-wide) node all but one of its entered inner children; gpu/raycast.py checks that the top
// level's depth plus the bottom levels' most pushes along a path (mesh/bvh.py compact_wide) is
// at most RAY_STACK_MAX, so the stack cannot overflow.  Every finished traversal returns from the outer loop or leaves the
// inner one by its `finished` break; lavapipe ends loops after 65535 passes of its 8-lane group
// (core/constants.py RAY_UNFINISHED), and a traversal that falls out otherwise is marked so.
// The nearest hit with t in (0, t_max), or with any_hit the first found; the instance `skip` names
// (RC_SKIP_NONE: none) is passed over.
fn rc_trace(origin: vec3f, dir: vec3f, t_max: f32, any_hit: bool, skip: RcSkip) -> RayHit {
    var best = RayHit(t_max, false, 0u, 0u, 0.0, 0.0, 0u);
    if rc_params.num_instances == 0u {
        return best;
    }
    let world_inv = rc_inv_dir(dir);
    var size = 0u;
    var node = rc_params.tlas_root;
    loop {
        best.steps++;
        if (node & RC_INSTANCE) != 0u && !rc_passed(node, skip, origin, dir, t_max, any_hit, &best) {
            let inst = rc_instance(node & ~RC_INSTANCE);
            let o = vec3f(dot(inst.r0.xyz, origin) + inst.r0.w, dot(inst.r1.xyz, origin) + inst.r1.w,
                          dot(inst.r2.xyz, origin) + inst.r2.w);
            let d = vec3f(dot(inst.r0.xyz, dir), dot(inst.r1.xyz, dir), dot(inst.r2.xyz, dir));
            let shear = ray_shear(d);
            let inv = rc_inv_dir(d);
            let base = size;
            var bnode = 4u * inst.info.z;           // the vec4 address of its root's record
            var finished = false;
            loop {
                best.steps++;
                let n = rc_node4(bnode, o, inv, best.t);
                if rc_leaves(n, inst, o, shear, &best, any_hit) {
                    if best.steps != RAY_UNFINISHED {
                        return best;
                    }
                    break;          // its triangles' loop was cut: not finished, marked below
                }
                let go = (n.t >= vec4f(0.0)) & (n.t <= vec4f(best.t * RAY_BOX_SLACK)) & (n.count == vec4u(0u));
                let key = select(vec4u(RC_NO_KEY), bitcast<vec4u>(n.t) & vec4u(0x7FFFFFFFu), go);
                var c0 = vec2u(key.x, n.index.x);
                var c1 = vec2u(key.y, n.index.y);
                var c2 = vec2u(key.z, n.index.z);
                var c3 = vec2u(key.w, n.index.w);
                rc_exchange(&c0, &c1);
                rc_exchange(&c2, &c3);
                rc_exchange(&c0, &c2);
                rc_exchange(&c1, &c3);
                rc_exchange(&c1, &c2);
                if c0.x != RC_NO_KEY {
                    if c1.x != RC_NO_KEY {
                        // the others onto the stack, farthest first; a missed one's slot is
                        // written over by the next (rc_trace's bound: size + pushes <= RAY_STACK_MAX)
                        rc_stack[min(size, RAY_STACK_MAX - 1u)] = c3.y;
                        size += u32(c3.x != RC_NO_KEY);
                        rc_stack[min(size, RAY_STACK_MAX - 1u)] = c2.y;
                        size += u32(c2.x != RC_NO_KEY);
                        rc_stack[min(size, RAY_STACK_MAX - 1u)] = c1.y;
                        size += 1u;
                    }
                    bnode = c0.y;
                    continue;
                }
                if size == base {
                    finished = true;
                    break;
                }
                size--;
                bnode = rc_stack[size];
            }
            if !finished {
                break;
            }
        } else if (node & RC_INSTANCE) == 0u {
            let n = rc_node(node, origin, world_inv, best.t);
            let next = rc_targets(n, true);
            if next.count > 0u {
                node = next.near;
                rc_push(&rc_stack, &size, next);
                continue;
            }
        }
        if size == 0u {
            return best;
        }
        size--;
        node = rc_stack[size];
    }
    best.steps = RAY_UNFINISHED;
    atomicAdd(&rc_unfinished[min(skip.object, arrayLength(&rc_unfinished) - 1u)], 1u);
    return best;
}

// A loop of a shading pass around the traversals (shadows.wgsl's sample loop, light_loop.wgsl's
// loop over the lights) that lavapipe's loop limit ended before its own condition did (its counter
// short of the bound; the loop has no other exit), counted as a cut-off traversal is, for the
// object the rays left from (gpu/shadows.py check_unfinished raises).  The limit counts the passes
// of every loop of an 8-lane group together, so once the traversals have spent it every later loop
// stops after one pass, finished traversals and all: a shading point's V_l of fewer samples, or a
// light left out, with no traversal of that lane cut (docs/raycast-profile.md "Lavapipe's loop limit").
fn rc_cut_off(object: u32) {
    atomicAdd(&rc_unfinished[min(object, arrayLength(&rc_unfinished) - 1u)], 1u);
}

// The nearest hit with t in (0, t_max) over the objects' triangles (hit = false: none).
// Twin: ray_closest.
fn ray_closest(origin: vec3f, dir: vec3f, t_max: f32) -> RayHit {
    return rc_trace(origin, dir, t_max, false, RC_SKIP_NONE);
}

// Whether any triangle is hit with t in (0, t_max).  Twin: ray_occluded.
fn ray_occluded(origin: vec3f, dir: vec3f, t_max: f32) -> bool {
    return rc_trace(origin, dir, t_max, true, RC_SKIP_NONE).hit;
}
