"""Encoding one frame: its compute and render passes into a command encoder.

Passes of one frame::

    compute  cs_shade_vertices   per Gouraud object with a texture (or in a frame that reads the
                                 intensities back): I at each vertex -> colour buffer; other
                                 Gouraud objects are lit in vs_gouraud (VERTEX_LIGHTING)
    compute  cs_shade_faces      per flat object: I at each face centroid -> colour buffer
    render   vs_/fs_background (with an environment background), then
             vs_/fs_phong | vs_/fs_gouraud | vs_/fs_flat, depth-tested, into rgba32float
             (rgba16float with MSAA: rgba32float is not multisample-resolvable on lavapipe)
    or, with shadows where every object is Phong and a pixel has one sample (the deferred
    shadows, Pipelines.deferred_shadows; encode_deferred_shading), in place of the two above:
    render   A: vs_phong / fs_phong_gbuffer: each pixel's shading inputs (P, N, shadow face)
    compute  cs_shadow_list, cs_shadow_cast (per shadowed light): V_l at those pixels
    render   B: vs_/fs_background, then vs_/fs_phong with V_l read, depth "equal" + stencil
    render   vs_/fs_copy_depth (a frame that reads its depth back, no visibility pass)
    render   vs_/fs_visibility (on request, and under MSAA for depth) into rgba32uint:
             object, face, barycentrics
    copy     colour -> the target's staging buffer, in the same submission (gpu/readback.py);
             depth and visibility textures -> buffers (rows padded to 256 bytes) -> NumPy

Each pass function takes the frame's (object, slot, mesh buffers) triples, the renderer's
:class:`~wgpu_illum.gpu.pipelines.Pipelines` and
:class:`~wgpu_illum.gpu.resources.GpuResources`, and the :class:`Timestamps` of a timed frame.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core.constants import WORKGROUP_SIZE_2D, workgroups
from wgpu_illum.gpu import bindings
from wgpu_illum.gpu.context import Context
from wgpu_illum.gpu.pipelines import Pipelines, gpu_lights, vertex_attributes
from wgpu_illum.gpu.resources import GpuResources
from wgpu_illum.gpu.targets import DEFERRED_DEPTH_FORMAT, VIS_FORMAT
from wgpu_illum.plan.frame import FramePlan


class Timestamps:
    """Timestamp queries around each pass of a frame (a renderer keeps one, made on its first
    timed frame): ``start()`` per frame, ``writes(name)`` per pass, ``resolve`` into the
    encoder, ``read`` after the submission."""

    QUERIES = 10         # begin and end of at most five passes

    def __init__(self, ctx: Context):
        S = ctx.wgpu.BufferUsage
        self.query_set = ctx.device.create_query_set(type="timestamp", count=self.QUERIES)
        self.buffer = ctx.buffer(size=8 * self.QUERIES, usage=S.QUERY_RESOLVE | S.COPY_SRC)
        self.names: list = []

    def start(self) -> "Timestamps":
        self.names = []
        return self

    def writes(self, name: str) -> dict:
        """The timestamp_writes of the pass ``name`` (the next two queries)."""
        k = len(self.names)
        self.names.append(name)
        return {"query_set": self.query_set, "beginning_of_pass_write_index": 2 * k,
                "end_of_pass_write_index": 2 * k + 1}

    def resolve(self, encoder) -> None:
        encoder.resolve_query_set(self.query_set, 0, 2 * len(self.names), self.buffer, 0)

    def read(self, ctx: Context) -> dict:
        """Per pass name, its GPU milliseconds."""
        t = np.frombuffer(ctx.read_buffer(self.buffer, 16 * len(self.names)), dtype=np.uint64)
        return {n: float(t[2 * k + 1] - t[2 * k]) * 1e-6 for k, n in enumerate(self.names)}


def _writes(stamps: Timestamps | None, name: str):
    return None if stamps is None else stamps.writes(name)


def _bind_rays(p, pipeline, feats, rays) -> None:
    """Group 2, the scene's shadow rays (gpu/shadows.py ShadowScene), for a pass with RAYCAST."""
    if "RAYCAST" in feats:
        p.set_bind_group(2, rays.group(pipeline, feats))


