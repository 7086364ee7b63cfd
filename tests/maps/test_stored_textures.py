"""Textures on the GPU at the stored precision (issue 13 row 7): level 0 keeps the file's codes
and channel count (r8unorm.. for 8-bit, r16unorm.. for 16-bit, r16float.. for half, r32float..
for float; RGB as RGBA), the shader decodes them through the file's table to exactly the float32
texels a float decode gives, mip levels 1.. are float32 with the image's channels and equal to the
chain of the decoded RGBA image, and the CPU copy is released once the GPU holds level 0."""

import numpy as np
import pytest

from wgpu_illum.core.constants import TEXEL_CODES16, TEXEL_CODES_FLOAT, TEXEL_LUT
from wgpu_illum.gpu.textures import GpuTexture, sample_gpu
from wgpu_illum.images import read as R
from wgpu_illum.reference import texture as T

H, W = 19, 23          # odd sizes: 3-tap mip footprints
SUFFIX = {1: "r", 2: "rg", 3: "rgba", 4: "rgba"}


def _texels(dtype: str, nc: int, srgb: bool = True) -> R.Texels:
    """Texels as decode_image makes them: random codes with their table, or half / float data."""
    rng = np.random.default_rng(nc)
    if dtype in ("uint8", "uint16"):
        top = np.iinfo(dtype).max
        codes = rng.integers(0, top + 1, (H, W, nc)).astype(dtype)
        codes[0, 0] = top
        codes[0, 1] = 0
        return R.Texels(codes, R.code_table(dtype, srgb))
    return R.Texels(rng.uniform(0, 4, (H, W, nc)).astype({"half": np.float16, "float": np.float32}[dtype]))


def _centres():
    j, i = np.mgrid[0:H, 0:W]
    return np.stack([(i.ravel() + 0.5) / W, (j.ravel() + 0.5) / H], -1)


@pytest.mark.gpu
@pytest.mark.parametrize("nc", [1, 2, 3, 4])
@pytest.mark.parametrize("dtype,fmt", [("uint8", "8unorm"), ("uint16", "16unorm"), ("half", "16float"),
                                       ("float", "32float")])
def test_level0_is_stored_and_decodes_to_the_float32_texels(ctx, dtype, fmt, nc):
    if dtype == "uint16" and "texture-format16bit-norm" not in ctx.features:
        pytest.skip("no 16-bit norm formats on this adapter (the float-held codes are tested below)")
    t = _texels(dtype, nc)
    want = t.linear()
    g = GpuTexture(ctx, t)
    assert g.format == SUFFIX[nc] + fmt
    assert bool(g.fmt & TEXEL_LUT) == (t.lut is not None) and (g.fmt & 3) == nc - 1
    np.testing.assert_array_equal(g.read_level(0), want)          # the codes, read back and decoded on the CPU
    # the shader's decode (texel_value, texel_rgba): every texel centre, bit for bit
    got = sample_gpu(g, _centres(), None, "nearest", ("clamp", "clamp"))
    np.testing.assert_array_equal(got, want.reshape(-1, 4))
    # mip levels 1..: float32 with the image's channels, equal to those of the decoded RGBA image
    ref = GpuTexture(ctx, want)
    assert g.mips.format == SUFFIX[nc] + "32float" and ref.format == "rgba32float"
    for k in range(1, g.levels):
        np.testing.assert_array_equal(g.read_level(k), ref.read_level(k))
    rng = np.random.default_rng(5)
    uv = rng.uniform(-2, 2, (4000, 2))
    lod = rng.uniform(-1, 6, 4000)
    np.testing.assert_array_equal(sample_gpu(g, uv, lod, "trilinear", ("repeat", "mirror")),
                                  sample_gpu(ref, uv, lod, "trilinear", ("repeat", "mirror")))


