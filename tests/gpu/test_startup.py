"""Start-up: the cffi type-parsing speed-up (wgpu_illum/gpu/startup.py) parses every type as cffi
does; the cold-start measurement; the f16 probe."""

import json
import os
import subprocess
import sys

import pytest

PROBE = r"""
import json, sys
from wgpu_illum.gpu.context import _import_wgpu
from wgpu_illum.gpu import startup
_import_wgpu()
from wgpu.backends.wgpu_native import ffi
typedefs, structs, unions = ffi.list_types()
names = sorted(typedefs)[::7]                         # every 7th of webgpu.h's typedefs
out = {}
for n in names:
    for spelling in (n, n + " *", "const " + n + " *", n + "[3]"):
        try:
            t = ffi.typeof(spelling)
        except Exception as e:                         # an incomplete type, etc.: the same error both ways
            out[spelling] = "error: " + type(e).__name__
            continue
        try:
            size = ffi.sizeof(t)
        except Exception:
            size = None
        out[spelling] = [t.cname, t.kind, size]
print(json.dumps({"applied": startup._applied, "types": out}))
"""


def _probe(disable: bool) -> dict:
    env = dict(os.environ)
    env.pop("WGPU_ILLUM_NO_CFFI_SPEEDUP", None)
    if disable:
        env["WGPU_ILLUM_NO_CFFI_SPEEDUP"] = "1"
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_speedup_parses_types_exactly_as_cffi():
    fast, slow = _probe(False), _probe(True)
    assert fast["applied"] is True           # the patch applies to the cffi this project installs
    assert slow["applied"] is False
    assert len(fast["types"]) > 200
    assert fast["types"] == slow["types"]


@pytest.mark.slow
@pytest.mark.gpu
def test_cold_start_measurement(tmp_path):
    """coldstart.measure times fresh render processes per condition and reports against 2 s."""
    from wgpu_illum.bench import coldstart
    res = coldstart.measure(runs=1, conditions=("warm", "cache off"), log=None)
    for c in ("warm", "cache off"):
        v = res["conditions"][c]
        assert v["n"] == 1 and 0.1 < v["median_s"] < 120
        assert v["parts"][0]["size"] == "960x540" and v["parts"][0]["device_ms"] > 0
    assert res["warm_cache_kib"] > 0          # the render filled Mesa's cache directory
    lines = coldstart.summary_lines(res)
    assert "target <= 2.0 s" in lines[0] and ("met" in lines[0] or "MISSED" in lines[0])


@pytest.mark.gpu
def test_f16_probe_measures_both_precisions():
    """The f16 probe times the same pass in f32 and f16 and compares them: f16's error on a
    (N.H)^64 highlight is of the order n u = 64 * 2^-11 = 3 %, far above f32's."""
    from wgpu_illum.bench import f16probe
    res = f16probe.probe(64, frames=2)
    if "unavailable" in res:
        pytest.skip(res["unavailable"])
    assert res["f32_ms"] > 0 and res["f16_ms"] > 0 and res["ratio"] > 0
    assert 1e-3 < res["max_rel_diff_highlight"] < 0.5
    assert "f16 takes" in f16probe.summary(res)


@pytest.mark.gpu
@pytest.mark.slow
def test_coldstart_stages_split_the_first_image():
    """--stages times each stage of a fresh warm-cache render in its own process: every stage is
    reported, positive, and the table states both targets (1.0 s, the PNG at most a tenth)."""
    from wgpu_illum.bench import coldstart
    res = coldstart.measure_stages(runs=1, log=None)
    assert tuple(res["stages_ms"]) == coldstart.STAGES
    assert all(v > 0 for v in res["stages_ms"].values())
    assert res["total_ms"] == pytest.approx(sum(res["stages_ms"].values()))
    lines = coldstart.stage_lines(res)
    assert len([ln for ln in lines if ln.startswith("| ")]) == len(coldstart.STAGES) + 2
    assert res["stages_ms"]["exit"] < 10_000
    assert "target <= 1.0 s" in lines[-1] and "target <= 0.10" in lines[-1]
