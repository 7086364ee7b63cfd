"""Texture images: loading (OpenImageIO), colour spaces, GPU upload with mip levels built on the GPU.

Images are decoded to linear float on the CPU: 8- and 16-bit PNG/JPEG (and anything whose
metadata says sRGB) through the IEC 61966-2-1 curve, EXR and HDR as stored (linear).  The size and
channel count are checked from the header, before any pixel is decoded or memory allocated.  On
the GPU a texture is rgba32float with a full mip chain, level k+1 made from level k by
``cs_downsample`` (wgsl/cs_mipmap.wgsl); lookups filter explicitly (wgsl/textures.wgsl).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import InputError
from .reference import texture as tref

COLORSPACES = ("auto", "srgb", "linear")
LINEAR_EXTENSIONS = {".exr", ".hdr", ".pfm"}


def load_image(path, colorspace: str = "auto", *, source=None, field=None, max_size: int = 16384) -> np.ndarray:
    """(H, W, 4) float32 linear RGBA.  InputError (naming ``source`` and ``field``) for a missing,
    unreadable, truncated or oversized file, or an unsupported channel count."""
    import OpenImageIO as oiio
    from .output import srgb_to_linear
    p = Path(path)
    src = source or str(p)
    if colorspace not in COLORSPACES:
        raise InputError(src, field, f"colorspace must be one of {', '.join(COLORSPACES)} (got {colorspace!r})")
    if not p.is_file():
        raise InputError(src, field, f"image file not found: {p}")
    cfg = oiio.ImageSpec()
    cfg.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(str(p), cfg)
    if inp is None:
        err = oiio.geterror()                       # (reading it clears it)
        raise InputError(src, field, f"cannot read image {p}: {err.splitlines()[0] if err else 'unknown format'}")
    try:
        spec = inp.spec()
        w, h, nc = spec.width, spec.height, spec.nchannels
        if not (1 <= w <= max_size and 1 <= h <= max_size):
            raise InputError(src, field, f"image {p.name} is {w}x{h}; each side must be in [1, {max_size}] "
                                         "(the device's maximum texture size)")
        if nc not in (1, 2, 3, 4):
            raise InputError(src, field, f"image {p.name} has {nc} channels; 1 (grey), 2 (grey+alpha), 3 (RGB) or 4 (RGBA) supported")
        data = inp.read_image(0, 0, 0, nc, "float")
        if data is None:
            err = inp.geterror() or oiio.geterror()
            raise InputError(src, field, f"image {p.name} is truncated or corrupt: {(err or 'read failed').splitlines()[0]}")
        cs = str(spec.getattribute("oiio:ColorSpace") or "").lower()
        is_int = spec.format.basetype in (oiio.UINT8, oiio.UINT16, oiio.INT8, oiio.INT16)
    finally:
        inp.close()
    img = np.asarray(data, dtype=np.float64).reshape(h, w, nc)
    if not np.isfinite(img).all():
        raise InputError(src, field, f"image {p.name} holds NaN or Inf texels")
    if colorspace == "auto":
        srgb = ("srgb" in cs) or (is_int and p.suffix.lower() not in LINEAR_EXTENSIONS and "lin" not in cs)
    else:
        srgb = colorspace == "srgb"
    rgba = np.ones((h, w, 4))
    if nc in (1, 2):
        rgba[..., :3] = img[..., :1]
        if nc == 2:
            rgba[..., 3] = img[..., 1]
    else:
        rgba[..., :3] = img[..., :3]
        if nc == 4:
            rgba[..., 3] = img[..., 3]
    if srgb:
        rgba[..., :3] = srgb_to_linear(np.clip(rgba[..., :3], 0, 1))
    return rgba.astype(np.float32)


class GpuTexture:
    """An rgba32float texture with mip levels (built on the GPU) and its CPU copy of level 0."""

    def __init__(self, ctx, rgba: np.ndarray, mipmaps: bool = True, label: str = "texture"):
        wgpu = ctx.wgpu
        T = wgpu.TextureUsage
        self.ctx = ctx
        h, w = rgba.shape[:2]
        self.size = (w, h)
        self.levels = tref.mip_count(w, h) if mipmaps else 1
        self.level0 = np.ascontiguousarray(rgba, dtype=np.float32)
        self.texture = ctx.device.create_texture(size=(w, h, 1), format="rgba32float", mip_level_count=self.levels,
                                                 usage=T.TEXTURE_BINDING | T.STORAGE_BINDING | T.COPY_DST | T.COPY_SRC,
                                                 label=label)
        ctx.counters["textures"] += 1
        ctx.queue.write_texture({"texture": self.texture, "mip_level": 0, "origin": (0, 0, 0)}, self.level0.tobytes(),
                                {"offset": 0, "bytes_per_row": 16 * w, "rows_per_image": h}, (w, h, 1))
        if self.levels > 1:
            self._build_mips()
        self.view = self.texture.create_view()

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
            bg = ctx.device.create_bind_group(layout=pipeline.get_bind_group_layout(0), entries=[
                {"binding": 0, "resource": src}, {"binding": 1, "resource": dst}])
            dw, dh = tref.level_size(w, h, k)
            cp = enc.begin_compute_pass()
            cp.set_pipeline(pipeline)
            cp.set_bind_group(0, bg)
            cp.dispatch_workgroups((dw + 7) // 8, (dh + 7) // 8)
            cp.end()
        ctx.checked("building mip levels", lambda: ctx.queue.submit([enc.finish()]))

    def read_level(self, k: int) -> np.ndarray:
        w, h = tref.level_size(*self.size, k)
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
    consts = {"WRAP_U": tref.WRAP_MODES[wrap[0]], "WRAP_V": tref.WRAP_MODES[wrap[1]],
              "FILTER": {"nearest": 0, "bilinear": 1, "trilinear": 2}[filter]}
    module, _ = ctx.shader("cs_sample_texture.wgsl", ())
    key = ("cs_sample_texture", tuple(sorted(consts.items())))
    pipeline = ctx.pipeline(key, lambda: ctx.device.create_compute_pipeline(
        layout="auto", compute={"module": module, "entry_point": "cs_sample_texture", "constants": consts}))
    qb = ctx.buffer(q, S.STORAGE)
    ob = ctx.buffer(size=16 * n, usage=S.STORAGE | S.COPY_SRC)
    bg = ctx.device.create_bind_group(layout=pipeline.get_bind_group_layout(0), entries=[
        {"binding": 0, "resource": tex.view}, {"binding": 1, "resource": {"buffer": qb, "size": 16 * n}},
        {"binding": 2, "resource": {"buffer": ob, "size": 16 * n}}])
    ctx.run_compute(pipeline, [bg], (n + 63) // 64, "sampling a texture (cs_sample_texture)")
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
        bg = ctx.device.create_bind_group(layout=pipeline.get_bind_group_layout(0), entries=[
            {"binding": 0, "resource": src.create_view()},
            {"binding": 1, "resource": self.texture.create_view(dimension="2d-array")}])
        ctx.run_compute(pipeline, [bg], ((self.n + 7) // 8, (self.n + 7) // 8, 6),
                        "converting an equirectangular image to a cube map")
        src.destroy()

    def read(self) -> np.ndarray:
        n = self.n
        bpr = (16 * n + 255) // 256 * 256
        raw = self.ctx.queue.read_texture({"texture": self.texture, "mip_level": 0, "origin": (0, 0, 0)},
                                          {"offset": 0, "bytes_per_row": bpr, "rows_per_image": n}, (n, n, 6))
        a = np.frombuffer(raw, np.uint8).reshape(6, n, bpr)[:, :, : 16 * n]
        return np.ascontiguousarray(a).view(np.float32).reshape(6, n, n, 4)


# Cross layouts, in face-size cells (column, row); each cell holds the face as the face table
# sees it (s right, t down), except the vertical cross's -Z, stored rotated by 180 degrees.
CROSS_H = {0: (2, 1), 1: (0, 1), 2: (1, 0), 3: (1, 2), 4: (1, 1), 5: (3, 1)}      # 4 x 3 cells
CROSS_V = {0: (2, 1), 1: (0, 1), 2: (1, 0), 3: (1, 2), 4: (1, 1), 5: (1, 3)}      # 3 x 4 cells


def cross_to_faces(img: np.ndarray, source=None, field=None) -> np.ndarray:
    """(6, n, n, 4) faces of a horizontal (4:3) or vertical (3:4) cross image."""
    h, w = img.shape[:2]
    if w * 3 == h * 4 and w % 4 == 0:
        n, layout_, vertical = w // 4, CROSS_H, False
    elif h * 3 == w * 4 and w % 3 == 0:
        n, layout_, vertical = w // 3, CROSS_V, True
    else:
        raise InputError(source, field, f"a cube cross must be 4:3 (horizontal) or 3:4 (vertical) with square "
                         f"cells (got {w}x{h})")
    faces = np.stack([img[r * n:(r + 1) * n, c * n:(c + 1) * n] for c, r in (layout_[k] for k in range(6))])
    if vertical:
        faces[5] = faces[5][::-1, ::-1]
    return faces


def faces_to_cross(faces: np.ndarray, vertical: bool = False) -> np.ndarray:
    """The inverse of cross_to_faces (empty cells black): for tests and tools."""
    n = faces.shape[1]
    lay = CROSS_V if vertical else CROSS_H
    w, h = (3 * n, 4 * n) if vertical else (4 * n, 3 * n)
    out = np.zeros((h, w, faces.shape[3]), faces.dtype)
    for k, (c, r) in lay.items():
        f = faces[k][::-1, ::-1] if (vertical and k == 5) else faces[k]
        out[r * n:(r + 1) * n, c * n:(c + 1) * n] = f
    return out


def load_cube(env, scene, field: str, max_size: int = 16384):
    """(key, faces (6, n, n, 4) | None, equirect (h, w, 4) | None) of an EnvMap, checked before GPU work."""
    src = scene.source or "<scene>"
    if env.faces:
        if len(env.faces) != 6:
            raise InputError(src, f"{field}.faces", f"must list 6 images +X, -X, +Y, -Y, +Z, -Z (got {len(env.faces)})")
        imgs = []
        for k, f in enumerate(env.faces):
            p = scene.resolve_path(f, field=f"{field}.faces[{k}]")
            imgs.append(load_image(p, env.colorspace, source=src, field=f"{field}.faces[{k}]", max_size=max_size))
        shapes = {im.shape[:2] for im in imgs}
        if len(shapes) != 1 or imgs[0].shape[0] != imgs[0].shape[1]:
            raise InputError(src, f"{field}.faces", "cube faces must be square and all the same size "
                             f"(got {', '.join(f'{s[1]}x{s[0]}' for s in (im.shape[:2] for im in imgs))})")
        key = ("cube",) + tuple(str(scene.resolve_path(f)) for f in env.faces) + (env.colorspace,)
        return key, np.stack(imgs), None
    if getattr(env, "cross", None) is not None:
        p = scene.resolve_path(env.cross, field=f"{field}.cross")
        img = load_image(p, env.colorspace, source=src, field=f"{field}.cross", max_size=max_size)
        return ("cross", str(p), env.colorspace), cross_to_faces(img, src, f"{field}.cross"), None
    p = scene.resolve_path(env.equirect, field=f"{field}.equirect")
    img = load_image(p, env.colorspace, source=src, field=f"{field}.equirect", max_size=max_size)
    return ("equirect", str(p), env.colorspace, int(env.size)), None, img