@pytest.mark.gpu
def test_16_bit_codes_held_as_floats_without_16_bit_norm_formats(ctx, monkeypatch):
    monkeypatch.setattr(ctx, "features", ctx.features - {"texture-format16bit-norm"})
    t = _texels("uint16", 2)
    g = GpuTexture(ctx, t)
    assert g.format == "rg32float" and g.fmt & TEXEL_CODES16 and g.fmt & TEXEL_CODES_FLOAT
    got = sample_gpu(g, _centres(), None, "nearest", ("clamp", "clamp"))
    np.testing.assert_array_equal(got, t.linear().reshape(-1, 4))


@pytest.mark.parametrize("dtype,nc", [("uint8", 1), ("uint8", 2), ("uint16", 4), ("uint8", 3)])
def test_twin_decode_of_stored_codes(dtype, nc):
    """reference/texture.py texel_value and texel_rgba on unorm codes give the decoded texels."""
    t = _texels(dtype, nc, srgb=False)
    top = np.iinfo(dtype).max
    v = np.zeros((H, W, 4))
    v[..., 3] = 1.0
    v[..., :nc] = t.data / top
    fmt = (nc - 1) | TEXEL_LUT | (TEXEL_CODES16 if dtype == "uint16" else 0)
    np.testing.assert_array_equal(T.texel_rgba(T.texel_value(v, fmt, t.lut), fmt), t.linear())


@pytest.mark.gpu
def test_the_cpu_copy_is_released_after_the_upload(ctx, tmp_path):
    import OpenImageIO as oiio
    codes = np.random.default_rng(3).integers(0, 256, (H, W, 1)).astype(np.uint8)
    out = oiio.ImageOutput.create(str(tmp_path / "g.png"))
    out.open(str(tmp_path / "g.png"), oiio.ImageSpec(W, H, 1, "uint8"))
    out.write_image(codes)
    out.close()
    t = R.decode_image(tmp_path / "g.png")
    assert t.data.shape == (H, W, 1) and t.data.dtype == np.uint8
    want = t.linear()
    g = GpuTexture(ctx, t)
    assert t.released                                  # nothing on the CPU holds the texels now
    np.testing.assert_array_equal(g.level0, want)      # ... and asking for them decodes the file again
    assert not t.released
    # an array handed in by the caller is the caller's: kept
    g2 = GpuTexture(ctx, want.copy())
    assert not g2.image.released


def test_mip_precision_follows_the_size():
    """core/texels.py mip_half: f16 mip levels only where float32 ones would pass 64 MiB."""
    from wgpu_illum.core.texels import mip_half
    assert not mip_half(256, 256, 4) and not mip_half(4096, 4096, 1)      # the example textures; 4096^2 grey
    assert not mip_half(2048, 2048, 4) and mip_half(4096, 4096, 4) and mip_half(8192, 8192, 1)


@pytest.mark.gpu
@pytest.mark.parametrize("nc", [1, 2, 3])
def test_f16_mip_levels_match_the_twin(ctx, nc):
    """f16 levels (forced here on a small texture) against the twin's chain rounded the same way.
    Bound of level k, relative to the largest texel M: each side rounds to the nearest f16
    (2^-11 of the value each), the GPU's box filter errs by 12 eps (tests/maps/test_textures.py),
    and a box filter, a convex combination, passes the level below's difference on unchanged:
    k (2^-10 + 12 eps) M."""
    t = _texels("uint8", nc)
    g = GpuTexture(ctx, t, half_mips=True)
    assert g.mips.format == SUFFIX[nc] + "16float"
    chain = T.mip_chain(t.linear(), half=True)
    m = np.abs(chain[0]).max()
    for k in range(1, g.levels):
        got = g.read_level(k)
        np.testing.assert_array_equal(got, got.astype(np.float16))
        assert np.abs(got - chain[k]).max() <= k * (2.0 ** -10 + 12 * 2.0 ** -23) * m, k


