// bindings_frame.wgsl - group 0: what every pass of a frame shares.
#include "layout.wgsl"

@group(0) @binding(0) var<uniform> frame: Frame;
#if HAS_LIGHTS
#if LIGHTS_UNIFORM
// Specialised pipelines of scenes with up to UNIFORM_LIGHTS_MAX lights (682: WebGPU's guaranteed
// 64 KiB uniform binding; the const comes from wgpu_illum/layout.py) read them from a fixed-size
// uniform array rather than the runtime-sized storage array, whose index goes through a bounds
// check against its length.  Bit-identical output; on a Phong render pass on lavapipe 1.15x
// (1 light) to 1.37x (8 lights, unrolled), and 1.36-1.38x (GPU time) for 16 and 32 lights in the
// run-time loop.
@group(0) @binding(1) var<uniform> lights: array<Light, UNIFORM_LIGHTS_MAX>;
#else
@group(0) @binding(1) var<storage, read> lights: array<Light>;
#endif
#endif
#if LIGHT_COUNT_FIXED
// With LIGHT_COUNT_FIXED (light_loop.wgsl): the kind of each of the frame's lights, LIGHT_POINT,
// LIGHT_DIRECTIONAL or LIGHT_SPOT, set by the renderer (renderer.py: _light_constants) from the
// same plan as the records above, whose own kind field they equal.  With the loop unrolled,
// get_incident_light's kind tests fold and each light keeps only its own code: lavapipe runs both
// sides of every `if` under a lane mask, so a point light beside a spotlight otherwise pays for
// the cone and its power too (Phong render pass of the bench scene 1.05x, Gouraud compute 1.08x).
override LIGHT_KIND_0: u32 = 0u;
override LIGHT_KIND_1: u32 = 0u;
override LIGHT_KIND_2: u32 = 0u;
override LIGHT_KIND_3: u32 = 0u;
override LIGHT_KIND_4: u32 = 0u;
override LIGHT_KIND_5: u32 = 0u;
override LIGHT_KIND_6: u32 = 0u;
override LIGHT_KIND_7: u32 = 0u;

fn fixed_light_kind(i: u32) -> u32 {
    switch i {
        case 0u: { return LIGHT_KIND_0; }
        case 1u: { return LIGHT_KIND_1; }
        case 2u: { return LIGHT_KIND_2; }
        case 3u: { return LIGHT_KIND_3; }
        case 4u: { return LIGHT_KIND_4; }
        case 5u: { return LIGHT_KIND_5; }
        case 6u: { return LIGHT_KIND_6; }
        default: { return LIGHT_KIND_7; }
    }
}

// Light i of a pipeline fixed to LIGHT_COUNT lights (light_loop.wgsl), with the kind the pipeline
// fixes; with FLAT_LIGHTS (a Phong fragment stage), the copy the vertex stage handed over
// (render_mesh.wgsl: flat_lights).
fn fixed_light(i: u32) -> Light {
#if FLAT_LIGHTS
    var light = flat_lights[i];
#else
    var light = lights[i];
#endif
    light.kind = fixed_light_kind(i);
    return light;
}
#endif
