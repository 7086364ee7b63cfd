"""Fuzzed scene and mesh files through the command line's own path (``wgpu_illum.cli.main``, in
process, with stderr captured): every case must render or give the documented one-line error with
exit status 2 - never a traceback, a hang (each case has a time limit), a GPU error or a malformed
message.  See wgpu_illum/testing/fuzz/ (strategies.py and mutations.py: the generators; runner.py:
the judge); ``make fuzz`` runs 10**4 cases.

A fixed set of 1000 generated cases of the classic flavours (hypothesis, derandomised, in process)
and the named bad inputs run here; most are rejected before any GPU work, so the whole file takes
well under a minute on lavapipe.  The hostile-file families (families.py: FIFOs, bombs) need a
worker process to be survivable - tests/testing/test_isolate.py - and run in ``make fuzz``.
"""

from __future__ import annotations

import os

import pytest

from wgpu_illum.testing.fuzz.campaign import run
from wgpu_illum.testing.fuzz.files import Case, Nested, to_json, to_toml
from wgpu_illum.testing.fuzz.named import named_cases
from wgpu_illum.testing.fuzz.runner import alarm_after, run_case

CASES = 1000


@pytest.fixture(scope="module")
def seeded_run(ctx):
    """The derandomised run; on the first bad case hypothesis shrinks it and the test fails with
    the minimal case and what went wrong."""
    return run(CASES, derandomize=True, shrink=True, time_limit=30.0, families=("classic",))


@pytest.mark.slow
def test_seeded_fuzz_cases_render_or_fail_cleanly(seeded_run):
    stats = seeded_run
    assert stats.tried >= CASES
    assert not stats.crashes, [(o.kind, o.detail[:300]) for _, o in stats.crashes[:5]]


@pytest.mark.slow
def test_seeded_fuzz_is_not_vacuous(seeded_run):
    """The mix reaches every flavour, both formats, renders and many kinds of rejection."""
    stats = seeded_run
    assert set(stats.flavours) == {"valid", "mutated", "bytes", "mesh", "junk"}, stats.flavours
    assert set(stats.formats) == {"toml", "json"}
    assert stats.sized["the file's size"] > 0 and stats.sized["--size 16x12"] > 0
    assert stats.rendered >= CASES // 10, stats.summary()
    rejected = sum(stats.rejected.values())
    assert rejected >= CASES // 3, stats.summary()
    assert {"syntax error", "wrong type", "mesh file", "not UTF-8"} <= set(stats.rejected), stats.summary()
    assert len(stats.rejected) >= 8, stats.summary()


@pytest.mark.slow
def test_no_python_warnings_reach_stderr(seeded_run):
    """Warnings (numpy overflow in a cast, trimesh's parsers) would break the one-line contract."""
    assert not seeded_run.warnings, seeded_run.warnings.most_common(5)


@pytest.mark.parametrize("what, case, expected", named_cases(), ids=[c[0] for c in named_cases()])
def test_named_bad_inputs(ctx, what, case, expected):
    outcome = run_case(case)
    assert outcome.ok, (outcome.kind, outcome.detail[:500])
    if expected == "rendered":
        assert outcome.status == "rendered", outcome.stderr
    else:
        assert outcome.status == "rejected", outcome
        assert expected in outcome.stderr, outcome.stderr


# --------------------------------------------------------------------------------------------
# the judge itself
# --------------------------------------------------------------------------------------------

def test_judge_flags_a_traceback(monkeypatch):
    from wgpu_illum import cli

    def broken(argv=None):
        raise KeyError("boom")
    monkeypatch.setattr(cli, "main", broken)
    o = run_case(Case("junk", "toml", b""))
    assert o.status == "crash" and o.kind == "traceback KeyError" and "boom" in o.detail


def test_judge_flags_two_lines_and_other_exit_codes(monkeypatch):
    import sys

    from wgpu_illum import cli

    def two_lines(argv=None):
        print("wgpu-illum: error: a\nsecond line", file=sys.stderr)
        return 2
    monkeypatch.setattr(cli, "main", two_lines)
    assert run_case(Case("junk", "toml", b"")).kind == "bad error line"
    monkeypatch.setattr(cli, "main", lambda argv=None: 4)
    assert run_case(Case("junk", "toml", b"")).kind == "exit 4 (GPU error)"


def test_judge_takes_notes_on_a_render_but_not_an_error_line(monkeypatch):
    """A render may print one-line notes (a warning, progress of a long unwrap), never an error
    line or anything else."""
    import sys

    from wgpu_illum import cli

    def render_with(lines):
        def fake(argv):
            out = argv[argv.index("-o") + 1]
            from wgpu_illum.images.write import write_image
            import numpy as np
            write_image(out, np.zeros((12, 16, 4), np.float32))
            print(out)
            for line in lines:
                print(line, file=sys.stderr)
            return 0
        return fake
    notes = ["wgpu-illum: warning: s.toml: the scene has no objects; the image is the background only",
             "wgpu-illum: light-map uvs for objects[0] (20000 triangles): 2 s"]
    monkeypatch.setattr(cli, "main", render_with(notes))
    assert run_case(Case("junk", "toml", b"")).status == "rendered"
    for bad in (["wgpu-illum: error: but it rendered"], ["some library's chatter"]):
        monkeypatch.setattr(cli, "main", render_with(bad))
        assert run_case(Case("junk", "toml", b"")).kind == "bad render", bad


