// phong_color.wgsl - I at a Phong-shaded point: the model (light_loop.wgsl shade), then the
// object's environment map (HAS_ENV), emission map (HAS_EMISSION_MAP, at the mesh uv ``uv``) and
// light map (HAS_LIGHTMAP, at the light-map uv ``uv2``; with lightmap_no_diffuse the lights'
// diffuse term is left out, the map holding it: mesh_common.wgsl lightmap_material).
// Shared by fs_phong (render_mesh.wgsl) and the ray tracer's hits (cs_raytrace.wgsl).
// Needs `frame`, `object` and the maps' bindings (bindings_frame.wgsl, mesh_common.wgsl).
// Twin: reference/image.py (reshade: shade, apply_env, apply_emission_map, apply_lightmap).

fn phong_color(geometry: Geometry, material: Material, uv: vec2f, uv2: vec2f) -> vec3f {
    var color = reflected_sum(shade(geometry, lightmap_material(material)));
#if HAS_ENV
    let e2w = mat3x3f(frame.eye_to_world[0].xyz, frame.eye_to_world[1].xyz, frame.eye_to_world[2].xyz);
    let env = sample_cube(env_map, env_direction(geometry.view, geometry.normal, object.env_refraction, e2w));
    color = env_combine(color, env.rgb, object.env_combine, object.env_reflectivity);
#endif
#if HAS_EMISSION_MAP
    color = apply_emission_map(color, object.material.emission, uv);
#endif
#if HAS_LIGHTMAP
    color = apply_lightmap(color, object.material.k_d, uv2);
#endif
    return color;
}