@pytest.mark.gpu
def test_f16_mip_levels_round_to_nearest_even(ctx):
    """The shader rounds (cs_mipmap.wgsl round_f16): lavapipe's own f32 -> f16 store truncates."""
    s = 2.0 ** -10                       # the f16 spacing in [1, 2)
    pairs = [1 + 0.75 * s, 1 + 1.5 * s, 1 + 0.5 * s, 2.0 ** -20 + 2.0 ** -26]
    img = np.repeat(np.array(pairs, np.float32), 2).reshape(1, 8, 1)       # level 1: the four values
    g = GpuTexture(ctx, img, half_mips=True)
    got = g.read_level(1)[0, :, 0]
    want = [1 + s, 1 + 2 * s, 1.0, 2.0 ** -20]
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(T.round_f16(pairs), want)


@pytest.mark.gpu
def test_a_large_texture_is_streamed_from_the_file_to_the_gpu(ctx, tmp_path, monkeypatch):
    """A base texture of 16 MiB or more (16 KiB here, and read bands of 2 KiB) is released once
    checked (its largest colour kept) and its upload reads the file again band by band: the
    texels never exist whole on the CPU and on the GPU at once (a 16384^2 grey PNG's render: 684
    MiB peak with the copy held, 626 without)."""
    import OpenImageIO as oiio
    monkeypatch.setattr(R, "_STREAM_MIN_BYTES", 16 << 10)
    monkeypatch.setattr(R, "_READ_BAND_BYTES", 2 << 10)
    n = 64
    j, i = np.mgrid[0:n, 0:n]
    codes = np.stack([(i + j) % 256, (3 * i) % 256, (5 * j) % 256, (i * j) % 256], -1).astype(np.uint8)
    out = oiio.ImageOutput.create(str(tmp_path / "big.png"))
    out.open(str(tmp_path / "big.png"), oiio.ImageSpec(n, n, 4, "uint8"))
    out.write_image(codes)
    out.close()
    t = R.decode_image(tmp_path / "big.png")
    assert t.released and t.nbytes == 16 << 10
    assert t.colour_max == float(R.code_table("uint8", True)[0][255])
    g = GpuTexture(ctx, t)
    assert t.released                                  # the upload did not decode it whole
    np.testing.assert_array_equal(g.read_level(0), t.linear())       # (t.linear() decodes it again)
    assert not R.decode_image(tmp_path / "big.png", keep=True).released


def _write_float(path, a):
    import OpenImageIO as oiio
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(a.shape[1], a.shape[0], a.shape[2], "float"))
    out.write_image(a)
    out.close()


@pytest.mark.parametrize("swap,message", [("value", "changed while it was being read: texels in"),
                                          ("nan", "changed while it was being read: texels in"),
                                          ("shape", "changed while it was being read (64x64")])
def test_a_file_changed_before_its_streamed_upload_is_refused(tmp_path, monkeypatch, swap, message):
    """A released image is read again at upload: a file swapped in between (a texel of 1e38 or
    NaN, another size) never reaches the GPU - every band is checked again (the checks ran on
    the first read only before, so the swapped texels went to the GPU unchecked)."""
    from wgpu_illum.core.errors import InputError
    monkeypatch.setattr(R, "_STREAM_MIN_BYTES", 16 << 10)
    monkeypatch.setattr(R, "_READ_BAND_BYTES", 2 << 10)
    a = np.full((64, 64, 1), 0.5, np.float32)
    _write_float(tmp_path / "t.exr", a)
    t = R.decode_image(tmp_path / "t.exr", source="s.toml", field="materials.m.texture.path")
    assert t.released
    b = np.full((64, 64, 1) if swap != "shape" else (32, 64, 1), 0.5, np.float32)
    b[-1, -1] = {"value": 1e38, "nan": np.nan}.get(swap, 0.5)
    _write_float(tmp_path / "t.exr", b)
    with pytest.raises(InputError, match="materials.m.texture.path") as e:
        list(t.bands(8))
    assert message in str(e.value) and "\n" not in str(e.value)
