// bindings_frame.wgsl - group 0: what every pass of a frame shares.
#include "layout.wgsl"

// frame, and with HAS_LIGHTS the lights (declared in wgpu_illum/gpu/bindings.py, set "frame").
// With LIGHTS_UNIFORM, specialised pipelines of scenes with up to UNIFORM_LIGHTS_MAX lights (682:
// WebGPU's guaranteed 64 KiB uniform binding; the const comes from wgpu_illum/core/layout.py) read
// them from a fixed-size uniform array<Light, UNIFORM_LIGHTS_MAX> rather than the runtime-sized
// storage array, whose index goes through a bounds check against its length.  Bit-identical
// output; on a Phong render pass on lavapipe 1.15x (1 light) to 1.37x (8 lights, unrolled), and
// 1.36-1.38x (GPU time) for 16 and 32 lights in the run-time loop.
#include "bindings/frame.wgsl"
#if LIGHT_COUNT_FIXED
// With LIGHT_COUNT_FIXED (light_loop.wgsl): the kind of each of the frame's lights, LIGHT_POINT,
// LIGHT_DIRECTIONAL or LIGHT_SPOT, set by the renderer (gpu/pipelines.py: light_constants) from the
// same plan as the records above, whose own kind field they equal.  With the loop unrolled,
// get_incident_light's kind tests fold and each light keeps only its own code: lavapipe runs both
// sides of every `if` under a lane mask, so a point light beside a spotlight otherwise pays for
// the cone and its power too (Phong render pass of the bench scene 1.05x, Gouraud compute 1.08x).
// LIGHT_KIND_0 .. LIGHT_KIND_{FIXED_LIGHT_COUNT_MAX - 1} and fixed_light_kind(i): gpu/unrolled.py.
#include "fixed_light_kinds.wgsl"

// Light i of a pipeline fixed to LIGHT_COUNT lights (light_loop.wgsl), with the kind the pipeline
// fixes; with FLAT_LIGHTS (a Phong fragment stage), the copy the vertex stage handed over
// (render_mesh.wgsl: flat_lights).
#if SHADOW_V_LOOKUP
// the slot of the light fixed_light returned last: its V_l in the deferred shadows' texture
// (render_mesh.wgsl deferred_visibility; each slot of light_loop.wgsl's shade calls fixed_light
// just before add_light)
var<private> shadow_slot: u32 = 0u;
#endif

fn fixed_light(i: u32) -> Light {
#if SHADOW_V_LOOKUP
    shadow_slot = i;
#endif
#if FLAT_LIGHTS
    var light = flat_lights[i];
#if RAYCAST
    // the flat varyings carry the shading fields only; the shadow's two come from the buffer
    light.radius = lights[i].radius;
    light.shadow_samples = lights[i].shadow_samples;
#endif
#else
    var light = lights[i];
#endif
    light.kind = fixed_light_kind(i);
    return light;
}
#endif
