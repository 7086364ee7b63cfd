"""Tests of wgpu_illum.images.write: the sRGB transfer curve, 8-bit quantisation, PNG / EXR writing and
the atomicity of writes (CPU only, fast).

The PNG files are also decoded here with a tiny independent decoder (zlib + the five PNG row
filters), so what is *in the file* is checked without relying on OpenImageIO's reader.
"""

from __future__ import annotations

import os
import re
import signal
import struct
import subprocess
import sys
import textwrap
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from wgpu_illum.core.errors import InputError
from wgpu_illum.images import write as output
from wgpu_illum.images.color import linear_to_srgb, srgb_to_linear
from wgpu_illum.images.write import check_output_path, read_image, to_png8, write_image

oiio = pytest.importorskip("OpenImageIO")


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------

def decode_png(path) -> np.ndarray:
    """(H, W, C) uint8 of an 8-bit, non-interlaced PNG (grey, grey+alpha, RGB or RGBA)."""
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG signature"
    pos, idat, ihdr = 8, b"", None
    while pos < len(data):
        (n,), kind = struct.unpack(">I", data[pos:pos + 4]), data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            break
        pos += 12 + n
    w, h, depth, ctype, _, _, interlace = ihdr
    assert depth == 8 and interlace == 0, (depth, interlace)
    c = {0: 1, 2: 3, 4: 2, 6: 4}[ctype]
    raw = zlib.decompress(idat)
    stride = w * c
    out = np.zeros((h, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.int32)
    for y in range(h):
        ftype = raw[y * (stride + 1)]
        line = np.frombuffer(raw, np.uint8, stride, y * (stride + 1) + 1).astype(np.int32)
        cur = np.zeros(stride, dtype=np.int32)
        for x in range(stride):
            a = cur[x - c] if x >= c else 0
            b = prev[x]
            cc = prev[x - c] if x >= c else 0
            if ftype == 0:
                pred = 0
            elif ftype == 1:
                pred = a
            elif ftype == 2:
                pred = b
            elif ftype == 3:
                pred = (a + b) // 2
            else:
                p = a + b - cc
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - cc)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else cc)
            cur[x] = (line[x] + pred) & 0xFF
        out[y] = cur
        prev = cur
    return out.reshape(h, w, c)


def srgb_reference(x: float) -> float:
    """IEC 61966-2-1, written out independently of the module under test."""
    return 12.92 * x if x <= 0.0031308 else 1.055 * x ** (1 / 2.4) - 0.055


def temp_leftovers(folder: Path, name: str | None = None) -> list[str]:
    """Our temporary files in ``folder`` (and, for the old naming, hidden ``.NAME.*`` ones)."""
    return sorted(p.name for p in folder.iterdir()
                  if p.name.startswith(output.TEMP_PREFIX) or (name and p.name.startswith(f".{name}.")))


