"""Timing: the summary of a list of frame times, interleaved head-to-head rounds, the peak-memory
probe, and :class:`Bench` (one device and its renderers; a configuration's timed frames, then its
GPU times, memory and errors from separate frames)."""

from __future__ import annotations

import dataclasses
import gc
import random
import sys
import time

import numpy as np

from wgpu_illum.bench.accuracy import GroundTruth, error_between, error_vs_gt, error_vs_reference
from wgpu_illum.bench.configs import Config, scene_triangles, sphere_triangles


MEMORY_FRAMES = 2                           # frames of each configuration under the peak-RSS probe


def summarize(ms) -> dict:
    """Median, min, max, quartiles and count of a list of milliseconds."""
    a = np.asarray(ms, dtype=np.float64)
    if a.size == 0:
        return {"median": None, "min": None, "max": None, "q1": None, "q3": None, "n": 0, "samples": []}
    q1, med, q3 = np.percentile(a, [25, 50, 75])
    return {"median": float(med), "min": float(a.min()), "max": float(a.max()), "q1": float(q1), "q3": float(q3),
            "n": int(a.size), "samples": [round(float(x), 3) for x in a]}


def head_to_head(contestants: dict, rounds: int, warmup: int, progress=None, seed: int = 0,
                 settle: int = 1, on_result=None) -> dict:
    """Interleaved timing: every round times one frame of every contestant, so that slow phases of
    a noisy machine hit all alike, in an order shuffled per round (seeded).  Each timed frame
    follows ``settle`` untimed frames of the same contestant: a frame's time depends on the frame
    before it (caches, the JIT code and the buffers of another renderer or driver; on lavapipe the
    same Phong frame measured 49 ms right after a Gouraud frame and 54 ms right after itself, in
    one fixed-order run), so what is timed is the steady state a renderer reused across frames
    sees, not the cost of switching.  Returns name -> list of wall ms; ``on_result(name, value)`` gets what each timed
    call returned."""
    for name, fn in contestants.items():
        for _ in range(warmup):
            fn()
    gc.collect()
    out = {n: [] for n in contestants}
    rng = random.Random(seed)
    order = list(contestants)
    for r in range(rounds):
        rng.shuffle(order)
        for name in order:
            fn = contestants[name]
            for _ in range(settle):
                fn()
            t0 = time.perf_counter()
            value = fn()
            out[name].append(1e3 * (time.perf_counter() - t0))
            if on_result is not None:
                on_result(name, value)
        if progress:
            progress(f"  round {r + 1}/{rounds}: " + ", ".join(f"{n} {v[-1]:.0f}" for n, v in out.items()) + " ms")
    return out


def wall_and_cpu(contestants: dict, rounds: int, seed: int = 1, warmup: int = 0, settle: int = 1, progress=None) -> dict:
    """The A/B harnesses' interleaved timing (benchmarks/raster_ab.py, plan_cache_ab.py,
    cull_prepass.py, cull_upper_bound.py): ``warmup`` untimed calls of each contestant, then
    ``rounds`` rounds in an order shuffled per round (seeded), a garbage collection before each round
    and ``settle`` untimed calls before each timed one (the settle frame of :func:`head_to_head`);
    ``progress(line)`` after each round.  Returns
    name -> (wall ms list, process-time ms list): the process time counts lavapipe's threads and is
    disturbed far less by the other processes of a shared machine."""
    for fn in contestants.values():
        for _ in range(warmup):
            fn()
    wall = {k: [] for k in contestants}
    cpu = {k: [] for k in contestants}
    rng = random.Random(seed)
    order = list(contestants)
    for r in range(rounds):
        rng.shuffle(order)
        gc.collect()
        for k in order:
            for _ in range(settle):
                contestants[k]()
            t, c = time.perf_counter(), time.process_time()
            contestants[k]()
            wall[k].append(1e3 * (time.perf_counter() - t))
            cpu[k].append(1e3 * (time.process_time() - c))
        if progress:
            progress(f"  round {r + 1}/{rounds}: " + ", ".join(f"{n} {v[-1]:.0f}" for n, v in wall.items()) + " ms")
    return {k: (wall[k], cpu[k]) for k in contestants}


