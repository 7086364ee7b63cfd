"""The Ray executor: actors holding a Renderer each, on an existing cluster or a local one.

Needs the ``ray`` extra (``pip install 'wgpu-illum[ray]'``).  ``address="auto"`` joins the cluster
this machine belongs to (``ray start``), or starts a local one when there is none; any other value
is a cluster address (``ray://host:10001``, ``host:6379``); a Ray already initialised in this
process (``ray.init(num_cpus=2)`` in a test) is used as it is.

Each actor asks for one GPU (``num_gpus=1``) where the cluster has GPUs, else one CPU (a lavapipe
worker, which spreads its frame over the machine's cores); by default there is one actor per GPU,
or one per 4 CPUs.  An actor keeps up to two frames queued, so it never waits for the driver between
frames.  Actors return the encoded file's bytes (their nodes need not share the output folder) and
the driver writes them atomically (batch/output.py).  An actor that dies (``ray.kill``, a lost node)
has its queued frames sent to a fresh actor, at most ``max_attempts`` times per frame.
"""

from __future__ import annotations

import os
import tempfile
from collections import deque

from wgpu_illum.batch.job import Outcome, Task, run_task
from wgpu_illum.batch.local import MAX_ATTEMPTS, Retrying
from wgpu_illum.core.errors import InputError

QUEUED_PER_ACTOR = 2


class FrameActor:
    """The actor's class (wrapped by ``ray.remote`` when the executor starts): one Renderer, reused."""

    def __init__(self, name: str):
        self.name = name
        self.renderer = None
        self.scratch = tempfile.mkdtemp(prefix="wgpu-illum-ray-")

    def render(self, task: Task) -> Outcome:
        if self.renderer is None:
            try:
                from wgpu_illum.gpu.renderer import Renderer
                self.renderer = Renderer()
            except Exception as e:                       # noqa: BLE001 - no device on this node
                return Outcome(task.frame, self.name, f"{type(e).__name__}: {e}".splitlines()[0], "error")
        return run_task(self.renderer, task, self.name, self.scratch)

    def pid(self) -> int:
        return os.getpid()


def _ray():
    try:
        import ray
    except ImportError:
        raise InputError(None, "--ray", "needs Ray: pip install 'wgpu-illum[ray]'") from None
    return ray


class _Slot:
    def __init__(self, actor, name: str):
        self.actor, self.name = actor, name
        self.queued: deque = deque()                     # (ref, task), in the order sent


class RayExecutor(Retrying):
    name = "ray"
    returns_bytes = True

    def __init__(self, address: str = "auto", actors: int | None = None, max_attempts: int = MAX_ATTEMPTS):
        ray = self.ray = _ray()
        if not ray.is_initialized():
            kw = dict(log_to_driver=False, include_dashboard=False)
            if address == "auto":
                try:
                    ray.init(address="auto", **kw)
                except ConnectionError:
                    ray.init(**kw)
            else:
                ray.init(address=address, **kw)
        res = ray.cluster_resources()
        self.gpus = int(res.get("GPU", 0))
        cpus = int(res.get("CPU", 1))
        self.size = self.actors = actors or (self.gpus if self.gpus else max(1, cpus // 4))
        opts = {"num_gpus": 1} if self.gpus else {"num_cpus": 1}
        self._cls = ray.remote(**opts)(FrameActor)
        self.max_attempts = max_attempts
        self._pool: list[_Slot] = []
        self._started = 0
        self.retried: list[int] = []
        self.dead: list[str] = []

    def handles(self) -> dict:
        """The live actors: name -> actor handle."""
        return {s.name: s.actor for s in self._pool}

    def _spawn(self) -> _Slot:
        name = f"ray-{self._started}"
        self._started += 1
        return _Slot(self._cls.remote(name), name)

    def _gather(self, pending: deque, attempts: dict) -> list[Outcome]:
        ready, _ = self.ray.wait([ref for s in self._pool for ref, _ in s.queued], num_returns=1)
        done: list[Outcome] = []
        for slot in list(self._pool):
            while slot.queued and slot.queued[0][0] in ready:
                done += self._collect(slot, pending, attempts)
                if slot not in self._pool:
                    break
        return done

    def _dispatch(self, pending: deque, attempts: dict) -> None:
        for slot in self._pool:
            while len(slot.queued) < QUEUED_PER_ACTOR and pending:
                task = pending.popleft()
                attempts[task.frame] = attempts.get(task.frame, 0) + 1
                slot.queued.append((slot.actor.render.remote(task), task))

    def _collect(self, slot: _Slot, pending: deque, attempts: dict) -> list[Outcome]:
        ray = self.ray
        ref, task = slot.queued[0]
        try:
            out = ray.get(ref)
            slot.queued.popleft()
            return [out]
        except (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError):
            pass
        # the actor died: every frame queued on it goes back to the front of the queue
        self.dead.append(slot.name)
        self._pool[self._pool.index(slot)] = self._spawn()
        failed = []
        for _, t in reversed(slot.queued):
            if attempts[t.frame] >= self.max_attempts:
                failed.append(Outcome(t.frame, slot.name, f"the actor died {attempts[t.frame]} times rendering "
                                      "this frame", "error"))
            else:
                self.retried.append(t.frame)
                pending.appendleft(t)
        self.retried.sort()
        slot.queued.clear()
        return failed

    def close(self) -> None:
        for s in self._pool:
            self.ray.kill(s.actor)
        self._pool = []
