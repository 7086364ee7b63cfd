"""One fuzz case run as the command line runs it (``wgpu_illum.cli.main`` in-process, with stdout
and stderr captured, under a time limit) and judged: rendered, rejected with one clean error line,
or a crash (see the package doc)."""

from __future__ import annotations

import contextlib
import faulthandler
import io
import logging
import os
import re
import shutil
import signal
import stat
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from wgpu_illum.testing.fuzz.files import Case

__all__ = ["Outcome", "run_case", "peak_rss", "reset_peak_rss"]

#: The size the cases are rendered at when ``--size`` is given.
FUZZ_SIZE = (16, 12)
#: Seconds one case may take (the first case also creates the device and compiles pipelines).
CASE_TIME_LIMIT = 30.0


@dataclass
class Outcome:
    status: str                  # "rendered" | "rejected" | "crash"
    kind: str                    # the error category (rejected), or what went wrong (crash)
    rc: int | None = None
    stderr: str = ""
    detail: str = ""             # a traceback, or why the outcome is wrong
    seconds: float = 0.0
    warnings: list = field(default_factory=list)   # Python warnings printed to stderr ("file:line: Category")
    peak_rss: int = 0            # bytes: the process's peak resident set during the case (0: not measured)

    @property
    def ok(self) -> bool:
        return self.status in ("rendered", "rejected")


class CaseTimeout(BaseException):
    """Raised by SIGALRM when a case runs longer than its limit (BaseException: no ``except
    Exception`` in the code under test may swallow it)."""


_CATEGORIES = [
    ("output path", re.compile(r"^\S.*?: output: ")),
    ("syntax error", re.compile(r"(TOML|JSON) (syntax )?error")),
    ("nested too deeply", re.compile(r"nested too deeply")),
    ("not UTF-8", re.compile(r"not valid UTF-8")),
    ("not a regular file", re.compile(r"not a regular file|is a directory|too large|cannot read:")),
    ("path outside the folder", re.compile(r"outside the scene folder")),
    ("image file", re.compile(r"\.(texture|lightmap|bump|displacement|env|background_env)(\.\w+)?(\[\d\])?: ")),
    ("mesh file", re.compile(r"mesh file|mesh path|\.mesh: ")),
    ("too many triangles", re.compile(r"triangles|vertices; at most")),
    ("unknown field", re.compile(r"unknown (field|parameter)")),
    ("missing field", re.compile(r": missing")),
    ("wrong type", re.compile(r": expected ")),
    ("not finite", re.compile(r"must be finite")),
    ("no such material", re.compile(r"no material named")),
    ("mesh / primitive", re.compile(r"exactly one of mesh / primitive")),
    ("too many", re.compile(r"at most \d+ (lights|objects)")),
    ("out of range", re.compile(r"must |must$")),
]


def categorise(line: str) -> str:
    """The coarse error kind of an error line."""
    for name, rx in _CATEGORIES:
        if rx.search(line):
            return name
    return "other"


_WARNING_LINE = re.compile(r"^(?P<file>.+?):(?P<line>\d+): (?P<cat>\w*Warning): (?P<msg>.*)$")


def split_warnings(stderr: str) -> tuple[list, list]:
    """Python warnings (``file:line: SomeWarning: msg`` and the source line below it) apart from
    the other stderr lines: (["file:line: Category: msg", ...], [other lines])."""
    found, rest = [], []
    lines = stderr.split("\n")
    if lines and lines[-1] == "":
        lines = lines[:-1]
    i = 0
    while i < len(lines):
        m = _WARNING_LINE.match(lines[i])
        if m:
            found.append(f"{m['file'].rsplit('site-packages/', 1)[-1].rsplit('/wgpu_illum/', 1)[-1]}:"
                         f"{m['line']}: {m['cat']}: {m['msg'][:80]}")
            i += 1
            if i < len(lines) and lines[i].startswith("  "):
                i += 1
            continue
        rest.append(lines[i])
        i += 1
    return found, rest


def _image_size(path: Path) -> tuple[int, int] | None:
    """(width, height) of a PNG (from its header) or an EXR (OpenImageIO); None for neither."""
    with open(path, "rb") as f:
        data = f.read(24)
    if data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR":
        return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    if data[:4] == b"\x76\x2f\x31\x01":
        import OpenImageIO as oiio
        inp = oiio.ImageInput.open(str(path))
        if inp is None:
            oiio.geterror()
            return None
        size = (inp.spec().width, inp.spec().height)
        inp.close()
        return size
    return None


def _lay_special(p: Path, kind: str) -> None:
    """A special file at ``p``: a FIFO, a folder, a link to /dev/zero, a link to itself, or
    ``link:TARGET`` (a symbolic link to TARGET, as written)."""
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "dir":
        p.mkdir()
    elif kind == "zero":
        p.symlink_to("/dev/zero")
    elif kind == "loop":
        p.symlink_to(p.name)
    elif kind.startswith("link:"):
        p.symlink_to(kind[len("link:"):])
    else:
        raise ValueError(kind)


