"""Cold start: the first image from a fresh ``wgpu-illum render`` process, and what changes it.

Each run is a new interpreter (``python -m wgpu_illum render SCENE -o tmp.png``), timed from
before the process starts until it has exited with the PNG written: imports, adapter and device,
shader compilation, the frame, the readback and the file.  Conditions, interleaved run by run:

- ``warm``: Mesa's on-disk shader cache as a user has it after one render (its own directory,
  filled by a first, untimed run);
- ``empty cache``: a new, empty ``MESA_SHADER_CACHE_DIR`` for every run (a first-ever render);
- ``cache off``: ``MESA_SHADER_CACHE_DISABLE=true``;
- ``no cffi speed-up``: warm cache, ``WGPU_ILLUM_NO_CFFI_SPEEDUP=1`` (see startup.py).

``--stages`` instead splits the warm-cache first image into its stages, each run a fresh process
that does what ``wgpu-illum render`` does, timed step by step (:data:`STAGES`): interpreter start
(process spawn to the script's first line), imports (``wgpu_illum.cli`` and the modules
``cmd_render`` imports), scene (loading and planning it: files read and checked), adapter and device (``Context.default()``), pipelines (the first frame
less a second frame of the same scene: shader modules and pipelines, made on first use), frame (the
second frame), encode (linear float to sRGB uint8, ``images.write.to_png8``) and write (the rest of
``write_image``: the PNG's zlib, the read-back check, fsync and rename) and exit (from there until
the parent sees the process end: interpreter and device teardown).

Command line: ``python -m wgpu_illum.bench.coldstart [--runs 5] [--stages] [SCENE]``.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

DEFAULT_SCENE = Path(__file__).resolve().parents[2] / "assets" / "scenes" / "default.toml"
CONDITIONS = ("warm", "empty cache", "cache off", "no cffi speed-up")
_REPORT = re.compile(r"rendered (\d+)x(\d+) in (\d+) ms \(device (\d+) ms, write (\d+) ms\)")


def _run(scene: Path, out: Path, env: dict) -> tuple[float, dict]:
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "wgpu_illum", "render", str(scene), "-o", str(out)],
                       env=env, capture_output=True, text=True, timeout=300)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"wgpu-illum render failed ({p.returncode}): {p.stderr.strip()[-400:]}")
    m = _REPORT.search(p.stdout + p.stderr)
    parts = {}
    if m:
        parts = {"size": f"{m.group(1)}x{m.group(2)}", "frame_ms": int(m.group(3)),
                 "device_ms": int(m.group(4)), "write_ms": int(m.group(5))}
    return wall, parts


def measure(scene: Path | str = DEFAULT_SCENE, runs: int = 5, conditions=CONDITIONS, log=print) -> dict:
    """Median seconds per condition (see the module docstring), with every run's figures."""
    scene = Path(scene)
    work = Path(tempfile.mkdtemp(prefix="wgpu-illum-cold-"))
    try:
        base = dict(os.environ)
        for k in ("MESA_SHADER_CACHE_DIR", "MESA_SHADER_CACHE_DISABLE", "WGPU_ILLUM_NO_CFFI_SPEEDUP"):
            base.pop(k, None)
        warm_dir = work / "warm-cache"
        warm_dir.mkdir()
        envs = {"warm": dict(base, MESA_SHADER_CACHE_DIR=str(warm_dir)),
                "cache off": dict(base, MESA_SHADER_CACHE_DISABLE="true"),
                "no cffi speed-up": dict(base, MESA_SHADER_CACHE_DIR=str(warm_dir), WGPU_ILLUM_NO_CFFI_SPEEDUP="1")}
        _run(scene, work / "fill.png", envs["warm"])          # fills the warm cache (untimed)
        out = {c: {"wall_s": [], "parts": []} for c in conditions}
        for r in range(runs):
            for c in conditions:
                env = envs.get(c)
                if c == "empty cache":
                    d = work / f"empty-{r}"
                    d.mkdir()
                    env = dict(base, MESA_SHADER_CACHE_DIR=str(d))
                wall, parts = _run(scene, work / f"{r}.png", env)
                out[c]["wall_s"].append(wall)
                out[c]["parts"].append(parts)
            if log:
                log(f"cold start run {r + 1}/{runs}: " + ", ".join(f"{c} {out[c]['wall_s'][-1]:.2f} s" for c in conditions))
        for c in conditions:
            w = np.asarray(out[c]["wall_s"])
            out[c].update(median_s=float(np.median(w)), min_s=float(w.min()), max_s=float(w.max()), n=len(w))
        cache_kib = sum(f.stat().st_size for f in warm_dir.rglob("*") if f.is_file()) / 1024
        return {"scene": str(scene), "runs": runs, "conditions": out, "warm_cache_kib": round(cache_kib, 1),
                "what": "process start to exit with the PNG written (python -m wgpu_illum render)"}
    finally:
        shutil.rmtree(work, ignore_errors=True)


STAGES = ("start", "imports", "scene", "adapter and device", "pipelines", "frame", "encode", "write", "exit")