def _proc_status_kib(field: str) -> int | None:
    """A 'VmXXX:  1234 kB' line of /proc/self/status, in KiB (None where there is none)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return None


def reset_peak_rss() -> bool:
    """Reset the process's peak RSS (VmHWM) to its current RSS: '5' into /proc/self/clear_refs
    (Linux).  False where that file is not writable (then only the process's peak is known)."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        return False
    return _proc_status_kib("VmHWM") is not None


def rss_mib() -> float | None:
    """The current RSS in MiB (None off Linux)."""
    k = _proc_status_kib("VmRSS")
    return None if k is None else k / 1024


def peak_rss_mib(resettable: bool) -> float:
    """The peak RSS in MiB: VmHWM (since the last reset_peak_rss) where ``resettable``, else the
    process's peak since it started (getrusage ru_maxrss: KiB on Linux, bytes on macOS)."""
    if resettable:
        k = _proc_status_kib("VmHWM")
        if k is not None:
            return k / 1024
    import resource
    m = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return m / (1024 * 1024) if sys.platform == "darwin" else m / 1024


PEAK_RSS_RESET = f"VmHWM reset through /proc/self/clear_refs: peak RSS during {MEMORY_FRAMES} frames of this configuration"
PEAK_RSS_PROCESS = "process peak, not resettable (getrusage ru_maxrss since the process started)"


class Bench:
    """One device, and one Renderer per (specialise, size, samples, format): a Renderer keeps the
    render targets of one size and format only, so configurations timed in interleaved rounds each
    keep theirs (no re-allocation inside a timed frame)."""

    def __init__(self, opts, log):
        from wgpu_illum.gpu.context import Context
        from wgpu_illum.gpu.renderer import Renderer
        self.opts = opts
        self.log = log
        self.ctx = Context.default()
        self._renderers = {}
        self._Renderer = Renderer
        self._scenes = {}
        self.rng = np.random.default_rng(opts.seed)

    def renderer(self, specialise: bool = True, key=None, flat_varyings: bool | None = None):
        k = (specialise, flat_varyings, key)
        if k not in self._renderers:
            self._renderers[k] = self._Renderer(self.ctx, specialise=specialise, flat_varyings=flat_varyings)
        return self._renderers[k]

    def renderer_for(self, cfg: Config):
        return self.renderer(cfg.specialise, (cfg.size, cfg.samples, cfg.format), cfg.flat_varyings)

    def scene(self, cfg: Config):
        if cfg not in self._scenes:
            self._scenes[cfg] = cfg.scene()
        return self._scenes[cfg]

    def frame_fn(self, cfg: Config, dtype: str = "float32"):
        """One frame of ``cfg``: render + readback into NumPy, as ``dtype`` (render_frame(dtype=))."""
        r = self.renderer_for(cfg)
        scene = self.scene(cfg)
        fmt, cull = cfg.format, cfg.cull
        return lambda: r.render_frame(scene, color_format=fmt, light_cull=cull, dtype=dtype)

    def time_all(self, cfgs, frames: int, warmup: int) -> dict:
        """Wall ms per configuration, in interleaved rounds (one timed frame of each per round, in a
        shuffled order, after one untimed frame of the same configuration: see head_to_head), so
        that the machine's slow and fast phases spread over all of them."""
        fns = {cfg: self.frame_fn(cfg) for cfg in cfgs}
        t0 = time.perf_counter()
        for cfg, fn in fns.items():
            for _ in range(warmup):
                fn()
        self.log(f"warm-up: {warmup} frame(s) of each of {len(cfgs)} configurations in {time.perf_counter() - t0:.1f} s")
        out = {cfg: [] for cfg in cfgs}
        prep = {cfg: [] for cfg in cfgs}
        rng = random.Random(self.opts.seed)      # each round in a new order (see head_to_head)
        order = list(cfgs)
        for r in range(frames):
            t1 = time.perf_counter()
            gc.collect()
            rng.shuffle(order)
            for cfg in order:
                fn = fns[cfg]
                fn()                              # settle: time the frame after one of its own
                t = time.perf_counter()
                res = fn()
                out[cfg].append(1e3 * (time.perf_counter() - t))
                prep[cfg].append(1e3 * res.timings.get("prepare_s", float("nan")))
            self.log(f"timing round {r + 1}/{frames}: one frame of each configuration, {time.perf_counter() - t1:.1f} s")
        return {cfg: (out[cfg], prep[cfg]) for cfg in cfgs}

    def details(self, cfg: Config, ms, prep, gt: GroundTruth, errors: bool = True) -> dict:
        """The record of one configuration: its wall times, then GPU times and errors from separate frames."""
        o = self.opts
        r = self.renderer_for(cfg)
        scene = self.scene(cfg)
        t0 = time.perf_counter()
        rec = {"name": cfg.name(), "config": dataclasses.asdict(cfg), "effective_format": cfg.effective_format,
               "sphere_triangles": sphere_triangles(cfg.density), "triangles": scene_triangles(cfg.density),
               "wall_ms": summarize(ms), "prepare_ms": float(np.nanmedian(prep)) if prep else None}
        # peak memory over this configuration's frames alone (the timed ones were interleaved)
        gc.collect()
        before = rss_mib()
        resettable = reset_peak_rss()
        res = None
        for _ in range(MEMORY_FRAMES):
            res = r.render_frame(scene, color_format=cfg.format, light_cull=cfg.cull)
        rec["peak_rss_mib"] = peak_rss_mib(resettable)
        rec["rss_before_mib"] = before
        rec["peak_rss_kind"] = PEAK_RSS_RESET if resettable else PEAK_RSS_PROCESS
        # what the plan made of it: the modes auto chose, the lights culled and the bound on what they add
        objs = [{"name": ob.name, "shading": ob.shading, "auto_predicted": ob.auto_predicted,
                 "culled": len(ob.culled), "cull_error": float(ob.cull_error)} for ob in res.plan.objects]
        rec["objects"] = objs
        rec["shadings"] = [ob["shading"] for ob in objs]
        rec["auto_predicted"] = [ob["auto_predicted"] for ob in objs]
        rec["culled"] = [ob["culled"] for ob in objs]
        rec["cull_bound"] = max((ob["cull_error"] for ob in objs), default=0.0) if cfg.cull is not None else None
        del res
        gpu = []
        for _ in range(o.gpu_frames):
            res = r.render_frame(scene, color_format=cfg.format, gpu_timing=True, light_cull=cfg.cull)
            if "gpu_ms" in res.timings:
                gpu.append(res.timings["gpu_ms"])
        if gpu:
            passes = sorted({k for g in gpu for k in g})
            rec["gpu_ms"] = {"total": float(np.median([sum(g.values()) for g in gpu])),
                             "per_pass": {k: float(np.median([g.get(k, 0.0) for g in gpu])) for k in passes},
                             "n": len(gpu)}
        else:
            rec["gpu_ms"] = None
        if errors:
            res = r.render_frame(scene, color_format=cfg.format, visibility=True, light_cull=cfg.cull)
            if res.visibility is None:
                # ray traced with several samples per pixel: no one visibility per pixel to re-shade
                # (the twin comparison is the 1-sample configuration's); coverage from that one
                rec["err_ref"] = None
                cov = r.render_frame(self.scene(cfg.replace(rt_samples=1)), visibility=True).visibility[..., 0] > 0
            else:
                rec["err_ref"] = error_vs_reference(res, cfg, o.ref_budget, self.rng)
                cov = res.visibility[..., 0] > 0
            rec["err_gt"] = error_vs_gt(res.color, cov, gt.get(cfg))
            if cfg.cull is not None:
                # what culling changed: against the exact frame of this configuration (linear, unclamped,
                # same format), to set beside cull_bound
                exact = r.render_frame(scene, color_format=cfg.format, light_cull=None)
                rec["err_exact"] = error_between(res.color[..., :3][cov], exact.color[..., :3][cov])
                del exact
            del res
        rec["seconds"] = time.perf_counter() - t0
        return rec
