"""End-to-end tests of the ``wgpu-illum`` command: ``python -m wgpu_illum`` in a subprocess.

The renders use the GPU through wgpu (Mesa lavapipe here, about 2 s each), so they are few and
small.  Bad input must give exit status 2 and one ``wgpu-illum: error:`` line naming the file and
the field, without a traceback, and must neither create nor touch the output file.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wgpu_illum.images.write import read_image, to_png8

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_SCENE = ROOT / "assets" / "scenes" / "default.toml"
DEFAULT_BACKGROUND = np.array([0.02, 0.02, 0.03, 1.0])      # [output] background of default.toml

oiio = pytest.importorskip("OpenImageIO")


def cli(*args, cwd=None, env=None, timeout=120) -> subprocess.CompletedProcess:
    full_env = {**os.environ, "XDG_RUNTIME_DIR": "/tmp", **(env or {})}
    return subprocess.run([sys.executable, "-m", "wgpu_illum", *map(str, args)], cwd=cwd,
                          env=full_env, capture_output=True, text=True, timeout=timeout)


def decode_png_size(path) -> tuple[int, int]:
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def read_png8(path) -> np.ndarray:
    return np.round(read_image(path) * 255).astype(np.uint8)


# --------------------------------------------------------------------------------------------
# fixtures: one `info --json`, and a cache of renders shared by the tests of this module
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def info_json():
    return cli("info", "--json")


@pytest.fixture(scope="module")
def gpu(info_json):
    if info_json.returncode == 3:
        pytest.skip(f"no wgpu adapter: {info_json.stderr.strip()}")
    assert info_json.returncode == 0, info_json.stderr


@pytest.fixture(scope="module")
def renders(gpu, tmp_path_factory):
    """``renders(name, *args)``: render the default scene once per name, -> (process, path)."""
    folder = tmp_path_factory.mktemp("renders")
    cache = {}

    def get(name, *args):
        if name not in cache:
            out = folder / name
            cache[name] = (cli("render", DEFAULT_SCENE, "-o", out, *args, cwd=folder), out)
        return cache[name]
    return get


def assert_rendered(proc, out: Path, size: tuple[int, int]):
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == f"{out}\n"                      # the path, and nothing else, on stdout
    assert "Traceback" not in proc.stderr
    assert out.is_file()
    assert sorted(p.name for p in out.parent.iterdir() if p.name.startswith((f".{out.name}.", ".wgpu-illum-"))) == []
    img = read_image(out)
    assert img.shape == (size[1], size[0], 4)
    return img


# --------------------------------------------------------------------------------------------
# render
# --------------------------------------------------------------------------------------------

@pytest.mark.gpu
def test_render_png(renders):
    proc, out = renders("x.png", "--size", "96x54")
    img = assert_rendered(proc, out, (96, 54))
    assert decode_png_size(out) == (96, 54)
    assert "rendered 96x54" in proc.stderr                # the timing line (not --quiet)
    png = read_png8(out)
    bg = to_png8(DEFAULT_BACKGROUND[None, None])[0, 0]
    is_bg = np.all(png == bg, axis=-1)
    # the top rows look past the ground plane; the objects and the lit ground cover the rest
    assert is_bg[0].all()
    assert 0.2 < (~is_bg).mean() < 0.9
    assert len(np.unique(png.reshape(-1, 4), axis=0)) > 50   # shaded, not a few flat colours
    assert np.all(png[..., 3] == 255)
    assert img.dtype == np.float32


@pytest.mark.gpu
def test_render_exr_is_linear_float(renders):
    proc, out = renders("x.exr", "--size", "96x54")
    img = assert_rendered(proc, out, (96, 54))
    inp = oiio.ImageInput.open(str(out))
    try:
        assert str(inp.spec().format) == "float"
        assert tuple(inp.spec().channelnames) == ("R", "G", "B", "A")
    finally:
        inp.close()
    bg = DEFAULT_BACKGROUND.astype(np.float32)
    # linear: the background is stored as the scene gives it (sRGB-encoded 0.02 would be 0.155)
    np.testing.assert_array_equal(img[0], np.broadcast_to(bg, img[0].shape))
    assert not np.all(img == bg, axis=-1).all()
    assert img[..., :3].max() > 0.5


@pytest.mark.gpu
def test_png_is_the_exr_encoded(renders):
    """The same render written twice: the PNG is to_png8 of the EXR's linear values."""
    (p1, png), (p2, exr) = renders("x.png", "--size", "96x54"), renders("x.exr", "--size", "96x54")
    assert p1.returncode == 0 and p2.returncode == 0
    np.testing.assert_array_equal(read_png8(png), to_png8(read_image(exr)))


