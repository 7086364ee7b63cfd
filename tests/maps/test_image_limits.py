"""Hostile images (issue 13, rows 7 and 9): texels decoded at the stored precision and exactly as a
per-texel float decode would, the memory budget checked from the header, the texel range of each
map kind, and the peak memory of a large texture."""

import subprocess
import sys

import numpy as np
import pytest

from wgpu_illum.core.errors import InputError
from wgpu_illum.images import read as R
from wgpu_illum.images.color import srgb_to_linear
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.frame import make_plan
from wgpu_illum.scene.files import load_scene


def _write(path, img, fmt):
    import OpenImageIO as oiio
    h, w, nc = img.shape
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(w, h, nc, fmt))
    out.write_image(img)
    out.close()


def _float_decode(path, srgb):
    """The decode before Texels: OpenImageIO's float, float64, the sRGB curve, float32."""
    import OpenImageIO as oiio
    cfg = oiio.ImageSpec()
    cfg.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(str(path), cfg)
    nc = inp.spec().nchannels
    d = np.asarray(inp.read_image(0, 0, 0, nc, "float"), np.float64)
    inp.close()
    if srgb:
        d[..., :3] = srgb_to_linear(np.clip(d[..., :3], 0, 1))
    return d.astype(np.float32)


@pytest.mark.parametrize("fmt,n", [("uint8", 256), ("uint16", 65536)])
def test_integer_images_stay_integers_and_decode_exactly(tmp_path, fmt, n):
    codes = np.arange(n, dtype=fmt)
    img = np.stack([codes, codes[::-1], np.roll(codes, 7), np.roll(codes, 99)], -1).reshape(n // 256, 256, 4)
    _write(tmp_path / "a.png", img, fmt)
    for cs, srgb in (("auto", True), ("linear", False)):
        t = R.decode_image(tmp_path / "a.png", cs)
        assert t.data.dtype == np.dtype(fmt) and t.data.shape == img.shape      # one copy, as stored
        np.testing.assert_array_equal(t.linear(), _float_decode(tmp_path / "a.png", srgb))
    grey = codes[:256].astype(fmt).reshape(16, 16, 1)
    _write(tmp_path / "g.png", grey, fmt)
    t = R.decode_image(tmp_path / "g.png")
    assert t.data.shape == (16, 16, 1)                  # the file's channel count
    lin = t.linear()
    np.testing.assert_array_equal(lin[..., :3], np.repeat(_float_decode(tmp_path / "g.png", True), 3, -1))
    assert (lin[..., 3] == 1.0).all()


def test_half_exr_stays_half(tmp_path):
    img = np.random.default_rng(0).uniform(0, 4, (8, 8, 3)).astype(np.float16)
    _write(tmp_path / "h.exr", img, "half")
    t = R.decode_image(tmp_path / "h.exr")
    assert t.data.dtype == np.float16
    np.testing.assert_array_equal(t.linear()[..., :3], img.astype(np.float32))


def _png_header(w, h, rows, colour_type=0):
    """An 8-bit PNG's signature and header (grey; colour type 6: RGBA), then ``rows`` rows of
    zeros (and no more)."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    nc = {0: 1, 6: 4}[colour_type]
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, colour_type, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\0" * ((nc * w + 1) * rows))) + chunk(b"IEND", b""))


def test_memory_budget_from_the_header(tmp_path, monkeypatch):
    """A 16384x14336 RGBA PNG of zeros (1 KB) passes every size check (OpenImageIO's own refuses
    16384x16384 RGBA from a file this small); decoding it took a 7 GiB allocation (float64 RGBA).
    The budget refuses it from the header, before any texel is read: 896 MiB of codes on the CPU,
    as many as level 0 on the GPU, 597 MiB of f16 mip levels."""
    n = 16384
    p = tmp_path / "bomb.png"
    p.write_bytes(_png_header(n, 7 * n // 8, rows=16, colour_type=6))   # a header and 16 rows: the decode would go on
    assert p.stat().st_size < 1 << 20
    with pytest.raises(InputError) as e:
        R.decode_image(p, source="s.toml", field="materials.m.texture.path")
    msg = str(e.value)
    assert msg == ("s.toml: materials.m.texture.path: image bomb.png is 16384x14336: decoding needs 2390 MiB, over "
                   "the budget of 2048 MiB (the default; raise it with WGPU_ILLUM_IMAGE_BUDGET_MIB=<MiB>)"), msg
    # grey at the stored precision: 256 MiB of codes, 256 MiB of r8unorm, 171 MiB of r16float mip levels
    assert -(-R.decode_bytes(n, n, 1, 1, compact=True) >> 20) == 683
    # the budget is overridable; a float copy (load_image) counts
    _write(tmp_path / "s.png", np.zeros((256, 256, 4), np.uint8), "uint8")
    monkeypatch.setenv(R.IMAGE_BUDGET_ENV, "2")
    assert R.decode_image(tmp_path / "s.png").data.dtype == np.uint8      # 256^2 x (4 + 21.3) B = 1.6 MiB
    with pytest.raises(InputError, match=r"needs 3 MiB, over the budget of 2 MiB \(WGPU_ILLUM_IMAGE_BUDGET_MIB"):
        R.load_image(tmp_path / "s.png")
    monkeypatch.setenv(R.IMAGE_BUDGET_ENV, "lots")
    with pytest.raises(InputError, match=r"WGPU_ILLUM_IMAGE_BUDGET_MIB: must be a positive number of MiB"):
        R.load_image(tmp_path / "s.png")


SCENE = """{top}
[output]
width = 8
height = 8
[camera]
eye = [0, 2, 2]
target = [0, 0, 0]
{lights}
[materials.m]
{material}
[[objects]]
material = "m"
shading = "phong"
primitive = {{ kind = "plane" }}
"""


def _plan(tmp_path, material):
    (tmp_path / "s.toml").write_text(SCENE.format(top="", material=material,
                                                  lights='[[lights]]\ntype = "point"\nposition = [0, 3, 0]'))
    return make_plan(load_scene(tmp_path / "s.toml"), AssetCache())


@pytest.mark.parametrize("value,table,field,what,rng", [
    (1e38, "texture", "texture.path", "base texture", "[0, 256]"),
    (-1.0, "texture", "texture.path", "base texture", "[0, 256]"),
    (-1.0, "lightmap", "lightmap.path", "light map", "[0, 1e9]"),
    (-1.0, "env", "env.equirect", "environment map", "[0, 1e9]"),
    (2e6, "bump", "bump.path", "bump or displacement map", "[-1e6, 1e6]"),
])
def test_texels_outside_the_map_kinds_range_are_refused(tmp_path, value, table, field, what, rng):
    """A 1e38 base texel made the whole object NaN, a -1 one negative colours: each map kind has a
    range that keeps the output finite (images.read.TEXEL_RANGES), refused at load in one line."""
    img = np.full((4, 8, 3), 0.5, np.float32)
    img[1, 2] = value
    _write(tmp_path / "t.exr", img, "float")
    key = "equirect" if table == "env" else "path"
    with pytest.raises(InputError) as e:
        _plan(tmp_path, f'[materials.m.{table}]\n{key} = "t.exr"')
    msg = str(e.value)
    assert f"materials.m.{field}: image t.exr has texels in [" in msg and f"{what} texels must be in {rng}" in msg, msg
    assert "\n" not in msg


def test_heights_may_be_negative(tmp_path):
    img = np.full((4, 8, 1), -0.5, np.float32)
    _write(tmp_path / "h.exr", img, "float")
    plan = _plan(tmp_path, '[materials.m.bump]\npath = "h.exr"')
    assert plan.objects[0].bump.image.data.min() == -0.5 and plan.objects[0].bump.image.data.shape == (4, 8, 1)


def test_texture_ranges_follow_the_scene_caps():
    from wgpu_illum.core.constants import ATTEN_DENOM_MIN
    from wgpu_illum.scene.declaration import MAX_RADIANCE
    assert R.TEXEL_RANGES["lightmap"][1] == R.TEXEL_RANGES["env"][1] == MAX_RADIANCE
    lit = 1024 * MAX_RADIANCE * MAX_RADIANCE ** 2 / ATTEN_DENOM_MIN      # one sum, every cap at its maximum
    assert R.TEXEL_RANGES["texture"][1] * lit + 2 * lit < float(np.finfo(np.float32).max)


@pytest.mark.gpu
def test_base_texture_at_the_limit_renders_finite(tmp_path, renderer):
    img = np.full((4, 4, 3), R.TEXEL_RANGES["texture"][1], np.float32)
    _write(tmp_path / "t.exr", img, "float")
    lights = "".join('[[lights]]\ntype = "point"\nposition = [0, 0.001, 0]\ncolor = [1e9, 1e9, 1e9]\n'
                     'intensity = 1e9\nambient = [1e9, 1e9, 1e9]\nattenuation = [1e-30, 0, 0]\n' for _ in range(1024))
    cap = "[1e9, 1e9, 1e9]"
    (tmp_path / "s.toml").write_text(SCENE.format(
        top=f"ambient = {cap}", lights=lights,
        material=f'k_a = {cap}\nk_d = {cap}\nk_s = {cap}\nemission = {cap}\n[materials.m.texture]\npath = "t.exr"'))
    res = renderer.render_frame(load_scene(tmp_path / "s.toml"))
    assert np.isfinite(res.color).all() and res.color[..., :3].max() > 1e35


RSS_CHILD = """
import sys, numpy as np, OpenImageIO as oiio
from pathlib import Path
d, n = Path(sys.argv[1]), int(sys.argv[2])
out = oiio.ImageOutput.create(str(d / "t.png"))
out.open(str(d / "t.png"), oiio.ImageSpec(n, n, 1, "uint8"))
out.write_image(np.zeros((n, n, 1), np.uint8))
out.close()
(d / "s.toml").write_text('[output]\\nwidth = 32\\nheight = 32\\n[camera]\\neye = [0, 2, 2]\\ntarget = [0, 0, 0]\\n'
    '[[lights]]\\ntype = "point"\\nposition = [0, 3, 0]\\n[materials.m.texture]\\npath = "t.png"\\n'
    '[[objects]]\\nmaterial = "m"\\nprimitive = { kind = "plane" }\\n')
import wgpu_illum as wi
wi.Renderer().render_frame(wi.load_scene(d / "s.toml"))
print([l for l in open("/proc/self/status") if l.startswith("VmHWM")][0].split()[1])
"""


DECODE_CHILD = """
import sys, numpy as np, OpenImageIO as oiio
def kib(key):
    return int([l for l in open("/proc/self/status") if l.startswith(key)][0].split()[1])
n = 8192
out = oiio.ImageOutput.create(sys.argv[1])
out.open(sys.argv[1], oiio.ImageSpec(n, n, 1, "uint8"))
out.write_image(np.zeros((n, n, 1), np.uint8))
out.close()
from wgpu_illum.images.read import decode_image
import gc; gc.collect()
open("/proc/self/clear_refs", "w").write("5")      # VmHWM := VmRSS (Linux)
before = kib("VmRSS")
t = decode_image(sys.argv[1])
print((kib("VmHWM") - before) / 1024, t.data.nbytes / (1 << 20))
"""


def test_an_image_is_decoded_in_one_copy(tmp_path):
    """OpenImageIO's whole-image read held its own buffer and the array at once: an 8192^2 grey
    PNG (64 MiB of texels) peaked 112-130 MiB above the process; read in bands of 2 MiB of rows,
    measured 70 MiB."""
    r = subprocess.run([sys.executable, "-c", DECODE_CHILD, str(tmp_path / "g.png")], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
    grew, texels = map(float, r.stdout.split())
    assert texels == 64 and grew < 1.25 * texels, grew


def _peak_mib(tmp_path, n: int) -> float:
    """VmHWM (MiB) of a child process rendering a 32x32 frame with an n x n grey PNG of zeros."""
    r = subprocess.run([sys.executable, "-c", RSS_CHILD, str(tmp_path), str(n)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    return int(r.stdout.split()[-1]) / 1024


def _bound_mib(n: int) -> float:
    """Issue 13 row 7: at most 1.5x the decoded texel bytes (1 channel, uint8) plus 300 MiB."""
    return 1.5 * n * n / (1 << 20) + 300


@pytest.mark.gpu
def test_peak_memory_of_a_4096_texture(tmp_path):
    """Measured (VmHWM, 32x32 render, a shared 2-core machine): 2461 MiB with float64 RGBA
    decoding; 622 MiB with uint8 RGBA texels and an rgba32float texture and mip chain; now
    228-259 MiB (bound 324): ~188 MiB of process, pipelines and tiny scene, 16 MiB of r8unorm level
    0, 21 MiB of r32float mip levels (the file read in bands: one copy of the codes)."""
    assert _peak_mib(tmp_path, 4096) < _bound_mib(4096)


@pytest.mark.gpu
@pytest.mark.slow
def test_peak_memory_of_an_8192_texture(tmp_path):
    """Measured: 1838 MiB before; now 297 MiB (bound 396): 64 MiB of level 0, 43 MiB of r16float
    mip levels (347 MiB with r32float ones), the upload's staging bands (4 MiB each); the codes
    are read from the file again for the upload, band by band, not held (307 MiB held)."""
    assert _peak_mib(tmp_path, 8192) < _bound_mib(8192)


@pytest.mark.parametrize("material,parts", [
    ('[materials.m.lightmap]\npath = "l.exr"\nmode = "multiply"\nintensity = 2.0', "light map x intensity 1e+06"),
    ('[materials.m.texture]\npath = "t.exr"\n[materials.m.env]\nequirect = "l.exr"\ncombine = "multiply"\n'
     'reflectivity = 0.5', "texture 200 x environment 500000"),
])
def test_maps_that_multiply_the_lit_colour_are_bounded_together(tmp_path, material, parts):
    """A light map in multiply mode (or an environment with combine = multiply) multiplies the lit
    colour as a base texel does, so their product gets the base texel's budget; alone, each was
    within its own range and still overflowed to Inf at the scene caps."""
    _write(tmp_path / "l.exr", np.full((4, 8, 3), 5e5, np.float32), "float")
    _write(tmp_path / "t.exr", np.full((4, 8, 3), 200.0, np.float32), "float")
    with pytest.raises(InputError) as e:
        _plan(tmp_path, material)
    msg = str(e.value)
    assert "materials.m: the maps that multiply the lit colour reach " in msg and parts in msg, msg
    assert f"at most {R.TEXEL_RANGES['texture'][1]:g} keeps the output finite" in msg


def test_a_light_map_that_adds_is_not_a_factor(tmp_path):
    _write(tmp_path / "l.exr", np.full((4, 8, 3), 5e5, np.float32), "float")
    plan = _plan(tmp_path, '[materials.m.lightmap]\npath = "l.exr"\nmode = "add"\nintensity = 2.0')
    assert plan.objects[0].lightmap.image.data.max() == 5e5


@pytest.mark.gpu
def test_light_map_at_the_limit_renders_finite(tmp_path, renderer):
    _write(tmp_path / "l.exr", np.full((4, 4, 3), R.TEXEL_RANGES["texture"][1], np.float32), "float")
    lights = "".join('[[lights]]\ntype = "point"\nposition = [0, 0.001, 0]\ncolor = [1e9, 1e9, 1e9]\n'
                     'intensity = 1e9\nambient = [1e9, 1e9, 1e9]\nattenuation = [1e-30, 0, 0]\n' for _ in range(1024))
    cap = "[1e9, 1e9, 1e9]"
    (tmp_path / "s.toml").write_text(SCENE.format(
        top=f"ambient = {cap}", lights=lights,
        material=f'k_a = {cap}\nk_d = {cap}\nk_s = {cap}\nemission = {cap}\n[materials.m.lightmap]\npath = "l.exr"\n'
                 'mode = "multiply"'))
    res = renderer.render_frame(load_scene(tmp_path / "s.toml"))
    assert np.isfinite(res.color).all() and res.color[..., :3].max() > 1e35