def random_rgba(shape=(13, 17), seed=0, scale=1.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (rng.random(shape + (4,)) * scale).astype(np.float32)


# --------------------------------------------------------------------------------------------
# the transfer curve
# --------------------------------------------------------------------------------------------

def test_srgb_endpoints_and_known_values():
    assert linear_to_srgb(0.0) == 0.0
    assert linear_to_srgb(1.0) == pytest.approx(1.0, abs=1e-15)
    assert srgb_to_linear(0.0) == 0.0
    assert srgb_to_linear(1.0) == pytest.approx(1.0, abs=1e-15)
    assert srgb_to_linear(0.5) == pytest.approx(0.214041140482232, abs=1e-12)
    assert linear_to_srgb(0.18) == pytest.approx(0.461356129500442, abs=1e-12)
    assert linear_to_srgb(0.214041140482232) == pytest.approx(0.5, abs=1e-12)


def test_srgb_breakpoints():
    # encoding: linear segment up to and including 0.0031308 (slope 12.92), power curve above
    assert linear_to_srgb(0.0031308) == pytest.approx(12.92 * 0.0031308, abs=1e-15)
    assert linear_to_srgb(0.001) == pytest.approx(0.01292, abs=1e-15)
    above = 0.0031308 * (1 + 1e-9)
    assert linear_to_srgb(above) == pytest.approx(1.055 * above ** (1 / 2.4) - 0.055, abs=1e-15)
    # decoding: linear segment up to and including 0.04045, power curve above
    assert srgb_to_linear(0.04045) == pytest.approx(0.04045 / 12.92, abs=1e-15)
    above = 0.04045 * (1 + 1e-9)
    assert srgb_to_linear(above) == pytest.approx(((above + 0.055) / 1.055) ** 2.4, abs=1e-15)
    # the standard's two segments meet (to the precision of its constants) at the breakpoints
    eps = 1e-12
    assert abs(linear_to_srgb(0.0031308 + eps) - linear_to_srgb(0.0031308 - eps)) < 1e-7
    assert abs(srgb_to_linear(0.04045 + eps) - srgb_to_linear(0.04045 - eps)) < 1e-8


def test_srgb_matches_reference_and_is_monotonic():
    x = np.concatenate([np.linspace(0, 1, 20001), np.geomspace(1e-9, 1, 2001)])
    y = linear_to_srgb(x)
    assert y.shape == x.shape
    np.testing.assert_allclose(y, [srgb_reference(v) for v in x], rtol=0, atol=1e-15)
    order = np.argsort(x, kind="stable")
    assert np.all(np.diff(y[order]) >= 0)


def test_srgb_round_trip():
    x = np.linspace(0, 1, 10001)
    np.testing.assert_allclose(srgb_to_linear(linear_to_srgb(x)), x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(linear_to_srgb(srgb_to_linear(x)), x, rtol=0, atol=1e-12)


def test_linear_to_srgb_clips_and_maps_nan_to_zero():
    y = linear_to_srgb(np.array([-1.0, -1e-30, 1.0000001, 7.5, np.inf, -np.inf, np.nan]))
    # (1.055 - 0.055 is 1 - 2**-53 in float64: "1" here is within one ulp)
    np.testing.assert_allclose(y, [0, 0, 1, 1, 1, 0, 0], rtol=0, atol=2e-16)
    assert np.all((y >= 0) & (y <= 1))


# --------------------------------------------------------------------------------------------
# to_png8
# --------------------------------------------------------------------------------------------

def test_to_png8_every_code_round_trips():
    codes = np.arange(256)
    lin = srgb_to_linear(codes / 255.0)
    rgba = np.stack([lin, lin, lin, codes / 255.0], axis=-1).astype(np.float64)[None]
    out = to_png8(rgba)
    assert out.dtype == np.uint8 and out.shape == (1, 256, 4)
    np.testing.assert_array_equal(out[0, :, 0], codes)
    np.testing.assert_array_equal(out[0, :, 3], codes)


@pytest.mark.parametrize("k", [0, 1, 2, 9, 10, 11, 127, 128, 200, 253, 254])
def test_to_png8_rounds_at_half_code_boundaries(k):
    """Encoded value (k + 0.5)/255 is the boundary between codes k and k + 1: just below goes to k,
    just above to k + 1.  The same for (linear) alpha."""
    d = 1e-7
    lo, hi = (k + 0.5 - d) / 255, (k + 0.5 + d) / 255
    rgba = np.array([[[srgb_to_linear(lo), srgb_to_linear(hi), 0.0, lo],
                      [0.0, 0.0, 0.0, hi]]])
    out = to_png8(rgba)
    assert out[0, 0, 0] == k and out[0, 0, 1] == k + 1
    assert out[0, 0, 3] == k and out[0, 1, 3] == k + 1


def test_to_png8_alpha_is_linear_colour_is_srgb():
    rgba = np.array([[[0.2, 0.5, 0.0031308, 0.2], [0.0, 0.0, 0.0, 0.5 + 1e-9]]], dtype=np.float32)
    out = to_png8(rgba)
    assert out[0, 0, 0] == round(srgb_reference(float(np.float32(0.2))) * 255) == 124
    assert out[0, 0, 1] == 188
    assert out[0, 0, 2] == 10                     # 12.92 * 0.0031308 * 255 = 10.31
    assert out[0, 0, 3] == 51                     # alpha 0.2 -> 51, not the sRGB code 124
    assert out[0, 1, 3] == 128


def test_to_png8_nan_inf_and_out_of_range():
    rgba = np.array([[[np.nan, np.nan, np.nan, np.nan],
                      [1.5, 100.0, np.inf, 1.0000001],
                      [-0.5, -np.inf, -1e-30, -2.0],
                      [2.0, 0.0, 0.0, np.inf]]], dtype=np.float32)
    out = to_png8(rgba)
    np.testing.assert_array_equal(out[0], [[0, 0, 0, 0], [255, 255, 255, 255], [0, 0, 0, 0],
                                           [255, 0, 0, 255]])


def test_to_png8_keeps_shape_and_does_not_modify_input():
    rgba = random_rgba((5, 3), scale=2.0)
    before = rgba.copy()
    out = to_png8(rgba)
    assert out.shape == (5, 3, 4) and out.dtype == np.uint8
    np.testing.assert_array_equal(rgba, before)


# --------------------------------------------------------------------------------------------
# write_image / read_image round trips
# --------------------------------------------------------------------------------------------

def test_exr_round_trip_is_bit_exact(tmp_path):
    rgba = random_rgba((21, 34), seed=1, scale=3.0)          # values above 1
    rgba[0, 0] = [1e6, 65504.0, 1e-30, 0.0]
    rgba[0, 1] = [123.456, 7.0, 0.5, 1.0]
    rgba[1, 0] = [-0.25, 0.0, 0.0, 0.5]                      # negative values are stored as given
    path = tmp_path / "img.exr"
    assert write_image(path, rgba) == path
    back = read_image(path)
    assert back.dtype == np.float32 and back.shape == rgba.shape
    np.testing.assert_array_equal(back.view(np.uint32), rgba.view(np.uint32))
    assert temp_leftovers(tmp_path, "img.exr") == []


def test_exr_is_float_rgba(tmp_path):
    path = write_image(tmp_path / "img.exr", random_rgba((4, 6)))
    inp = oiio.ImageInput.open(str(path))
    try:
        spec = inp.spec()
        assert str(spec.format) == "float"
        assert tuple(spec.channelnames) == ("R", "G", "B", "A")
        assert (spec.width, spec.height, spec.nchannels) == (6, 4, 4)
    finally:
        inp.close()


def test_exr_accepts_float64_input(tmp_path):
    rgba = random_rgba((3, 5), seed=2, scale=4.0).astype(np.float64)
    back = read_image(write_image(tmp_path / "d.exr", rgba))
    np.testing.assert_array_equal(back, rgba.astype(np.float32))


def test_png_round_trip_opaque(tmp_path):
    rgba = random_rgba((19, 23), seed=3, scale=1.3)          # some values clip
    rgba[..., 3] = 1.0
    rgba[0, 0, :3] = [np.nan, -1.0, 0.5]
    path = tmp_path / "img.png"
    assert write_image(path, rgba) == path
    expected = to_png8(rgba)
    np.testing.assert_array_equal(decode_png(path), expected)
    back = read_image(path)
    assert back.shape == rgba.shape
    # OpenImageIO's uint8 -> float may differ from k / 255 by one float32 ulp
    np.testing.assert_allclose(back, expected / 255.0, rtol=0, atol=1e-7)
    np.testing.assert_array_equal(np.round(back * 255).astype(np.uint8), expected)
    assert temp_leftovers(tmp_path, "img.png") == []


def test_png_file_holds_to_png8_with_alpha(tmp_path):
    rgba = random_rgba((9, 11), seed=4)
    rgba[0, 0] = [0.5, 0.25, 0.125, 0.0]
    path = write_image(tmp_path / "a.png", rgba)
    np.testing.assert_array_equal(decode_png(path), to_png8(rgba))


def test_read_image_returns_png_values_as_stored(tmp_path):
    data = to_png8(random_rgba((6, 8), seed=5))
    path = str(tmp_path / "stored.png")
    spec = oiio.ImageSpec(8, 6, 4, "uint8")
    spec.attribute("oiio:UnassociatedAlpha", 1)
    out = oiio.ImageOutput.create(path)
    assert out.open(path, spec) and out.write_image(data) and out.close()
    np.testing.assert_array_equal(decode_png(path), data)      # the file holds exactly `data`
    np.testing.assert_array_equal(np.round(read_image(path) * 255).astype(np.uint8), data)


def test_write_image_upper_case_extension_and_relative_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rgba = np.ones((2, 3, 4), np.float32)
    assert check_output_path("X.PNG") == "png" and check_output_path("y.Exr") == "exr"
    write_image("X.PNG", rgba)
    write_image("y.Exr", rgba)
    np.testing.assert_array_equal(decode_png("X.PNG"), np.full((2, 3, 4), 255, np.uint8))
    np.testing.assert_array_equal(read_image("y.Exr"), rgba)
    assert sorted(os.listdir(tmp_path)) == ["X.PNG", "y.Exr"]


def test_write_image_replaces_existing_file(tmp_path):
    path = tmp_path / "img.exr"
    path.write_bytes(b"old contents")
    rgba = random_rgba((4, 4), seed=6)
    write_image(path, rgba)
    np.testing.assert_array_equal(read_image(path), rgba)
    assert temp_leftovers(tmp_path, "img.exr") == []


def test_written_file_honours_umask(tmp_path):
    old = os.umask(0o022)
    try:
        path = write_image(tmp_path / "img.png", np.ones((2, 2, 4), np.float32))
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o644


# --------------------------------------------------------------------------------------------
# atomicity
# --------------------------------------------------------------------------------------------

def _write_returns_false(monkeypatch):
    monkeypatch.setattr(oiio.ImageOutput, "write_image", lambda self, *a, **k: False)


def _write_raises(monkeypatch):
    real = oiio.ImageOutput.write_image

    def boom(self, *a, **k):
        real(self, *a, **k)             # the temporary file has data in it by now
        raise RuntimeError("simulated failure mid-write")
    monkeypatch.setattr(oiio.ImageOutput, "write_image", boom)


def _close_returns_false(monkeypatch):
    real = oiio.ImageOutput.close
    monkeypatch.setattr(oiio.ImageOutput, "close", lambda self: (real(self), False)[1])


def _replace_fails(monkeypatch):
    def fail(src, dst):
        raise OSError(28, "No space left on device (simulated)")
    monkeypatch.setattr(os, "replace", fail)


FAILURES = {
    "write_image returns False": (_write_returns_false, OSError),
    "write_image raises": (_write_raises, RuntimeError),
    "close returns False": (_close_returns_false, OSError),
    "os.replace fails": (_replace_fails, OSError),
}


@pytest.mark.parametrize("ext", [".png", ".exr"])
@pytest.mark.parametrize("failure", list(FAILURES))
def test_failed_write_keeps_existing_file_and_leaves_no_temp(tmp_path, monkeypatch, failure, ext):
    name = "target" + ext
    target = tmp_path / name
    write_image(target, random_rgba((8, 8), seed=7))
    original = target.read_bytes()
    patch, exc = FAILURES[failure]
    patch(monkeypatch)
    with pytest.raises(exc):
        write_image(target, random_rgba((8, 8), seed=8))
    monkeypatch.undo()
    assert target.read_bytes() == original
    assert temp_leftovers(tmp_path, name) == []
    assert sorted(os.listdir(tmp_path)) == [name]


@pytest.mark.parametrize("ext, shape", [(".png", (4, 4, 5)), (".png", (0, 4, 4)), (".exr", (0, 4, 4))])
def test_array_oiio_cannot_write_keeps_existing_file(tmp_path, ext, shape):
    """Arrays OpenImageIO refuses (five channels in a PNG, an empty image): an OSError naming the
    target, the existing file kept, nothing else left in the folder."""
    target = tmp_path / ("t" + ext)
    target.write_bytes(b"precious")
    from wgpu_illum.core.errors import InputError
    with pytest.raises((OSError, InputError), match=re.escape(str(target))):
        write_image(target, np.zeros(shape, np.float32))
    assert target.read_bytes() == b"precious"
    assert sorted(os.listdir(tmp_path)) == [target.name]


_CHILD = textwrap.dedent("""
    import os, sys, time
    import numpy as np
    import OpenImageIO as oiio
    from wgpu_illum.images import write as output

    target, ready, hook = sys.argv[1:4]

    def stall(what):
        with open(ready + ".tmp", "w") as f:
            f.write(what)
        os.rename(ready + ".tmp", ready)
        time.sleep(120)

    if hook == "before-close":          # scanlines handed to OpenEXR, file not closed yet
        real = oiio.ImageOutput.write_image
        def write_image(self, *a, **k):
            ok = real(self, *a, **k)
            stall("write")
            return ok
        oiio.ImageOutput.write_image = write_image
    elif hook == "before-replace":      # the temporary file complete and closed
        real_replace = os.replace
        def replace(src, dst):
            stall(src)
            return real_replace(src, dst)
        os.replace = replace

    rgba = (np.random.default_rng(9).random((768, 1024, 4), dtype=np.float32) * 4).astype(np.float32)
    output.write_image(target, rgba)
""")


@pytest.mark.parametrize("hook", ["before-close", "before-replace"])
def test_sigkill_mid_write_keeps_existing_file(tmp_path, hook):
    target = tmp_path / "big.exr"
    write_image(target, random_rgba((16, 16), seed=10))
    original = target.read_bytes()
    ready = tmp_path / "ready"
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(target), str(ready), hook],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while not ready.exists():
            if proc.poll() is not None:
                out, err = proc.communicate()
                pytest.fail(f"child exited early ({proc.returncode}): {err.decode(errors='replace')}")
            if time.monotonic() > deadline:
                pytest.fail("child never reached the write")
            time.sleep(0.02)
        # the temporary file exists next to the target while the write is in progress
        tmps = temp_leftovers(tmp_path, "big.exr")
        assert len(tmps) == 1 and tmps[0].endswith(output.TEMP_SUFFIX)
        assert f"-{proc.pid}-" in tmps[0]                 # named for its writer, so a later write can tell
        if hook == "before-replace":
            assert ready.read_text() == str(tmp_path / tmps[0])
            assert (tmp_path / tmps[0]).stat().st_size > len(original)
        assert target.read_bytes() == original
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    assert target.read_bytes() == original
    np.testing.assert_array_equal(read_image(target), random_rgba((16, 16), seed=10))
    # a SIGKILL cannot be cleaned up after; what is left is only the hidden temporary file ...
    assert sorted(os.listdir(tmp_path)) == sorted(["big.exr", "ready", *tmps])
    # ... which the next write to that folder removes once it is stale (its writer is gone)
    old = time.time() - 2 * output.STALE_TEMP_SECONDS
    os.utime(tmp_path / tmps[0], (old, old))
    write_image(tmp_path / "next.png", random_rgba((4, 4), seed=11))
    assert sorted(os.listdir(tmp_path)) == sorted(["big.exr", "next.png", "ready"])


# --------------------------------------------------------------------------------------------
# bad paths
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["img.jpg", "img.tiff", "img", "img.png.bak", "img.exr.tmp"])
def test_unsupported_extension(tmp_path, name):
    path = tmp_path / name
    with pytest.raises(InputError) as e:
        check_output_path(path)
    assert e.value.source == str(path) and e.value.field == "output"
    with pytest.raises(InputError) as e:
        write_image(path, np.ones((2, 2, 4), np.float32))
    msg = str(e.value)
    assert msg.startswith(str(path)) and "unsupported image format" in msg and ".png" in msg
    assert "\n" not in msg
    assert os.listdir(tmp_path) == []


