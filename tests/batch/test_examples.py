"""The example sweeps (assets/sweeps/) and what the frames are put together into: the MP4 and the contact sheet."""

from pathlib import Path

import numpy as np
import pytest

from wgpu_illum.batch.assemble import check_video_path, contact_sheet, frame_rgb8, write_video
from wgpu_illum.batch.sweep import load_sweep
from wgpu_illum.core.errors import InputError
from wgpu_illum.images.color import srgb_to_linear
from wgpu_illum.images.write import write_image

SWEEPS = Path(__file__).resolve().parents[2] / "assets" / "sweeps"


def test_turntable_orbits_once_in_120_frames():
    s = load_sweep(SWEEPS / "turntable.toml")
    eyes = np.array([f.scene.camera.eye for f in s.frames])
    assert len(s) == 120 and tuple(eyes[0]) == s.frames[0].scene.camera.eye == (0.0, 2.2, 6.5)
    r = np.hypot(eyes[:, 0], eyes[:, 2])
    assert np.all(np.abs(r / 6.5 - 1) < 2e-3) and np.all(eyes[:, 1] == 2.2)
    angle = np.unwrap(np.arctan2(eyes[:, 0], eyes[:, 2]))
    steps = np.diff(np.append(angle, angle[0] + 2 * np.pi))      # the loop closes: frame 119 -> frame 0
    assert np.allclose(steps, 2 * np.pi / 120, rtol=0.05)


def test_lights_sweep_is_a_cutoff_by_exponent_grid():
    s = load_sweep(SWEEPS / "lights.toml")
    grid = [(f.scene.lights[1].cutoff, f.scene.lights[1].exponent) for f in s.frames]
    assert grid == [(c, e) for c in (10.0, 20.0, 30.0, 45.0) for e in (0.0, 5.0, 20.0, 80.0)]


def _frames(tmp_path, size=(33, 17)) -> list:
    out = []
    for k, colour in enumerate(((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))):
        rgba = np.zeros((size[1], size[0], 4), np.float32)
        rgba[..., :3], rgba[..., 3] = colour, 1.0
        rgba[: size[1] // 2, : size[0] // 2, :3] = 0.2                 # a darker quarter
        out.append(write_image(tmp_path / f"frame_{k:06d}.png", rgba))
    return out


def test_video_h264_frames_in_order(tmp_path):
    ffmpeg = pytest.importorskip("imageio_ffmpeg")
    frames = _frames(tmp_path)                                        # odd 33x17: padded to 34x18
    out = write_video(frames, tmp_path / "v.mp4", fps=10)
    reader = ffmpeg.read_frames(str(out))
    meta = next(reader)
    assert meta["size"] == (34, 18) and meta["fps"] == 10
    got = [np.frombuffer(b, np.uint8).reshape(18, 34, 3)[:17, :33] for b in reader]
    assert len(got) == 3
    for g, f in zip(got, frames):                                     # H.264 at CRF 18: close, not exact
        assert np.abs(g.astype(int) - frame_rgb8(f).astype(int))[4:-4, 4:-4].mean() < 6


def test_video_path_checked_before_rendering(tmp_path):
    with pytest.raises(InputError, match=r"--video: the video must be an \.mp4 file"):
        check_video_path(tmp_path / "v.avi")
    with pytest.raises(InputError, match="folder does not exist"):
        check_video_path(tmp_path / "nope" / "v.mp4")


def test_contact_sheet_frames_row_by_row(tmp_path):
    frames = _frames(tmp_path, (8, 6))
    sheet = frame_rgb8(contact_sheet(frames, tmp_path / "sheet.png", columns=2))
    assert sheet.shape == (6 * 2 + 2, 8 * 2 + 2, 3)
    assert tuple(sheet[5, 7]) == (255, 0, 0) and tuple(sheet[5, 17]) == (0, 255, 0)
    assert tuple(sheet[13, 7]) == (0, 0, 255) and tuple(sheet[13, 17]) == (0, 0, 0)   # an empty cell
    assert tuple(sheet[0, 0]) == tuple(frame_rgb8(frames[0])[0, 0])
    assert np.allclose(srgb_to_linear(sheet[0, 0] / 255.0), 0.2, atol=0.01)
