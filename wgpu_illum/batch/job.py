"""One frame's work, the same in every executor: render with a reused Renderer, then hand the image on.

A :class:`Task` says where the image goes: ``out`` a file path (written atomically and verified by
images/write.py, its SHA-256 taken from the bytes on disk), or ``mode = "bytes"`` (the encoded
file's bytes returned, for an executor whose workers may not share the output folder: Ray), or
``mode = "array"`` (the float32 RGBA returned, for render_many).  Every outcome is an
:class:`Outcome`: an error is one line, ``kind`` "input" (bad input: the frame fails, the batch
goes on) or "error" (anything else).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wgpu_illum.core.errors import InputError
from wgpu_illum.scene.model import Scene


@dataclass
class Task:
    frame: int
    scene: Scene
    mode: str = "array"                   # "array" | "file" | "bytes"
    out: str | None = None                # the file ("file"), or its name ("bytes": the format from it)


@dataclass
class Outcome:
    frame: int
    worker: str = ""
    error: str | None = None
    kind: str = ""                        # "" (done), "input" or "error"
    color: np.ndarray | None = None
    data: bytes | None = None
    sha256: str | None = None
    render_s: float = 0.0
    write_s: float = 0.0

    @property
    def ok(self) -> bool:
        return self.error is None


def sha256_file(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def run_task(renderer, task: Task, worker: str, scratch: str | None = None) -> Outcome:
    """Render ``task`` on ``renderer`` and deliver it as the task asks; never raises for the frame's
    own failure (the Outcome carries it)."""
    from wgpu_illum.images.write import write_image

    out = Outcome(task.frame, worker)
    try:
        t0 = time.perf_counter()
        color = renderer.render_frame(task.scene).color
        t1 = time.perf_counter()
        out.render_s = t1 - t0
        if task.mode == "array":
            out.color = color
            return out
        if task.mode == "file":
            write_image(task.out, color, clean_stale=False)
            out.sha256 = sha256_file(task.out)
        else:
            folder = scratch or tempfile.gettempdir()
            tmp = Path(folder) / f"wgpu-illum-{os.getpid()}-{task.frame}{Path(task.out).suffix}"
            write_image(tmp, color, clean_stale=False)
            out.data = tmp.read_bytes()
            tmp.unlink()
            out.sha256 = hashlib.sha256(out.data).hexdigest()
        out.write_s = time.perf_counter() - t1
    except InputError as e:
        out.error, out.kind = f"{e.field + ': ' if e.field else ''}{e.message}".splitlines()[0], "input"
    except Exception as e:                               # noqa: BLE001 - reported as the frame's failure
        out.error, out.kind = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}", "error"
    return out
