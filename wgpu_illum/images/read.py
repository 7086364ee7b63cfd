"""Texture images on the CPU: loading (OpenImageIO), colour spaces, cube-map layouts.

Images are decoded at the precision the file stores (:class:`Texels`), with the file's channel
count (1 grey, 2 grey + alpha, 3 RGB, 4 RGBA): 8- and 16-bit integer files stay integer codes,
with a table of their linear float32 values (sRGB through the IEC 61966-2-1 curve, computed once
per code in float64 exactly as a per-texel decode would), half-float EXRs stay half, float files
float32.  The GPU keeps level 0 in that form too (:mod:`wgpu_illum.gpu.textures`: the shader maps
a code through the table and expands grey), after which the CPU copy is released and decoded
again only if something asks for it (``Texels.release``).  ``Texels.rows`` gives linear float32
RGBA rows on demand (the twin's view).  Before any texel is decoded the header is checked: the
size, the channel count and the memory the image needs (:func:`decode_bytes`, against
:func:`image_budget`); after decoding, the texel range of the map kind (:data:`TEXEL_RANGES`).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from wgpu_illum.core.enums import COLORSPACES
from wgpu_illum.core.errors import InputError
from wgpu_illum.core.texels import gpu_channels, mip_bytes, mip_half
from wgpu_illum.images.codec import c_stderr_captured, check_regular_file
from wgpu_illum.images.color import srgb_to_linear

LINEAR_EXTENSIONS = {".exr", ".hdr", ".pfm"}

# The memory one image may take, every copy counted (decode_bytes), in MiB; the environment
# variable overrides it.  2048 admits an 8192x8192 RGBA8 texture (256 MiB of codes on the CPU until
# the upload, 256 MiB of level 0 and 171 MiB of f16 mip levels on the GPU, which on lavapipe is host
# memory: 683 MiB) and a 4096 cube from an equirectangular image (1536 MiB); a 16384x16384 RGBA8
# PNG (2731 MiB) is refused from its header, a 16384x16384 grey one (683 MiB) is not.
IMAGE_BUDGET_ENV = "WGPU_ILLUM_IMAGE_BUDGET_MIB"
IMAGE_BUDGET_MIB = 2048
# GPU bytes per level-0 texel of a map uploaded from float32 RGBA (load_image's arrays): rgba32float
# with a full mip chain (4/3 of level 0; an upper bound for the maps uploaded without mip levels).
GPU_BYTES_PER_TEXEL = 16 * 4 / 3

# The texels each map kind accepts (every channel), so that the output stays finite.  With every
# scene cap at its maximum (docs/scene-format.md "Limits": k_d, k_s <= 1e9, a light's colour x
# intensity <= 1e18, f_rad <= 1e6 (core.constants.ATTEN_DENOM_MIN), 1024 lights) the diffuse and
# the specular sums are each <= 1024 x 1e9 x 1e18 x 1e6 = 1.02e36; a base texel t multiplies the
# diffuse (and ambient) sum, so t x 1.02e36 + 1.02e36 + ... stays below f32's 3.4e38 for t <= 330:
# base textures take [0, 256].  Light maps and environments are radiances: [0, 1e9], the cap of
# every colour and intensity (scene.declaration.MAX_RADIANCE).  Heights (bump and displacement
# maps) may be negative: [-1e6, 1e6], the range of their `scale`, keeps a displacement
# (scale x height <= 1e12) far inside f32 and a bump's perturbed normal normalisable.
TEXEL_RANGES = {"texture": (0.0, 256.0), "lightmap": (0.0, 1e9), "env": (0.0, 1e9), "height": (-1e6, 1e6)}
TEXEL_WHAT = {"texture": "base texture", "lightmap": "light map", "env": "environment map",
              "height": "bump or displacement map"}
_STORED = {"uint8": np.uint8, "uint16": np.uint16, "half": np.float16}
_BAND_BYTES = 16 << 20            # float64 rows decoded at a time for an sRGB float image
_READ_BAND_BYTES = 2 << 20        # texels read from the file at a time
# A base texture of at least this many bytes is not held between the checks and the upload: the
# GPU upload reads the file again, band by band (Texels.bands), so that its texels never exist
# whole on the CPU and on the GPU (host memory on lavapipe, where wgpu also clears the whole of
# level 0 at its first band's write) at once.
_STREAM_MIN_BYTES = 16 << 20


def image_budget() -> tuple[int, str]:
    """(bytes, where the value came from) of the per-image memory budget."""
    raw = os.environ.get(IMAGE_BUDGET_ENV)
    if raw is None:
        return IMAGE_BUDGET_MIB << 20, "the default"
    try:
        mib = float(raw)
    except ValueError:
        mib = -1.0
    if not (mib > 0 and np.isfinite(mib)):
        raise InputError(IMAGE_BUDGET_ENV, None, f"must be a positive number of MiB (got {raw!r})")
    return int(mib * (1 << 20)), IMAGE_BUDGET_ENV


def decode_bytes(w: int, h: int, nc: int, itemsize: int, compact: bool, extra: int = 0) -> int:
    """The memory an image takes, every stage that holds a copy: OpenImageIO's read (nc channels
    as stored: the Texels themselves); kept compact (a base texture, gpu/textures.py), level 0 on
    the GPU at the stored precision and the mip levels 1.. (float32, or f16 for large textures:
    core/texels.py mip_half), else the linear float32 RGBA copy (load_image) and its rgba32float
    texture with a full mip chain (an upper bound for light, bump and displacement maps: they keep
    the file's channels, plan/assets.py); plus ``extra`` (an environment's cube)."""
    if compact:
        g = gpu_channels(nc)
        return w * h * (nc + g) * itemsize + mip_bytes(w, h, g, 2 if mip_half(w, h, g) else 4) + extra
    return int(w * h * (nc * itemsize + 16 + GPU_BYTES_PER_TEXEL)) + extra


class Texels:
    """An image as stored: (h, w, nc) ``data`` (uint8, uint16, float16 or float32; nc the file's
    channel count) and, for integer data, ``lut``: (2, 2^bits) float32 linear values of each code,
    colour and alpha.  With ``reload`` (a function that decodes the file again), :meth:`release`
    frees the data once the GPU holds it; the next read of ``data`` decodes it again."""

    def __init__(self, data: np.ndarray, lut: np.ndarray | None = None, reload=None, stream=None):
        self._data = data
        self.lut = lut
        self._reload = reload
        self._stream = stream            # () -> (y0, rows) bands read from the file again
        self.shape = data.shape
        self.dtype = data.dtype

    @property
    def data(self) -> np.ndarray:
        if self._data is None:
            self._data = self._reload()
        return self._data

    @property
    def nbytes(self) -> int:
        return int(np.prod(self.shape)) * self.dtype.itemsize

    @property
    def channels(self) -> int:
        return self.shape[2]

    @property
    def released(self) -> bool:
        return self._data is None

    def pin(self) -> "Texels":
        """Keep the CPU copy for good (its file is gone: release() then frees nothing, and nothing
        is read from the file again)."""
        self.data
        self._reload = self._stream = None
        return self

    def release(self) -> None:
        """Drop the CPU copy (when it can be decoded again)."""
        if self._reload is not None:
            self._data = None

    def bands(self, rows: int):
        """(y0, texels (n, w, nc) as stored) in bands of about ``rows`` rows: of ``data`` where it
        is held, else read from the file again band by band (never whole)."""
        if self._data is None and self._stream is not None:
            yield from self._stream()
            return
        d = self.data
        for y in range(0, d.shape[0], rows):
            yield y, d[y:y + rows]

    @property
    def colour_max(self) -> float:
        """The largest linear colour value (grey or R, G, B), computed once."""
        if getattr(self, "_colour_max", None) is None:
            top = self.colour_codes().max()
            self._colour_max = float(top if self.lut is None else self.lut[0][int(top)])
        return self._colour_max

    def colour_codes(self) -> np.ndarray:
        """The colour channels of ``data`` (grey or RGB; no alpha)."""
        return self.data[..., :1] if self.channels < 3 else self.data[..., :3]

    def rows(self, y0: int, y1: int) -> np.ndarray:
        """Rows [y0, y1) as linear float32 RGBA: grey to RGB, alpha 1 where the file has none."""
        d = self.data[y0:y1]
        nc = d.shape[2]
        out = np.empty(d.shape[:2] + (4,), np.float32)
        colour = d[..., :1] if nc < 3 else d[..., :3]
        out[..., :3] = colour if self.lut is None else self.lut[0][colour]
        if nc in (2, 4):
            a = d[..., nc - 1]
            out[..., 3] = a if self.lut is None else self.lut[1][a]
        else:
            out[..., 3] = 1.0
        return out

    def values(self) -> np.ndarray:
        """The whole image as linear float32 with its own channels (codes through the table: the
        colour entries for grey and R, G, B, the alpha ones for alpha)."""
        d = self.data
        if self.lut is None:
            return d.astype(np.float32)
        nc = d.shape[2]
        alpha = {2: 1, 4: 3}.get(nc)
        out = np.empty(d.shape, np.float32)
        for c in range(nc):
            out[..., c] = self.lut[1 if c == alpha else 0][d[..., c]]
        return out

    def linear(self) -> np.ndarray:
        """The whole image as linear float32 RGBA (what load_image returns)."""
        return self.rows(0, self.shape[0])

    def astype(self, dtype) -> np.ndarray:
        return self.linear().astype(dtype, copy=False)

    def __array__(self, dtype=None, copy=None):
        a = self.linear()
        return a if dtype is None else a.astype(dtype, copy=False)


def _stored_format(oiio, spec) -> str:
    """The OpenImageIO type name the texels are read as: uint8, uint16 and half as stored,
    anything else as float."""
    return {oiio.UINT8: "uint8", oiio.UINT16: "uint16", oiio.HALF: "half"}.get(spec.format.basetype, "float")


def _decode(oiio, p: Path, src, field, max_size: int, compact: bool, extra: int):
    """(texels as stored, spec, stored format) of the file's first subimage, its size, channel
    count and memory checked from the header before any texel is decoded."""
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
        fmt = _stored_format(oiio, spec)
        need = decode_bytes(w, h, nc, np.dtype(_STORED.get(fmt, np.float32)).itemsize, compact, extra)
        budget, origin = image_budget()
        if need > budget:
            raise InputError(src, field, f"image {p.name} is {w}x{h}: decoding needs {-(-need >> 20)} MiB, over "
                             f"the budget of {budget >> 20} MiB ({origin}; raise it with {IMAGE_BUDGET_ENV}=<MiB>)")
        return _read_texels(oiio, inp, spec, fmt, p, src, field), spec, fmt
    finally:
        inp.close()


def _read_texels(oiio, inp, spec, fmt: str, p: Path, src, field) -> np.ndarray:
    """(h, w, nc) texels as stored, in one copy: a scanline file is read in bands of rows into the
    array (a whole-image read holds OpenImageIO's buffer and the array at once: 2x, measured on an
    8192^2 PNG); a tiled one whole."""
    w, h, nc = spec.width, spec.height, spec.nchannels
    if spec.tile_width:
        data = inp.read_image(0, 0, 0, nc, fmt)
        if data is None:
            raise _read_failed(oiio, inp, p, src, field)
        return np.asarray(data).reshape(h, w, nc)
    out = np.empty((h, w, nc), _STORED.get(fmt, np.float32))
    for y, rows in _scanline_bands(oiio, inp, spec, fmt, p, src, field):
        out[y:y + len(rows)] = rows
    return out


def _read_failed(oiio, inp, p: Path, src, field) -> InputError:
    err = inp.geterror() or oiio.geterror()
    return InputError(src, field, f"image {p.name} is truncated or corrupt: {(err or 'read failed').splitlines()[0]}")


def _scanline_bands(oiio, inp, spec, fmt: str, p: Path, src, field):
    """(y0, rows (n, w, nc) as stored) of a scanline file, in bands of _READ_BAND_BYTES."""
    w, h, nc = spec.width, spec.height, spec.nchannels
    band = max(1, _READ_BAND_BYTES // (w * nc * np.dtype(_STORED.get(fmt, np.float32)).itemsize))
    for y in range(0, h, band):
        with c_stderr_captured():
            rows = inp.read_scanlines(0, 0, y, min(h, y + band), 0, 0, nc, fmt)
        if rows is None:
            raise _read_failed(oiio, inp, p, src, field)
        yield y, np.asarray(rows).reshape(-1, w, nc)


def _streamed(path: Path, fmt: str, srgb: bool, src, field, shape: tuple, kind: str):
    """The texels of a scanline file as _scanline_bands gives them, read again (sRGB float
    colour decoded band by band): Texels.bands of a released image.  The file may have changed
    since it was checked: it must still be a regular file of the same size, channels and format,
    and float texels are checked again band by band (finite, within TEXEL_RANGES[kind]), so what
    reaches the GPU always passed the checks (InputError otherwise)."""
    import OpenImageIO as oiio
    check_regular_file(path, src, field)
    cfg = oiio.ImageSpec()
    cfg.attribute("oiio:UnassociatedAlpha", 1)
    with c_stderr_captured():
        inp = oiio.ImageInput.open(str(path), cfg)
    if inp is None:
        raise InputError(src, field, f"cannot read image {path}: {oiio.geterror().splitlines()[0] or 'unknown format'}")
    try:
        spec = inp.spec()
        if (spec.height, spec.width, spec.nchannels) != shape or _stored_format(oiio, spec) != fmt or spec.tile_width:
            raise InputError(src, field, f"image {path.name} changed while it was being read ({shape[1]}x{shape[0]}, "
                             f"{shape[2]} channels, {fmt} when checked); nothing of it was used")
        lo_ok, hi_ok = TEXEL_RANGES[kind]
        for y, rows in _scanline_bands(oiio, inp, spec, fmt, path, src, field):
            if fmt not in ("uint8", "uint16"):
                rows = _srgb_decoded(rows) if srgb else rows
                lo, hi = rows.min(), rows.max()            # (NaN propagates: the test below fails)
                if not (lo >= lo_ok and hi <= hi_ok):
                    raise InputError(src, field, f"image {path.name} changed while it was being read: texels in "
                                     f"[{_num(float(lo))}, {_num(float(hi))}] now; {TEXEL_WHAT[kind]} texels must be "
                                     f"in [{_num(lo_ok)}, {_num(hi_ok)}]")
            yield y, rows
    finally:
        inp.close()


_TABLES: dict = {}


def code_table(fmt: str, srgb: bool) -> np.ndarray:
    """(2, 2^bits) float32: the linear colour and the alpha of every code of an integer format,
    each exactly what decoding a texel of that code gives: OpenImageIO's own conversion to float
    (it is not u / 255 rounded), then in float64 the sRGB curve (colour only), then float32."""
    key = (fmt, srgb)
    if key not in _TABLES:
        import OpenImageIO as oiio
        n = 1 << (8 * np.dtype(_STORED[fmt]).itemsize)
        buf = oiio.ImageBuf(oiio.ImageSpec(n, 1, 1, fmt))
        buf.set_pixels(oiio.ROI(0, n, 0, 1, 0, 1, 0, 1), np.arange(n, dtype=_STORED[fmt]).reshape(1, n, 1))
        v = np.asarray(buf.get_pixels(oiio.FLOAT), np.float64).ravel()
        colour = srgb_to_linear(np.clip(v, 0, 1)) if srgb else v
        _TABLES[key] = np.stack([colour, v]).astype(np.float32)
    return _TABLES[key]


def _srgb_decoded(d: np.ndarray) -> np.ndarray:
    """Float texels (h, w, nc) with their colour channels (grey or RGB) decoded from sRGB (clipped
    to [0, 1], the curve in float64), in bands of rows so the float64 temporaries stay small;
    float32."""
    out = d if d.dtype == np.float32 else d.astype(np.float32)
    c = 1 if d.shape[2] < 3 else 3
    band = max(1, _BAND_BYTES // (d.shape[1] * c * 8))
    for y in range(0, d.shape[0], band):
        out[y:y + band, :, :c] = srgb_to_linear(np.clip(d[y:y + band, :, :c].astype(np.float64), 0, 1))
    return out


def _check_range(tex: Texels, kind: str, name: str, src, field) -> None:
    """InputError unless every texel is within TEXEL_RANGES[kind]."""
    lo_ok, hi_ok = TEXEL_RANGES[kind]
    vals = tex.lut if tex.lut is not None else tex.data
    lo, hi = float(vals.min()), float(vals.max())
    if lo < lo_ok or hi > hi_ok:
        raise InputError(src, field, f"image {name} has texels in [{_num(lo)}, {_num(hi)}]; {TEXEL_WHAT[kind]} "
                         f"texels must be in [{_num(lo_ok)}, {_num(hi_ok)}] (the range that keeps the output finite)")


def _num(x: float) -> str:
    """1e+09 as 1e9, 0.5 as 0.5."""
    return f"{x:.6g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


def decode_image(path, colorspace: str = "auto", *, source=None, field=None, max_size: int = 16384,
                 kind: str = "texture", compact: bool = True, extra_bytes: int = 0, keep: bool = False) -> Texels:
    """The image as stored (:class:`Texels`).  InputError (naming ``source`` and ``field``) for a
    missing, unreadable, truncated or oversized file, an unsupported channel count, more memory
    than the budget (``compact``: no float copy is made; ``extra_bytes``: what a derived texture
    adds), NaN or Inf texels, or texels outside TEXEL_RANGES[kind].  A compact scanline image of
    _STREAM_MIN_BYTES or more is released once checked (its largest colour kept), unless ``keep``:
    its upload reads the file again band by band, ``data`` decodes it again whole."""
    import OpenImageIO as oiio
    p = Path(path)
    src = source or str(p)
    if colorspace not in COLORSPACES:
        raise InputError(src, field, f"colorspace must be one of {', '.join(COLORSPACES)} (got {colorspace!r})")
    check_regular_file(p, src, field)
    with c_stderr_captured():                        # libpng's own error lines stay off stderr
        data, spec, fmt = _decode(oiio, p, src, field, max_size, compact, extra_bytes)
    cs = str(spec.getattribute("oiio:ColorSpace") or "").lower()
    is_int = spec.format.basetype in (oiio.UINT8, oiio.UINT16, oiio.INT8, oiio.INT16)
    if colorspace == "auto":
        srgb = ("srgb" in cs) or (is_int and p.suffix.lower() not in LINEAR_EXTENSIONS and "lin" not in cs)
    else:
        srgb = colorspace == "srgb"
    def reload():
        return decode_image(path, colorspace, source=source, field=field, max_size=max_size, kind=kind,
                            compact=compact, extra_bytes=extra_bytes, keep=True).data
    shape = data.shape
    stream = None if spec.tile_width else (lambda: _streamed(p, fmt, srgb, src, field, shape, kind))
    if fmt in ("uint8", "uint16"):
        tex = Texels(data, code_table(fmt, srgb), reload, stream)
    else:
        if not (np.isfinite(data.min()) and np.isfinite(data.max())):     # (min and max propagate NaN)
            raise InputError(src, field, f"image {p.name} holds NaN or Inf texels")
        tex = Texels(_srgb_decoded(data) if srgb else data, None, reload, stream)
    del data
    _check_range(tex, kind, p.name, src, field)
    if compact and not keep and stream is not None and tex.nbytes >= _STREAM_MIN_BYTES:
        tex.colour_max                   # (kept: the plan checks it every frame)
        tex.release()
    return tex


def load_image(path, colorspace: str = "auto", *, source=None, field=None, max_size: int = 16384,
               kind: str = "texture", extra_bytes: int = 0) -> np.ndarray:
    """(H, W, 4) float32 linear RGBA: :func:`decode_image`'s texels, decoded (the budget counts
    the float copy)."""
    return decode_image(path, colorspace, source=source, field=field, max_size=max_size, kind=kind,
                        compact=False, extra_bytes=extra_bytes).linear()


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



def cube_bytes(n: int) -> int:
    """GPU bytes of an n x n cube map (six rgba32float layers, no mip levels)."""
    return 6 * n * n * 16


def cube_paths(env, scene, field: str) -> list:
    """The resolved files of an EnvMap: six faces, a cross or an equirectangular image."""
    if env.faces:
        return [scene.resolve_path(f, field=f"{field}.faces[{k}]") for k, f in enumerate(env.faces)]
    if getattr(env, "cross", None) is not None:
        return [scene.resolve_path(env.cross, field=f"{field}.cross")]
    return [scene.resolve_path(env.equirect, field=f"{field}.equirect")]


def cube_key(env, scene, field: str) -> tuple:
    """What defines an EnvMap's cube: its files and colour space, and for an equirectangular
    image the cube's size (materials with equal keys share one conversion and one GPU cube)."""
    paths = tuple(str(p) for p in cube_paths(env, scene, field))
    if env.faces:
        return ("cube",) + paths + (env.colorspace,)
    if getattr(env, "cross", None) is not None:
        return ("cross",) + paths + (env.colorspace,)
    return ("equirect",) + paths + (env.colorspace, int(env.size))

