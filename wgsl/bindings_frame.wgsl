// bindings_frame.wgsl - group 0: what every pass of a frame shares.
#include "layout.wgsl"

@group(0) @binding(0) var<uniform> frame: Frame;
#if HAS_LIGHTS
#if LIGHTS_UNIFORM
// Pipelines compiled for their light count (LIGHT_COUNT_FIXED, at most 8 lights) read the lights
// from a fixed-size uniform array: with the loop unrolled every index is a constant, where the
// runtime-sized storage array's index still goes through a bounds check against its length.
// 1.15x (1 light) to 1.37x (8 lights) on a Phong render pass on lavapipe, bit-identical output.
// The size matches FIXED_LIGHT_COUNT_MAX in wgpu_illum/renderer.py (a test checks).
@group(0) @binding(1) var<uniform> lights: array<Light, 8>;
#else
@group(0) @binding(1) var<storage, read> lights: array<Light>;
#endif
#endif
#if LIGHT_LIST
// light culling: every object's surviving light indices, concatenated (Object.light_offset/count)
@group(0) @binding(2) var<storage, read> light_indices: array<u32>;
#endif
