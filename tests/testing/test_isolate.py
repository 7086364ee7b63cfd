"""The fuzzer's isolation (wgpu_illum/testing/fuzz/isolate.py): a worker that dies of a signal or
goes silent is a recorded crash and the campaign goes on in a new worker from the next case; a
restarted worker draws the same stream; the per-case peak RSS is measured."""

from __future__ import annotations

import json
import signal
import subprocess
import sys

import pytest

from wgpu_illum.testing.fuzz.isolate import CRASH_AT_ENV, supervise


def test_a_segfaulting_worker_is_recorded_and_the_campaign_goes_on(monkeypatch):
    monkeypatch.setenv(CRASH_AT_ENV, f"{int(signal.SIGSEGV)}:1")
    stats = supervise(4, seed=1, families=("output",), draw_only=True)
    assert stats.tried == 4 and stats.drawn == 3, stats.summary()
    [(case, outcome)] = stats.crashes
    assert case.index == 1 and outcome.kind == "SIGSEGV" and outcome.rc == -signal.SIGSEGV
    assert "output" in case.describe()
    assert "SIGSEGV" in stats.summary()


def test_a_silent_worker_is_killed_as_a_hang(monkeypatch):
    monkeypatch.setenv(CRASH_AT_ENV, f"{int(signal.SIGSTOP)}:2")     # stopped: no report, no exit
    stats = supervise(3, seed=1, families=("output",), draw_only=True, time_limit=0.2, grace=0.3)
    assert stats.tried == 3 and stats.drawn == 2
    [(case, outcome)] = stats.crashes
    assert case.index == 2 and outcome.kind == "hang over 0.2 s", outcome


def _drawn(n: int, skip: int, families: str, run: bool = False) -> dict:
    cmd = [sys.executable, "-m", "wgpu_illum.testing.fuzz", "--worker", "--cases", str(n), "--seed", "5",
           "--skip", str(skip), "--families", families] + ([] if run else ["--draw-only"])
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True)
    reps = [json.loads(x) for x in res.stdout.splitlines()]
    return {r["index"]: r["describe"] for r in reps if r["event"] == "start"}


@pytest.mark.slow
def test_a_restarted_worker_draws_the_same_stream():
    """Restarted inside the first family's block (drawn from the block's start) and inside a later
    one (the blocks before it not drawn at all)."""
    families = "classic,sidefile,image,texels,unwrap,output"
    whole = _drawn(24, 0, families)
    assert sorted(whole) == list(range(24))
    for skip in (13, 19):
        rest = _drawn(24, skip, families)
        assert sorted(rest) == list(range(skip, 24))
        assert {i: whole[i] for i in rest} == rest


@pytest.mark.slow
def test_a_worker_that_runs_its_cases_draws_what_one_that_skips_draws():
    """Running cases loads modules (trimesh, OpenImageIO, the GPU stack); the stream must not
    depend on them."""
    ran, skipped = _drawn(8, 0, "classic,output", run=True), _drawn(8, 3, "classic,output")
    assert {i: ran[i] for i in skipped} == skipped


def test_peak_rss_is_per_case():
    """VmHWM is reset before each case: a case that allocates 200 MiB reports it, the next does not."""
    from wgpu_illum.testing.fuzz.runner import peak_rss, reset_peak_rss
    import numpy as np
    assert reset_peak_rss()
    base = peak_rss()
    a = np.ones(200 * 2**20 // 8)
    high = peak_rss()
    del a
    assert reset_peak_rss()
    low = peak_rss()
    assert high - base > 150 * 2**20 and low < high - 150 * 2**20, (base, high, low)


def test_preload_imports_every_module_of_the_package():
    """preload.py names every module (a new module missing from it would change the stream of a
    restarted worker once a case loads it)."""
    import ast
    import pkgutil
    from pathlib import Path

    import wgpu_illum
    import wgpu_illum.testing.fuzz.preload as preload
    tree = ast.parse(Path(preload.__file__).read_text())
    imported = {a.name for node in tree.body if isinstance(node, ast.Import) for a in node.names}
    modules = {m.name for m in pkgutil.walk_packages(wgpu_illum.__path__, "wgpu_illum.")
               if not m.name.endswith("__main__") and not m.name.startswith("wgpu_illum.testing")}
    assert modules == imported, (sorted(modules - imported), sorted(imported - modules))
