"""Hostile files II, the output side: every written file verified before it replaces the target,
paths refused before any GPU work, temporary files that a later write can recognise and clean up,
Ctrl-C and decoder noise kept to one line.  Each test fails on the writer of before this change."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from wgpu_illum import cli
from wgpu_illum.core.errors import InputError
from wgpu_illum.images import write as output
from wgpu_illum.images.write import check_output_path, read_image, write_image

ROOT = Path(__file__).resolve().parents[2]
TEXTURES = ROOT / "assets" / "scenes" / "textures.toml"


def ours(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(output.TEMP_PREFIX))


def noise(shape=(480, 640), seed=0) -> np.ndarray:
    """An image that compresses badly (so its file is large)."""
    return np.random.default_rng(seed).random(shape + (4,), dtype=np.float32)


_LIMITED = textwrap.dedent("""
    import resource, sys
    import numpy as np
    from wgpu_illum.images.write import write_image
    target, limit = sys.argv[1], int(sys.argv[2])
    img = np.random.default_rng(0).random((480, 640, 4), dtype=np.float32)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    try:
        write_image(target, img)
    except OSError as e:
        print("OSError", e)
        sys.exit(5)
    print("written")
""")


@pytest.mark.parametrize("ext", [".png", ".exr"])
def test_short_write_under_a_file_size_limit_keeps_the_old_file(tmp_path, ext):
    """ulimit -f (RLIMIT_FSIZE): OpenImageIO's PNG writer does not report the short write; the
    read-back does.  The old image stays, no temporary file is left."""
    target = tmp_path / f"img{ext}"
    write_image(target, noise((8, 8), seed=1))
    before = target.read_bytes()
    proc = subprocess.run([sys.executable, "-c", _LIMITED, str(target), str(16 * 1024)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 5, (proc.stdout, proc.stderr)
    assert proc.stdout.startswith(f"OSError {target}: write failed"), proc.stdout
    assert target.read_bytes() == before
    assert ours(tmp_path) == []
    assert "libpng" not in proc.stderr


def test_a_file_that_does_not_read_back_is_an_io_error(tmp_path, monkeypatch):
    """The verification compares pixels: a file whose bytes changed after the encoder closed it
    (here: truncated behind its back) never replaces the target."""
    target = tmp_path / "img.png"
    target.write_bytes(b"precious")
    real = output._encode

    def encode_then_truncate(oiio, fmt, tmp, spec, data, path):
        real(oiio, fmt, tmp, spec, data, path)
        with open(tmp, "r+b") as f:
            f.truncate(os.path.getsize(tmp) // 2)
    monkeypatch.setattr(output, "_encode", encode_then_truncate)
    with pytest.raises(OSError, match="write failed: the file on disk is incomplete"):
        write_image(target, noise((64, 64)))
    assert target.read_bytes() == b"precious"
    assert ours(tmp_path) == []


def test_output_path_that_is_a_folder_is_refused_before_rendering(tmp_path):
    (tmp_path / "out.png").mkdir()
    with pytest.raises(InputError, match="out.png: output: is a folder, not an image file"):
        check_output_path(tmp_path / "out.png")
    os.mkfifo(tmp_path / "fifo.png")
    with pytest.raises(InputError, match="is a FIFO, not an image file"):
        check_output_path(tmp_path / "fifo.png")


def test_cli_refuses_a_folder_output_before_any_gpu_work(tmp_path, capsys, monkeypatch):
    from wgpu_illum.gpu import context
    monkeypatch.setattr(context.Context, "default", classmethod(lambda cls: pytest.fail("GPU work started")))
    (tmp_path / "out.png").mkdir()
    assert cli.main(["render", str(ROOT / "assets/scenes/default.toml"), "-o", str(tmp_path / "out.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is a folder, not an image file" in err


def test_longest_name_the_folder_takes_is_written(tmp_path):
    """A 244-character name (the temporary file's name is short, so it fits wherever the target fits)."""
    target = tmp_path / ("x" * 240 + ".png")
    write_image(target, noise((4, 4)))
    assert read_image(target).shape == (4, 4, 4)
    name_max = os.pathconf(tmp_path, "PC_NAME_MAX")
    target = tmp_path / ("y" * (name_max - 4) + ".png")
    write_image(target, noise((4, 4)))
    assert target.is_file() and ours(tmp_path) == []
    assert len(output.temp_name()) <= 32


def test_a_name_too_long_is_refused_before_rendering(tmp_path):
    name_max = os.pathconf(tmp_path, "PC_NAME_MAX")
    with pytest.raises(InputError, match=rf"output: file name too long: {name_max + 1} bytes \(at most {name_max} here\)"):
        check_output_path(tmp_path / ("z" * (name_max - 3) + ".png"))


def test_an_unwritable_folder_is_refused_before_rendering(tmp_path, monkeypatch):
    """A read-only folder (mode 0555); root may write anywhere, so there the file system's answer
    (os.access) is made the one a normal user gets - the test runs as root too, as CI does."""
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    if os.geteuid() == 0:
        real = os.access
        monkeypatch.setattr(os, "access", lambda p, mode, **k: False if Path(p) == ro else real(p, mode, **k))
    with pytest.raises(InputError, match="folder is not writable"):
        check_output_path(ro / "x.png")


def test_stale_temporary_files_are_removed_and_live_ones_kept(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True)
    dead_pid = int(dead.stdout)
    old = time.time() - 2 * output.STALE_TEMP_SECONDS
    names = {
        "stale": f"{output.TEMP_PREFIX}{dead_pid}-0123abcd{output.TEMP_SUFFIX}",          # removed
        "young": f"{output.TEMP_PREFIX}{dead_pid}-4567abcd{output.TEMP_SUFFIX}",          # kept: maybe being written
        "live": f"{output.TEMP_PREFIX}{os.getppid()}-89abcdef{output.TEMP_SUFFIX}",        # kept: its writer runs
        "other": ".img.png.u5fra9_e.png",                                                  # not ours: never touched
    }
    for k, n in names.items():
        (tmp_path / n).write_bytes(b"partial")
        if k != "young":
            os.utime(tmp_path / n, (old, old))
    write_image(tmp_path / "img.png", noise((4, 4)))
    left = set(os.listdir(tmp_path))
    assert names["stale"] not in left
    assert {names["young"], names["live"], names["other"], "img.png"} <= left


def test_ctrl_c_during_a_render_is_one_line_and_status_130(tmp_path, capsys, monkeypatch):
    from wgpu_illum.gpu import renderer

    def interrupted(self, scene, **kw):
        raise KeyboardInterrupt
    monkeypatch.setattr(renderer.Renderer, "render_frame", interrupted)
    monkeypatch.setattr(renderer.Renderer, "__init__", lambda self, *a, **k: None)
    out = tmp_path / "x.png"
    assert cli.main(["render", str(ROOT / "assets/scenes/default.toml"), "-o", str(out), "--size", "8x8"]) == 130
    captured = capsys.readouterr()
    assert captured.err == "wgpu-illum: interrupted\n"
    assert not out.exists() and ours(tmp_path) == []


def test_ctrl_c_during_the_write_leaves_no_temporary_file(tmp_path, monkeypatch):
    target = tmp_path / "x.exr"
    target.write_bytes(b"precious")

    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(output, "_verify", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_image(target, noise((8, 8)))
    assert target.read_bytes() == b"precious" and ours(tmp_path) == []


def _scene_with_texture(tmp_path: Path, texture: Path) -> Path:
    text = TEXTURES.read_text().replace('"../textures/checker.png"', f'"{texture}"')
    assert str(texture) in text
    scene = tmp_path / "t.toml"
    scene.write_text(text)
    return scene


def test_truncated_png_texture_gives_only_our_line(tmp_path):
    """libpng prints its own 'libpng error:' line on file descriptor 2; it must not reach the user."""
    trunc = tmp_path / "trunc.png"
    trunc.write_bytes((ROOT / "assets/textures/checker.png").read_bytes()[:2000])
    scene = _scene_with_texture(tmp_path, trunc)
    proc = subprocess.run([sys.executable, "-m", "wgpu_illum", "render", str(scene), "-o", str(tmp_path / "o.png")],
                          capture_output=True, text=True, timeout=120, env={**os.environ, "XDG_RUNTIME_DIR": "/tmp"})
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith("wgpu-illum: error: ") and "truncated or corrupt" in proc.stderr


def test_fifo_texture_is_not_a_regular_file(tmp_path):
    from wgpu_illum.images.read import load_image
    fifo = tmp_path / "tex.png"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match=r"image file .*tex.png is not a regular file \(a FIFO\)"):
        load_image(fifo, source="s.toml", field="materials.m.texture.path")
    with pytest.raises(InputError, match=r"image file not found"):
        load_image(tmp_path / "missing.png", source="s.toml", field="f")


def test_writing_without_a_stderr_file_descriptor(tmp_path):
    """A daemon with file descriptor 2 closed still writes (the decoder-noise capture steps aside)."""
    code = ("import os, sys\nimport numpy as np\nos.close(2)\nfrom wgpu_illum.images.write import write_image\n"
            "write_image(sys.argv[1], np.zeros((4, 4, 4), np.float32))\nprint('ok')\n")
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "x.png")], capture_output=True, text=True,
                          timeout=60)
    assert proc.stdout == "ok\n" and (tmp_path / "x.png").is_file()


def test_an_output_name_with_a_control_character_is_refused(tmp_path):
    """The command line prints the written path as its only stdout line: a newline in the name
    would make it two."""
    for name in ("a\nb.png", "tab\t.exr", "bell\x07.png"):
        with pytest.raises(InputError, match="the path has a control character") as e:
            check_output_path(tmp_path / name)
        assert "\n" not in str(e.value)
    check_output_path(tmp_path / "naïve café.png")       # printable unicode is fine
