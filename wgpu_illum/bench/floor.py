"""The fill-rate floor: a constant-colour pass of the same geometry plus the renderer's own
readback, in raw wgpu (the cheapest frame a renderer of this scene could draw)."""

from __future__ import annotations

import numpy as np


FLOOR_WGSL = """
struct U { mvp: mat4x4f, color: vec4f }
@group(0) @binding(0) var<uniform> u: U;

@vertex
fn vs_main(@location(0) p: vec3f) -> @builtin(position) vec4f {
    return u.mvp * vec4f(p, 1.0);
}

@fragment
fn fs_main() -> @location(0) vec4f {
    return u.color;
}
"""


class FillFloor:
    """The cheapest frame of the same geometry: depth-tested, constant colour, the same target
    format and the same readback into NumPy as the renderer.  Vertex + index buffers (the
    conventional fast path), one uniform (MVP, colour) per object, front to back."""

    def __init__(self, ctx, scene, color_format: str = "rgba32float"):
        from wgpu_illum.plan.assets import AssetCache
        from wgpu_illum.plan.frame import make_plan
        from wgpu_illum.gpu.readback import stage_buffer
        self.ctx = ctx
        wgpu = ctx.wgpu
        device = ctx.device
        plan = make_plan(scene, AssetCache())
        self.w, self.h = plan.width, plan.height
        self.format = color_format
        module = device.create_shader_module(code=FLOOR_WGSL, label="fill floor")

        def pipeline(cull):
            return device.create_render_pipeline(
                layout="auto",
                vertex={"module": module, "entry_point": "vs_main",
                        "buffers": [{"array_stride": 12, "step_mode": "vertex",
                                     "attributes": [{"format": "float32x3", "offset": 0, "shader_location": 0}]}]},
                primitive={"topology": "triangle-list", "cull_mode": "back" if cull else "none", "front_face": "ccw"},
                depth_stencil={"format": "depth32float", "depth_write_enabled": True, "depth_compare": "less"},
                multisample={"count": 1},
                fragment={"module": module, "entry_point": "fs_main", "targets": [{"format": color_format}]},
            )
        # the same faces as the renderer draws: back faces culled where it culls them (plan.cull_back)
        self.pipelines = {False: pipeline(False), True: pipeline(True)}
        B = wgpu.BufferUsage
        self.draws = []
        for obj in sorted(plan.objects, key=lambda o: -o.model_view[2, 3]):
            mvp = (plan.projection @ obj.model_view).astype(np.float32)
            u = np.zeros(20, np.float32)
            u[:16] = mvp.T.ravel()                      # column-major for WGSL
            u[16:] = (0.5, 0.5, 0.5, 1.0)
            ubuf = device.create_buffer_with_data(data=u.tobytes(), usage=B.UNIFORM)
            vbuf = device.create_buffer_with_data(data=np.ascontiguousarray(obj.mesh.positions, np.float32).tobytes(),
                                                  usage=B.VERTEX)
            ibuf = device.create_buffer_with_data(data=np.ascontiguousarray(obj.mesh.faces, np.uint32).tobytes(),
                                                  usage=B.INDEX)
            pipe = self.pipelines[bool(obj.cull_back)]
            bg = device.create_bind_group(layout=pipe.get_bind_group_layout(0),
                                          entries=[{"binding": 0, "resource": {"buffer": ubuf}}])
            self.draws.append((pipe, vbuf, ibuf, int(obj.mesh.faces.size), bg))
        T = wgpu.TextureUsage
        self.color = device.create_texture(size=(self.w, self.h, 1), format=color_format,
                                           usage=T.RENDER_ATTACHMENT | T.COPY_SRC)
        self.stage = stage_buffer(ctx, color_format, self.w, self.h)    # the renderer's readback path
        self.depth = device.create_texture(size=(self.w, self.h, 1), format="depth32float", usage=T.RENDER_ATTACHMENT)
        self.query = None
        if "timestamp-query" in ctx.features:
            self.query = (device.create_query_set(type="timestamp", count=2),
                          device.create_buffer(size=16, usage=B.QUERY_RESOLVE | B.COPY_SRC))

    def frame(self, gpu_timing: bool = False, dtype: str = "float32"):
        """One frame: (image as ``dtype``, as Renderer.render_frame(dtype=), GPU ms or None)."""
        from wgpu_illum.gpu.readback import copy_to_stage, read_stage
        device, queue = self.ctx.device, self.ctx.queue
        enc = device.create_command_encoder(label="fill floor")
        ts = None
        if gpu_timing and self.query is not None:
            ts = {"query_set": self.query[0], "beginning_of_pass_write_index": 0, "end_of_pass_write_index": 1}
        rp = enc.begin_render_pass(
            color_attachments=[{"view": self.color.create_view(), "clear_value": (0, 0, 0, 1), "load_op": "clear",
                                "store_op": "store"}],
            depth_stencil_attachment={"view": self.depth.create_view(), "depth_clear_value": 1.0,
                                      "depth_load_op": "clear", "depth_store_op": "store"},
            timestamp_writes=ts)
        for pipe, vbuf, ibuf, n, bg in self.draws:
            rp.set_pipeline(pipe)
            rp.set_bind_group(0, bg)
            rp.set_vertex_buffer(0, vbuf)
            rp.set_index_buffer(ibuf, "uint32")
            rp.draw_indexed(n)
        rp.end()
        if ts is not None:
            enc.resolve_query_set(self.query[0], 0, 2, self.query[1], 0)
        copy_to_stage(enc, self.color, self.stage, self.format, self.w, self.h)
        queue.submit([enc.finish()])
        img = read_stage(self.ctx, self.stage, self.format, self.w, self.h, dtype)
        gpu_ms = None
        if ts is not None:
            t = np.frombuffer(queue.read_buffer(self.query[1], 0, 16), dtype=np.uint64)
            gpu_ms = float(t[1] - t[0]) * 1e-6
        return img, gpu_ms
