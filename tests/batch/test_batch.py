"""The batch folder: frames and manifest, --resume, a killed worker's frame retried (the folder bit-identical
to a serial run's), a frame failing on bad input, the stale-temporary scan once per batch, the progress line."""

import json
import os
import signal
import time

import pytest

import wgpu_illum.batch.output as output_mod
from wgpu_illum.batch.local import InlineExecutor, LocalExecutor
from wgpu_illum.batch.output import MANIFEST
from wgpu_illum.batch.progress import progress_line
from wgpu_illum.batch.run import run_batch
from wgpu_illum.batch.sweep import sweep_from_dict
from wgpu_illum.core.errors import InputError
from wgpu_illum.images.write import TEMP_PREFIX

SCENE = {"output": {"width": 32, "height": 24}, "camera": {"eye": [0, 0, 4]},
         "lights": [{"type": "point", "position": [2, 2, 3]}], "objects": [{"primitive": "sphere"}]}


def sweep(values=(0.5, 1.0, 1.5, 2.0), size=(32, 24), **extra):
    scene = dict(SCENE, output={"width": size[0], "height": size[1]})
    return sweep_from_dict({"scene": scene, "vary": [{"field": "lights[0].intensity", "values": list(values)}],
                            **extra})


def files(folder) -> dict:
    """The folder's frames, name -> bytes, and the manifest without timings and workers."""
    out = {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.name != MANIFEST}
    recs = [json.loads(line) for line in (folder / MANIFEST).read_text().splitlines()]
    out[MANIFEST] = [{k: v for k, v in r.items() if k not in ("render_s", "write_s", "worker")} for r in recs]
    return out


def test_progress_line():
    assert progress_line(40, 120, 40, 10.0) == "[##########--------------------]  40/120 frames    4.0 frames/s  20 s left"
    assert progress_line(0, 5, 0, 1.0).endswith("time left: after the first frame")
    assert progress_line(5, 5, 2, 1.0).endswith("2.0 frames/s  done")
    assert "1 min 40 s left" in progress_line(100, 200, 100, 100.0)


def test_batch_folder_frames_manifest_and_resume(tmp_path, renderer):
    s = sweep()
    rep = run_batch(s, tmp_path / "a", executor=InlineExecutor(renderer), progress=False)
    assert rep.rendered == 4 and not rep.failed and rep.first_frame_s is not None
    first = files(tmp_path / "a")
    assert sorted(first) == [f"frame_00000{i}.png" for i in range(4)] + [MANIFEST]
    assert [r["frame"] for r in first[MANIFEST]] == [0, 1, 2, 3]
    assert first[MANIFEST][2]["values"] == {"lights[0].intensity": 1.5}
    # damage: one frame's bytes changed, one frame gone, the manifest's last line cut short
    a = tmp_path / "a"
    (a / "frame_000001.png").write_bytes(b"x" + first["frame_000001.png"][1:])
    (a / "frame_000002.png").unlink()
    lines = (a / MANIFEST).read_text().splitlines()
    (a / MANIFEST).write_text("\n".join(lines[:-1] + [lines[-1][:20]]) + "\n")
    rep = run_batch(s, a, executor=InlineExecutor(renderer), resume=True, progress=False)
    assert rep.resumed == [0] and rep.rendered == 3
    assert files(a) == first
    # a changed sweep: only the frame whose scene changed is rendered again
    rep = run_batch(sweep((0.5, 1.0, 1.25, 2.0)), a, executor=InlineExecutor(renderer), resume=True, progress=False)
    assert rep.resumed == [0, 1, 3] and rep.rendered == 1


def test_frame_failing_on_bad_input_fails_the_batch_others_kept(tmp_path, renderer):
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = dict(SCENE, objects=[{"mesh": "tri.obj"}])
    s = sweep_from_dict({"scene": scene, "vary": [{"field": "objects[0].mesh",
                                                   "values": ["tri.obj", "missing.obj", "tri.obj"]}]},
                        str(tmp_path / "s.toml"), tmp_path)
    rep = run_batch(s, tmp_path / "out", executor=InlineExecutor(renderer), progress=False)
    assert rep.rendered == 2 and [f[:2] for f in rep.failed] == [(1, "input")]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["frame_000000.png", "frame_000002.png", MANIFEST]
    with pytest.raises(InputError) as e:
        rep.check("s.toml")
    assert str(e.value) == (f"s.toml: frame 1: objects[0].mesh: mesh file not found: {tmp_path / 'missing.obj'} "
                            "(1 frame failed; the other 2 are kept)")


