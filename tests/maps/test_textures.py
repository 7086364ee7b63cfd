"""Texture lookups and GPU mip generation against the float64 twin (reference/texture.py).

Bounds (eps = 2^-23): the texel position x = uv * size - 0.5 carries eps (2 |uv size| + 1); a
bilinear lookup then errs by that times the texel differences it weights, plus the two levels of
mix (each inherited from a (1 - t) + b t: 3 eps) on the texel magnitude.  A mip level is a box
filter of at most 3 x 3 texels with exact integer weights and one division: 12 eps of the texel
magnitude per level, accumulated level by level."""

import numpy as np
import pytest

from wgpu_illum.core.errors import InputError
from wgpu_illum.reference import texture as T
from wgpu_illum.gpu.textures import GpuTexture, sample_gpu
from wgpu_illum.images.read import load_image

EPS = 2.0 ** -23


@pytest.fixture(scope="module")
def tex(ctx):
    rng = np.random.default_rng(0)
    img = rng.uniform(0, 1, (37, 53, 4)).astype(np.float32)      # odd sizes: 3-tap footprints
    return GpuTexture(ctx, img)


def test_mip_levels_built_on_gpu_match_twin(tex):
    chain = T.mip_chain(tex.level0.astype(np.float64))
    assert tex.levels == len(chain) == 6
    for k in range(tex.levels):
        g = tex.read_level(k)
        assert g.shape == chain[k].shape
        # integer box weights: 9 products and sums (9 eps) and one division (2.5 eps) per level,
        # on texel values <= 1, accumulated over the k levels below
        assert np.abs(g - chain[k]).max() <= 12 * EPS * k, k
    # a box filter keeps the mean of an even-sized image exactly (up to rounding)
    assert np.allclose(chain[1][..., 0].mean(), chain[0][:36, :52, 0].mean(), atol=0.02)


def _bilinear_bound(levels, level, uv):
    h, w = levels[level].shape[:2]
    dx = EPS * (2 * np.abs(uv * [w, h]) + 1)
    rng = np.ptp(levels[level]) + 1e-30
    return (dx.sum(-1) * rng + 8 * EPS * np.abs(levels[level]).max())[:, None]


@pytest.mark.parametrize("wrap", [("repeat", "repeat"), ("clamp", "mirror"), ("mirror", "clamp")])
def test_nearest_and_bilinear(tex, wrap):
    rng = np.random.default_rng(1)
    uv = rng.uniform(-3, 3, (40000, 2)).astype(np.float32).astype(np.float64)
    wm = tuple(T.WRAP_MODES[m] for m in wrap)
    levels = [tex.level0.astype(np.float64)]
    g = sample_gpu(tex, uv, None, "bilinear", wrap)
    r = T.sample_bilinear(levels, T.LINEAR_RGBA, 0, uv, wm)
    assert (np.abs(g - r) <= _bilinear_bound(levels, 0, uv)).all()
    g = sample_gpu(tex, uv, None, "nearest", wrap)
    r = T.sample_nearest(levels, T.LINEAR_RGBA, 0, uv, wm)
    x = uv * [53, 37]
    ambiguous = (np.abs(x - np.round(x)) <= EPS * (np.abs(x) + 1)).any(-1)
    assert (g[~ambiguous] == r[~ambiguous]).all()


def test_trilinear_with_lod_varying_per_invocation(tex):
    # lavapipe's textureDimensions(t, level) with a per-invocation level answers for lane 0:
    # textures.wgsl computes level sizes instead.  Random lods per point catch a regression.
    rng = np.random.default_rng(2)
    uv = rng.uniform(-2, 2, (40000, 2)).astype(np.float32).astype(np.float64)
    lod = rng.uniform(-1, 7, 40000).astype(np.float32).astype(np.float64)
    levels = [tex.read_level(k).astype(np.float64) for k in range(tex.levels)]
    g = sample_gpu(tex, uv, lod, "trilinear", ("repeat", "clamp"))
    r = T.sample_trilinear(levels, T.LINEAR_RGBA, lod, uv, (0, 1))
    bound = max(_bilinear_bound(levels, k, uv).max() for k in range(len(levels))) + 3 * EPS
    assert np.abs(g - r).max() <= bound


