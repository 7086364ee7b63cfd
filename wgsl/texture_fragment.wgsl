// texture_fragment.wgsl - the base-colour texture per fragment.          (fragment stage only:
// the level of detail comes from screen-space derivatives, which only the fragment stage has)
//
// k_d (and, with TEX_MODULATE_KA, k_a) are multiplied by the texel colour, as OpenGL's
// GL_MODULATE with a separate specular colour: emission and specular are not textured.
// Twin: base_color / textured_material in wgpu_illum/reference/image.py.

// rho for the level of detail.  Mesh uvs: the uv derivatives.  Cylinder and sphere mapping: u
// wraps at the seam, so each derivative of u is taken from u or from fract(u + 1/2), whichever is
// smaller (Tarini's method: no one-pixel line of the coarsest mip along the seam).  Box mapping:
// from the derivatives of the object-space position (continuous across face changes) over the
// face size.
fn texture_lod(uv: vec2f, p_obj: vec3f, size: vec2f) -> f32 {
    var dx = dpdx(uv);
    var dy = dpdy(uv);
    let u2 = fract(uv.x + 0.5);
    let dx2 = dpdx(u2);
    let dy2 = dpdy(u2);
    let dpx = dpdx(p_obj);
    let dpy = dpdy(p_obj);
#if UV_INTERMEDIATE
    let surf = object.uvmap.surface;
    if surf == SURFACE_CYLINDER || surf == SURFACE_SPHERE {
        dx.x = select(dx.x, dx2, abs(dx2) < abs(dx.x));
        dy.x = select(dy.x, dy2, abs(dy2) < abs(dy.x));
    }
    if surf == SURFACE_BOX {
        let k = size / object.uvmap.size;
        return log2(max(max(length(dpx) * max(k.x, k.y), length(dpy) * max(k.x, k.y)), LOD_RHO_MIN));
    }
#endif
    return mip_lod(dx, dy, size);
}

fn base_color(uv: vec2f, p_obj: vec3f) -> vec4f {
#if TEX_TRILINEAR
    let wrap = vec2u(object.tex_wrap_u, object.tex_wrap_v);
    let size = vec2f(textureDimensions(base_texture, 0));
    return sample_trilinear(base_texture, base_mips, object.tex_format, texture_lod(uv, p_obj, size), uv, wrap);
#else
    return base_color_level0(uv);
#endif
}

// The base colour on level 0: nearest or bilinear (a trilinear texture is bilinear here: the ray
// tracer, cs_raytrace.wgsl, has no screen-space derivatives for a level of detail).
fn base_color_level0(uv: vec2f) -> vec4f {
    let wrap = vec2u(object.tex_wrap_u, object.tex_wrap_v);
#if TEX_NEAREST
    return sample_nearest(base_texture, object.tex_format, 0, uv, wrap);
#else
    return sample_bilinear(base_texture, object.tex_format, 0, uv, wrap);
#endif
}

fn textured_material(m: Material, tex: vec3f) -> Material {
    var out = m;
    out.k_d = m.k_d * tex;
#if TEX_MODULATE_KA
    out.k_a = m.k_a * tex;
#endif
    return out;
}
