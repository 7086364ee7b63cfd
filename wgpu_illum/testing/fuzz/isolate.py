"""Cases run in a worker process, so that a segfault, a native hang or a runaway allocation is a
recorded failure and not the end of the campaign.

The parent (:func:`supervise`) starts ``python -m wgpu_illum.testing.fuzz --worker --cases N --seed S
--skip K``; the worker (:func:`work`) draws the same seeded hypothesis streams (one per family's
block of cases, shares.blocks), skips the first K cases without running them (blocks wholly
before K are not even drawn), and for each later case prints one JSON line on its report stream
before the case (``{"event": "start", "index": i, ...}``) and one after it (the outcome: status,
kind, seconds, peak RSS, the error line).  Its own stdout is moved onto stderr, so nothing native
code prints can corrupt the reports.  The parent watches the stream and the worker's memory:

* the worker exits with a signal (``SIGSEGV``, ``SIGABRT``...) or another status during a case
  (faulthandler's exit after a native hang is status 1): the case is a crash of that kind;
* no report for ``time_limit + GRACE`` seconds after a start: the worker is killed and the case is
  a crash "hang over T s" (the worker's own SIGALRM records Python-level hangs at ``time_limit``);
* the worker's resident set passes ``memory_limit``: killed, a crash "memory over N GiB";

and a new worker is started at K = that case + 1.  Each case is also laid out in a folder of its
own under the work folder; a dead worker's is saved with ``--save``.

The same stream on restart: hypothesis mixes literals of the *local* modules loaded when it
draws into its choices, so the worker imports every module of the package (:func:`preload`)
before the first draw (preload.py: static imports of every module); after that no local module
is loaded while it runs, and a worker that
skips K cases draws what one that ran them drew (tests/testing/test_isolate.py checks it).

No pickling: the reports are JSON, the case is re-drawn, never sent."""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from wgpu_illum.testing.fuzz.runner import CASE_TIME_LIMIT, Outcome, peak_rss

__all__ = ["supervise", "work", "preload"]

#: Seconds past the per-case limit before the parent kills a silent worker (its own alarm, a
#: Python exception at ``time_limit``, needs a moment to unwind and report).
GRACE = 5.0
#: Default cap on a worker's resident set: past any case that renders at 16x12 (they peak at about
#: 0.3 GiB here) and far below the 23 GiB this shared machine has (an 8192^2 PNG bomb reached 10
#: GiB, a 16384^2 one 17 GiB, before they were capped).
MEMORY_LIMIT = 4 * 2**30
#: How often the parent samples the worker's memory.
POLL = 0.1
#: Seconds a worker may take to start (import, preload, draw the skipped cases) before its first
#: report; it takes about 3 s here, plus about 0.01 s per skipped case.
START_LIMIT = 300.0
#: The environment variable that makes the worker kill itself with this signal number at the case
#: of the given index (``"SIG:INDEX"``): how the tests show that a crash is recorded.
CRASH_AT_ENV = "WGPU_ILLUM_FUZZ_CRASH_AT"


def preload() -> list[str]:
    """Import every module of ``wgpu_illum`` (preload.py), so that hypothesis sees the same local
    literals in every worker; the names of the package's modules now loaded."""
    import wgpu_illum.testing.fuzz.preload  # noqa: F401
    return sorted(m for m in sys.modules if m.startswith("wgpu_illum."))


# ------------------------------------------------------------------------------------------------
# the worker
# ------------------------------------------------------------------------------------------------

def _report_stream():
    """The worker's report stream: the original stdout; fd 1 then points at stderr."""
    fd = os.dup(1)
    os.dup2(2, 1)
    sys.stdout = open(1, "w", closefd=False)
    return open(fd, "w", buffering=1)


def _crash_at() -> tuple[int, int] | None:
    spec = os.environ.get(CRASH_AT_ENV)
    if not spec:
        return None
    sig, index = spec.split(":")
    return int(sig), int(index)


