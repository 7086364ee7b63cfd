"""Cold start: the first image from a fresh ``wgpu-illum render`` process, and what changes it.

Each run is a new interpreter (``python -m wgpu_illum render SCENE -o tmp.png``), timed from
before the process starts until it has exited with the PNG written: imports, adapter and device,
shader compilation, the frame, the readback and the file.  Conditions, interleaved run by run:

- ``warm``: Mesa's on-disk shader cache as a user has it after one render (its own directory,
  filled by a first, untimed run);
- ``empty cache``: a new, empty ``MESA_SHADER_CACHE_DIR`` for every run (a first-ever render);
- ``cache off``: ``MESA_SHADER_CACHE_DISABLE=true``;
- ``no cffi speed-up``: warm cache, ``WGPU_ILLUM_NO_CFFI_SPEEDUP=1`` (see startup.py).

Command line: ``python -m wgpu_illum.bench.coldstart [--runs 5] [SCENE]``.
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
    a = p.parse_args(argv)
    res = measure(a.scene, a.runs)
    print("\n".join(summary_lines(res)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
