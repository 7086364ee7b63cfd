"""``wgpu-illum bench --sweep scaling``: how a frame's cost and memory grow with pixels, lights and
vertices, beside the peers on the same points (issue 18, "Scaling, with memory").

The design (:func:`design`): a full grid of sizes x lights x densities would take hours here, so
each mode is measured one axis at a time through the bench point (1024x1024, the 80k sphere, 2
lights), plus the four corners of its two main axes (Phong: pixels x lights, from 512x512 to
3840x2160 and 1 to 256 lights; Gouraud: vertices x lights, from the 4k to the 1.3M sphere and 1 to 256
lights), plus the ends of its third axis.  Each point renders the bench scene into rgba8unorm and
reads it back into a uint8 array (``render_frame(dtype="uint8")``), the peers' delivery.

Each point runs in a fresh subprocess (``python -m wgpu_illum.bench.scaling --point ...``), so that
its memory is its own: after the device is made, the process's peak RSS (VmHWM) is reset through
/proc/self/clear_refs and the GPU memory counter (``Context.memory``) gets a new peak; then the
renderer, the scene and the frames.  ``peak_rss_mib`` is VmHWM after our frames (the interpreter, wgpu
and the device included: ``base_rss_mib`` is the RSS before the scene); ``gpu_peak_mib`` is the
most bytes of buffers and textures the renderer held at once (sizes as asked of the device; on
lavapipe "GPU" memory is host memory, so it is inside the RSS too).  Our frames are timed alone
first (the median of ``n`` frames after the first, ``n`` from a time budget per point); then, where a
peer runs on that point (pygfx for Phong, Mesa GL with GL_CULL_FACE for Gouraud: GL has 8 lights at
most, pygfx fails past some lights), ours and the peer in interleaved rounds, for the ratio.

The slopes: a log-log least-squares fit of the wall time on all axes at once over a mode's points
(``log t = c + sum_k b_k log x_k``: the exponent per axis, +- its standard error from the residuals),
and one per axis over that axis's points alone.  The table (markdown and JSON) and the plot go
beside the bench's JSON: ``bench-scaling.md``, ``bench-scaling.json``, ``bench-scaling.png``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

from wgpu_illum.bench.configs import Config

SWEEPS = ("scaling", "scaling-quick")
AXES = ("pixels", "lights", "vertices")
MAIN_AXES = {"phong": ("pixels", "lights"), "gouraud": ("vertices", "lights")}
PEER_OF = {"phong": "pygfx", "gouraud": "gl"}
PEER_NAME = {"pygfx": "pygfx", "gl": "Mesa GL (cull)"}
MARK = "SCALING_POINT "


@dataclasses.dataclass(frozen=True)
class Point:
    """One point of the design: the configuration, and the axis it lies on ("bench", an axis of
    :data:`AXES`, or "corner")."""
    cfg: Config
    family: str


def _spec(quick: bool) -> dict:
    """The values per axis, per mode: (bench point, axis values, corner values of the main axes)."""
    if quick:
        return {"base": Config(width=64, height=64, density="1k", lights=1, format="rgba8unorm"),
                "pixels": [(64, 64), (128, 96)], "lights": [1, 3], "vertices": ["1k", "32x9"]}
    return {"base": Config(width=1024, height=1024, density="80k", lights=2, format="rgba8unorm"),
            "pixels": [(512, 512), (1024, 1024), (1920, 1080), (2048, 2048), (3840, 2160)],
            "lights": [1, 2, 8, 32, 128, 256], "vertices": ["4k", "16k", "80k", "320k", "1.3M"]}


def _with(cfg: Config, axis: str, v) -> Config:
    if axis == "pixels":
        return cfg.replace(width=v[0], height=v[1])
    return cfg.replace(**{"lights" if axis == "lights" else "density": v})


def design(name: str) -> list[Point]:
    """The points of sweep ``name`` (:data:`SWEEPS`): per mode, its main axes one at a time through
    the bench point, their four corners, and the two ends of the third axis (see the docstring)."""
    if name not in SWEEPS:
        raise ValueError(f"unknown scaling sweep {name!r} (known: {', '.join(SWEEPS)})")
    spec = _spec(name == "scaling-quick")
    out: list[Point] = []
    seen = set()

    def add(cfg, family):
        if cfg not in seen:
            seen.add(cfg)
            out.append(Point(cfg, family))
    for shading, (a1, a2) in MAIN_AXES.items():
        base = spec["base"].replace(shading=shading)
        add(base, "bench")
        for axis in (a1, a2):
            for v in spec[axis]:
                add(_with(base, axis, v), axis)
        for v1 in (spec[a1][0], spec[a1][-1]):
            for v2 in (spec[a2][0], spec[a2][-1]):
                add(_with(_with(base, a1, v1), a2, v2), "corner")
        third = next(a for a in AXES if a not in (a1, a2))
        for v in (spec[third][0], spec[third][-1]):
            add(_with(base, third, v), third)
    return out


# ------------------------------------------------------------------------------------------------
# one point, in its own process
# ------------------------------------------------------------------------------------------------

def _blank(img) -> bool:
    """True for a frame of one colour (a peer that failed to draw: pygfx logs its errors and hands
    back the cleared target)."""
    a = np.asarray(img)
    if a.ndim != 3 or a.size == 0:          # pygfx hands back no image at all when its draw failed
        return True
    return bool((a == a.reshape(-1, a.shape[-1])[0]).all())


def _make_peer(kind: str, scene):
    from wgpu_illum.bench import peers
    if kind == "pygfx":
        return peers.PygfxPeer(scene, pixel_scale=1, ppaa="none")
    return peers.MesaGLPeer(scene, cull_faces=True)


def measure_point(cfg: Config, peer: str | None, budget_s: float, max_frames: int, min_frames: int = 1) -> dict:
    """One point, in this process (a fresh one: see the docstring): our frames timed alone with
    the peak RSS and GPU memory over them, then ours and ``peer`` interleaved."""
    from wgpu_illum.bench.timing import head_to_head, peak_rss_mib, reset_peak_rss, rss_mib, summarize
    from wgpu_illum.gpu.context import Context
    from wgpu_illum.gpu.renderer import Renderer
    ctx = Context.default()
    base_rss = rss_mib()
    resettable = reset_peak_rss()
    ctx.memory.reset_peak()
    gpu0 = ctx.memory.live
    r = Renderer(ctx)
    scene = cfg.scene()

    def ours():
        return r.render_frame(scene, color_format=cfg.format, dtype="uint8")
    t0 = time.perf_counter()
    res = ours()                                  # pipelines, meshes, targets: the warm-up
    first = time.perf_counter() - t0
    wall, cpu = [], []

    def timed():
        t, c = time.perf_counter(), time.process_time()
        ours()
        wall.append(1e3 * (time.perf_counter() - t))
        cpu.append(1e3 * (time.process_time() - c))
    timed()                                       # the first timed frame sets how many follow
    n = max(min_frames, min(max_frames, int(budget_s / max(wall[0] / 1e3, 1e-3))))
    for _ in range(n - 1):
        timed()
    rec = {"config": dataclasses.asdict(cfg), "pixels": cfg.width * cfg.height,
           "vertices": int(sum(o.mesh.positions.shape[0] for o in res.plan.objects)),
           "triangles": int(sum(o.mesh.faces.shape[0] for o in res.plan.objects)),
           "first_frame_ms": 1e3 * first, "wall_ms": summarize(wall), "cpu_ms": summarize(cpu),
           "base_rss_mib": base_rss, "peak_rss_mib": peak_rss_mib(resettable),
           "peak_rss_kind": "VmHWM reset after the device was made" if resettable else "process peak (ru_maxrss)",
           "gpu_peak_mib": (ctx.memory.peak - gpu0) / 2 ** 20, "gpu_live_mib": (ctx.memory.live - gpu0) / 2 ** 20,
           "peer": None}
    del res
    if peer:
        rec["peer"] = _peer_rounds(peer, scene, ours, n, head_to_head, summarize)
    return rec


def _peer_rounds(peer: str, scene, ours, n: int, head_to_head, summarize) -> dict:
    """Ours and the peer in ``n`` interleaved rounds (one settle frame each where frames are cheap)."""
    from wgpu_illum.bench.peers import PeerUnavailable
    name = PEER_NAME[peer]
    try:
        p = _make_peer(peer, scene)
    except PeerUnavailable as e:
        return {"name": name, "unavailable": str(e)}
    except Exception as e:   # noqa: BLE001 - a broken peer must not stop the sweep
        return {"name": name, "unavailable": f"failed: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"}
    try:
        t0 = time.perf_counter()
        img = p.frame()
        first = time.perf_counter() - t0
        if _blank(img):
            return {"name": name, "unavailable": "its frame is blank (the peer failed to draw; see its log)"}
        settle = 1 if first < 0.5 else 0
        times = head_to_head({"ours": ours, name: p.frame}, max(n, 1), 0, settle=settle)
        o, q = float(np.median(times["ours"])), float(np.median(times[name]))
        return {"name": name, "wall_ms": summarize(times[name]), "ours_wall_ms": summarize(times["ours"]),
                "ratio": q / o, "first_frame_ms": 1e3 * first}
    finally:
        p.close()


def _child(argv) -> int:
    """The point subprocess: one JSON line (prefixed :data:`MARK`) on stdout."""
    a = json.loads(argv[0])
    rec = measure_point(Config(**a["config"]), a["peer"], a["budget_s"], a["max_frames"], a.get("min_frames", 1))
    from wgpu_illum.bench.report import jsonable
    print(MARK + json.dumps(jsonable(rec)), flush=True)
    return 0


def run_point(pt: Point, peer: str | None, budget_s: float, max_frames: int, min_frames: int = 1,
              timeout: float = 600) -> dict:
    """:func:`measure_point` in a fresh ``python -m wgpu_illum.bench.scaling --point`` process."""
    arg = json.dumps({"config": dataclasses.asdict(pt.cfg), "peer": peer, "budget_s": budget_s,
                      "max_frames": max_frames, "min_frames": min_frames})
    env = dict(os.environ)
    env.setdefault("XDG_RUNTIME_DIR", "/tmp")
    p = subprocess.run([sys.executable, "-m", "wgpu_illum.bench.scaling", "--point", arg], env=env,
                       capture_output=True, text=True, timeout=timeout)
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith(MARK)]
    if p.returncode != 0 or not lines:
        tail = (p.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"scaling point {pt.cfg.name()} failed ({p.returncode}): {tail[-300:]}")
    rec = json.loads(lines[-1][len(MARK):])
    rec["family"] = pt.family
    rec["name"] = pt.cfg.name()
    return rec


# ------------------------------------------------------------------------------------------------
# the fits
# ------------------------------------------------------------------------------------------------

def loglog_fit(columns: dict, y) -> dict | None:
    """Least squares of log y on the logs of ``columns`` (name -> values) and a constant: per axis
    the exponent and its standard error (from the residual variance, None without a degree of
    freedom left); axes whose values do not vary are left out.  None with too few points."""
    y = np.log(np.asarray(y, np.float64))
    names = [k for k, v in columns.items() if len(set(v)) > 1]
    if len(y) < len(names) + 1 or not names:
        return None
    X = np.column_stack([np.ones(len(y))] + [np.log(np.asarray(columns[k], np.float64)) for k in names])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    resid = y - X @ coef
    dof = len(y) - X.shape[1]
    cov = None
    if dof > 0:
        s2 = float(resid @ resid) / dof
        cov = s2 * np.linalg.pinv(X.T @ X)
    out = {"n": int(len(y)), "dof": int(dof), "intercept": float(coef[0]),
           "rms_log_residual": float(np.sqrt(np.mean(resid ** 2))), "slopes": {}}
    for i, k in enumerate(names, start=1):
        out["slopes"][k] = {"slope": float(coef[i]), "stderr": None if cov is None else float(math.sqrt(max(cov[i, i], 0)))}
    return out


def fits(records: list, key: str = "wall_ms") -> dict:
    """Per mode: the joint fit over all its points, and per axis a fit over that axis's points
    (those of its family and the bench point), of the median ``key`` (wall_ms, or cpu_ms: the
    process time, which a loaded machine inflates less)."""
    out = {}
    for shading in MAIN_AXES:
        recs = [r for r in records if r["config"]["shading"] == shading]
        if not recs:
            continue
        y = [r[key]["median"] for r in recs]
        joint = loglog_fit({a: [_axis_value(r, a) for r in recs] for a in AXES}, y)
        per = {}
        for a in AXES:
            sub = [r for r in recs if r["family"] in (a, "bench")]
            per[a] = loglog_fit({a: [_axis_value(r, a) for r in sub]}, [r[key]["median"] for r in sub])
        out[shading] = {"joint": joint, "per_axis": per}
    return out


def _axis_value(rec: dict, axis: str) -> float:
    return {"pixels": rec["pixels"], "lights": rec["config"]["lights"], "vertices": rec["vertices"]}[axis]


def peer_text(rec: dict) -> str:
    """The peer's figures on a point, one line ('-' where no peer was asked)."""
    p = rec.get("peer")
    if not p:
        return "-"
    if "unavailable" in p:
        return f"{p['name']}: not run ({p['unavailable'][:60]})"
    return f"{p['name']} {p['wall_ms']['median']:.1f} ms, ours {p['ours_wall_ms']['median']:.1f} -> {p['ratio']:.2f}x"


