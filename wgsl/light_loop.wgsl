// light_loop.wgsl - the sum over lights.                              (shared: every stage includes it)
//
//   I = emission + k_a I_a + sum_l re_direct(l)
//
// Needs the module-scope bindings `frame` and, when the scene has lights, `lights`
// (declared by bindings_frame.wgsl); with LIGHT_LIST (light culling) also `object`: the light
// buffer then holds every object's surviving lights in turn (renderer.py: _gpu_lights), and the
// loop visits the object's own, lights[object.light_offset ..].
// Twin: shade() in wgpu_illum/reference/lighting.py.

#include "lighting.wgsl"

#if LIGHT_COUNT_FIXED
// The number of lights, fixed per pipeline (a pipeline-overridable constant; equals
// frame.num_lights, set by the renderer in wgpu_illum/renderer.py: _render_pipeline).  With the trip
// count known at pipeline creation the loop below is unrolled (1.33x for 1 light, 1.39x for 2 on a
// Phong render pass on lavapipe; see also LIGHTS_UNIFORM in bindings_frame.wgsl).
override LIGHT_COUNT: u32 = 1u;
// Light i and its kind: fixed_light(i) and fixed_light_kind(i) in bindings_frame.wgsl.
#endif

// total += one light's contribution
fn add_light(total: ptr<function, ReflectedLight>, light: Light, geometry: Geometry, material: Material) {
    let r = re_direct(get_incident_light(light, geometry.position), geometry, material);
    (*total).ambient += r.ambient;
    (*total).diffuse += r.diffuse;
    (*total).specular += r.specular;
}

fn shade(geometry: Geometry, material: Material) -> ReflectedLight {
#if FLAT_MATERIAL
    let ambient = flat_ambient;      // from the vertex stage (render_mesh.wgsl: FLAT_MATERIAL)
#else
    let ambient = frame.ambient;
#endif
    var result = ReflectedLight(ambient_emission(material, ambient), vec3f(0.0), vec3f(0.0));
#if HAS_LIGHTS
#if LIGHT_LIST
    for (var k = 0u; k < object.light_count; k++) {
        add_light(&result, lights[object.light_offset + k], geometry, material);
    }
#else
#if LIGHT_COUNT_FIXED
    // The loop over LIGHT_COUNT lights unrolled by hand into FIXED_LIGHT_COUNT_MAX (8) slots, each
    // kept when i < LIGHT_COUNT (constant once the pipeline fixes LIGHT_COUNT).  The driver's own
    // unroller stops at a size limit (Mesa's nir_opt_loop_unroll: 26 x 32 instructions), which the
    // Phong loop crossed at 4 lights; a loop that stays a loop indexes its lights at run time.
    if 0u < LIGHT_COUNT { add_light(&result, fixed_light(0u), geometry, material); }
    if 1u < LIGHT_COUNT { add_light(&result, fixed_light(1u), geometry, material); }
    if 2u < LIGHT_COUNT { add_light(&result, fixed_light(2u), geometry, material); }
    if 3u < LIGHT_COUNT { add_light(&result, fixed_light(3u), geometry, material); }
    if 4u < LIGHT_COUNT { add_light(&result, fixed_light(4u), geometry, material); }
    if 5u < LIGHT_COUNT { add_light(&result, fixed_light(5u), geometry, material); }
    if 6u < LIGHT_COUNT { add_light(&result, fixed_light(6u), geometry, material); }
    if 7u < LIGHT_COUNT { add_light(&result, fixed_light(7u), geometry, material); }
#else
    for (var i = 0u; i < frame.num_lights; i++) {
        add_light(&result, lights[i], geometry, material);
    }
#endif
#endif
#endif
    return result;
}
