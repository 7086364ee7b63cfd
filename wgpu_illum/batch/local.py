"""Executors on this machine: ``inline`` (this process, one Renderer) and ``local`` (worker processes).

A local worker is a spawned process (never forked: a forked wgpu device is not usable) that makes
its own device and one Renderer on its first task and reuses it for every frame it renders
(pipelines, meshes and targets stay cached across frames).  The parent sends each worker one task
at a time over a pipe, and the next one as soon as an outcome arrives, before handing that outcome
on; so a worker that dies (killed, out of memory, a driver crash) has at most one frame in flight,
which goes back to the front of the queue and is rendered by a fresh worker, at most
``max_attempts`` times in all before the frame fails.  On lavapipe, which spreads one frame over
every core already, the default is one worker.
"""

from __future__ import annotations

import multiprocessing as mp
from collections import deque
from collections.abc import Iterable, Iterator
from multiprocessing.connection import wait

from wgpu_illum.batch.job import Outcome, Task, run_task

MAX_ATTEMPTS = 3


class InlineExecutor:
    """Frames in this process, on one Renderer (``renderer`` given, or made on the first frame)."""

    name = "inline"

    def __init__(self, renderer=None):
        self.renderer = renderer
        self.dead_pids: set[int] = set()

    def run(self, tasks: Iterable[Task]) -> Iterator[Outcome]:
        for task in tasks:
            if self.renderer is None:
                from wgpu_illum.gpu.renderer import Renderer
                self.renderer = Renderer()
            yield run_task(self.renderer, task, self.name)

    def close(self) -> None:
        pass


def _worker_main(conn, name: str) -> None:
    """A worker process: tasks in, outcomes out, one Renderer for all of them."""
    renderer = None
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        if renderer is None:
            try:
                from wgpu_illum.gpu.renderer import Renderer
                renderer = Renderer()
            except Exception as e:                       # noqa: BLE001 - no device: every frame says so
                conn.send(Outcome(task.frame, name, f"{type(e).__name__}: {e}".splitlines()[0], "error"))
                continue
        conn.send(run_task(renderer, task, name))


class _Worker:
    def __init__(self, ctx, index: int):
        self.name = f"local-{index}"
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child, self.name), name=f"wgpu-illum {self.name}",
                                daemon=True)
        self.proc.start()
        child.close()
        self.task: Task | None = None

    def stop(self) -> None:
        try:
            self.conn.send(None)
        except (OSError, ValueError):
            pass
        self.proc.join(timeout=10)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()


class Retrying:
    """The loop the local and the Ray executors share: start ``size`` workers (``_spawn``), send each
    its frames (``_dispatch``), wait for outcomes (``_gather``, which puts a dead worker's frames back
    in ``pending``), and send the next frames before handing the outcomes on."""

    size = 1
    _pool: list

    def run(self, tasks: Iterable[Task]) -> Iterator[Outcome]:
        pending = deque(tasks)
        attempts: dict[int, int] = {}
        remaining = len(pending)
        while len(self._pool) < min(self.size, remaining):
            self._pool.append(self._spawn())
        while remaining:
            self._dispatch(pending, attempts)
            done = self._gather(pending, attempts)
            self._dispatch(pending, attempts)           # the next frame goes out before this one is handed on
            remaining -= len(done)
            yield from done


class LocalExecutor(Retrying):
    """``workers`` worker processes (see the module's docstring)."""

    name = "local"

    def __init__(self, workers: int = 1, max_attempts: int = MAX_ATTEMPTS):
        self.size = self.workers = max(1, int(workers))
        self.max_attempts = max_attempts
        self._ctx = mp.get_context("spawn")
        self._pool: list[_Worker] = []
        self._started = 0
        self.dead_pids: set[int] = set()                 # workers that died mid-batch (their temp files)
        self.retried: list[int] = []                     # frames sent again after their worker died

    def pids(self) -> dict[str, int]:
        """The live workers: name -> process id."""
        return {w.name: w.proc.pid for w in self._pool if w.proc.is_alive()}

    def _spawn(self) -> _Worker:
        w = _Worker(self._ctx, self._started)
        self._started += 1
        return w

    def _gather(self, pending: deque, attempts: dict) -> list[Outcome]:
        ready = wait([w.conn for w in self._pool] + [w.proc.sentinel for w in self._pool])
        done: list[Outcome] = []
        for w in list(self._pool):
            if w.conn in ready or w.proc.sentinel in ready:
                done += self._collect(w, pending, attempts)
        return done

    def _dispatch(self, pending: deque, attempts: dict) -> None:
        for w in self._pool:
            if w.task is None and pending:
                w.task = pending.popleft()
                attempts[w.task.frame] = attempts.get(w.task.frame, 0) + 1
                w.conn.send(w.task)

    def _collect(self, w: _Worker, pending: deque, attempts: dict) -> list[Outcome]:
        """The outcome ``w`` sent, or, when it died, its frame back in the queue (or failed)."""
        try:
            if w.conn.poll():
                out = w.conn.recv()
                w.task = None
                return [out]
        except (EOFError, OSError):
            pass
        if w.proc.is_alive():
            return []
        w.proc.join()
        self.dead_pids.add(w.proc.pid)
        w.conn.close()
        task, w.task = w.task, None
        retry = task is not None and attempts[task.frame] < self.max_attempts
        if retry or pending:
            self._pool[self._pool.index(w)] = self._spawn()
        else:
            self._pool.remove(w)
        if task is None:
            return []
        if not retry:
            return [Outcome(task.frame, w.name, f"the worker died {attempts[task.frame]} times rendering this frame "
                            f"(last exit status {w.proc.exitcode})", "error")]
        self.retried.append(task.frame)
        pending.appendleft(task)
        return []

    def close(self) -> None:
        for w in self._pool:
            w.stop()
        self._pool = []
