"""Textures on the GPU: upload, mip levels built on the GPU, filtered lookups, cube maps.

Level 0 of a texture keeps the image as stored (images.read.Texels): 8- and 16-bit integer codes
as r8unorm.. / r16unorm.. (the shader maps each code through the file's table, a storage buffer:
wgsl/textures.wgsl texel_value), half as r16float.., float as r32float..; with the file's channel
count, except RGB, which becomes RGBA (no 3-channel formats).  Its texel format word (``fmt``,
core/constants.py TEXEL_*) tells the shader how to decode and expand it.  Mip levels 1.. are a
second texture with the image's channels (r32float for grey), level k+1 made from level k by
``cs_downsample`` (wgsl/cs_mipmap.wgsl), level 1 from level 0's decoded values.  They are float32
up to 64 MiB of levels and f16 (rounded to nearest even by the shader) beyond
(core/texels.py mip_half): float32 keeps every small texture's trilinear lookups bit-identical to
the float32 chain before (trilinear is the default filter), f16 halves a large texture's largest
allocation (an 8192^2 grey PNG's render: 347 MiB peak with float32 levels, 307 MiB with f16;
tests/maps/test_image_limits.py).  Once level 0 is on the GPU the CPU copy is released
(Texels.release; decoded again from the file if the twin asks), before the mip levels are built;
a large one (images/read.py _STREAM_MIN_BYTES) is not held at all: its upload reads the file again
band by band (Texels.bands).  Decoding image files is :mod:`wgpu_illum.images.read`'s.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core.texels import gpu_channels, level_size, mip_count, mip_half
from wgpu_illum.core.constants import (TEXEL_CHANNELS, TEXEL_CODES16, TEXEL_CODES_FLOAT, TEXEL_LUT, WORKGROUP_SIZE_2D,
                                       workgroups)
from wgpu_illum.core.enums import FILTERS, WRAP_MODES
from wgpu_illum.gpu import bindings
from wgpu_illum.gpu.context import texture_bytes
from wgpu_illum.images.read import Texels


# Level 0 is uploaded in bands of rows of at most this many bytes (as stored on the GPU), each
# made from the stored texels just before its write and flushed with a submit, so that the
# queue's staging copies of the image never exist at once.
UPLOAD_BAND_BYTES = 4 << 20
_SUFFIX = {1: "r", 2: "rg", 4: "rgba"}
_MIP_FEATURE = {1: "MIP_R", 2: "MIP_RG", 4: None}


def level0_format(dtype, nc: int, norm16: bool) -> tuple[str, int, object]:
    """(WebGPU format, texel format word without TEXEL_LUT, the dtype uploaded) of level 0 for
    stored texels of ``dtype`` with nc channels."""
    g = gpu_channels(nc)
    word = nc - 1
    dtype = np.dtype(dtype)
    if dtype == np.uint8:
        return f"{_SUFFIX[g]}8unorm", word, np.uint8
    if dtype == np.uint16:
        if norm16:
            return f"{_SUFFIX[g]}16unorm", word | TEXEL_CODES16, np.uint16
        return f"{_SUFFIX[g]}32float", word | TEXEL_CODES16 | TEXEL_CODES_FLOAT, np.float32
    if dtype == np.float16:
        return f"{_SUFFIX[g]}16float", word, np.float16
    return f"{_SUFFIX[g]}32float", word, np.float32


class GpuTexture:
    """Level 0 at the stored precision, its code table and its mip levels 1.. (built on the GPU;
    float32, or f16 for a large texture or with ``half_mips``), from an image as stored (images.read.Texels: ``data`` (h, w, nc), ``lut``, ``rows``)
    or from linear float32 (h, w, nc) texels.  ``fmt``: the texel format word the shaders take."""

    def __init__(self, ctx, image, mipmaps: bool = True, label: str = "texture", half_mips: bool | None = None):
        T = ctx.wgpu.TextureUsage
        self.ctx = ctx
        if not hasattr(image, "rows"):
            a = np.ascontiguousarray(image, dtype=np.float32)
            image = Texels(a if a.ndim == 3 else a[..., None])
        self.image = image
        h, w, nc = self.image.shape
        self.size = (w, h)
        self.channels = nc
        self.levels = mip_count(w, h) if mipmaps else 1
        lut = self.image.lut
        fmt, word, self._upload_dtype = level0_format(self.image.dtype, nc, "texture-format16bit-norm" in ctx.features)
        self.format = fmt
        self.fmt = word | (TEXEL_LUT if lut is not None else 0)
        self.texture = ctx.device.create_texture(size=(w, h, 1), format=fmt, mip_level_count=1,
                                                 usage=T.TEXTURE_BINDING | T.COPY_DST | T.COPY_SRC, label=label)
        ctx.track_texture(self.texture)
        self.lut_buffer = None if lut is None else ctx.buffer(np.ascontiguousarray(lut, np.float32).ravel(),
                                                              ctx.wgpu.BufferUsage.STORAGE)
        self._upload()
        self.view = self.texture.create_view()
        if hasattr(self.image, "release"):
            self.image.release()             # the GPU holds level 0 now; decoded again on request
        self.mips = None
        g = gpu_channels(nc)
        # f16 mip levels for a large texture (core/texels.py mip_half; ``half_mips`` overrides);
        # r16float / rg16float storage needs the adapter's own format features, else rgba16float
        self.half_mips = mip_half(w, h, g) if half_mips is None else bool(half_mips)
        narrow = not self.half_mips or "texture-adapter-specific-format-features" in ctx.features
        self.mip_channels = g if narrow else 4
        if self.levels > 1:
            mw, mh = level_size(w, h, 1)
            self.mips = ctx.device.create_texture(size=(mw, mh, 1),
                                                  format=f"{_SUFFIX[self.mip_channels]}{16 if self.half_mips else 32}float",
                                                  mip_level_count=self.levels - 1,
                                                  usage=T.TEXTURE_BINDING | T.STORAGE_BINDING | T.COPY_SRC,
                                                  label=f"{label} (mip levels)")
            ctx.track_texture(self.mips)
            self._build_mips()
        elif mipmaps:                        # a 1x1 image: a stand-in the shaders bind but never read
            self.mips = ctx.device.create_texture(size=(1, 1, 1), format="r32float", usage=T.TEXTURE_BINDING,
                                                  label=f"{label} (no mip levels)")
            ctx.memory.add(self.mips, texture_bytes(self.mips))
        self.mips_view = None if self.mips is None else self.mips.create_view()

    def _upload(self):
        ctx, (w, h) = self.ctx, self.size
        nc = self.channels
        g = gpu_channels(nc)
        isz = np.dtype(self._upload_dtype).itemsize
        band = max(1, UPLOAD_BAND_BYTES // (g * isz * w))
        for y, stored in self.image.bands(band):
            rows = self._stored_rows(stored, g)
            ctx.queue.write_texture({"texture": self.texture, "mip_level": 0, "origin": (0, y, 0)}, rows,
                                    {"offset": 0, "bytes_per_row": g * isz * w, "rows_per_image": rows.shape[0]},
                                    (w, rows.shape[0], 1))
            if h > rows.shape[0]:
                ctx.queue.submit([])         # the queue's staging copy of this band is released

    def _stored_rows(self, d: np.ndarray, g: int) -> np.ndarray:
        """Stored texels (n, w, nc) as level 0 holds them: g channels (RGB padded with a full
        alpha) of the uploaded dtype."""
        if d.shape[2] != g:
            one = np.iinfo(d.dtype).max if d.dtype.kind == "u" else 1
            pad = np.full(d.shape[:2] + (g,), one, d.dtype)
            pad[..., :d.shape[2]] = d
            d = pad
        return np.ascontiguousarray(d, dtype=self._upload_dtype)

    @property
    def level0(self) -> np.ndarray:
        """Level 0 as linear float32 RGBA (on the CPU; decoded from the stored texels on demand)."""
        return np.ascontiguousarray(self.image.rows(0, self.size[1]))

    def _build_mips(self):
        ctx = self.ctx
        enc = ctx.device.create_command_encoder(label="mipmaps")
        w, h = self.size
        mip = _MIP_FEATURE[self.mip_channels]
        for k in range(1, self.levels):
            if k == 1:
                src, src_fmt = self.view, self.fmt
            else:
                src, src_fmt = self.mips.create_view(base_mip_level=k - 2, mip_level_count=1), self.fmt & TEXEL_CHANNELS
            feats = tuple(f for f in (mip, "MIP_F16" if self.half_mips else None,
                                      "TEX_LUT" if src_fmt & TEXEL_LUT else None) if f)
            module, _ = ctx.shader("cs_mipmap.wgsl", feats)
            pipeline = ctx.pipeline(("cs_downsample", feats, src_fmt), lambda: ctx.device.create_compute_pipeline(
                layout="auto", compute={"module": module, "entry_point": "cs_downsample",
                                        "constants": {"SRC_FORMAT": src_fmt}}))
            dst = self.mips.create_view(base_mip_level=k - 1, mip_level_count=1)
            bg = ctx.device.create_bind_group(layout=pipeline.get_bind_group_layout(0), entries=bindings.entries(
                "cs_mipmap.wgsl", 0, feats, {"src": src, "dst": dst, "map_lut": self.lut_buffer}))
            dw, dh = level_size(w, h, k)
            ctx.encode_compute(enc, pipeline, [bg], (workgroups(dw, WORKGROUP_SIZE_2D), workgroups(dh, WORKGROUP_SIZE_2D)))
        ctx.checked("building mip levels", lambda: ctx.queue.submit([enc.finish()]))

    def read_level(self, k: int) -> np.ndarray:
        """Level k read back from the GPU as float32 RGBA, as the shaders see it (level 0's codes
        through the table, grey expanded)."""
        w, h = level_size(*self.size, k)
        g = gpu_channels(self.channels) if k == 0 else self.mip_channels
        dtype = np.dtype(self._upload_dtype if k == 0 else np.float16 if self.half_mips else np.float32)
        texture = self.texture if k == 0 else self.mips
        bpr = (dtype.itemsize * g * w + 255) // 256 * 256
        raw = self.ctx.queue.read_texture({"texture": texture, "mip_level": max(0, k - 1), "origin": (0, 0, 0)},
                                          {"offset": 0, "bytes_per_row": bpr, "rows_per_image": h}, (w, h, 1))
        a = np.frombuffer(raw, np.uint8).reshape(h, bpr)[:, : dtype.itemsize * g * w]
        a = np.ascontiguousarray(a).view(dtype).reshape(h, w, g)[..., :self.channels]
        return Texels(a.astype(np.int64) if k == 0 and self.image.lut is not None else a, self.image.lut if k == 0
                      else None).rows(0, h)

    def destroy(self):
        self.texture.destroy()
        if self.mips is not None:
            self.mips.destroy()
        if self.lut_buffer is not None:
            self.lut_buffer.destroy()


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
              "FILTER": FILTERS[filter], "TEX_FORMAT": tex.fmt}
    feats = ("TEX_LUT",) if tex.fmt & TEXEL_LUT else ()
    module, _ = ctx.shader("cs_sample_texture.wgsl", feats)
    key = ("cs_sample_texture", feats, tuple(sorted(consts.items())))
    pipeline = ctx.pipeline(key, lambda: ctx.device.create_compute_pipeline(
        layout="auto", compute={"module": module, "entry_point": "cs_sample_texture", "constants": consts}))
    qb = ctx.buffer(q, S.STORAGE)
    ob = ctx.buffer(size=16 * n, usage=S.STORAGE | S.COPY_SRC)
    stand_in = None
    if tex.mips_view is None:
        stand_in = ctx.device.create_texture(size=(1, 1, 1), format="r32float", usage=ctx.wgpu.TextureUsage.TEXTURE_BINDING)
        ctx.memory.add(stand_in, texture_bytes(stand_in))
    bg = ctx.device.create_bind_group(layout=pipeline.get_bind_group_layout(0), entries=bindings.entries(
        "cs_sample_texture.wgsl", 0, feats, {
            "tex": tex.view, "tex_mips": tex.mips_view if stand_in is None else stand_in.create_view(),
            "map_lut": tex.lut_buffer, "queries": {"buffer": qb, "size": 16 * n},
            "results": {"buffer": ob, "size": 16 * n}}))
    ctx.run_compute(pipeline, [bg], workgroups(n), "sampling a texture (cs_sample_texture)")
    out = np.frombuffer(ctx.read_buffer(ob, 16 * n), np.float32).reshape(n, 4).copy()
    qb.destroy()
    ob.destroy()
    if stand_in is not None:
        stand_in.destroy()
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
        ctx.track_texture(self.texture)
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
        ctx.memory.add(src, texture_bytes(src))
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
