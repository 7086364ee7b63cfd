"""Pipelines: which WGSL features a pass is compiled with, and the pipelines built from them.

A pass's feature set (its shading mode, the frame's light kinds, the object's maps, the
fixed-count and flat-varyings decisions below) defines its WGSL text; the pipeline is cached in
the Context by that set and whatever else its creation takes (entry point, target format,
samples, culling, the light-count override constants).  :class:`Pipelines` holds a renderer's
two choices, ``specialise`` and ``flat_varyings``, and asks the Context for each pass's pipeline.
"""

from __future__ import annotations

from wgpu_illum.core import layout
from wgpu_illum.core import enums
from wgpu_illum.core.constants import FIXED_LIGHT_COUNT_MAX
from wgpu_illum.gpu.context import Context
from wgpu_illum.gpu.targets import DEFERRED_DEPTH_FORMAT, DEPTH_FORMAT, GBUFFER_FORMAT
from wgpu_illum.gpu.unrolled import light_kind_override
from wgpu_illum.gpu.varyings import FLAT_LIGHTS_MAX, FLAT_MATERIAL_LOCATIONS, light_locations
from wgpu_illum.plan.frame import FramePlan, ObjectPlan, pixels_per_triangle

# Phong pipelines of scenes with up to FIXED_LIGHT_COUNT_MAX (core/constants.py) lights (and no
# light culling) are compiled for their exact light count (wgsl/light_loop.wgsl: LIGHT_COUNT_FIXED);
# more lights use the loop over frame.num_lights, so that a scene adding lights one by one does not
# compile a pipeline each time.
# Specialised passes of scenes with up to UNIFORM_LIGHTS_MAX lights read them from a uniform
# array<Light, UNIFORM_LIGHTS_MAX> (wgsl/bindings_frame.wgsl: LIGHTS_UNIFORM; the WGSL const is
# generated from the same layout.uniform_lights_max), as many records as WebGPU's guaranteed
# 64 KiB uniform binding holds; more lights, and the all-features pipeline, read the storage
# array.  False only to measure the difference.
LIGHTS_UNIFORM = True
UNIFORM_LIGHTS_MAX = layout.uniform_lights_max()
# ... but not the shadowed Phong render pass and Gouraud/flat compute passes (RAYCAST): from the
# uniform array lavapipe (Mesa 22.3) inlines light values into the large shadowed shader and
# compiles it again for every new camera or light position (bench scene 256x256, CPU a frame:
# Phong ~600 ms against ~80 repeated, Gouraud ~900 against ~48, flat ~770 against ~75); from the
# storage array no recompiles, steady frames as fast or faster (docs/raycast-profile.md "Shadow
# overhead").  Same image.  The ray tracer's cs_rt_shade reads the storage array too (gpu/raytrace.py).
# True only to measure the difference.
SHADOWED_UNIFORM_LIGHTS = False
# A specialised Phong render pass can read its lights (at most FLAT_LIGHTS_MAX), material and the
# frame's ambient in the vertex stage and hand them to the fragment stage as flat varyings
# (wgsl/render_mesh.wgsl: FLAT_LIGHTS, FLAT_MATERIAL), at the locations of wgpu_illum/gpu/varyings.py.
# On lavapipe a fragment shader loads each uniform lane by lane; see Renderer(flat_varyings=...).
# ... for an object whose triangles cover at least this many pixels each (plan.pixels_per_triangle):
# flat varyings cost the rasteriser's per-triangle set-up, uniform loads cost per fragment
FLAT_MIN_PIXELS_PER_TRIANGLE = 4.0
# Phong and Gouraud render passes take the mesh's positions and normals as vertex attributes
# (wgsl/render_mesh.wgsl: VERTEX_BUFFERS), from the same buffers the compute passes bind as storage;
# the flat and visibility passes index the mesh per face corner and keep pulling them.  False only
# to measure the difference (docs/raster-profile.md).
VERTEX_BUFFERS = True
# A Gouraud object without a texture is lit in the vertex stage of its render pass
# (wgsl/render_mesh.wgsl: VERTEX_LIGHTING; the same shade_vertex as cs_shade_vertices): one pass
# and no colour buffer.  A frame that asks for the vertex intensities (render_frame(vertex_colors=))
# runs the compute pass.  False only to measure the difference.
VERTEX_LIGHTING = True
# The shadowed Phong objects' shadow rays cast in a compute pass over the pixels instead of the
# fragment stage (gpu/passes.py encode_deferred_shading: pass A writes each pixel's shading inputs,
# cs_shadow_pixels casts, pass B shades with V_l read back), where that is exact and possible
# (Pipelines.deferred_shadows).  False: every shadow ray in the fragment stage, as before.
DEFERRED_SHADOWS = True
# the vertex attributes of VERTEX_BUFFERS: (buffer slot, mesh buffer, its location in MeshVertex)
VERTEX_ATTRIBUTES = (("positions", 0), ("normals", 1))


