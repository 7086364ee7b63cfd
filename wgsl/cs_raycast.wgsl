// cs_raycast.wgsl - one ray per invocation through raycast.wgsl (gpu/raycast.py SceneBVH.cast:
// the conformance suite and the bench).  Ray i: rays[2i] = (origin, t_max), rays[2i+1] = (dir, 0).
// OCCLUDED (a pipeline constant): ray_occluded, only `hit` written; otherwise ray_closest.
// Both write the traversal's steps (RAY_UNFINISHED: its loop was ended; SceneBVH.cast raises).
#include "raycast.wgsl"

#include "bindings/raycast_rays.wgsl"

override OCCLUDED: bool = false;

@compute @workgroup_size(WORKGROUP_SIZE)
fn cs_raycast(@builtin(global_invocation_id) gid: vec3u) {
    let i = gid.x;
    if i >= arrayLength(&hits) {
        return;
    }
    let a = rays[2u * i];
    let d = rays[2u * i + 1u].xyz;
    if OCCLUDED {
        let o = rc_trace(a.xyz, d, a.w, true, RC_SKIP_NONE);      // ray_occluded, with its steps
        hits[i] = RayRecord(0.0, u32(o.hit), 0u, 0u, 0.0, 0.0, o.steps, 0u);
        return;
    }
    let h = ray_closest(a.xyz, d, a.w);
    hits[i] = RayRecord(select(0.0, h.t, h.hit), u32(h.hit), h.object, h.triangle, h.b1, h.b2, h.steps, 0u);
}
