// bindings_frame.wgsl - group 0: what every pass of a frame shares.
#include "layout.wgsl"

@group(0) @binding(0) var<uniform> frame: Frame;
#if HAS_LIGHTS
@group(0) @binding(1) var<storage, read> lights: array<Light>;
#endif
#if LIGHT_LIST
// light culling: every object's surviving light indices, concatenated (Object.light_offset/count)
@group(0) @binding(2) var<storage, read> light_indices: array<u32>;
#endif