def shading_features(shading: str, specular_model: str, plan: FramePlan, specialise: bool = True) -> set:
    """The WGSL features of one pass (the Phong render pass, the Gouraud and flat compute passes).
    ``specialise=False`` gives the all-features variant (every light kind, the specular model
    chosen per material at run time), for measuring what specialisation gains.  RAYCAST (shadow
    rays, group 2) only in the passes of a plan with a light that casts shadows."""
    f = {f"SHADING_{shading.upper()}"}
    if len(plan.lights) and bool((plan.lights["range"] > 0).any()):
        f.add("HAS_RANGE")        # a light with a range (lighting.wgsl range_window); else none
    if plan.shadow_lights:
        f.add("RAYCAST")          # shadow rays (wgsl/shadows.wgsl) against the scene (group 2)
    if not specialise:
        f |= {"HAS_LIGHTS", "HAS_SPOT", "HAS_DIRECTIONAL"}
        return f | ({"LIGHT_LIST"} if plan.light_indices is not None else set())
    kinds = plan.light_kinds
    if len(plan.lights):
        f.add("HAS_LIGHTS")
    if enums.LIGHT_SPOT in kinds:
        f.add("HAS_SPOT")
    if enums.LIGHT_DIRECTIONAL in kinds:
        f.add("HAS_DIRECTIONAL")
    f.add("SPECULAR_PHONG" if specular_model == "phong" else "SPECULAR_BLINN")
    if plan.light_indices is not None and len(plan.lights):
        f.add("LIGHT_LIST")
    return f


def texture_features(obj: ObjectPlan) -> set:
    """The WGSL features of an object's base-colour texture (none without one)."""
    t = obj.texture
    if t is None:
        return set()
    f = {"HAS_TEXTURE", "NEEDS_NORMALS", "UV_MESH" if t.uv == "mesh" else "UV_INTERMEDIATE",
         {"nearest": "TEX_NEAREST", "linear": "TEX_BILINEAR", "trilinear": "TEX_TRILINEAR"}[t.filter]}
    if t.modulate == "kd+ka":
        f.add("TEX_MODULATE_KA")
    if getattr(t.image, "lut", None) is not None:
        f.add("TEX_LUT")             # integer codes: the shader maps them through map_lut
    return f


def map_features(mode: str, obj: ObjectPlan) -> set:
    """The WGSL features of an object's maps in a render pass of ``mode`` (environment and bump
    maps in Phong passes only)."""
    f = texture_features(obj)
    if obj.env is not None and mode == "phong":
        f.add("HAS_ENV")
    if obj.lightmap is not None:
        f.add("HAS_LIGHTMAP")
    if obj.bump is not None and mode == "phong":
        f |= {"HAS_BUMP", "UV_MESH"} | ({"BUMP_NORMAL_MAP"} if obj.bump.kind == "normal" else set())
    if obj.emission_map is not None and mode != "visibility":
        f |= {"HAS_EMISSION_MAP", "UV_MESH"}
    if mode == "phong" and f & {"HAS_BUMP", "HAS_EMISSION_MAP"}:
        f.add("MESH_UV_VARYING")
    return f


