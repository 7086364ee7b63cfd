// cs_rt_background.wgsl - the ray tracer's escaping rays (gpu/raytrace.py): each sees the
// environment along its world-space direction, as the background pass (render_background.wgsl)
// sees it along a pixel's view ray.  rt_miss_in: (dir_world, 0), (weight, 0) per ray;
// rt_miss_out: w * env(dir).  Twin: background_rays in wgpu_illum/reference/raytrace.py.
#include "layout.wgsl"
#include "cubemap.wgsl"

#include "bindings/rt_background.wgsl"

@compute @workgroup_size(WORKGROUP_SIZE)
fn cs_rt_background(@builtin(global_invocation_id) gid: vec3u) {
    let i = gid.x;
    if i >= arrayLength(&rt_miss_out) {
        return;
    }
    let d = rt_miss_in[2u * i].xyz;
    rt_miss_out[i] = vec4f(rt_miss_in[2u * i + 1u].xyz * sample_cube(env_map, d).rgb, 0.0);
}
