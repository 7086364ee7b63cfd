// light_loop.wgsl - the sum over lights.                              (shared: every stage includes it)
//
//   I = emission + k_a I_a + sum_l re_direct(l)
//
// Needs the module-scope bindings `frame` and, when the scene has lights, `lights`
// (declared by bindings_frame.wgsl).  Twin: shade() in wgpu_illum/reference/lighting.py.

#include "lighting.wgsl"

fn shade(geometry: Geometry, material: Material) -> ReflectedLight {
    var result = ReflectedLight(ambient_emission(material, frame.ambient), vec3f(0.0), vec3f(0.0));
#if HAS_LIGHTS
    for (var i = 0u; i < frame.num_lights; i++) {
        let r = re_direct(get_incident_light(lights[i], geometry.position), geometry, material);
        result.ambient += r.ambient;
        result.diffuse += r.diffuse;
        result.specular += r.specular;
    }
#endif
    return result;
}
