// render_background.wgsl - the environment as the background: a full-screen triangle drawn first
// (no depth write), each pixel the cube map along its world-space view ray.
// Twin: background() in wgpu_illum/reference/image.py.
#include "layout.wgsl"
#include "cubemap.wgsl"

#include "bindings/background.wgsl"

struct BackgroundVarying {
    @builtin(position) clip: vec4f,
    @location(0) ndc: vec2f,
}

@vertex
fn vs_background(@builtin(vertex_index) k: u32) -> BackgroundVarying {
    let xy = vec2f(f32((k << 1u) & 2u), f32(k & 2u)) * 2.0 - 1.0;    // (-1,-1), (3,-1), (-1,3)
    return BackgroundVarying(vec4f(xy, 1.0, 1.0), xy);
}

// The eye-space ray through an ndc point: (x / P00, y / P11, -1) for a perspective projection,
// -z for an orthographic one (projection[3][3] = 1).
fn view_ray(ndc: vec2f) -> vec3f {
    let p = frame.projection;
    if p[3][3] != 0.0 {
        return vec3f(0.0, 0.0, -1.0);
    }
    return vec3f(ndc.x / p[0][0], ndc.y / p[1][1], -1.0);
}

@fragment
fn fs_background(in: BackgroundVarying) -> @location(0) vec4f {
    let e2w = mat3x3f(frame.eye_to_world[0].xyz, frame.eye_to_world[1].xyz, frame.eye_to_world[2].xyz);
    return vec4f(sample_cube(env_map, e2w * view_ray(in.ndc)).rgb, 1.0);
}
