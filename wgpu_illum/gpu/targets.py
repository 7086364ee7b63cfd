"""Render targets: the formats a frame draws into and the textures that hold them.

One target set per (size, samples, visibility, format): the colour texture (the MSAA resolve
target under multisampling), the multisampled colour and depth, the single-sample depth, the
visibility texture on request, and the colour readback's persistent staging buffer (made on
first use, destroyed with the target).  A renderer re-used at another size or format drops the
old set, so it keeps only the current ones.
"""

from __future__ import annotations

import itertools

from wgpu_illum.gpu.context import Context
from wgpu_illum.gpu.readback import stage_buffer

COLOR_FORMAT = "rgba32float"
MSAA_COLOR_FORMAT = "rgba16float"      # rgba32float is not multisample-resolvable on lavapipe
DEPTH_FORMAT = "depth32float"
VIS_FORMAT = "rgba32uint"
# the deferred shadows (gpu/passes.py encode_deferred_shading): pass A's shading inputs, exact
# float32; the depth (as exact as DEPTH_FORMAT) with the stencil that picks pass A's fragment
GBUFFER_FORMAT = "rgba32float"
DEFERRED_DEPTH_FORMAT = "depth32float-stencil8"
SHADOW_V_FORMAT = "r32float"
# a fresh number for every set of deferred textures made (RenderTargets.deferred: "deferred_id"),
# for keying the bind groups that hold them: id() of a destroyed texture may be reused by the next
_DEFERRED_IDS = itertools.count(1)
COLOR_FORMATS = ("rgba32float", "rgba16float", "rgba8unorm")
# render_frame(dtype=...): the element type of RenderResult.color, and the target format each
# non-default one needs (the target's own values, read back without conversion)
COLOR_DTYPES = {"float32": None, "float16": "rgba16float", "uint8": "rgba8unorm"}


def target_bytes(w: int, h: int, samples: int) -> int:
    """What a frame's targets take, for refusing a frame the device cannot hold before allocating."""
    return w * h * (16 if samples == 1 else 8 * samples + 8)


class RenderTargets:
    """The renderer's cached render targets (``cache``: key -> dict of textures and "format")."""

    def __init__(self, ctx: Context):
        self.ctx = ctx
        self.cache: dict = {}

    def get(self, w: int, h: int, samples: int, want_vis: bool, color_format: str | None) -> dict:
        fmt = color_format or COLOR_FORMAT
        if samples > 1 and fmt == "rgba32float":
            fmt = MSAA_COLOR_FORMAT
        key = (w, h, samples, want_vis, fmt)
        if key in self.cache:
            return self.cache[key]
        T = self.ctx.wgpu.TextureUsage
        device = self.ctx.device
        t = {"format": fmt}
        t["color"] = device.create_texture(size=(w, h, 1), format=fmt, usage=T.RENDER_ATTACHMENT | T.COPY_SRC)
        if samples > 1:
            t["msaa"] = device.create_texture(size=(w, h, 1), format=fmt, sample_count=samples,
                                              usage=T.RENDER_ATTACHMENT)
            t["msaa_depth"] = device.create_texture(size=(w, h, 1), format=DEPTH_FORMAT,
                                                    sample_count=samples, usage=T.RENDER_ATTACHMENT)
        t["depth"] = device.create_texture(size=(w, h, 1), format=DEPTH_FORMAT,
                                           usage=T.RENDER_ATTACHMENT | T.COPY_SRC)
        if want_vis:
            t["vis"] = device.create_texture(size=(w, h, 1), format=VIS_FORMAT,
                                             usage=T.RENDER_ATTACHMENT | T.COPY_SRC)
        for k, tex in t.items():
            if k != "format":
                self.ctx.track_texture(tex)       # counters and memory (bytes)
        # drop targets of other sizes (a renderer re-used at many sizes keeps only the current ones)
        for k in [k for k in self.cache if k[:3] != key[:3] or k[4] != key[4]]:
            for name, tex in self.cache.pop(k).items():
                if name not in ("format", "deferred_id"):
                    tex.destroy()
        self.cache[key] = t
        return t

    def deferred(self, target: dict, w: int, h: int, layers: int) -> dict:
        """The deferred shadows' textures of a (single-sample) target, made on first use and
        destroyed with it: "gb_position", "gb_normal", "gb_face" (pass A's GBUFFER_FORMAT targets),
        "ds" (its DEFERRED_DEPTH_FORMAT depth and stencil, kept by pass B), "shadow_v" (V_l,
        ``layers`` layers: one per fixed light slot), "shadow_rays" and "shadow_counts" (per slot
        the pixels to cast from, and pass C2's dispatch size and the count; "shadow_args" their
        copy for the indirect dispatch), "shadow_lights" (the frame's Light records as texels);
        "deferred_id": a number new with each of these sets, for the bind groups' keys."""
        T = self.ctx.wgpu.TextureUsage
        device = self.ctx.device
        if "ds" not in target:
            for name in ("gb_position", "gb_normal", "gb_face"):
                target[name] = device.create_texture(size=(w, h, 1), format=GBUFFER_FORMAT,
                                                     usage=T.RENDER_ATTACHMENT | T.TEXTURE_BINDING)
            target["ds"] = device.create_texture(size=(w, h, 1), format=DEFERRED_DEPTH_FORMAT,
                                                 usage=T.RENDER_ATTACHMENT | T.TEXTURE_BINDING)
            for name in ("gb_position", "gb_normal", "gb_face", "ds"):
                self.ctx.track_texture(target[name])
            target["deferred_id"] = next(_DEFERRED_IDS)
        if "shadow_v" not in target or target["shadow_v"].size[2] != layers:
            target["deferred_id"] = next(_DEFERRED_IDS)
            for name in ("shadow_v", "shadow_rays", "shadow_counts", "shadow_args", "shadow_lights"):
                if name in target:
                    target.pop(name).destroy()
            target["shadow_v"] = device.create_texture(size=(w, h, layers), format=SHADOW_V_FORMAT,
                                                       usage=T.STORAGE_BINDING | T.TEXTURE_BINDING)
            self.ctx.track_texture(target["shadow_v"])
            S = self.ctx.wgpu.BufferUsage
            target["shadow_rays"] = device.create_texture(size=(w, h, layers), format="r32uint",
                                                          usage=T.STORAGE_BINDING | T.TEXTURE_BINDING)
            self.ctx.track_texture(target["shadow_rays"])
            target["shadow_counts"] = self.ctx.buffer(size=16 * layers, usage=S.STORAGE | S.COPY_SRC | S.COPY_DST,
                                                      label="shadow ray counts")
            # their copy that pass C2's dispatch takes (a buffer bound as storage in a dispatch
            # cannot be its indirect argument too)
            target["shadow_lights"] = device.create_texture(size=(6, layers + 1, 1), format="rgba32uint",
                                                            usage=T.TEXTURE_BINDING | T.COPY_DST)
            target["shadow_args"] = self.ctx.buffer(size=16 * layers, usage=S.INDIRECT | S.COPY_DST,
                                                    label="shadow ray dispatch")
        return target

    def color_stage(self, target: dict, w: int, h: int):
        """The target's persistent staging buffer for the colour readback (made with the target,
        destroyed with it)."""
        if "stage" not in target:
            target["stage"] = stage_buffer(self.ctx, target["format"], w, h)
        return target["stage"]

    def __len__(self) -> int:
        return len(self.cache)
