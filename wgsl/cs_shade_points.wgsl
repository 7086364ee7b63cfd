// cs_shade_points.wgsl - the model evaluated on arrays of shading points, term by term, so that the
// GPU and the float64 reference (wgpu_illum/reference/lighting.py: shade_points) are compared at
// exactly the same inputs.  Both specular models are compiled in; each point's material picks one.
#include "bindings_frame.wgsl"
#include "light_loop.wgsl"

#include "bindings/shade_points.wgsl"

@compute @workgroup_size(WORKGROUP_SIZE)
fn cs_shade_points(@builtin(global_invocation_id) gid: vec3u) {
    let i = gid.x;
    if i >= arrayLength(&points) {
        return;
    }
    let point = points[i];
    let material = materials[point.material];
    let geometry = make_geometry(frame.viewer, point.position, point.normal);
    var out: ShadeTerms;
    if point.light == ALL_LIGHTS {
        let r = shade(geometry, material);
        out.ambient = vec4f(r.ambient, 0.0);
        out.diffuse = vec4f(r.diffuse, 0.0);
        out.specular = vec4f(r.specular, 0.0);
        out.factors = vec4f(0.0);
    } else {
        let light = lights[point.light];
        let incident = get_incident_light(light, geometry.position);
        let r = re_direct(incident, geometry, material);
        out.ambient = vec4f(ambient_emission(material, frame.ambient) + r.ambient, 0.0);
        out.diffuse = vec4f(r.diffuse, 0.0);
        out.specular = vec4f(r.specular, 0.0);
        out.factors = vec4f(incident.f_rad, incident.f_ang, dot(geometry.normal, incident.direction),
                            specular_base(material.specular_model, geometry.normal,
                                          incident.direction, geometry.view));
    }
    out.total = out.ambient + out.diffuse + out.specular;
    terms[i] = out;
}