def test_mip_lod_formula():
    assert T.mip_lod([1 / 64, 0], [0, 1 / 64], [64, 64]) == pytest.approx(0.0)
    assert T.mip_lod([4 / 64, 0], [0, 1 / 64], [64, 64]) == pytest.approx(2.0)


def test_load_image_colour_spaces_and_errors(tmp_path):
    from wgpu_illum.images.color import linear_to_srgb
    from wgpu_illum.images.write import write_image
    lin = np.random.default_rng(3).uniform(0, 1, (5, 7, 4)).astype(np.float32)
    lin[..., 3] = 1.0
    write_image(tmp_path / "a.png", lin)
    write_image(tmp_path / "a.exr", lin)
    png = load_image(tmp_path / "a.png")                # 8-bit PNG: sRGB, decoded to linear
    assert np.abs(png[..., :3] - lin[..., :3]).max() < 0.01
    np.testing.assert_array_equal(load_image(tmp_path / "a.exr"), lin)      # EXR: linear, as stored
    raw = load_image(tmp_path / "a.png", colorspace="linear")
    np.testing.assert_allclose(raw[..., :3], np.round(linear_to_srgb(lin[..., :3]) * 255) / 255, atol=1e-6)
    (tmp_path / "bad.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage")
    for path, needle in ((tmp_path / "missing.png", "not found"), (tmp_path / "bad.png", "cannot read")):
        with pytest.raises(InputError) as e:
            load_image(path, source="s.toml", field="materials.m.texture")
        assert "s.toml: materials.m.texture:" in str(e.value) and needle in str(e.value)
    with pytest.raises(InputError, match=r"each side must be in \[1, 4\]"):
        load_image(tmp_path / "a.png", max_size=4)                       # refused from the header


def test_bad_images_get_clear_errors(tmp_path):
    """Truncated or corrupt EXR/HDR/PNG, unsupported channel counts, oversized headers: one
    InputError naming the file and field, before any pixel reaches the GPU."""
    import OpenImageIO as oiio
    from wgpu_illum.images.write import write_image
    img = np.random.default_rng(0).uniform(0, 1, (32, 32, 4)).astype(np.float32)
    write_image(tmp_path / "ok.exr", img)
    data = (tmp_path / "ok.exr").read_bytes()
    (tmp_path / "trunc.exr").write_bytes(data[: len(data) // 2])
    write_image(tmp_path / "ok.png", img)
    png = (tmp_path / "ok.png").read_bytes()
    (tmp_path / "trunc.png").write_bytes(png[: len(png) // 2])
    out = oiio.ImageOutput.create(str(tmp_path / "ok.hdr"))
    out.open(str(tmp_path / "ok.hdr"), oiio.ImageSpec(32, 32, 3, "float"))
    out.write_image(img[..., :3])
    out.close()
    (tmp_path / "trunc.hdr").write_bytes((tmp_path / "ok.hdr").read_bytes()[:200])
    five = tmp_path / "five.exr"
    out = oiio.ImageOutput.create(str(five))
    out.open(str(five), oiio.ImageSpec(4, 4, 5, "float"))
    out.write_image(np.zeros((4, 4, 5), np.float32))
    out.close()
    assert load_image(tmp_path / "ok.hdr").shape == (32, 32, 4)
    for name, needle in (("trunc.exr", ""), ("trunc.png", ""), ("trunc.hdr", ""), ("five.exr", "5 channels")):
        with pytest.raises(InputError) as e:
            load_image(tmp_path / name, source="s.toml", field="materials.m.texture.path")
        msg = str(e.value)
        assert msg.startswith("s.toml: materials.m.texture.path:") and needle in msg and "\n" not in msg, msg
    with pytest.raises(InputError, match=r"each side must be in \[1, 16\]"):
        load_image(tmp_path / "ok.exr", max_size=16)
