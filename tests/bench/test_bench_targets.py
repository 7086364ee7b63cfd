"""The bench's headline (equal work first) and the issue-18 targets with their verdicts and the
spread over --repeat runs (bench/contest.py peer_ratios, bench/targets.py, run.py)."""

import json

import pytest

from wgpu_illum.bench import contest, targets
from wgpu_illum.bench import run as bench
from wgpu_illum.bench.configs import Config

TINY = ["--size", "48x48", "--density", "1k", "--gt-density", "1k", "--gt-ss", "2", "--frames", "2",
        "--warmup", "1", "--gpu-frames", "1", "--rounds", "1", "--cold-runs", "0", "--no-f16-probe"]


def _contestants(**ms):
    return {"contestants": {k.replace("_", " "): {"wall_ms": {"median": v, "n": 1}} for k, v in ms.items()}}


def test_verdicts_and_spread():
    assert targets.verdict(1.2, 1.2, ">=") == "PASS" and targets.verdict(1.19, 1.2, ">=") == "MISS"
    assert targets.verdict(1.4, 1.4, "<=") == "PASS" and targets.verdict(1.41, 1.4, "<=") == "MISS"
    assert targets.verdict(None, 1.0, "<=") == "not measured"
    ratios = {"gouraud_vs_mesa_gl_cull": 1.3, "phong_vs_pygfx": 3.9, "phong1_over_fill_floor": 1.5,
              "cold_start_s": 0.9, "cold_start_png_fraction": 0.12}
    repeats = [{"gouraud_vs_mesa_gl_cull": 1.1, "phong_vs_pygfx": 4.2, "phong1_over_fill_floor": 1.3},
               {"gouraud_vs_mesa_gl_cull": 1.0, "phong_vs_pygfx": 4.4, "phong1_over_fill_floor": 1.35}]
    rows = {r["key"]: r for r in targets.evaluate(ratios, repeats, "1.3M", Config())}
    assert [r.key for r in targets.TARGETS] == list(rows)
    assert rows["gouraud_vs_mesa_gl_cull"]["verdict"] == "PASS"
    assert rows["gouraud_vs_mesa_gl_cull"]["spread"] == {"median": 1.1, "min": 1.0, "max": 1.3, "n": 3}
    assert rows["gouraud_vs_mesa_gl_cull"]["verdict_median"] == "MISS"
    assert rows["phong_vs_pygfx"]["verdict"] == "MISS" and rows["phong_vs_pygfx"]["verdict_median"] == "PASS"
    assert rows["phong1_over_fill_floor"]["verdict"] == "MISS" and rows["phong1_over_fill_floor"]["verdict_median"] == "PASS"
    assert rows["cold_start_s"]["verdict"] == "PASS" and rows["cold_start_s"]["spread"] is None   # not repeated
    assert rows["cold_start_png_fraction"]["verdict"] == "MISS"
    assert rows["gouraud_vs_mesa_gl_cull_big"]["verdict"] == "not measured"
    assert "1.3M sphere at 1024x1024" in rows["phong_vs_pygfx_big"]["what"]
    text = "\n".join(targets.lines(list(rows.values())))
    assert "| Gouraud vs Mesa GL with GL_CULL_FACE, bench point (80k sphere, 1024x1024) | 1.30x | >= 1.2x | PASS | " \
           "1.10x (1.00x-1.30x), 3 | MISS |" in text


def test_headline_compares_equal_work_first():
    out = _contestants(**{"ours_gouraud_8-bit": 30.0, "Mesa_GL_(cull)": 36.0, "Mesa_GL": 45.0,
                          "ours_phong_8-bit": 50.0, "pygfx": 200.0, "ours_phong_1_light": 70.0, "fill_floor": 50.0,
                          "ours_gouraud": 40.0, "ours_phong": 60.0})
    lines, ratios = contest.peer_ratios(out)
    assert ratios["gouraud_vs_mesa_gl_cull"] == pytest.approx(1.2) and ratios["gouraud_vs_mesa_gl"] == pytest.approx(1.5)
    assert ratios["phong_vs_pygfx"] == pytest.approx(4.0) and ratios["phong1_over_fill_floor"] == pytest.approx(1.4)
    assert ratios["gouraud_vs_mesa_gl_cull_big"] is None
    split = lines.index("informative (unequal work or variants of ours):")
    head, info = lines[1:split], lines[split + 1:]
    assert lines[0].startswith("headline")
    assert "GL_CULL_FACE" in head[0] and "Mesa GL (cull) 36.0 ms" in head[0]
    assert any("pygfx 200.0 ms" in x and "ours phong 8-bit 50.0" in x for x in head)
    assert any("fill-rate floor" in x and "1.40x" in x for x in head)
    # GL without culling draws twice our triangles: informative, never a headline
    assert not any("without face culling" in x for x in head)
    assert all("[informative" in x for x in info) and any("without face culling" in x for x in info)


def test_repeat_times_the_headline_groups_again(tmp_path, capsys, ctx):
    out = tmp_path / "b.json"
    assert bench.main(TINY + ["--axes", "shading=phong", "--peers", "floor", "--repeat", "2", "--json", str(out),
                              "--no-plot"]) == 0
    data = json.loads(out.read_text())
    reps = data["peers"]["repeats"]
    assert len(reps) == 2 and all(r["phong1_over_fill_floor"] > 0 for r in reps)
    row = next(r for r in data["targets"] if r["key"] == "phong1_over_fill_floor")
    assert row["spread"]["n"] == 3 and row["verdict"] in ("PASS", "MISS")
    assert row["spread"]["min"] <= row["value"] <= row["spread"]["max"]
    printed = capsys.readouterr().out
    assert "targets (issue 18), this run, with 2 repeats" in printed
    assert "| 1-light Phong / (fill-rate floor + readback) |" in printed


def test_bad_repeat_and_big_density():
    assert bench.main(TINY + ["--repeat", "-1"]) == 2
    assert bench.main(TINY + ["--big-density", "lots"]) == 2