def encode_compute(encoder, pipes: Pipelines, res: GpuResources, plan: FramePlan, objs, stamps=None,
                   rays=None, vertex_colors: bool = False) -> None:
    """1. Per-vertex (Gouraud) and per-face (flat) shading in compute, into the objects' colour
    buffers; no pass at all without such an object.  Gouraud objects lit in the vertex stage
    (Pipelines.lit_in_vertex_stage) are left out unless ``vertex_colors`` (the frame reads the
    intensities back).  ``rays``: the ShadowScene of a plan with shadows."""
    compute = [(o, s, m) for o, s, m in objs if o.shading in ("gouraud", "flat")
               and not pipes.lit_in_vertex_stage(o, plan, vertex_colors)]
    if not compute:
        return
    cp = encoder.begin_compute_pass(label="shade vertices/faces", timestamp_writes=_writes(stamps, "compute"))
    for obj, slot, mesh in compute:
        pipeline, feats = pipes.compute(obj, plan)
        cp.set_pipeline(pipeline)
        cp.set_bind_group(0, res.frame_group(pipeline, feats))
        cp.set_bind_group(1, res.object_group(pipeline, feats, obj, slot, mesh, "cs_shade_mesh.wgsl"))
        _bind_rays(cp, pipeline, feats, rays)
        n = obj.mesh.positions.shape[0] if obj.shading == "gouraud" else obj.mesh.faces.shape[0]
        cp.dispatch_workgroups(workgroups(n))
    cp.end()


def encode_shading(encoder, pipes: Pipelines, res: GpuResources, plan: FramePlan, objs, target: dict,
                   stamps=None, rays=None, vertex_colors: bool = False) -> None:
    """2. The shading render pass: the background, then every object front to back, into the
    target's colour (resolved from its multisampled colour under MSAA) and depth.
    ``vertex_colors``: as encode_compute."""
    fmt, samples = target["format"], plan.samples
    color_att = {"clear_value": tuple(float(x) for x in plan.background), "load_op": "clear", "store_op": "store"}
    if samples > 1:
        color_att.update(view=target["msaa"].create_view(), resolve_target=target["color"].create_view(),
                         store_op="discard")
        depth_view = target["msaa_depth"].create_view()
    else:
        color_att["view"] = target["color"].create_view()
        depth_view = target["depth"].create_view()
    # front to back (by eye-space depth of the object's origin): early depth test saves shading
    draw_order = sorted(objs, key=lambda o: -o[0].model_view[2, 3])
    rp = encoder.begin_render_pass(
        color_attachments=[color_att], timestamp_writes=_writes(stamps, "render"),
        depth_stencil_attachment={"view": depth_view, "depth_clear_value": 1.0, "depth_load_op": "clear",
                                  "depth_store_op": "store"})
    if plan.background_env is not None:
        pipeline = pipes.background(fmt, samples)
        rp.set_pipeline(pipeline)
        rp.set_bind_group(0, res.background_group(pipeline, plan.background_env))
        rp.draw(3)
    for obj, slot, mesh in draw_order:
        pipeline, feats = pipes.render(obj.shading, obj.specular_model, plan, fmt, samples, obj, obj.cull_back,
                                       vertex_colors)
        rp.set_pipeline(pipeline)
        rp.set_bind_group(0, res.frame_group(pipeline, feats))
        rp.set_bind_group(1, res.object_group(pipeline, feats, obj, slot, mesh, "render_mesh.wgsl"))
        _bind_rays(rp, pipeline, feats, rays)
        for k, name in enumerate(vertex_attributes(feats)):
            rp.set_vertex_buffer(k, mesh[name])
        if obj.shading == "flat":
            rp.draw(mesh["n_indices"])
        else:
            rp.set_index_buffer(mesh["indices"], "uint32")
            rp.draw_indexed(mesh["n_indices"])
    rp.end()


