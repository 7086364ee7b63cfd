"""xatlas in a child process (:mod:`wgpu_illum.mesh.unwrap_worker`), fed through a temporary
.npz: a child that crashes, fails or runs past the time limit becomes :class:`UnwrapFailed`, and
a long run reports progress on stderr."""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

#: Seconds one unwrap may take before its child is killed (a 1M-triangle mesh takes about 5 s on
#: 2 cores; a limit keeps hostile input from holding a render for ever).
TIME_LIMIT_S = 600.0

#: Seconds an unwrap runs before progress lines appear on stderr, and between them (a quick
#: render's stderr stays empty, as the command line's one-line-error contract needs).
PROGRESS_AFTER_S = 2.0
PROGRESS_EVERY_S = 3.0

_WORKER = Path(__file__).with_name("unwrap_worker.py")


class UnwrapFailed(Exception):
    """xatlas crashed, failed or ran too long in its child process (the message says which)."""


def _why(rc: int, err: bytes) -> str:
    if rc < 0:
        try:
            name = signal.Signals(-rc).name
        except ValueError:
            name = f"signal {-rc}"
        return f"xatlas crashed ({name})"
    lines = [ln for ln in err.decode("utf-8", "replace").splitlines() if ln.strip()]
    return f"xatlas failed (exit status {rc}{': ' + lines[-1].strip() if lines else ''})"


def run_worker(arrays: dict, label: str = "mesh") -> dict:
    """The worker's output arrays for its input ``arrays`` (see the worker's docstring)."""
    with tempfile.TemporaryDirectory(prefix="wgpu-illum-unwrap-") as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, **arrays)
        proc = subprocess.Popen([sys.executable, "-I", str(_WORKER), str(src), str(dst)],
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            err = _wait(proc, label)
        finally:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            proc.stderr.close()
        if proc.returncode != 0:
            raise UnwrapFailed(_why(proc.returncode, err))
        with np.load(dst, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}


def _wait(proc, label: str) -> bytes:
    """Wait for the child, keeping the tail of its stderr; raise UnwrapFailed past the time
    limit. Progress on stderr from PROGRESS_AFTER_S on."""
    err = b""
    start = time.monotonic()
    next_note = start + PROGRESS_AFTER_S
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stderr, selectors.EVENT_READ)
        while True:
            now = time.monotonic()
            if now - start > TIME_LIMIT_S:
                raise UnwrapFailed(f"xatlas ran over {TIME_LIMIT_S:g} s (stopped)")
            if now >= next_note:
                print(f"wgpu-illum: light-map uvs for {label}: {now - start:.0f} s", file=sys.stderr, flush=True)
                next_note = now + PROGRESS_EVERY_S
            if sel.select(timeout=min(0.2, max(0.0, TIME_LIMIT_S - (now - start)))):
                data = os.read(proc.stderr.fileno(), 65536)
                if not data:
                    break
                err = (err + data)[-4096:]
    try:
        proc.wait(timeout=max(0.0, TIME_LIMIT_S - (time.monotonic() - start)))
    except subprocess.TimeoutExpired:
        raise UnwrapFailed(f"xatlas ran over {TIME_LIMIT_S:g} s (stopped)") from None
    if time.monotonic() - start > PROGRESS_AFTER_S:
        print(f"wgpu-illum: light-map uvs for {label}: done in {time.monotonic() - start:.1f} s",
              file=sys.stderr, flush=True)
    return err
