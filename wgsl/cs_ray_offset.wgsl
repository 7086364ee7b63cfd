// cs_ray_offset.wgsl - ray_offset (raycast.wgsl) on arrays of points and normals, for the
// conformance of the offset against its twin (wgpu_illum/reference/raycast.py ray_offset).
#include "raycast.wgsl"

#include "bindings/ray_offset_points.wgsl"

@compute @workgroup_size(WORKGROUP_SIZE)
fn cs_ray_offset(@builtin(global_invocation_id) gid: vec3u) {
    let i = gid.x;
    if i >= arrayLength(&offset_points) {
        return;
    }
    offset_points[i] = vec4f(ray_offset(offset_pn[2u * i].xyz, offset_pn[2u * i + 1u].xyz), 0.0);
}