def test_judge_flags_a_hang(monkeypatch):
    import time

    from wgpu_illum import cli
    monkeypatch.setattr(cli, "main", lambda argv=None: time.sleep(30))
    t0 = time.perf_counter()
    o = run_case(Case("junk", "toml", b""), time_limit=0.5)
    assert o.kind == "timeout" and time.perf_counter() - t0 < 5


def test_writers_round_trip():
    import json
    import tomllib
    data = {"a": [1, 2.5, "x\"y\\\n\x7f"], "t": {"k y": {"z": True}}, "lights": [{"type": "point"}, {"type": "spot"}],
            "n": float("nan"), "i": float("-inf"), "big": 10**30}
    for tables in (True, False):
        back = tomllib.loads(to_toml(data, tables))
        assert back["a"] == data["a"] and back["t"] == data["t"] and back["lights"] == data["lights"]
        assert back["big"] == 10**30 and back["i"] == float("-inf")
    back = json.loads(to_json(data))
    assert back["a"] == data["a"] and back["lights"] == data["lights"]
    deep = to_json({"x": Nested(100_000)})
    assert len(deep) > 200_000


def test_largest_valid_output_size_fails_cleanly(ctx, tmp_path, capsys):
    from wgpu_illum import cli
    scene = tmp_path / "s.toml"
    scene.write_text('[[objects]]\nprimitive = "box"\n')
    with alarm_after(60):
        rc = cli.main(["render", str(scene), "-o", str(tmp_path / "o.png"), "--size", "16384x16384", "--quiet"])
    err = capsys.readouterr().err
    assert rc in (2, 4) and len(err.splitlines()) == 1 and err.startswith("wgpu-illum: error: "), err


def test_judge_flags_a_swallowed_timeout(monkeypatch):
    """Code that catches every exception (trimesh's loaders) may swallow the alarm's CaseTimeout
    and go on to exit 0: still a timeout."""
    import time

    from wgpu_illum import cli

    def swallow(argv=None):
        try:
            time.sleep(5)
        except BaseException:  # noqa: BLE001 - what the code under test does
            pass
        return 0
    monkeypatch.setattr(cli, "main", swallow)
    o = run_case(Case("junk", "toml", b""), time_limit=0.3)
    assert o.status == "crash" and o.kind == "timeout" and "swallowed" in o.detail, o


def test_judge_flags_a_render_that_should_have_been_refused(ctx):
    o = run_case(Case("x", "toml", b"", must_reject="it reads a file outside the folder"))
    assert o.status == "crash" and o.kind == "bad render" and "outside the folder" in o.detail, o


def test_judge_takes_an_output_error_naming_the_output(ctx):
    """An error about the output names the output path, not the scene; a folder that was there
    before the run is not an output the run wrote."""
    o = run_case(Case("output", "toml", b"", output="x.png", out_special={"x.png": "dir"}))
    assert o.status == "rejected" and o.kind == "output path", o
    o = run_case(Case("output", "toml", b"", output="nope/x.png"))
    assert o.status == "rejected" and "folder does not exist" in o.stderr, o
    o = run_case(Case("output", "toml", b"", output="o.exr"))
    assert o.status == "rendered", o


def test_cases_lay_out_root_paths_and_links(ctx):
    """``@ROOT@`` becomes the case's folder; ``link:T`` is a symbolic link to T: an absolute path to
    a file outside the scene folder renders, and is refused with --restrict-paths."""
    from wgpu_illum.testing.fuzz.files import TETRA_F, TETRA_V, write_mesh
    mesh = write_mesh("obj", TETRA_V, TETRA_F)
    for mesh_path, special in (("@ROOT@/outside.obj", {}), ("link.obj", {"link.obj": "link:../outside.obj"})):
        text = f'[[objects]]\nmesh = "{mesh_path}"\n'.encode()
        case = Case("x", "toml", text, {"../outside.obj": mesh}, special)
        assert run_case(case).status == "rendered"
        case.extra_args = ("--restrict-paths",)
        o = run_case(case)
        assert o.status == "rejected" and o.kind == "path outside the folder", o


@pytest.mark.slow
def test_every_family_draws():
    """Each hostile-file family yields cases its runner can lay out (drawn, not run: some crash
    the renderer today)."""
    from hypothesis import HealthCheck, given, settings

    from wgpu_illum.testing.fuzz.families import FAMILIES
    from wgpu_illum.testing.fuzz.runner import _write_case
    import tempfile
    from pathlib import Path
    for name, strategy in FAMILIES.items():
        seen = []

        @settings(max_examples=15, derandomize=True, database=None, suppress_health_check=list(HealthCheck))
        @given(strategy)
        def lay(case):
            assert case.flavour == name and case.use_size
            with tempfile.TemporaryDirectory() as d:
                scene, out = _write_case(case, Path(d))
                assert os.path.lexists(scene) and b"@ROOT@" not in scene.read_bytes()
            seen.append(case.note)
        lay()
        assert len(set(seen)) >= 5, (name, seen)