SHADING_RUNS = [("flat", "1"), ("gouraud", "1"), ("phong", "4")]


@pytest.mark.gpu
@pytest.mark.parametrize("mode, samples", SHADING_RUNS)
def test_render_shading_and_samples(renders, mode, samples):
    proc, out = renders(f"{mode}-{samples}.exr", "--size", "64x48", "--shading", mode,
                        "--samples", samples, "--quiet")
    img = assert_rendered(proc, out, (64, 48))
    assert proc.stderr == ""                              # --quiet: only the path, on stdout
    assert np.isfinite(img).all()
    assert not np.all(img == img[0, 0], axis=-1).all()


@pytest.mark.gpu
def test_shading_modes_differ(renders):
    imgs = {m: read_image(renders(f"{m}-{s}.exr", "--size", "64x48", "--shading", m,
                                  "--samples", s, "--quiet")[1]) for m, s in SHADING_RUNS}
    assert not np.array_equal(imgs["flat"], imgs["gouraud"])
    assert not np.array_equal(imgs["gouraud"], imgs["phong"])
    # flat shading: one colour per triangle, so far fewer distinct colours than gouraud
    distinct = {m: len(np.unique(imgs[m].reshape(-1, 4), axis=0)) for m in imgs}
    assert distinct["flat"] < distinct["gouraud"]


OBJ_QUAD = """\
v -0.5 -0.5 0
v 0.5 -0.5 0
v 0.5 0.5 0
v -0.5 0.5 0
vn 0 0 1
f 1//1 2//1 3//1
f 1//1 3//1 4//1
"""

QUAD_SCENE = """\
[output]
width = 32
height = 24
background = [0.0, 0.0, 0.0, 1.0]

[camera]
eye = [0.0, 0.0, 3.0]
target = [0.0, 0.0, 0.0]
fov_y = 40.0

[materials.glow]
k_a = 0.0
k_d = 0.0
emission = [1.0, 0.5, 0.25]

[[objects]]
mesh = "meshes/quad.obj"
material = "glow"
shading = "flat"
"""