def gpu_lights(plan: FramePlan):
    """The Light records the light buffer holds: the frame's lights, or with light culling
    (LIGHT_LIST) every object's surviving lights, copied out in object order
    (plan.lights[plan.light_indices]; Object.light_offset/light_count index into it), so that the
    shader reads lights[offset + k] without going through an index buffer."""
    if plan.light_indices is None:
        return plan.lights
    return plan.lights[plan.light_indices]


def gpu_light_count(plan: FramePlan) -> int:
    """len(gpu_lights(plan)), without copying the records (asked once per pass)."""
    return len(plan.lights) if plan.light_indices is None else len(plan.light_indices)


def fixed_kinds(plan: FramePlan, n_fixed: int) -> tuple:
    """The kinds of the first ``n_fixed`` lights (the LIGHT_KIND_i overrides, gpu/unrolled.py), from the
    very records the frame uploads; () for a pass that keeps the run-time loop."""
    return tuple(int(k) for k in plan.lights["kind"][:n_fixed]) if n_fixed else ()


def light_constants(plan: FramePlan, n_fixed: int) -> dict:
    """Pipeline-overridable constants of a pass specialised to the frame's lights."""
    c = {"LIGHT_COUNT": n_fixed}
    for i, k in enumerate(fixed_kinds(plan, n_fixed)):
        c[light_kind_override(i)] = k
    return c


def vertex_attributes(feats) -> list:
    """The mesh buffers a render pass with ``feats`` takes as vertex buffers, in slot order
    (positions, and normals with NEEDS_NORMALS; none without VERTEX_BUFFERS)."""
    if "VERTEX_BUFFERS" not in feats:
        return []
    return [name for name, _ in VERTEX_ATTRIBUTES if name == "positions" or "NEEDS_NORMALS" in feats]


def vertex_buffer_layouts(feats) -> list:
    """The vertex buffer layouts of :func:`vertex_attributes`: tight float32x3 (12-byte stride)."""
    loc = dict(VERTEX_ATTRIBUTES)
    return [{"array_stride": 12, "step_mode": "vertex",
             "attributes": [{"format": "float32x3", "offset": 0, "shader_location": loc[name]}]}
            for name in vertex_attributes(feats)]