def work(n: int, seed: int, skip: int = 0, *, time_limit: float = CASE_TIME_LIMIT, workdir: str | None = None,
         families=None, draw_only: bool = False) -> int:
    """The worker: draw ``n`` cases of the seeded stream, run those from index ``skip`` on, and
    report each as JSON lines (see the module doc).  ``draw_only``: report the cases without
    running them (for the stream test)."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hseed
    from wgpu_illum.testing.fuzz.shares import SHARES, blocks
    from wgpu_illum.testing.fuzz.runner import run_case
    from wgpu_illum.testing.fuzz.strategies import family_strategies

    preload()
    out = _report_stream()
    crash = _crash_at()
    strategies = family_strategies()

    def report(**kw):
        out.write(json.dumps(kw, ensure_ascii=True) + "\n")
        out.flush()

    def one(i: int, case):
        if i < skip:
            return
        report(event="start", index=i, flavour=case.flavour, fmt=case.fmt, use_size=case.use_size,
               describe=case.describe()[:600])
        if crash is not None and crash[1] == i:
            os.kill(os.getpid(), crash[0])
        if draw_only:
            report(event="end", index=i, status="drawn", kind="drawn", seconds=0.0, peak_rss=0)
            return
        o = run_case(case, time_limit=time_limit, workdir=workdir)
        report(event="end", index=i, status=o.status, kind=o.kind, rc=o.rc, seconds=o.seconds,
               peak_rss=o.peak_rss, line=o.stderr.split("\n")[0][:500], detail=o.detail[-2000:],
               warnings=o.warnings)

    for family, first, count in blocks(n, tuple(families or SHARES)):
        if count == 0 or first + count <= skip:
            continue                            # a block wholly before the restart: not drawn
        index = [first - 1]

        @hseed(seed)
        @settings(max_examples=count, deadline=None, database=None, suppress_health_check=list(HealthCheck),
                  phases=[Phase.generate])
        @given(strategies[family])
        def block(case):
            index[0] += 1
            one(index[0], case)

        block()
    report(event="done", cases=n)
    return 0


# ------------------------------------------------------------------------------------------------
# the parent
# ------------------------------------------------------------------------------------------------

class CaseInfo:
    """What the parent knows of a case: its start report."""

    def __init__(self, rep: dict):
        self.index = rep["index"]
        self.flavour, self.fmt, self.use_size = rep["flavour"], rep["fmt"], rep["use_size"]
        self._describe = rep["describe"]

    def describe(self) -> str:
        return self._describe


def _signal_name(rc: int) -> str:
    try:
        return signal.Signals(-rc).name
    except ValueError:
        return f"signal {-rc}"


def _tail(path: Path, n: int = 2000) -> str:
    try:
        with open(path, "rb") as f:
            f.seek(max(0, os.path.getsize(path) - n))
            return f.read().decode("utf-8", "replace")
    except OSError:
        return ""


class _Worker:
    """One worker process and its report stream."""

    def __init__(self, n, seed, skip, time_limit, workdir, families, log: Path, draw_only: bool):
        cmd = [sys.executable, "-m", "wgpu_illum.testing.fuzz", "--worker", "--cases", str(n), "--seed", str(seed),
               "--skip", str(skip), "--time-limit", str(time_limit), "--workdir", str(workdir)]
        if families:
            cmd += ["--families", ",".join(families)]
        if draw_only:
            cmd.append("--draw-only")
        self.log = log
        self.err = open(log, "wb")
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self.err, stdin=subprocess.DEVNULL)
        self.buf = b""
        self.hwm = 0

    def lines(self, timeout: float):
        """Report lines that arrived within ``timeout`` seconds (empty at EOF or silence)."""
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        if not ready:
            return [], False
        chunk = os.read(self.proc.stdout.fileno(), 65536)
        if not chunk:
            return [], True
        self.buf += chunk
        *done, self.buf = self.buf.split(b"\n")
        return [json.loads(x) for x in done if x.strip()], False

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        self.err.close()


def _outcome(kind: str, detail: str, seconds: float, peak: int, rc=None) -> Outcome:
    return Outcome("crash", kind, rc, "", detail, seconds, peak_rss=peak)


def supervise(n: int, seed: int, *, time_limit: float = CASE_TIME_LIMIT, memory_limit: int = MEMORY_LIMIT,
              families=None, stats=None, progress=None, save: str | None = None, grace: float = GRACE,
              draw_only: bool = False):
    """Run ``n`` seeded cases in worker processes (see the module doc); returns the Stats.
    ``draw_only``: the workers draw and report the cases without running them (for tests)."""
    from wgpu_illum.testing.fuzz.campaign import Stats
    stats = stats if stats is not None else Stats()
    with tempfile.TemporaryDirectory(prefix="wgpu-illum-fuzz-work-") as tmp:
        skip, failed_starts = 0, 0
        while skip < n:
            workdir = Path(tmp) / f"w{skip}"
            workdir.mkdir()
            w = _Worker(n, seed, skip, time_limit, workdir, families, Path(tmp) / f"w{skip}.log", draw_only)
            current, started, outcome, heard = None, 0.0, None, time.perf_counter()
            try:
                while True:
                    lines, eof = w.lines(POLL)
                    if lines:
                        heard = time.perf_counter()
                    for rep in lines:
                        if rep["event"] == "start":
                            current, started = CaseInfo(rep), time.perf_counter()
                        elif rep["event"] == "end":
                            o = Outcome(rep["status"], rep["kind"], rep.get("rc"), rep.get("line", ""),
                                        rep.get("detail", ""), rep["seconds"], rep.get("warnings", []),
                                        rep.get("peak_rss", 0))
                            stats.add(current, o)
                            skip, current = rep["index"] + 1, None
                            failed_starts = 0
                            if progress is not None:
                                progress(stats)
                        elif rep["event"] == "done":
                            skip = n
                    if eof or skip >= n:
                        break
                    if current is None and time.perf_counter() - heard > START_LIMIT:
                        break
                    if current is not None:
                        rss = peak_rss(w.proc.pid, "VmRSS")
                        w.hwm = max(w.hwm, rss)
                        elapsed = time.perf_counter() - started
                        if rss > memory_limit:
                            outcome = _outcome(f"memory over {memory_limit / 2**30:g} GiB",
                                               f"resident set {rss / 2**30:.1f} GiB after {elapsed:.1f} s; killed",
                                               elapsed, rss)
                            break
                        if elapsed > time_limit + grace:
                            outcome = _outcome(f"hang over {time_limit:g} s",
                                               f"no report for {elapsed:.1f} s; killed", elapsed, w.hwm)
                            break
            finally:
                w.kill()
            rc = w.proc.returncode
            if current is not None:
                if outcome is None:
                    kind = _signal_name(rc) if rc < 0 else f"worker exit {rc}"
                    outcome = _outcome(kind, _tail(w.log), time.perf_counter() - started, w.hwm, rc)
                stats.add(current, outcome)
                _save_dead_case(save, workdir, len(stats.crashes) - 1)
                skip = current.index + 1
                if progress is not None:
                    progress(stats)
            elif skip < n:
                failed_starts += 1
                if failed_starts >= 2:
                    raise RuntimeError(f"the fuzz worker died twice outside a case (exit {rc}): {_tail(w.log)}")
    return stats


def _save_dead_case(save: str | None, workdir: Path, k: int) -> None:
    """The folder a dead worker left its case in, into ``save/crash-K``."""
    if not save:
        return
    import shutil
    left = [p for p in workdir.iterdir() if p.name.startswith("wgpu-illum-fuzz-")]
    if left:
        dest = Path(save) / f"crash-{k}"
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(left[0]), dest)
