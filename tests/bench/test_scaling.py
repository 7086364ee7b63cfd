"""The scaling sweep (bench/scaling.py, bench/scaling_report.py): its design, the log-log fits, one
point in its own process with its memory, and the command line's table, JSON and plot."""

import json

import numpy as np
import pytest

from wgpu_illum.bench import scaling, scaling_report
from wgpu_illum.bench import run as bench
from wgpu_illum.bench.configs import Config, sphere_triangles


def test_design_spans_the_issue_ranges():
    pts = scaling.design("scaling")
    assert len(pts) == len({p.cfg for p in pts}) <= 34
    for shading in ("phong", "gouraud"):
        cfgs = [p.cfg for p in pts if p.cfg.shading == shading]
        assert all(c.format == "rgba8unorm" for c in cfgs)
        assert min(c.width * c.height for c in cfgs) == 512 * 512
        assert max(c.width * c.height for c in cfgs) == 3840 * 2160
        assert {min(c.lights for c in cfgs), max(c.lights for c in cfgs)} == {1, 256}
        tris = [sphere_triangles(c.density) for c in cfgs]
        assert min(tris) < 5_000 and max(tris) > 1_200_000
        assert sum(p.family == "bench" for p in pts if p.cfg.shading == shading) == 1
    # the corners of each mode's main axes
    corners = {(p.cfg.shading, p.cfg.width, p.cfg.density, p.cfg.lights) for p in pts if p.family == "corner"}
    assert {("phong", 3840, "80k", 256), ("phong", 512, "80k", 1), ("gouraud", 1024, "1.3M", 256),
            ("gouraud", 1024, "4k", 1)} <= corners
    quick = scaling.design("scaling-quick")
    assert len(quick) <= 10 and max(p.cfg.width * p.cfg.height for p in quick) <= 128 * 128
    with pytest.raises(ValueError, match="unknown scaling sweep"):
        scaling.design("huge")


def test_loglog_fit_recovers_the_exponents():
    rng = np.random.default_rng(1)
    p = np.array([0.25, 1, 2, 4, 8, 1, 1, 1, 0.25, 8]) * 1e6
    lights = np.array([2, 2, 2, 2, 2, 1, 16, 256, 256, 1])
    y = 3e-5 * p ** 0.8 * lights ** 0.6 * np.exp(rng.normal(0, 0.02, p.size))
    f = scaling.loglog_fit({"pixels": p, "lights": lights, "vertices": [42] * p.size}, y)
    assert set(f["slopes"]) == {"pixels", "lights"}          # a constant axis is left out
    assert f["slopes"]["pixels"]["slope"] == pytest.approx(0.8, abs=0.03)
    assert f["slopes"]["lights"]["slope"] == pytest.approx(0.6, abs=0.03)
    assert 0 < f["slopes"]["pixels"]["stderr"] < 0.03 and f["dof"] == p.size - 3
    exact = scaling.loglog_fit({"lights": [1, 4]}, [10, 40])
    assert exact["slopes"]["lights"] == {"slope": pytest.approx(1.0), "stderr": None}     # no degree of freedom
    assert scaling.loglog_fit({"lights": [1]}, [10]) is None
    assert scaling.fmt_slope(f, "pixels").startswith("0.8") and "+-" in scaling.fmt_slope(f, "pixels")


@pytest.mark.gpu
def test_one_point_in_its_own_process():
    cfg = Config(shading="phong", width=64, height=48, density="1k", lights=1, format="rgba8unorm")
    rec = scaling.run_point(scaling.Point(cfg, "bench"), None, budget_s=0.05, max_frames=2, min_frames=2)
    assert rec["family"] == "bench" and rec["peer"] is None and rec["wall_ms"]["n"] == 2
    assert rec["pixels"] == 64 * 48 and rec["triangles"] > 1000 and rec["vertices"] > 500
    assert rec["peak_rss_mib"] >= rec["base_rss_mib"] > 0
    # at least its targets: rgba8unorm colour + depth32float (8 B a pixel) and the 8-bit readback stage
    assert rec["gpu_peak_mib"] * 2 ** 20 >= 64 * 48 * 8 + 256 * 48
    assert rec["gpu_peak_mib"] >= rec["gpu_live_mib"] > 0