#: the child of ``--stages``: prints one ``stage <name> <seconds>`` line per stage
_STAGED_CHILD = r"""
import sys, time
t = [time.time()]
import wgpu_illum.cli
from wgpu_illum.images.write import check_output_path, to_png8, write_image
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.frame import make_plan
from wgpu_illum.gpu.renderer import Renderer
from wgpu_illum.gpu.context import Context
from wgpu_illum.scene.files import load_scene
t.append(time.time())
scene_path, out_path = sys.argv[1], sys.argv[2]
check_output_path(out_path)
scene = load_scene(scene_path)
assets = AssetCache()
make_plan(scene, assets)
t.append(time.time())
ctx = Context.default()
t.append(time.time())
r = Renderer(ctx, assets=assets)
a = time.time(); r.render_frame(scene); first = time.time() - a
a = time.time(); res = r.render_frame(scene); frame = time.time() - a
t.append(t[-1] + first - frame); t.append(t[-1] + frame)
a = time.time(); to_png8(res.color); encode = time.time() - a
a = time.time(); write_image(out_path, res.color); full = time.time() - a
t.append(t[-1] + encode); t.append(t[-1] + max(full - encode, 0.0))
print("stages", t[0], *[b - a for a, b in zip(t, t[1:])], t[0] + sum(b - a for a, b in zip(t, t[1:])), flush=True)
"""


def measure_stages(scene: Path | str = DEFAULT_SCENE, runs: int = 5, log=print) -> dict:
    """Median seconds per stage of :data:`STAGES` over ``runs`` fresh processes, warm Mesa cache."""
    work = Path(tempfile.mkdtemp(prefix="wgpu-illum-cold-"))
    try:
        env = {k: v for k, v in os.environ.items() if k not in ("MESA_SHADER_CACHE_DISABLE", "WGPU_ILLUM_NO_CFFI_SPEEDUP")}
        env["MESA_SHADER_CACHE_DIR"] = str(work / "warm-cache")
        _run(Path(scene), work / "fill.png", env)              # fills the warm cache (untimed)
        rows = []
        for r in range(runs):
            t0 = time.time()
            p = subprocess.run([sys.executable, "-c", _STAGED_CHILD, str(scene), str(work / f"{r}.png")],
                               env=env, capture_output=True, text=True, timeout=300)
            if p.returncode != 0:
                raise RuntimeError(f"staged render failed ({p.returncode}): {p.stderr.strip()[-400:]}")
            t1 = time.time()
            f = [float(x) for x in p.stdout.split("stages", 1)[1].split()]
            rows.append([f[0] - t0] + f[1:-1] + [t1 - f[-1]])       # exit: the last stage's end to the exit seen here
            if log:
                log(f"stages run {r + 1}/{runs}: " + ", ".join(f"{n} {1e3 * v:.0f}" for n, v in zip(STAGES, rows[-1])) + " ms")
        m = np.median(np.asarray(rows), axis=0)
        return {"scene": str(scene), "runs": runs, "stages_ms": {n: float(1e3 * v) for n, v in zip(STAGES, m)},
                "total_ms": float(1e3 * np.median(np.sum(rows, axis=1))), "rows_s": rows}
    finally:
        shutil.rmtree(work, ignore_errors=True)


def stage_lines(res: dict, target_s: float = 1.0) -> list[str]:
    """The table of :func:`measure_stages`, with the targets (total within ``target_s``, the PNG's
    encode and write together at most a tenth of it)."""
    st, total = res["stages_ms"], res["total_ms"]
    png = st["encode"] + st["write"]
    lines = [f"first image, warm shader cache, median of {res['runs']} fresh processes ({Path(res['scene']).name}):",
             "| stage | ms |", "|---|---|"]
    lines += [f"| {n} | {v:.0f} |" for n, v in st.items()]
    lines.append(f"| total (median of the sums: process start to exit, less the one extra frame) | {total:.0f} |")
    lines.append(f"total {total / 1e3:.2f} s, target <= {target_s} s: {'met' if total <= 1e3 * target_s else 'MISSED'}; "
                 f"PNG encode + write {png:.0f} ms = {png / total:.2f} of it, target <= 0.10: "
                 f"{'met' if png <= 0.1 * total else 'MISSED'}")
    return lines


def summary_lines(res: dict, target_s: float = 2.0) -> list[str]:
    c = res["conditions"]
    lines = []
    for name, v in c.items():
        parts = [p for p in v["parts"] if p]
        extra = ""
        if parts:
            extra = (f"; in-process: device {np.median([p['device_ms'] for p in parts]):.0f} ms, frame "
                     f"{np.median([p['frame_ms'] for p in parts]):.0f} ms, write {np.median([p['write_ms'] for p in parts]):.0f} ms")
        lines.append(f"  {name:17} median {v['median_s']:.2f} s (min {v['min_s']:.2f}, max {v['max_s']:.2f}, n {v['n']}){extra}")
    if "warm" in c:
        w = c["warm"]["median_s"]
        lines.insert(0, f"cold start, first image of a fresh `wgpu-illum render` ({Path(res['scene']).name}): {w:.2f} s "
                        f"with a warm Mesa shader cache; target <= {target_s} s: {'met' if w <= target_s else 'MISSED'}")
        if "empty cache" in c:
            lines.append(f"  Mesa's shader cache saves {c['empty cache']['median_s'] - w:+.2f} s "
                         f"(empty {c['empty cache']['median_s']:.2f} s vs warm {w:.2f} s; the warm cache holds "
                         f"{res['warm_cache_kib']:.0f} KiB)")
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m wgpu_illum.bench.coldstart", description=__doc__.splitlines()[0])
    p.add_argument("scene", nargs="?", default=str(DEFAULT_SCENE))
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--stages", action="store_true", help="the warm-cache first image stage by stage")
    a = p.parse_args(argv)
    if a.stages:
        print("\n".join(stage_lines(measure_stages(a.scene, a.runs))))
        return 0
    res = measure(a.scene, a.runs)
    print("\n".join(summary_lines(res)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