def load_cube(env, scene, field: str, max_size: int = 16384):
    """(key, faces (6, n, n, 4) | None, equirect (h, w, 4) | None) of an EnvMap, checked before GPU
    work (environment texels: TEXEL_RANGES["env"]; the budget counts the cube an equirectangular
    image becomes)."""
    src = scene.source or "<scene>"
    if env.faces:
        if len(env.faces) != 6:
            raise InputError(src, f"{field}.faces", f"must list 6 images +X, -X, +Y, -Y, +Z, -Z (got {len(env.faces)})")
        imgs = []
        for k, f in enumerate(env.faces):
            p = scene.resolve_path(f, field=f"{field}.faces[{k}]")
            imgs.append(load_image(p, env.colorspace, source=src, field=f"{field}.faces[{k}]", max_size=max_size,
                                   kind="env"))
        shapes = {im.shape[:2] for im in imgs}
        if len(shapes) != 1 or imgs[0].shape[0] != imgs[0].shape[1]:
            raise InputError(src, f"{field}.faces", "cube faces must be square and all the same size "
                             f"(got {', '.join(f'{s[1]}x{s[0]}' for s in (im.shape[:2] for im in imgs))})")
        return cube_key(env, scene, field), np.stack(imgs), None
    if getattr(env, "cross", None) is not None:
        p = scene.resolve_path(env.cross, field=f"{field}.cross")
        img = load_image(p, env.colorspace, source=src, field=f"{field}.cross", max_size=max_size, kind="env")
        return cube_key(env, scene, field), cross_to_faces(img, src, f"{field}.cross"), None
    p = scene.resolve_path(env.equirect, field=f"{field}.equirect")
    img = load_image(p, env.colorspace, source=src, field=f"{field}.equirect", max_size=max_size, kind="env",
                     extra_bytes=cube_bytes(int(env.size)))
    return cube_key(env, scene, field), None, img
