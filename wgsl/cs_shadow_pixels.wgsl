// cs_shadow_pixels.wgsl - the deferred shadows' compute pass (gpu/passes.py encode_deferred_shading):
// V_l of every shadowed light at every pixel whose visible fragment is a Phong one, cast from the
// shading inputs pass A wrote (render_mesh.wgsl fs_phong_gbuffer: P, N, the shadow face and its
// flag, the object id) by the same shadow_visibility as the fragment stage would call, into
// shadow_v (one layer per fixed light slot); pass B (fs_phong with SHADOW_V_LOOKUP) reads it there.
//
// Why: lavapipe runs rc_trace's set-up, one pass of its loops and the triangle test for every
// fragment and shadowed light even where no lane needs a ray (docs/raycast-profile.md "Shadow
// overhead"); here cs_shadow_list lists the pixels each light needs a ray from, and
// cs_shadow_cast runs over the list, so that every lane of its 8-lane groups casts.
// A ray is cast where the light's diffuse or specular term could be > 0 at that fragment (a
// superset of apply_shadow's test, light_loop.wgsl: both terms are 0 unless N.L > 0 and, for a
// spotlight, the point is inside the cone; the tests here have a margin of 1e-3, so that a rounding
// difference between this pass and the fragment stage cannot leave out a ray the fragment needs).
// Elsewhere V is not written, and never read (apply_shadow returns the terms unchanged there).
#include "lighting.wgsl"
#include "shadows.wgsl"
#include "fixed_light_kinds.wgsl"
#include "bindings/shadow_pixels.wgsl"

// The frame's lights: LIGHT_COUNT, each with the kind its slot fixes (fixed_light_kind), as the
// Phong pass has them (light_loop.wgsl LIGHT_COUNT_FIXED, set by gpu/pipelines.py light_constants).
override LIGHT_COUNT: u32 = 1u;

// shadows.wgsl reads frame.eye_to_world: here a private copy from shadow_lights' last row
// (load_frame), not the uniform buffer, which lavapipe would load lane by lane
var<private> frame: Frame;

fn load_frame() {
    for (var j = 0u; j < 4u; j++) {
        frame.eye_to_world[j] = bitcast<vec4f>(textureLoad(shadow_lights, vec2u(j, LIGHT_COUNT), 0));
    }
}

// shadows.wgsl shadow_skip counts cut-off traversals in rc_unfinished[object.object_id]: here the
// object is the pixel's (pass A's id), not a pass's uniform
struct PixelObject {
    object_id: u32,
}
var<private> object: PixelObject;

// Light i of the frame, from shadow_lights (the records of the light buffer as texels, six
// rgba32uint a light: core/layout.py's Light is six 16-byte rows of a vec3 and a scalar; then a
// row with Frame.eye_to_world's columns), with the kind its slot fixes (fixed_light_kind).  Why
// not the storage array: lavapipe loads a storage buffer lane by lane even at a constant offset
// (the list pass at 1024x1024: 190 ms, 40 without the lights' loads), a texel at 3.5 ns a lane.
fn texel_light(i: u32) -> Light {
    var t: array<vec4u, 6>;
    for (var j = 0u; j < 6u; j++) {
        t[j] = textureLoad(shadow_lights, vec2u(j, i), 0);
    }
    var l: Light;
    l.position = bitcast<vec3f>(t[0].xyz);
    l.kind = fixed_light_kind(i);
    l.direction = bitcast<vec3f>(t[1].xyz);
    l.cos_cutoff = bitcast<f32>(t[1].w);
    l.diffuse = bitcast<vec3f>(t[2].xyz);
    l.spot_exponent = bitcast<f32>(t[2].w);
    l.specular = bitcast<vec3f>(t[3].xyz);
    l.radius = bitcast<f32>(t[3].w);
    l.ambient = bitcast<vec3f>(t[4].xyz);
    l.shadow_samples = t[4].w;
    l.attenuation = bitcast<vec3f>(t[5].xyz);
    l.range = bitcast<f32>(t[5].w);
    return l;
}

// whether light's diffuse or specular term could be > 0 at the point p with the unit normal n (see
// the top of this file)
fn shadow_needed(light: Light, p: vec3f, n: vec3f) -> bool {
    if light.shadow_samples == 0u {
        return false;
    }
    let incident = get_incident_light(light, p);
    var inside = true;
#if HAS_SPOT
    if light.kind == LIGHT_SPOT {
        inside = dot(-incident.direction, light.direction) >= light.cos_cutoff - 1e-3;
    }
#endif
    return inside && dot(n, incident.direction) > -1e-3;
}