def encode_deferred_shading(encoder, pipes: Pipelines, res: GpuResources, plan: FramePlan, objs, target: dict,
                            stamps=None, rays=None, copy_depth: bool = False) -> None:
    """2, with the shadow rays deferred (Pipelines.deferred_shadows: every object Phong, one
    sample a pixel): in place of encode_shading, four passes into the target's colour and its
    deferred textures (RenderTargets.deferred), the depth in target["ds"]:

    A. every object, in encode_shading's order, depth "less": fs_phong_gbuffer writes the shading
       inputs fs_phong would shade with (P, N after bump mapping, the shadow face and its flag,
       the object id) and stencil 1; so each pixel holds the first drawn of the fragments at the
       least depth, the one fs_phong's pass would have kept;
    C1. cs_shadow_list: per shadowed light, the pixels with a Phong fragment where its diffuse
       or specular term could be > 0, listed (and counted into C2's indirect dispatch);
    C2. cs_shadow_cast, per shadowed light over its list: V_l = shadow_visibility, cast from A's
       inputs at the pixel, into the light's layer of target["shadow_v"];
    B. the background, then every object in the same order with depth "equal" and the stencil
       equal to 1 (then zeroed): only the first fragment at pass A's depth, pass A's own, is
       shaded, by fs_phong with V_l read at its pixel (SHADOW_V_LOOKUP) instead of cast.

    The rasteriser gives both draws of an object the same fragments with the same interpolated
    varyings (the same vertex stage on the same vertices), so pass B shades from the values pass
    A stored, and V_l is what the fragment would have cast: the same image as encode_shading.
    ``copy_depth``: then copy the depth into target["depth"] (copy_depth.wgsl), for its readback."""
    w, h = target["color"].size[:2]
    fmt = target["format"]
    layers = len(plan.lights)
    d = target
    draw_order = sorted(objs, key=lambda o: -o[0].model_view[2, 3])
    ds_view = d["ds"].create_view()

    def pipelines_of(obj, which):
        return pipes.render("phong", obj.specular_model, plan, fmt, 1, obj, obj.cull_back, False, which)

    def draw(rp, obj, slot, mesh, pipeline, feats):
        rp.set_pipeline(pipeline)
        rp.set_bind_group(0, res.frame_group(pipeline, feats))
        rp.set_bind_group(1, res.object_group(pipeline, feats, obj, slot, mesh, "render_mesh.wgsl"))
        for k, name in enumerate(vertex_attributes(feats)):
            rp.set_vertex_buffer(k, mesh[name])
        rp.set_index_buffer(mesh["indices"], "uint32")
        rp.draw_indexed(mesh["n_indices"])

    # A: the shading inputs
    gb = [{"view": d[n].create_view(), "clear_value": (0.0, 0.0, 0.0, 0.0), "load_op": "clear", "store_op": "store"}
          for n in ("gb_position", "gb_normal", "gb_face")]
    rp = encoder.begin_render_pass(
        color_attachments=gb, timestamp_writes=_writes(stamps, "gbuffer"),
        depth_stencil_attachment={"view": ds_view, "depth_clear_value": 1.0, "depth_load_op": "clear",
                                  "depth_store_op": "store", "stencil_clear_value": 0, "stencil_load_op": "clear",
                                  "stencil_store_op": "store"})
    rp.set_stencil_reference(1)
    for obj, slot, mesh in draw_order:
        draw(rp, obj, slot, mesh, *pipelines_of(obj, "gbuffer"))
    rp.end()

    # C1: the rays to cast, listed per light; C2: cast, per light, over its list (indirect)
    queue = res.ctx.queue
    queue.write_buffer(d["shadow_counts"], 0, np.tile(np.array([0, 1, 1, 0], np.uint32), layers).tobytes())
    # the Light records, 24 words a light, then a row with Frame.eye_to_world (column by column)
    rows = np.zeros((layers + 1, 24), np.uint32)
    rows[:layers] = np.ascontiguousarray(gpu_lights(plan)).view(np.uint32).reshape(layers, 24)
    rows[layers, :16] = np.ascontiguousarray(plan.frame["eye_to_world"]).view(np.uint32).reshape(-1)
    queue.write_texture({"texture": d["shadow_lights"]}, rows.tobytes(), {"bytes_per_row": 96, "rows_per_image": layers + 1},
                        (6, layers + 1, 1))
    resources = {"gb_position": d["gb_position"].create_view(), "gb_normal": d["gb_normal"].create_view(),
                 "gb_face": d["gb_face"].create_view(), "shadow_v": d["shadow_v"].create_view(dimension="2d-array"),
                 "shadow_rays": d["shadow_rays"].create_view(dimension="2d-array"),
                 "shadow_rays_in": d["shadow_rays"].create_view(dimension="2d-array"), "shadow_counts": d["shadow_counts"],
                 "shadow_lights": d["shadow_lights"].create_view()}
    cp = encoder.begin_compute_pass(label="shadow ray lists", timestamp_writes=_writes(stamps, "shadow lists"))
    pipeline, feats = pipes.shadow_pixels(plan, "cs_shadow_list")
    cp.set_pipeline(pipeline)
    cp.set_bind_group(0, res.bind(pipeline, 0, "empty", lambda: []))        # no frame uniforms here
    cp.set_bind_group(1, res.bind(pipeline, 1, ("shadow_list", d["deferred_id"]), lambda: bindings.entries(
        "cs_shadow_pixels.wgsl", 1, feats, resources,
        only={"gb_position", "gb_normal", "shadow_rays", "shadow_counts", "shadow_lights"})))
    cp.dispatch_workgroups(workgroups(w, WORKGROUP_SIZE_2D), workgroups(h, WORKGROUP_SIZE_2D))
    cp.end()
    encoder.copy_buffer_to_buffer(d["shadow_counts"], 0, d["shadow_args"], 0, 16 * layers)
    cp = encoder.begin_compute_pass(label="shadow rays", timestamp_writes=_writes(stamps, "shadow cast"))
    for i in range(layers):
        if not plan.lights["shadow_samples"][i]:
            continue
        pipeline, feats = pipes.shadow_pixels(plan, "cs_shadow_cast", i)
        cp.set_pipeline(pipeline)
        cp.set_bind_group(0, res.bind(pipeline, 0, "empty", lambda: []))
        cp.set_bind_group(1, res.bind(pipeline, 1, ("shadow_cast", d["deferred_id"]), lambda: bindings.entries(
            "cs_shadow_pixels.wgsl", 1, feats, resources, only=set(resources) - {"shadow_rays"})))
        cp.set_bind_group(2, rays.group(pipeline, feats))
        cp.dispatch_workgroups_indirect(d["shadow_args"], 16 * i)
    cp.end()

    # B: shading, V_l read back
    color_att = {"view": target["color"].create_view(), "clear_value": tuple(float(x) for x in plan.background),
                 "load_op": "clear", "store_op": "store"}
    rp = encoder.begin_render_pass(
        color_attachments=[color_att], timestamp_writes=_writes(stamps, "render"),
        depth_stencil_attachment={"view": ds_view, "depth_load_op": "load", "depth_store_op": "store",
                                  "stencil_load_op": "load", "stencil_store_op": "store"})
    rp.set_stencil_reference(1)
    if plan.background_env is not None:
        pipeline = pipes.background(fmt, 1, DEFERRED_DEPTH_FORMAT)
        rp.set_pipeline(pipeline)
        rp.set_bind_group(0, res.background_group(pipeline, plan.background_env))
        rp.draw(3)
    for obj, slot, mesh in draw_order:
        b, b_feats = pipelines_of(obj, "shade")
        rp.set_pipeline(b)
        rp.set_bind_group(2, res.bind(b, 2, ("shadow_v_in", d["deferred_id"]), lambda: bindings.set_entries(
            "shadow_lookup", b_feats, {"shadow_v_in": d["shadow_v"].create_view(dimension="2d-array")})))
        draw(rp, obj, slot, mesh, b, b_feats)
    rp.end()

    if copy_depth:      # the depth into the frame's own target, for its readback
        pipeline = pipes.copy_depth()
        rp = encoder.begin_render_pass(color_attachments=[], depth_stencil_attachment={
            "view": target["depth"].create_view(), "depth_clear_value": 1.0, "depth_load_op": "clear",
            "depth_store_op": "store"})
        rp.set_pipeline(pipeline)
        rp.set_bind_group(0, res.bind(pipeline, 0, ("copy_depth", d["deferred_id"]), lambda: bindings.set_entries(
            "copy_depth", (), {"depth_src": d["ds"].create_view(format="depth32float", aspect="depth-only")})))
        rp.draw(3)
        rp.end()