def test_stale_temps_removed_once_per_batch_not_per_frame(tmp_path, renderer, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    stale = out / f"{TEMP_PREFIX}999999999-0123abcd.tmp"      # a pid that cannot exist, an hour old
    stale.write_bytes(b"partial")
    os.utime(stale, (time.time() - 3600,) * 2)
    import wgpu_illum.images.write as write_mod
    calls = []
    real = write_mod.remove_stale_temps
    monkeypatch.setattr(write_mod, "remove_stale_temps", lambda *a, **k: calls.append(a) or real(*a, **k))
    monkeypatch.setattr(output_mod, "remove_stale_temps", write_mod.remove_stale_temps)
    run_batch(sweep(), out, executor=InlineExecutor(renderer), progress=False)
    assert not stale.exists() and len(calls) == 1


@pytest.mark.gpu
@pytest.mark.slow
def test_killed_worker_frame_retried_folder_identical_to_serial(tmp_path, renderer):
    s = sweep(values=(0.5, 0.75, 1.0, 1.25, 1.5), size=(512, 512))
    run_batch(s, tmp_path / "serial", executor=InlineExecutor(renderer), progress=False)
    ex = LocalExecutor(1)
    killed = []

    def kill_after_first(outcome):
        if not killed:                       # the worker has frame 1 in flight already (sent before this outcome)
            pid = ex.pids()["local-0"]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)
    rep = run_batch(s, tmp_path / "local", executor=ex, progress=False, on_frame=kill_after_first)
    assert rep.retried == [1] and not rep.failed and ex.dead_pids == set(killed)
    assert files(tmp_path / "local") == files(tmp_path / "serial")
    workers = [json.loads(line)["worker"] for line in (tmp_path / "local" / MANIFEST).read_text().splitlines()]
    assert workers == ["local-0"] + ["local-1"] * 4
    assert not [p for p in (tmp_path / "local").iterdir() if p.name.startswith(TEMP_PREFIX)]


def test_cli_bad_sweep_refused_before_any_frame(tmp_path, capsys):
    from wgpu_illum.cli import main
    p = tmp_path / "s.json"
    p.write_text(json.dumps({"scene": SCENE, "vary": [{"field": "lights[0].intensty", "values": [1]}]}))
    assert main(["batch", str(p), "-o", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == (f"wgpu-illum: error: {p}: vary[0].field: unknown field 'intensty' in "
                                       "lights[0] (did you mean 'intensity'?)\n")
    assert not (tmp_path / "out").exists()


@pytest.mark.gpu
@pytest.mark.slow
def test_cli_batch_resume_video_and_sheet(tmp_path, capsys):
    pytest.importorskip("imageio_ffmpeg")
    from wgpu_illum.cli import main
    p = tmp_path / "s.json"
    p.write_text(json.dumps({"scene": SCENE, "vary": [{"field": "lights[0].intensity", "linspace": [0.5, 2, 4]}]}))
    out = tmp_path / "out"
    args = ["batch", str(p), "-o", str(out), "--video", str(tmp_path / "v.mp4"),
            "--contact-sheet", str(tmp_path / "sheet.png")]
    assert main(args) == 0
    said = capsys.readouterr()
    assert said.out.splitlines() == [str(tmp_path / "v.mp4"), str(tmp_path / "sheet.png"), str(out)]
    assert "4 of 4 frames rendered" in said.err and "frames/s" in said.err
    first = files(out)
    assert main(["batch", str(p), "-o", str(out), "--resume"]) == 0
    assert "0 of 4 frames rendered (4 kept by --resume)" in capsys.readouterr().err
    assert files(out) == first and (tmp_path / "v.mp4").stat().st_size > 0