// Pass C1: the rays to cast, listed per light slot i (layer i of shadow_rays, entry k at texel
// (k % width, k / width): the pixel's index; a texture, not a storage buffer, which lavapipe
// would write lane by lane; shadow_counts[4 i ..]: the dispatch size of pass C2 (x, 1, 1) and the count): so that pass
// C2's groups of 8 lanes are all rays, and a pixel that needs none costs it nothing.
// Slot i of cs_shadow_list: list pixel ``pixel`` (P = p, N = n; ``ok``: a Phong fragment there) if
// light i needs a ray from it.  ``lane``: the invocation's place in its subgroup (SUBGROUPS).
fn shadow_list_slot(i: u32, ok: bool, p: vec3f, n: vec3f, pixel: u32, width: u32, lane: u32) {
    let need = ok && shadow_needed(texel_light(i), p, n);
#if SUBGROUPS
    // one atomic per subgroup: its lanes' rays at consecutive places (lavapipe makes an atomic a
    // loop over the active lanes)
    let one = select(0u, 1u, need);
    let count = subgroupAdd(one);
    let before = subgroupExclusiveAdd(one);
    var base = 0u;
    if lane == subgroupBroadcastFirst(lane) && count > 0u {       // subgroupElect()
        base = atomicAdd(&shadow_counts[4u * i + 3u], count);
        atomicMax(&shadow_counts[4u * i], (base + count + WORKGROUP_SIZE - 1u) / WORKGROUP_SIZE);
    }
    let k = subgroupBroadcastFirst(base) + before;
    if need {
        textureStore(shadow_rays, vec2u(k % width, k / width), i, vec4u(pixel, 0u, 0u, 0u));
    }
#else
    if need {
        let k = atomicAdd(&shadow_counts[4u * i + 3u], 1u);
        textureStore(shadow_rays, vec2u(k % width, k / width), i, vec4u(pixel, 0u, 0u, 0u));
        atomicMax(&shadow_counts[4u * i], k / WORKGROUP_SIZE + 1u);
    }
#endif
}

// (an 8x8 tile of pixels a workgroup, one-dimensional for the subgroup builtins)
@compute @workgroup_size(WORKGROUP_SIZE_2D * WORKGROUP_SIZE_2D)
fn cs_shadow_list(@builtin(workgroup_id) tile: vec3u, @builtin(local_invocation_index) index: u32,
#if SUBGROUPS
                  @builtin(subgroup_invocation_id) lane: u32,
#endif
) {
#if !SUBGROUPS
    let lane = 0u;
#endif
    let gid = tile.xy * WORKGROUP_SIZE_2D + vec2u(index % WORKGROUP_SIZE_2D, index / WORKGROUP_SIZE_2D);
    let size = textureDimensions(gb_position);
    let inside = gid.x < size.x && gid.y < size.y;    // no early return: the subgroup operations
    let px = min(gid.xy, size - 1u);
    let pn = textureLoad(gb_normal, px, 0);
    let p = textureLoad(gb_position, px, 0).xyz;
    let n = pn.xyz;
    let ok = inside && pn.w == 1.0;
    let pixel = gid.y * size.x + gid.x;
    let width = size.x;
#include "shadow_list_slots.wgsl"
}

// The light slot pass C2 casts for (one pipeline per slot: the light's record and kind constant),
// and whether its radius is 0 (a point or spot light's hard shadow: the radius a constant 0, so
// that shadow_visibility's sample point off the centre, which select computes either way, folds
// away; the same value, so the same V).
override SHADOW_SLOT: u32 = 0u;
override SHADOW_HARD: bool = false;

// Pass C2: V_l of light SHADOW_SLOT at each listed pixel, into shadow_v's layer SHADOW_SLOT.
@compute @workgroup_size(WORKGROUP_SIZE)
fn cs_shadow_cast(@builtin(global_invocation_id) gid: vec3u) {
    let k = gid.x;
    if k >= atomicLoad(&shadow_counts[4u * SHADOW_SLOT + 3u]) {
        return;
    }
    let size = textureDimensions(gb_position);
    let e = textureLoad(shadow_rays_in, vec2u(k % size.x, k / size.x), SHADOW_SLOT, 0).x;
    let px = vec2u(e % size.x, e / size.x);
    let pp = textureLoad(gb_position, px, 0);
    let pn = textureLoad(gb_normal, px, 0);
    let pf = textureLoad(gb_face, px, 0);
    object.object_id = u32(pp.w);
    set_shadow_face(pf.xyz, u32(pf.w));
    load_frame();
    var light = texel_light(SHADOW_SLOT);
    light.radius = select(light.radius, 0.0, SHADOW_HARD);
    let v = shadow_visibility(light, pp.xyz, pn.xyz);
    textureStore(shadow_v, px, SHADOW_SLOT, vec4f(v, 0.0, 0.0, 0.0));
}