@pytest.mark.slow
@pytest.mark.gpu
def test_scaling_quick_writes_table_json_and_plot(tmp_path, monkeypatch, capsys):
    """The command line on two points of scaling-quick, Mesa GL beside the Gouraud one where it runs."""
    pts = scaling.design("scaling-quick")
    two = [next(p for p in pts if p.cfg.shading == "phong"), next(p for p in pts if p.cfg.shading == "gouraud")]
    monkeypatch.setattr(scaling, "design", lambda name: two)
    assert bench.main(["--sweep", "scaling-quick", "--peers", "gl", "--json", str(tmp_path / "bench.json")]) == 0
    data = json.loads((tmp_path / "bench-scaling-quick.json").read_text())
    assert [r["config"]["shading"] for r in data["records"]] == ["phong", "gouraud"]
    assert data["records"][0]["peer"] is None                 # pygfx not asked for
    gl = data["records"][1]["peer"]
    assert gl["name"] == "Mesa GL (cull)" and ("ratio" in gl or "unavailable" in gl)
    if "ratio" in gl:
        assert gl["ratio"] == pytest.approx(gl["wall_ms"]["median"] / gl["ours_wall_ms"]["median"])
    assert set(data["fits"]) == {"phong", "gouraud"}
    md = (tmp_path / "bench-scaling-quick.md").read_text()
    assert md.count("\n| phong | bench |") == 1 and "Fitted exponents" in md and "peak RSS MiB" in md
    assert "| phong | wall | axis |" in md and "| gouraud | cpu | axis |" in md
    png = tmp_path / "bench-scaling-quick.png"
    pytest.importorskip("matplotlib")
    assert png.stat().st_size > 10_000
    assert "plot: " in capsys.readouterr().out


def test_markdown_of_a_synthetic_result():
    rec = {"config": {"shading": "gouraud", "width": 1024, "height": 1024, "lights": 2}, "family": "bench",
           "pixels": 1024 ** 2, "triangles": 82_048, "vertices": 41_000, "wall_ms": {"median": 30.0, "min": 29.0,
                                                                                    "max": 31.0, "n": 3},
           "cpu_ms": {"median": 55.0}, "peak_rss_mib": 200.0, "base_rss_mib": 120.0, "gpu_peak_mib": 12.5,
           "peer": {"name": "Mesa GL (cull)", "wall_ms": {"median": 36.0}, "ours_wall_ms": {"median": 30.0},
                    "ratio": 1.2}}
    result = {"meta": {"sweep": "scaling", "time": "now", "seconds": 1.0, "cpus": 2, "budget_s": 3.0,
                       "max_frames": 7, "memory": "m", "load_average": [1.0, 1.0, 1.0]},
              "records": [rec], "fits": scaling.fits([dict(rec, name="x")])}
    md = scaling_report.markdown(result)
    assert "| gouraud | bench | 1024x1024 | 1.05 | 82,048 | 41,000 | 2 | 3 | 30.0 (29.0-31.0) | 55.0 | 200 (120) | " \
           "12.5 | Mesa GL (cull) 36.0 ms, ours 30.0 -> 1.20x |" in md


def test_a_peer_that_drew_nothing_is_not_timed():
    """pygfx past some number of lights logs a draw error and hands back the cleared target, or no
    array at all: such a frame is 'blank' and its peer is reported as not run."""
    img = np.zeros((4, 5, 4), np.uint8)
    img[..., 3] = 255
    assert scaling._blank(img) and scaling._blank(np.asarray(())) and scaling._blank(np.asarray(3))
    img[2, 3, 0] = 7
    assert not scaling._blank(img)