def _write_case(case: Case, root: Path) -> tuple[Path, Path]:
    """Lay the case out under ``root`` (``root/case/scene.EXT``, meshes beside it, ``@ROOT@`` in
    its bytes replaced by ``root``); returns (scene, output path)."""
    folder = root / "case"
    folder.mkdir(parents=True)
    here = os.fsencode(str(root))
    for name, data in case.files.items():
        p = (folder / name)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data.replace(b"@ROOT@", here))
    for name, kind in case.special.items():
        p = folder / name
        p.parent.mkdir(parents=True, exist_ok=True)
        _lay_special(p, kind.replace("@ROOT@", str(root)))
    scene = folder / f"scene.{case.fmt}"
    if case.scene_special == "sparse":                       # 17 MiB, no disk used
        with open(scene, "wb") as f:
            f.truncate(17 * 2**20)
    elif case.scene_special in ("dir", "fifo", "zero"):
        _lay_special(scene, case.scene_special)
    else:
        scene.write_bytes(case.text.replace(b"@ROOT@", here))
    out_dir = root / "out"
    out_dir.mkdir()
    for name, kind in case.out_special.items():
        _lay_special(out_dir / name, kind)
    return scene, out_dir / case.output


class _LogCatcher(logging.Handler):
    def __init__(self):
        super().__init__(logging.ERROR)
        self.records = []

    def emit(self, record):
        self.records.append(record.getMessage())


@contextlib.contextmanager
def alarm_after(seconds: float, fired: list | None = None):
    """SIGALRM after ``seconds`` (main thread only) and, at 3x, faulthandler ends the process (a
    hang in native code).  ``fired`` gets True appended when the alarm went off (code that
    swallows every exception - trimesh's loaders do - may hide the CaseTimeout)."""
    if seconds <= 0 or not hasattr(signal, "setitimer"):
        yield
        return
    import threading
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_alarm(signum, frame):
        if fired is not None:
            fired.append(True)
        raise CaseTimeout(f"case ran longer than {seconds:g} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    # (to the real stderr: a captured sys.stderr, as under pytest's capsys, has no file descriptor)
    faulthandler.dump_traceback_later(3 * seconds + 5, exit=True, file=sys.__stderr__)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        faulthandler.cancel_dump_traceback_later()


@contextlib.contextmanager
def _warnings_to_stderr():
    """Warnings as a fresh ``wgpu-illum`` process shows them: each location once per case, printed
    on (the redirected) sys.stderr - also under pytest, which otherwise records them."""
    import warnings

    def show(message, category, filename, lineno, file=None, line=None):
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))

    with warnings.catch_warnings():
        warnings.simplefilter("default")
        warnings.showwarning = show
        yield


def _render_problems(case: Case, out: Path, so: str, rest: list, leftovers: list, err: str) -> list:
    """What is wrong with a case that exited 0: no PNG of the asked size, stderr, stdout, leftovers."""
    problems = []
    if case.must_reject:
        problems.append(f"rendered, but {case.must_reject}")
    if not out.is_file():
        problems.append("no output file")
    elif case.use_size and _image_size(out) != FUZZ_SIZE:
        problems.append(f"image size {_image_size(out)} != {FUZZ_SIZE}")
    # notes a render may print: "wgpu-illum: warning: ..." (a scene with no objects) and progress
    # of long work ("wgpu-illum: light-map uvs for objects[0] (...): 2 s"); never an error line
    ours = [line for line in rest if line.startswith("wgpu-illum: ") and not line.startswith("wgpu-illum: error: ")]
    if len(ours) != len(rest):
        problems.append(f"stderr not empty: {err[:200]!r}")
    for line in ours:
        if not line.isprintable():
            problems.append(f"note has unprintable characters: {line[:300]!r}")
    if so != f"{out}\n":
        problems.append(f"stdout {so[:200]!r}")
    if leftovers:
        problems.append(f"files left beside the output: {leftovers}")
    return problems


def _reject_problems(case: Case, scene: Path, out: Path, so: str, rest: list, leftovers: list, err: str,
                     before: set) -> list:
    """What is wrong with a case that exited 2: not one printable error line naming the scene (or,
    for an error about the output, the output path), stdout not empty, an output file written
    (``before``: what the output folder held before the run)."""
    problems = []
    if len(rest) != 1 or not err.endswith("\n"):
        problems.append(f"expected exactly one line on stderr, got {err[:300]!r}")
    line = rest[0] if rest else ""
    if not line.startswith("wgpu-illum: error: "):
        problems.append(f"line does not start with 'wgpu-illum: error: ': {line[:200]!r}")
    if not line.isprintable():
        problems.append(f"line has unprintable characters: {line[:300]!r}")
    if str(scene) not in line and not (line.startswith(f"wgpu-illum: error: {out}: output") or
                                        line.startswith(f"wgpu-illum: error: {str(out)!r}: output") or
                                        line.startswith(f"wgpu-illum: error: {out.parent}")):
        problems.append(f"line does not name the scene file: {line[:300]!r}")
    if so:
        problems.append(f"stdout not empty: {so[:200]!r}")
    if (out.name not in before and os.path.lexists(out)) or leftovers:
        problems.append("an output file was written")
    return problems


