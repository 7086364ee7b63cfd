"""Running a sweep: ``run_batch`` (frames into a folder, with its manifest) and ``render_many`` (images
back to Python, in frame order), on an executor: inline (this process), local (worker processes,
batch/local.py) or Ray (batch/ray_exec.py).

A frame that fails on bad input (a mesh file missing for that frame, say) fails that frame only:
the batch goes on, keeps every other frame, and then fails naming the frame (``BatchReport.check``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from wgpu_illum.batch.job import Outcome, Task
from wgpu_illum.batch.local import InlineExecutor, LocalExecutor
from wgpu_illum.batch.output import BatchFolder
from wgpu_illum.batch.progress import Progress
from wgpu_illum.batch.sweep import Sweep, as_sweep
from wgpu_illum.core.errors import GPUError, InputError


def make_executor(workers: int | None = None, ray: str | None = None, renderer=None):
    """The executor for ``workers`` local processes, or a Ray cluster (``ray``: "auto" or an address),
    or, with neither, this process (``renderer``: the Renderer to use there)."""
    if ray is not None:
        from wgpu_illum.batch.ray_exec import RayExecutor
        return RayExecutor(address=ray, actors=workers)
    if workers is None:
        return InlineExecutor(renderer)
    if not isinstance(workers, int) or isinstance(workers, bool) or not 1 <= workers <= 256:
        raise InputError("<api>", "workers", f"must be an integer in [1, 256] (got {workers!r})")
    return LocalExecutor(workers)


@dataclass
class BatchReport:
    total: int
    resumed: list = field(default_factory=list)       # frames kept from a previous run (--resume)
    rendered: int = 0
    failed: list = field(default_factory=list)        # (frame, kind, one-line error)
    retried: list = field(default_factory=list)       # frames sent again after their worker died
    wall_s: float = 0.0
    first_frame_s: float | None = None                # from the start to the first frame on disk

    def check(self, source: str) -> None:
        """Raise for the first failed frame (InputError for bad input), naming it and how many failed."""
        if not self.failed:
            return
        frame, kind, error = self.failed[0]
        n = len(self.failed)
        more = f" ({n} frame{'s' if n != 1 else ''} failed; the other {self.total - n} are kept)"
        if kind == "input":
            raise InputError(source, f"frame {frame}", error + more)
        raise GPUError(f"{source}: frame {frame}: {error}{more}")


def run_batch(sweep, folder, *, executor=None, resume: bool = False, progress: bool = True, stream=None,
              on_frame=None) -> BatchReport:
    """Render every frame of ``sweep`` (a Sweep or a sweep file) into ``folder``.  ``on_frame(outcome)``
    is called as each frame is recorded.  Returns the BatchReport (``check`` raises for failures)."""
    t0 = time.perf_counter()
    sweep = as_sweep(sweep)
    out = BatchFolder(folder, sweep, resume)
    executor = executor if executor is not None else LocalExecutor(1)
    report = BatchReport(len(sweep), out.resumed)
    bar = Progress(len(sweep), len(out.resumed), stream, progress)
    mode = "bytes" if getattr(executor, "returns_bytes", False) else "file"
    tasks = [Task(f.index, f.scene, mode, str(out.path(f.index))) for f in out.todo()]
    try:
        for o in executor.run(tasks):
            if o.ok:
                out.record(o)
                report.rendered += 1
                if report.first_frame_s is None:
                    report.first_frame_s = time.perf_counter() - t0
            else:
                report.failed.append((o.frame, o.kind, o.error))
            bar.update()
            if on_frame is not None:
                on_frame(o)
    finally:
        bar.close()
        report.retried = list(getattr(executor, "retried", []))
        out.finish(getattr(executor, "dead_pids", ()))
        executor.close()
    report.failed.sort()
    report.wall_s = time.perf_counter() - t0
    return report


@dataclass
class FrameResult:
    """One frame of render_many: its number, the varied values, the (H, W, 4) float32 linear RGBA."""
    frame: int
    values: dict
    color: np.ndarray
    render_s: float
    worker: str


def render_many(scenes_or_sweep, *, workers: int | None = None, ray: str | None = None, renderer=None):
    """Render a sweep (a Sweep or a sweep file) or an iterable of Scenes; an iterator of FrameResult
    in frame order.  Everything is checked before the first frame renders.  ``workers``: local worker
    processes (None: this process, on ``renderer`` or a new Renderer); ``ray``: "auto" or a cluster's
    address.  A frame that fails raises (InputError for bad input) when the iterator reaches it."""
    sweep = as_sweep(scenes_or_sweep)
    executor = make_executor(workers, ray, renderer)
    return _in_order(sweep, executor)


def _in_order(sweep: Sweep, executor):
    waiting: dict[int, Outcome] = {}
    nxt = 0
    try:
        for o in executor.run([Task(f.index, f.scene, "array") for f in sweep.frames]):
            waiting[o.frame] = o
            while nxt in waiting:
                yield _result(sweep, waiting.pop(nxt))
                nxt += 1
    finally:
        executor.close()


def _result(sweep: Sweep, o: Outcome) -> FrameResult:
    if not o.ok:
        if o.kind == "input":
            raise InputError(sweep.source, f"frame {o.frame}", o.error)
        raise GPUError(f"{sweep.source}: frame {o.frame}: {o.error}")
    return FrameResult(o.frame, sweep.frames[o.frame].values, o.color, o.render_s, o.worker)
