"""Render targets: the formats a frame draws into and the textures that hold them.

One target set per (size, samples, visibility, format): the colour texture (the MSAA resolve
target under multisampling), the multisampled colour and depth, the single-sample depth, the
visibility texture on request, and the colour readback's persistent staging buffer (made on
first use, destroyed with the target).  A renderer re-used at another size or format drops the
old set, so it keeps only the current ones.
"""

from __future__ import annotations

from wgpu_illum.gpu.context import Context
from wgpu_illum.gpu.readback import stage_buffer

COLOR_FORMAT = "rgba32float"
MSAA_COLOR_FORMAT = "rgba16float"      # rgba32float is not multisample-resolvable on lavapipe
DEPTH_FORMAT = "depth32float"
VIS_FORMAT = "rgba32uint"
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
                if name != "format":
                    tex.destroy()
        self.cache[key] = t
        return t

    def color_stage(self, target: dict, w: int, h: int):
        """The target's persistent staging buffer for the colour readback (made with the target,
        destroyed with it)."""
        if "stage" not in target:
            target["stage"] = stage_buffer(self.ctx, target["format"], w, h)
        return target["stage"]

    def __len__(self) -> int:
        return len(self.cache)
