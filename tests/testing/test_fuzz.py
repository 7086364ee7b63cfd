"""Fuzzed scene and mesh files through the command line's own path (``wgpu_illum.cli.main``, in
process, with stderr captured): every case must render or give the documented one-line error with
exit status 2 - never a traceback, a hang (each case has a time limit), a GPU error or a malformed
message.  See wgpu_illum/testing/fuzz/ (strategies.py and mutations.py: the generators; runner.py:
the judge); ``make fuzz`` runs 10**4 cases.

A fixed set of 1000 generated cases (hypothesis, derandomised) and the named bad inputs run here;
most are rejected before any GPU work, so the whole file takes well under a minute on lavapipe.
"""

from __future__ import annotations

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
    return run(CASES, derandomize=True, shrink=True, time_limit=30.0)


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