def test_missing_folder(tmp_path):
    path = tmp_path / "no" / "such" / "folder" / "img.png"
    with pytest.raises(InputError) as e:
        write_image(path, np.ones((2, 2, 4), np.float32))
    msg = str(e.value)
    assert e.value.source == str(path) and e.value.field == "output"
    assert msg.startswith(str(path)) and "folder does not exist" in msg
    assert str(path.parent) in msg
    assert os.listdir(tmp_path) == []


def test_folder_is_a_file(tmp_path):
    (tmp_path / "file").write_text("x")
    path = tmp_path / "file" / "img.exr"
    with pytest.raises(InputError, match="folder does not exist"):
        check_output_path(path)


def test_png8_in_bands_is_the_whole_image_encoding(monkeypatch):
    """to_png8 works in row bands (a 4096^2 output: 0.56 GB peak instead of 1.9 GB); the bytes are
    those of encoding the whole image at once."""
    img = random_rgba((37, 11), seed=3, scale=1.3)
    whole = to_png8(img)
    monkeypatch.setattr(output, "_BAND_TEXELS", 3 * 11 + 5)        # bands of 3 rows, a ragged last one
    assert np.array_equal(to_png8(img), whole)
    monkeypatch.setattr(output, "_BAND_TEXELS", 1)
    assert np.array_equal(to_png8(img), whole)