def progress_line(i: int, n: int, rec: dict) -> str:
    w = rec["wall_ms"]
    return (f"[{i + 1:2d}/{n}] {rec['name']:56} {w['median']:9.1f} ms (n={w['n']}), peak RSS "
            f"{rec['peak_rss_mib']:.0f} MiB, GPU {rec['gpu_peak_mib']:.1f} MiB; {peer_text(rec)}")


def fmt_slope(f: dict | None, axis: str) -> str:
    if not f or axis not in f["slopes"]:
        return "-"
    s = f["slopes"][axis]
    return f"{s['slope']:.2f}" + ("" if s["stderr"] is None else f" +- {s['stderr']:.2f}")


# ------------------------------------------------------------------------------------------------
# the sweep
# ------------------------------------------------------------------------------------------------

def run(opts, log=None) -> dict:
    """The scaling sweep ``opts.sweep`` with the peers ``opts.peers`` asks for; returns the result
    (bench/scaling_report.py writes it)."""
    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    quick = opts.sweep == "scaling-quick"
    which = set() if opts.peers in ("none", "") else (set(PEER_NAME) if opts.peers == "all" else
                                                       {x.strip() for x in opts.peers.split(",")})
    budget, max_frames = (0.5, 2) if quick else (2.0, 5)
    points = design(opts.sweep)
    log(f"scaling sweep {opts.sweep}: {len(points)} points, each in a fresh process"
        f"{'; peers ' + ', '.join(sorted(which & set(PEER_NAME))) if which & set(PEER_NAME) else ', no peers'}")
    t0 = time.perf_counter()
    records, failed = [], []
    for i, pt in enumerate(points):
        peer = PEER_OF[pt.cfg.shading] if PEER_OF[pt.cfg.shading] in which else None
        try:
            rec = run_point(pt, peer, budget, max_frames)
        except (RuntimeError, subprocess.TimeoutExpired) as e:      # one point must not stop the sweep
            failed.append({"name": pt.cfg.name(), "family": pt.family, "error": str(e)})
            log(f"[{i + 1:2d}/{len(points)}] {pt.cfg.name()}: FAILED - {e}")
            continue
        records.append(rec)
        log(progress_line(i, len(points), rec))
    result = {"meta": {"sweep": opts.sweep, "seconds": time.perf_counter() - t0, "time": time.strftime("%Y-%m-%d %H:%M:%S"),
                       "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None,
                       "cpus": os.cpu_count(), "budget_s": budget, "max_frames": max_frames,
                       "what": __doc__.split("\n\n")[1].replace("\n", " "),
                       "memory": ("peak_rss_mib: VmHWM of the point's own process, reset after the device was made "
                                  "(interpreter, wgpu and device included; base_rss_mib before the scene); "
                                  "gpu_peak_mib: the most bytes of buffers and textures the renderer held at once "
                                  "(Context.memory), which on lavapipe is host memory inside the RSS")},
              "records": records, "failed": failed, "fits": fits(records), "fits_cpu": fits(records, "cpu_ms")}
    return result


def main(argv=None) -> int:
    """``python -m wgpu_illum.bench.scaling --point JSON``: one point (the sweep's child); the sweep
    itself is ``wgpu-illum bench --sweep scaling``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--point"] and len(argv) == 2:
        return _child(argv[1:])
    print("usage: python -m wgpu_illum.bench.scaling --point JSON (the sweep: wgpu-illum bench --sweep scaling)",
          file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