class Pipelines:
    """A renderer's pipeline choices and the pipelines of its passes (cached in the Context).

    specialise: compile for what the scene uses (False: the all-features variant).
    flat_varyings: let specialised Phong passes pass lights and material as flat varyings.
    """

    def __init__(self, ctx: Context, specialise: bool, flat_varyings: bool):
        self.ctx = ctx
        self.specialise = specialise
        self.flat_varyings = flat_varyings

    def compute(self, obj: ObjectPlan, plan: FramePlan):
        """The Gouraud (cs_shade_vertices) or flat (cs_shade_faces) compute pipeline of ``obj``
        and its features."""
        feats = shading_features(obj.shading, obj.specular_model, plan, self.specialise)
        feats.add("NEEDS_NORMALS" if obj.shading == "gouraud" else "NEEDS_INDICES")
        if obj.texture is not None:
            feats.add("SPLIT_TERMS")
        n_fixed = self.fix_light_count(feats, plan, uniform_lights=SHADOWED_UNIFORM_LIGHTS or "RAYCAST" not in feats)
        feats = frozenset(feats)
        entry = "cs_shade_vertices" if obj.shading == "gouraud" else "cs_shade_faces"
        module, _ = self.ctx.shader("cs_shade_mesh.wgsl", feats)

        def create():
            constants = {"constants": light_constants(plan, n_fixed)} if n_fixed else {}
            return self.ctx.device.create_compute_pipeline(
                layout="auto", compute={"module": module, "entry_point": entry, **constants})
        return self.ctx.pipeline((entry, feats, n_fixed, fixed_kinds(plan, n_fixed)), create), feats

    def fix_light_count(self, feats: set, plan: FramePlan, uniform_lights: bool = True) -> int:
        """Specialise a pass to the frame's lights where that is allowed: LIGHTS_UNIFORM (the
        uniform light array) for at most UNIFORM_LIGHTS_MAX lights where ``uniform_lights``; LIGHT_COUNT_FIXED for at most
        FIXED_LIGHT_COUNT_MAX lights and no per-object light lists, returning the count, the value
        of the pipeline's LIGHT_COUNT override; 0 where the pass keeps the run-time loop.  The
        same rule for the Phong render pass and the Gouraud/flat compute passes."""
        if "HAS_LIGHTS" not in feats or not self.specialise:
            return 0
        if LIGHTS_UNIFORM and uniform_lights and gpu_light_count(plan) <= UNIFORM_LIGHTS_MAX:
            feats.add("LIGHTS_UNIFORM")
        if "LIGHT_LIST" not in feats and len(plan.lights) <= FIXED_LIGHT_COUNT_MAX:
            feats.add("LIGHT_COUNT_FIXED")
            return len(plan.lights)
        return 0

    def add_flat_varyings(self, feats: set, n_fixed: int, obj: ObjectPlan | None = None,
                          plan: FramePlan | None = None) -> None:
        """Add to a Phong pass's ``feats`` what can travel from its vertex to its fragment stage
        as flat varyings, where the renderer allows it (``flat_varyings``), the pass is
        specialised and ``obj`` (when given) has triangles of at least FLAT_MIN_PIXELS_PER_TRIANGLE
        pixels: FLAT_LIGHTS and FLAT_LIGHT_0 .. FLAT_LIGHT_{n-1} for a pass fixed to
        1..FLAT_LIGHTS_MAX lights; FLAT_MATERIAL unless those lights reach its locations (4 flat
        lights do); every location below the device's max-inter-stage-shader-variables."""
        if not (self.flat_varyings and self.specialise):
            return
        if "HAS_RANGE" in feats:      # the five flat vec4 of a light are full: no room for its range
            return
        if obj is not None and pixels_per_triangle(obj, plan) < FLAT_MIN_PIXELS_PER_TRIANGLE:
            return
        limit = int(self.ctx.limits.get("max-inter-stage-shader-variables", 16))
        taken = set()
        if 0 < n_fixed <= FLAT_LIGHTS_MAX and light_locations(n_fixed - 1).stop <= limit:
            feats.add("FLAT_LIGHTS")
            feats.update(f"FLAT_LIGHT_{i}" for i in range(n_fixed))
            taken = {loc for i in range(n_fixed) for loc in light_locations(i)}
        if not taken & set(FLAT_MATERIAL_LOCATIONS) and FLAT_MATERIAL_LOCATIONS.stop <= limit:
            feats.add("FLAT_MATERIAL")

    def lit_in_vertex_stage(self, obj: ObjectPlan, plan: FramePlan, vertex_colors: bool = False) -> bool:
        """Whether ``obj`` is lit in its render pass's vertex stage (VERTEX_LIGHTING): Gouraud
        without a texture, in a frame that does not read the compute pass's intensities back, in a
        specialised pass whose lights are fixed (LIGHT_COUNT_FIXED, or no lights) and cast no shadows.
        Why those: a loop or branch on uniform values alone in a vertex shader (the run-time light
        loop, a light list's, the shadow samples', the specular model chosen per material) makes
        lavapipe inline the values and compile the shader again on every frame (see
        wgsl/lighting.wgsl view_vector); the compute pass has no such cost."""
        if not (VERTEX_LIGHTING and self.specialise and obj.shading == "gouraud" and obj.texture is None
                and not vertex_colors and not plan.shadow_lights):
            return False
        return plan.light_indices is None and len(plan.lights) <= FIXED_LIGHT_COUNT_MAX

    def deferred_shadows(self, plan: FramePlan) -> bool:
        """Whether the frame's shadow rays are cast in the deferred compute pass (DEFERRED_SHADOWS;
        gpu/passes.py encode_deferred_shading) rather than in the Phong fragment stage: a frame
        with shadows, one sample a pixel (under MSAA a pixel's samples are shaded by one fragment
        that pass A cannot single out), every object Phong (the stencil picks pass A's fragment
        among every object's), the pass specialised to at most FIXED_LIGHT_COUNT_MAX lights with
        no light lists (V_l is kept per fixed light slot) and a device with depth32float-stencil8.
        Elsewhere the fragment stage casts, as before; the image is the same either way."""
        return (DEFERRED_SHADOWS and bool(plan.shadow_lights) and plan.samples == 1 and self.specialise
                and "depth32float-stencil8" in self.ctx.features and plan.light_indices is None
                and 0 < len(plan.lights) <= FIXED_LIGHT_COUNT_MAX
                and all(o.shading == "phong" for o in plan.objects))

    def shadow_pixels(self, plan: FramePlan, entry: str, slot: int = 0):
        """A deferred shadows' compute pipeline of cs_shadow_pixels.wgsl and its features: the
        frame's lights as the Phong pass fixes them (their kinds, the storage array), RAYCAST;
        ``entry`` cs_shadow_list (pass C1) or cs_shadow_cast (pass C2, for light ``slot``; with
        SHADOW_HARD where its radius is 0)."""
        feats = shading_features("phong", "phong", plan, self.specialise)
        n_fixed = self.fix_light_count(feats, plan, uniform_lights=False)
        if entry == "cs_shadow_list" and "subgroup" in self.ctx.features:
            feats.add("SUBGROUPS")
        feats = frozenset(feats)
        module, _ = self.ctx.shader("cs_shadow_pixels.wgsl", feats)
        constants = light_constants(plan, n_fixed)
        hard = False
        if entry == "cs_shadow_cast":
            hard = bool(plan.lights["radius"][slot] == 0.0)
            constants.update(SHADOW_SLOT=slot, SHADOW_HARD=hard)

        def create():
            return self.ctx.device.create_compute_pipeline(
                layout="auto", compute={"module": module, "entry_point": entry, "constants": constants})
        return self.ctx.pipeline((entry, feats, n_fixed, fixed_kinds(plan, n_fixed), slot, hard), create), feats

    def render(self, mode: str, specular_model: str, plan: FramePlan, fmt: str, samples: int, obj=None,
               cull: bool = False, vertex_colors: bool = False, deferred: str = ""):
        """The render pipeline of a pass of ``mode`` (phong, gouraud, flat or visibility) for
        ``obj`` (its maps; None: none) into a ``fmt`` target of ``samples``, and its features.
        vertex_colors: the frame reads the Gouraud compute pass's intensities back (no
        VERTEX_LIGHTING).  deferred (Phong, gpu/passes.py encode_deferred_shading): "gbuffer"
        for pass A (fs_phong_gbuffer into three GBUFFER_FORMAT targets, depth "less", stencil 1
        where it drew), "shade" for pass B (fs_phong reading V_l, SHADOW_V_LOOKUP; depth "equal",
        stencil: equal to 1, then zeroed), both with DEFERRED_DEPTH_FORMAT (pass A's bind groups
        leave out what it does not use: gpu/bindings.py unused_bindings)."""
        n_fixed = 0
        if mode == "visibility":
            feats = frozenset({"VISIBILITY", "NEEDS_INDICES"})
        else:
            feats = {f"SHADING_{mode.upper()}"}
            if mode == "phong":
                feats = shading_features(mode, specular_model, plan, self.specialise) | {"NEEDS_NORMALS"}
                n_fixed = self.fix_light_count(feats, plan, uniform_lights=SHADOWED_UNIFORM_LIGHTS or "RAYCAST" not in feats)
                self.add_flat_varyings(feats, n_fixed, obj, plan)
                if deferred:
                    # pass A casts nothing, pass B reads V_l: neither writes storage, so the depth
                    # test is early without EARLY_DEPTH_TEST
                    feats.add("SHADOW_GBUFFER" if deferred == "gbuffer" else "SHADOW_V_LOOKUP")
                elif "RAYCAST" in feats and "shader-early-depth-test" in self.ctx.features:
                    feats.add("EARLY_DEPTH_TEST")     # exact: fs_phong neither discards nor writes depth
            elif mode == "gouraud" and obj is not None and self.lit_in_vertex_stage(obj, plan, vertex_colors):
                # the compute pass's features (Pipelines.compute), here for the vertex stage
                feats = shading_features(mode, specular_model, plan, self.specialise) | {"NEEDS_NORMALS",
                                                                                          "VERTEX_LIGHTING"}
                n_fixed = self.fix_light_count(feats, plan)
            elif mode == "flat":
                feats.add("NEEDS_INDICES")
            if VERTEX_BUFFERS and mode in ("phong", "gouraud"):
                feats.add("VERTEX_BUFFERS")
            if obj is not None:
                feats |= map_features(mode, obj)
            feats = frozenset(feats)
        module, _ = self.ctx.shader("render_mesh.wgsl", feats)
        constants = {"constants": light_constants(plan, n_fixed)} if n_fixed else {}

        depth_stencil = {"format": DEPTH_FORMAT, "depth_write_enabled": True, "depth_compare": "less"}
        targets = [{"format": fmt}]
        entry = f"fs_{mode}"
        if deferred:
            # pass A: stencil 1 wherever a fragment passed; pass B: only where it is 1, then 0, so
            # that of the fragments at pass A's depth only the first drawn is shaded (pass A's)
            op = "replace" if deferred == "gbuffer" else "zero"
            face = {"compare": "always" if deferred == "gbuffer" else "equal", "fail_op": "keep",
                    "depth_fail_op": "keep", "pass_op": op}
            depth_stencil = {"format": DEFERRED_DEPTH_FORMAT, "depth_write_enabled": deferred == "gbuffer",
                             "depth_compare": "less" if deferred == "gbuffer" else "equal",
                             "stencil_front": face, "stencil_back": face, "stencil_read_mask": 0xFF,
                             "stencil_write_mask": 0xFF}
        if deferred == "gbuffer":
            targets = [{"format": GBUFFER_FORMAT}] * 3
            entry = "fs_phong_gbuffer"

        def create():
            return self.ctx.device.create_render_pipeline(
                layout="auto",
                vertex={"module": module, "entry_point": f"vs_{mode}", "buffers": vertex_buffer_layouts(feats),
                        **(constants if "VERTEX_LIGHTING" in feats else {})},
                primitive={"topology": "triangle-list", "cull_mode": "back" if cull else "none", "front_face": "ccw"},
                depth_stencil=depth_stencil,
                multisample={"count": samples},
                fragment={"module": module, "entry_point": entry, "targets": targets,
                          **(constants if "VERTEX_LIGHTING" not in feats else {})},
            )
        return self.ctx.pipeline((f"render_{mode}", feats, fmt, samples, cull, deferred, n_fixed,
                                  fixed_kinds(plan, n_fixed)), create), feats

    def copy_depth(self):
        """The deferred shadows' depth copy (copy_depth.wgsl): a full-screen triangle that writes
        its texel as the fragment's depth into a DEPTH_FORMAT target, no colour."""
        ctx = self.ctx
        module, _ = ctx.shader("copy_depth.wgsl", ())
        return ctx.pipeline(("copy_depth",), lambda: ctx.device.create_render_pipeline(
            layout="auto", vertex={"module": module, "entry_point": "vs_copy_depth", "buffers": []},
            primitive={"topology": "triangle-list", "cull_mode": "none"},
            depth_stencil={"format": DEPTH_FORMAT, "depth_write_enabled": True, "depth_compare": "always"},
            multisample={"count": 1},
            fragment={"module": module, "entry_point": "fs_copy_depth", "targets": []}))

    def background(self, fmt: str, samples: int, depth_format: str = DEPTH_FORMAT):
        """The environment-background pipeline: a full-screen triangle, no depth write (into a
        pass with ``depth_format``: the deferred shadows' pass B has DEFERRED_DEPTH_FORMAT)."""
        ctx = self.ctx
        module, _ = ctx.shader("render_background.wgsl", ())
        return ctx.pipeline(("render_background", fmt, samples, depth_format), lambda: ctx.device.create_render_pipeline(
            layout="auto", vertex={"module": module, "entry_point": "vs_background", "buffers": []},
            primitive={"topology": "triangle-list", "cull_mode": "none"},
            depth_stencil={"format": depth_format, "depth_write_enabled": False, "depth_compare": "always"},
            multisample={"count": samples},
            fragment={"module": module, "entry_point": "fs_background", "targets": [{"format": fmt}]}))
