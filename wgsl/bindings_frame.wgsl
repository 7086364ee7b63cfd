// bindings_frame.wgsl - group 0: what every pass of a frame shares.
#include "layout.wgsl"

@group(0) @binding(0) var<uniform> frame: Frame;
#if HAS_LIGHTS
@group(0) @binding(1) var<storage, read> lights: array<Light>;
#endif