@pytest.mark.gpu
def test_relative_mesh_path_resolves_against_scene_folder(gpu, tmp_path):
    scene_dir = tmp_path / "project" / "scenes" / "sub"
    (scene_dir / "meshes").mkdir(parents=True)
    (scene_dir / "meshes" / "quad.obj").write_text(OBJ_QUAD)
    (scene_dir / "quad.toml").write_text(QUAD_SCENE)
    # a decoy at the same relative path from the current directory: reading it would fail
    cwd = tmp_path / "elsewhere"
    (cwd / "meshes").mkdir(parents=True)
    (cwd / "meshes" / "quad.obj").write_text("this is not an OBJ file\nf 1 2 99\n")
    out = cwd / "quad.png"
    proc = cli("render", os.path.relpath(scene_dir / "quad.toml", cwd), "-o", "quad.png", cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "quad.png\n"
    png = read_png8(out)
    assert png.shape == (24, 32, 4)
    glow = to_png8(np.array([[[1.0, 0.5, 0.25, 1.0]]]))[0, 0]
    np.testing.assert_array_equal(png[12, 16], glow)      # the quad, in the middle
    np.testing.assert_array_equal(png[0, 0], [0, 0, 0, 255])
    assert 0.05 < np.all(png == glow, axis=-1).mean() < 0.9


# --------------------------------------------------------------------------------------------
# info
# --------------------------------------------------------------------------------------------

@pytest.mark.gpu
def test_info(gpu):
    proc = cli("info")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("adapter:") and len(lines[0]) > len("adapter:  ")
    assert any(l.startswith("backend:") for l in lines)
    assert "limits:" in lines
    assert any(l.strip().startswith("max-texture-dimension-2d:") for l in lines)


@pytest.mark.gpu
def test_info_json(gpu, info_json):
    info = json.loads(info_json.stdout)
    for key in ("adapter", "backend", "adapter_type", "vendor", "description"):
        assert isinstance(info[key], str)
    assert info["adapter"] and info["backend"]
    assert isinstance(info["features"], list)
    assert isinstance(info["limits"], dict) and info["limits"]["max-texture-dimension-2d"] >= 2048


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------

# name -> (scene file name, its text or None for no file, extra arguments, output name,
#          substrings the message must hold; "{scene}" / "{out}" stand for the paths)
BAD = {
    "missing scene": ("missing.toml", None, [], "out.png", ["{scene}", "file not found"]),
    "yaml scene": ("scene.yaml", "[camera]\nfov_y = 40\n", [], "out.png",
                   ["{scene}", "unsupported scene format '.yaml'"]),
    "unknown field": ("scene.toml", "[camera]\nfov = 40\n", [], "out.png",
                      ["{scene}", "camera.fov:", "unknown field", "fov_y"]),
    "width 0": ("scene.toml", "[output]\nwidth = 0\n", [], "out.png",
                ["{scene}", "output.width:", "[1, 16384]", "(got 0)"]),
    "zero attenuation": ("scene.toml", '[[lights]]\ntype = "point"\nattenuation = [0, 0, 0]\n', [],
                         "out.png", ["{scene}", "lights[0].attenuation:", "(got [0, 0, 0])"]),
    "spot cutoff 120": ("scene.toml", '[[lights]]\ntype = "spot"\ncutoff = 120\n', [], "out.png",
                        ["{scene}", "lights[0].cutoff:", "[0, 90]", "(got 120)"]),
    "missing mesh": ("scene.toml", '[[objects]]\nmesh = "meshes/nope.obj"\n', [], "out.png",
                     ["{scene}", "objects[0].mesh:", "not found", "nope.obj"]),
    "toml syntax": ("scene.toml", "[camera\nfov_y = 40\n", [], "out.png",
                    ["{scene}", "TOML syntax error", "line 1"]),
    "jpg output": ("scene.toml", "", [], "out.jpg", ["{out}", "unsupported image format '.jpg'"]),
    "output folder missing": ("scene.toml", "", [], "no/such/out.png", ["{out}", "folder does not exist"]),
    "size 0x10": ("scene.toml", "", ["--size", "0x10"], "out.png", ["--size", "0x10"]),
    "size abc": ("scene.toml", "", ["--size", "abc"], "out.png", ["--size", "abc"]),
    "samples 3": ("scene.toml", "", ["--samples", "3"], "out.png", ["--samples", "3"]),
}


def run_bad(tmp_path, case, existing: bool, env=None):
    scene_name, text, extra, out_name, needles = BAD[case]
    work = tmp_path / "work"
    work.mkdir()
    scene = work / scene_name
    if text is not None:
        scene.write_text(text)
    out = work / out_name
    sentinel = b"an existing output file that must survive\n"
    if existing and out.parent.is_dir():
        out.write_bytes(sentinel)
    before = sorted(p.relative_to(work) for p in work.rglob("*"))
    proc = cli("render", scene, "-o", out, "--size", "32x24", *extra, cwd=work, env=env)
    return proc, scene, out, needles, before, work, sentinel


@pytest.mark.parametrize("existing", [False, True], ids=["no-output", "existing-output"])
@pytest.mark.parametrize("case", list(BAD))
def test_bad_input(tmp_path, case, existing):
    proc, scene, out, needles, before, work, sentinel = run_bad(tmp_path, case, existing)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and proc.stderr.endswith("\n"), proc.stderr
    line = lines[0]
    assert line.startswith("wgpu-illum: error: "), line
    for needle in needles:
        assert needle.format(scene=scene, out=out) in line, (needle, line)
    assert proc.stdout == ""
    # nothing written: no output, no temporary file, an existing output byte-identical
    assert sorted(p.relative_to(work) for p in work.rglob("*")) == before
    if existing and out.parent.is_dir():
        assert out.read_bytes() == sentinel
    else:
        assert not out.exists()


NO_ADAPTER = {"WGPU_ILLUM_ADAPTER": "no-such-adapter-for-wgpu-illum-tests"}


def test_no_adapter_gives_status_3(tmp_path):
    """The environment the next test uses really keeps the GPU out of reach."""
    out = tmp_path / "x.png"
    proc = cli("render", DEFAULT_SCENE, "-o", out, "--size", "32x24", env=NO_ADAPTER)
    assert proc.returncode == 3, proc.stderr
    assert proc.stderr.startswith("wgpu-illum: error: ") and len(proc.stderr.splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("case", [
    "width 0",
    "spot cutoff 120",
    "missing mesh",
])
def test_bad_input_reported_before_gpu_work(tmp_path, case):
    proc, scene, out, needles, before, work, sentinel = run_bad(tmp_path, case, False, env=NO_ADAPTER)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    for needle in needles:
        assert needle.format(scene=scene, out=out) in proc.stderr