def encode_visibility(encoder, pipes: Pipelines, res: GpuResources, plan: FramePlan, objs, target: dict,
                      stamps=None) -> None:
    """3. The visibility pass into the target's "vis" texture and its single-sample depth (also
    the depth source under MSAA)."""
    rp = encoder.begin_render_pass(
        color_attachments=[{"view": target["vis"].create_view(), "clear_value": (0, 0, 0, 0),
                            "load_op": "clear", "store_op": "store"}], timestamp_writes=_writes(stamps, "visibility"),
        depth_stencil_attachment={"view": target["depth"].create_view(), "depth_clear_value": 1.0,
                                  "depth_load_op": "clear", "depth_store_op": "store"})
    for obj, slot, mesh in objs:
        pipeline, feats = pipes.render("visibility", "", plan, VIS_FORMAT, 1, cull=obj.cull_back)
        rp.set_pipeline(pipeline)
        rp.set_bind_group(0, res.frame_group(pipeline, feats))
        rp.set_bind_group(1, res.object_group(pipeline, feats, obj, slot, mesh, "render_mesh.wgsl"))
        rp.draw(mesh["n_indices"])
    rp.end()


def encode_frame(encoder, pipes: Pipelines, res: GpuResources, plan: FramePlan, objs, target: dict,
                 stamps: Timestamps | None = None, rays=None, vertex_colors: bool = False,
                 deferred: bool = False, copy_depth: bool = False) -> None:
    """Every pass of the frame, in order (the visibility pass where the target has its texture),
    and the timestamps' resolve.  ``rays``: the ShadowScene (gpu/shadows.py) of a plan with
    shadows, bound to the passes compiled with RAYCAST.  ``vertex_colors``: the frame reads the
    compute pass's intensities back, so every Gouraud object is lit there.  ``deferred``: the
    shadow rays in a compute pass (encode_deferred_shading; Pipelines.deferred_shadows, the
    target's deferred textures made), the frame's depth then in target["ds"], and with
    ``copy_depth`` (the frame reads its depth back) in target["depth"] too (or the visibility
    pass's there, as in encode_shading's frames)."""
    if deferred:
        encode_deferred_shading(encoder, pipes, res, plan, objs, target, stamps, rays, copy_depth and "vis" not in target)
    else:
        encode_compute(encoder, pipes, res, plan, objs, stamps, rays, vertex_colors)
        encode_shading(encoder, pipes, res, plan, objs, target, stamps, rays, vertex_colors)
    if "vis" in target:
        encode_visibility(encoder, pipes, res, plan, objs, target, stamps)
    if stamps is not None:
        stamps.resolve(encoder)
