"""What a new user following the README meets: the Python API accepts what files accept, the
commands end with a line that says how it went, an empty scene is not silent."""

from pathlib import Path

import numpy as np
import pytest

import wgpu_illum as wi
from wgpu_illum import cli
from wgpu_illum.images.write import read_image, write_image

ROOT = Path(__file__).resolve().parents[2]


def test_output_background_takes_three_numbers_as_files_do():
    s = wi.Scene(output=wi.Output(background=(1.0, 0.5, 0.25)))
    s.validate()
    assert s.output.background == (1.0, 0.5, 0.25, 1.0)
    assert wi.Output(background=[0, 0, 0, 0.5]).background == [0, 0, 0, 0.5]


def test_object_primitive_takes_the_string_shorthand_as_files_do():
    s = wi.Scene(objects=[wi.Object(primitive="sphere")])
    s.validate()
    assert s.objects[0].primitive == wi.Primitive("sphere")
    with pytest.raises(wi.InputError, match=r"objects\[0\]\.primitive\.kind: must be one of .*'sphere'"):
        wi.Scene(objects=[wi.Object(primitive="spere")]).validate()


@pytest.mark.parametrize("channels", [1, 3, 4])
@pytest.mark.parametrize("ext", [".png", ".exr"])
def test_write_image_takes_the_channel_counts_its_message_names(tmp_path, channels, ext):
    img = np.random.default_rng(channels).random((5, 7, channels), dtype=np.float32)
    out = write_image(tmp_path / f"x{ext}", img)
    back = read_image(out)
    assert back.shape == (5, 7, channels)
    if ext == ".exr":
        np.testing.assert_array_equal(back, img)


@pytest.mark.gpu
def test_check_ends_with_a_pass_line(capsys):
    rc = cli.main(["check", str(ROOT / "assets/scenes/default.toml"), "--size", "48x32"])
    out = capsys.readouterr().out.splitlines()
    assert rc == 0
    assert out[-1].startswith("check: PASS: worst err/bound ") and "(at most 1)" in out[-1]


@pytest.mark.gpu
def test_empty_scene_renders_with_a_warning(tmp_path, capsys):
    scene = tmp_path / "empty.toml"
    scene.write_text("")
    out = tmp_path / "empty.png"
    assert cli.main(["render", str(scene), "-o", str(out), "--size", "8x6", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == (f"wgpu-illum: warning: {scene}: the scene has no objects; the image is the "
                            "background only\n")
    assert captured.out == f"{out}\n" and read_image(out).shape == (6, 8, 4)
