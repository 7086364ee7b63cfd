"""Textures on the GPU: upload, mip levels built on the GPU, filtered lookups, cube maps.

A texture is rgba32float with a full mip chain, level k+1 made from level k by ``cs_downsample``
(wgsl/cs_mipmap.wgsl); lookups filter explicitly (wgsl/textures.wgsl).  Level 0 is uploaded from
the image as stored (8-bit, 16-bit, half), converted to float32 band by band on the way.  Decoding image files is
:mod:`wgpu_illum.images.read`'s.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core.texels import level_size, mip_count
from wgpu_illum.core.constants import WORKGROUP_SIZE_2D, workgroups
from wgpu_illum.core.enums import FILTERS, WRAP_MODES
from wgpu_illum.gpu import bindings


# Level 0 is uploaded in bands of rows of at most this many float32 bytes, each converted from the
# stored texels (images.read.Texels.rows) just before its write and flushed with a submit, so that
# neither a float copy of the image nor the queue's staging copies of it exist at once.
UPLOAD_BAND_BYTES = 16 << 20


class GpuTexture:
    """An rgba32float texture with mip levels (built on the GPU), from linear float32 RGBA or from
    an image as stored (images.read.Texels: anything with ``shape`` and ``rows(y0, y1)``)."""

    def __init__(self, ctx, image, mipmaps: bool = True, label: str = "texture"):
        wgpu = ctx.wgpu
        T = wgpu.TextureUsage
        self.ctx = ctx
        h, w = image.shape[:2]
        self.size = (w, h)
        self.levels = mip_count(w, h) if mipmaps else 1
        self.image = image if hasattr(image, "rows") else np.ascontiguousarray(image, dtype=np.float32)
        self.texture = ctx.device.create_texture(size=(w, h, 1), format="rgba32float", mip_level_count=self.levels,
                                                 usage=T.TEXTURE_BINDING | T.STORAGE_BINDING | T.COPY_DST | T.COPY_SRC,
                                                 label=label)
        ctx.counters["textures"] += 1
        band = max(1, UPLOAD_BAND_BYTES // (16 * w))
        for y in range(0, h, band):
            rows = self._rows(y, min(h, y + band))
            ctx.queue.write_texture({"texture": self.texture, "mip_level": 0, "origin": (0, y, 0)}, rows,
                                    {"offset": 0, "bytes_per_row": 16 * w, "rows_per_image": rows.shape[0]},
                                    (w, rows.shape[0], 1))
            if h > band:
                ctx.queue.submit([])         # the queue's staging copy of this band is released
        if self.levels > 1:
            self._build_mips()
        self.view = self.texture.create_view()

    def _rows(self, y0: int, y1: int) -> np.ndarray:
        im = self.image
        return np.ascontiguousarray(im.rows(y0, y1) if hasattr(im, "rows") else im[y0:y1])

    @property
    def level0(self) -> np.ndarray:
        """Level 0 as linear float32 RGBA (on the CPU; decoded from the stored texels on demand)."""
        return self._rows(0, self.size[1])

    def _build_mips(self):
        ctx = self.ctx
        module, _ = ctx.shader("cs_mipmap.wgsl", ())
        pipeline = ctx.pipeline(("cs_downsample",), lambda: ctx.device.create_compute_pipeline(
            layout="auto", compute={"module": module, "entry_point": "cs_downsample"}))
        enc = ctx.device.create_command_encoder(label="mipmaps")
        w, h = self.size
        for k in range(1, self.levels):
            src = self.texture.create_view(base_mip_level=k - 1, mip_level_count=1)
            dst = self.texture.create_view(base_mip_level=k, mip_level_count=1)
            bg = ctx.device.create_bind_group(layout=pipeline.get_bind_group_layout(0), entries=bindings.entries(
                "cs_mipmap.wgsl", 0, (), {"src": src, "dst": dst}))
            dw, dh = level_size(w, h, k)
            cp = enc.begin_compute_pass()
            cp.set_pipeline(pipeline)
            cp.set_bind_group(0, bg)
            cp.dispatch_workgroups(workgroups(dw, WORKGROUP_SIZE_2D), workgroups(dh, WORKGROUP_SIZE_2D))
            cp.end()
        ctx.checked("building mip levels", lambda: ctx.queue.submit([enc.finish()]))

    def read_level(self, k: int) -> np.ndarray:
        w, h = level_size(*self.size, k)
        bpr = (16 * w + 255) // 256 * 256
        raw = self.ctx.queue.read_texture({"texture": self.texture, "mip_level": k, "origin": (0, 0, 0)},
                                          {"offset": 0, "bytes_per_row": bpr, "rows_per_image": h}, (w, h, 1))
        a = np.frombuffer(raw, np.uint8).reshape(h, bpr)[:, : 16 * w]
        return np.ascontiguousarray(a).view(np.float32).reshape(h, w, 4)

    def destroy(self):
        self.texture.destroy()


def sample_gpu(tex: GpuTexture, uv: np.ndarray, lod: np.ndarray | None = None, filter: str = "bilinear",
               wrap=("repeat", "repeat")) -> np.ndarray:
    """Run cs_sample_texture on (n, 2) uv (and (n,) lod for trilinear): (n, 4) float32."""
    ctx = tex.ctx
    S = ctx.wgpu.BufferUsage
    n = len(uv)
    q = np.zeros((n, 4), np.float32)
    q[:, :2] = uv
    if lod is not None:
        q[:, 2] = lod
    consts = {"WRAP_U": WRAP_MODES[wrap[0]], "WRAP_V": WRAP_MODES[wrap[1]],
              "FILTER": FILTERS[filter]}
    module, _ = ctx.shader("cs_sample_texture.wgsl", ())
    key = ("cs_sample_texture", tuple(sorted(consts.items())))
    pipeline = ctx.pipeline(key, lambda: ctx.device.create_compute_pipeline(
        layout="auto", compute={"module": module, "entry_point": "cs_sample_texture", "constants": consts}))
    qb = ctx.buffer(q, S.STORAGE)
    ob = ctx.buffer(size=16 * n, usage=S.STORAGE | S.COPY_SRC)
    bg = ctx.device.create_bind_group(layout=pipeline.get_bind_group_layout(0), entries=bindings.entries(
        "cs_sample_texture.wgsl", 0, (), {"tex": tex.view, "queries": {"buffer": qb, "size": 16 * n},
                                          "results": {"buffer": ob, "size": 16 * n}}))
    ctx.run_compute(pipeline, [bg], workgroups(n), "sampling a texture (cs_sample_texture)")
    out = np.frombuffer(ctx.read_buffer(ob, 16 * n), np.float32).reshape(n, 4).copy()
    qb.destroy()
    ob.destroy()
    return out


class GpuCube:
    """A cube map as a 6-layer rgba32float texture_2d_array (+X, -X, +Y, -Y, +Z, -Z), from six
    square face images of one size or from an equirectangular image converted on the GPU
    (wgsl/cs_equirect_to_cube.wgsl)."""

    def __init__(self, ctx, faces: np.ndarray | None = None, equirect: np.ndarray | None = None, size: int = 256):
        T = ctx.wgpu.TextureUsage
        self.ctx = ctx
        n = faces.shape[1] if faces is not None else int(size)
        self.n = n
        self.texture = ctx.device.create_texture(size=(n, n, 6), format="rgba32float",
                                                 usage=T.TEXTURE_BINDING | T.STORAGE_BINDING | T.COPY_DST | T.COPY_SRC,
                                                 label="cube map")
        ctx.counters["textures"] += 1
        if faces is not None:
            data = np.ascontiguousarray(faces, np.float32)
            ctx.queue.write_texture({"texture": self.texture, "mip_level": 0, "origin": (0, 0, 0)}, data.tobytes(),
                                    {"offset": 0, "bytes_per_row": 16 * n, "rows_per_image": n}, (n, n, 6))
        else:
            self._from_equirect(np.ascontiguousarray(equirect, np.float32))
        self.view = self.texture.create_view(dimension="2d-array")

    def _from_equirect(self, img):
        ctx = self.ctx
        h, w = img.shape[:2]
        src = ctx.device.create_texture(size=(w, h, 1), format="rgba32float",
                                        usage=ctx.wgpu.TextureUsage.TEXTURE_BINDING | ctx.wgpu.TextureUsage.COPY_DST)
        ctx.queue.write_texture({"texture": src, "mip_level": 0, "origin": (0, 0, 0)}, img.tobytes(),
                                {"offset": 0, "bytes_per_row": 16 * w, "rows_per_image": h}, (w, h, 1))
        module, _ = ctx.shader("cs_equirect_to_cube.wgsl", ())
        pipeline = ctx.pipeline(("cs_equirect_to_cube",), lambda: ctx.device.create_compute_pipeline(
            layout="auto", compute={"module": module, "entry_point": "cs_equirect_to_cube"}))
        bg = ctx.device.create_bind_group(layout=pipeline.get_bind_group_layout(0), entries=bindings.entries(
            "cs_equirect_to_cube.wgsl", 0, (), {"src": src.create_view(),
                                                "dst": self.texture.create_view(dimension="2d-array")}))
        ctx.run_compute(pipeline, [bg], (workgroups(self.n, WORKGROUP_SIZE_2D),) * 2 + (6,),
                        "converting an equirectangular image to a cube map")
        src.destroy()

    def read(self) -> np.ndarray:
        n = self.n
        bpr = (16 * n + 255) // 256 * 256
        raw = self.ctx.queue.read_texture({"texture": self.texture, "mip_level": 0, "origin": (0, 0, 0)},
                                          {"offset": 0, "bytes_per_row": bpr, "rows_per_image": n}, (n, n, 6))
        a = np.frombuffer(raw, np.uint8).reshape(6, n, bpr)[:, :, : 16 * n]
        return np.ascontiguousarray(a).view(np.float32).reshape(6, n, n, 4)