def judge(case: Case, scene: Path, out: Path, rc: int | None, so: str, err: str, dt: float,
          before: frozenset = frozenset()) -> Outcome:
    """The outcome of a case that returned exit status ``rc`` with ``so`` / ``err`` on stdout /
    stderr: rendered, rejected (by category), or a crash (see the package doc).  ``before``: the
    names the output folder held before the run (the case's own folder or FIFO)."""
    warned, rest = split_warnings(err)
    folder = out.parent if out.parent.is_dir() else out.parent.parent
    leftovers = [p.name for p in folder.iterdir() if p.name != out.name and p.name not in before]
    if rc == 0:
        problems = _render_problems(case, out, so, rest, leftovers, err)
        if problems:
            return Outcome("crash", "bad render", rc, err, "; ".join(problems), dt, warned)
        return Outcome("rendered", "rendered", rc, err, "", dt, warned)
    if rc == 2:
        problems = _reject_problems(case, scene, out, so, rest, leftovers, err, before)
        if problems:
            return Outcome("crash", "bad error line", rc, err, "; ".join(problems), dt, warned)
        line = rest[0]
        return Outcome("rejected", categorise(line[len("wgpu-illum: error: "):]), rc, line + "\n", "",
                       dt, warned)
    kind = {4: "exit 4 (GPU error)", 5: "exit 5 (I/O error)", 3: "exit 3 (no adapter)"}.get(rc, f"exit {rc}")
    return Outcome("crash", kind, rc, err, err[:2000], dt)


def reset_peak_rss() -> bool:
    """Reset this process's peak resident set (VmHWM) to its current one (Linux: "5" into
    /proc/self/clear_refs); False where that is not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def peak_rss(pid: int | str = "self", key: str = "VmHWM") -> int:
    """The peak resident set (VmHWM; ``key="VmRSS"``: the current one) of a process in bytes; 0
    where /proc does not say."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def run_case(case: Case, *, time_limit: float = CASE_TIME_LIMIT, workdir: str | os.PathLike | None = None,
             extra_args=()) -> Outcome:
    """Run one case through ``wgpu_illum.cli.main`` and judge the outcome (see the module doc);
    the outcome's ``peak_rss`` is the process's peak resident set during the case (VmHWM, reset
    before it)."""
    measured = reset_peak_rss()
    outcome = _run_case(case, time_limit=time_limit, workdir=workdir, extra_args=extra_args)
    if measured:
        outcome.peak_rss = peak_rss()
    return outcome


def _run_case(case: Case, *, time_limit: float, workdir, extra_args) -> Outcome:
    from wgpu_illum import cli
    from wgpu_illum.gpu.context import _import_wgpu
    _import_wgpu()                # before logging.getLogger("wgpu"): wgpu-py asserts its own logger class

    root = Path(tempfile.mkdtemp(prefix="wgpu-illum-fuzz-", dir=workdir))
    t0 = time.perf_counter()
    try:
        scene, out = _write_case(case, root)
        before = frozenset(case.out_special)
        argv = ["render", str(scene), "-o", str(out), "--quiet", *case.extra_args, *extra_args]
        if case.use_size:
            argv += ["--size", f"{FUZZ_SIZE[0]}x{FUZZ_SIZE[1]}"]
        stdout, stderr = io.StringIO(), io.StringIO()
        catcher = _LogCatcher()
        wgpu_logger = logging.getLogger("wgpu")
        wgpu_logger.addHandler(catcher)
        rc, tb, fired = None, None, []
        try:
            with alarm_after(time_limit, fired), contextlib.redirect_stdout(stdout), \
                    contextlib.redirect_stderr(stderr), _warnings_to_stderr():
                rc = cli.main(argv)
        except CaseTimeout as e:
            return Outcome("crash", "timeout", None, stderr.getvalue(), str(e), time.perf_counter() - t0)
        except SystemExit as e:
            rc = e.code if isinstance(e.code, int) else 1
        except BaseException as e:  # noqa: BLE001 - that is the point: nothing may escape
            if isinstance(e, KeyboardInterrupt):
                raise
            tb = traceback.format_exc()
            return Outcome("crash", f"traceback {type(e).__name__}", None, stderr.getvalue(), tb,
                           time.perf_counter() - t0)
        finally:
            wgpu_logger.removeHandler(catcher)
        dt = time.perf_counter() - t0
        err, so = stderr.getvalue(), stdout.getvalue()
        if fired:
            return Outcome("crash", "timeout", rc, err, f"case ran longer than {time_limit:g} s (the alarm's "
                           f"exception was swallowed; it ended after {dt:.1f} s with exit status {rc})", dt)
        if catcher.records:
            return Outcome("crash", "wgpu logged an error", rc, err, "\n".join(catcher.records)[:2000], dt)
        return judge(case, scene, out, rc, so, err, dt, before)
    finally:
        _rmtree(root)


def _rmtree(root: Path):
    def onerror(func, path, exc):
        try:
            os.chmod(path, stat.S_IRWXU)
            func(path)
        except OSError:
            pass
    shutil.rmtree(root, onerror=onerror)
