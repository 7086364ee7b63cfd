// light_loop.wgsl - the sum over lights.                              (shared: every stage includes it)
//
//   I = emission + k_a I_a + sum_l re_direct(l)
//
// Needs the module-scope bindings `frame` and, when the scene has lights, `lights`
// (declared by bindings_frame.wgsl); with LIGHT_LIST (light culling) also `object` and
// `light_indices`: the loop then visits only the object's own lights.
// Twin: shade() in wgpu_illum/reference/lighting.py.

#include "lighting.wgsl"

#if LIGHT_COUNT_FIXED
// The number of lights, fixed per pipeline (a pipeline-overridable constant; equals
// frame.num_lights, set by the renderer in wgpu_illum/renderer.py: _render_pipeline).  With the trip
// count known at pipeline creation the driver's compiler unrolls the loop (1.33x for 1 light,
// 1.39x for 2 on a Phong render pass on lavapipe; see also LIGHTS_UNIFORM in bindings_frame.wgsl).
override LIGHT_COUNT: u32 = 1u;
// The kind of each of those lights: fixed_light_kind(i) in bindings_frame.wgsl.
#endif

fn shade(geometry: Geometry, material: Material) -> ReflectedLight {
    var result = ReflectedLight(ambient_emission(material, frame.ambient), vec3f(0.0), vec3f(0.0));
#if HAS_LIGHTS
#if LIGHT_LIST
    for (var k = 0u; k < object.light_count; k++) {
        let light = lights[light_indices[object.light_offset + k]];
#else
#if LIGHT_COUNT_FIXED
    for (var i = 0u; i < LIGHT_COUNT; i++) {
        var light = lights[i];
        light.kind = fixed_light_kind(i);
#else
    for (var i = 0u; i < frame.num_lights; i++) {
        let light = lights[i];
#endif
#endif
        let r = re_direct(get_incident_light(light, geometry.position), geometry, material);
        result.ambient += r.ambient;
        result.diffuse += r.diffuse;
        result.specular += r.specular;
    }
#endif
    return result;
}
