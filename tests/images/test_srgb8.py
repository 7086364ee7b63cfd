"""The 8-bit sRGB table (images.color.linear_to_srgb8) gives srgb8_code's float64 byte: on a
strided subset of the float32 values in [0, 1], every float32 within 64 ulps of each code
threshold, and the values the clip and nan_to_num handle.  tools/srgb8_exhaustive.py checks
every float32 in [0, 1]."""

import numpy as np

from wgpu_illum.images import color
from wgpu_illum.images.write import to_png8

ONE = 0x3F800000


def test_table_matches_float64_on_a_strided_subset():
    bits = np.arange(0, ONE + 1, 997, dtype=np.uint32)        # ~1.07M values, every exponent
    x = bits.view(np.float32)
    assert np.array_equal(color.linear_to_srgb8(x), color.srgb8_code(x))


def test_table_matches_float64_around_every_threshold():
    thr = color._srgb8_thresholds().view(np.uint32).astype(np.int64)
    assert len(thr) == 255 and np.all(np.diff(thr) > 0)
    bits = np.clip((thr[:, None] + np.arange(-64, 65)[None, :]).ravel(), 0, ONE).astype(np.uint32)
    x = bits.view(np.float32)
    assert np.array_equal(color.linear_to_srgb8(x), color.srgb8_code(x))
    # each threshold is where the float64 code steps up to k
    k = np.arange(1, 256)
    assert np.array_equal(color.srgb8_code(thr.astype(np.uint32).view(np.float32)), k)
    assert np.array_equal(color.srgb8_code((thr - 1).astype(np.uint32).view(np.float32)), k - 1)


def test_table_clamps_like_the_float64_curve():
    x = np.array([np.nan, -np.nan, np.inf, -np.inf, -0.0, 0.0, -1e-30, -5.0, 1.0, 1.0000001, 7.0, 3e38, 1e-45],
                 np.float32)
    assert np.array_equal(color.linear_to_srgb8(x), color.srgb8_code(x))
    assert color.linear_to_srgb8(x).tolist() == [0, 0, 255, 0, 0, 0, 0, 0, 255, 255, 255, 255, 0]


def test_png_bytes_unchanged_for_float32_and_float64_images():
    """to_png8 gives the float64 formula's bytes, for a strided (non-contiguous) float32 image and
    for a float64 one (which keeps the float64 curve)."""
    rng = np.random.default_rng(18)
    img = rng.uniform(-0.1, 1.1, (37, 41, 4)).astype(np.float32)
    img[3, 5, 0] = np.nan
    for a in (img, img[:, ::2], img.astype(np.float64)):
        want = np.round(color.linear_to_srgb(a[..., :3]) * 255.0).astype(np.uint8)
        assert np.array_equal(to_png8(a)[..., :3], want)


def test_png_is_written_with_zlib_level_3_and_the_sub_filter(tmp_path):
    """write_image's PNG: every row filtered with Sub (filter byte 1), the zlib stream marked
    'fast' (FLEVEL 1: levels 2-5), and the pixels read back as written."""
    import struct
    import zlib

    from wgpu_illum.images.write import read_image, write_image
    rng = np.random.default_rng(3)
    img = rng.uniform(0, 1, (23, 31, 4)).astype(np.float32)
    p = write_image(tmp_path / "a.png", img)
    data, pos, idat = p.read_bytes(), 8, b""
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        if kind == b"IDAT":
            idat += data[pos + 8:pos + 8 + n]
        pos += 12 + n
    assert (idat[1] >> 6) == 1                            # zlib FLEVEL: compressor used a fast level
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(23, 1 + 31 * 4)
    assert np.all(raw[:, 0] == 1)
    assert np.array_equal(np.round(read_image(p) * 255).astype(np.uint8), to_png8(img))
