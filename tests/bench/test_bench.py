"""The bench (wgpu_illum/bench/: run.py the command; configs, timing, accuracy, contest, report, plot;
peers.py): a tiny run through the same code path, the JSON's fields, the Pareto front, and the
optional peers (skipped where their packages are missing)."""

import dataclasses
import json

import numpy as np
import pytest

from wgpu_illum.bench import configs, contest, report, timing
from wgpu_illum.bench.floor import FillFloor
from wgpu_illum.bench.plot import plot as bench_plot
from wgpu_illum.bench import run as bench

TINY = ["--size", "48x48", "--density", "1k", "--gt-density", "1k", "--gt-ss", "2", "--frames", "2",
        "--warmup", "1", "--gpu-frames", "1", "--rounds", "1", "--cold-runs", "0", "--no-f16-probe"]


def test_pareto_front_hand_made():
    pts = [(1.0, 10.0),    # front: most accurate
           (2.0, 5.0),     # front
           (3.0, 5.0),     # dominated by (2, 5): same time, worse error
           (4.0, 1.0),     # front: fastest
           (2.5, 6.0),     # dominated by (2, 5)
           (2.0, 5.0),     # duplicate of a front point: on it too
           (None, 0.5),    # no error measured: never on it
           (0.5, float("nan")),
           (5.0, 1.0)]     # dominated by (4, 1)
    assert configs.pareto_front(pts) == [True, True, False, True, False, True, False, False, False]
    assert configs.pareto_front([]) == []
    assert configs.pareto_front([(1.0, 1.0)]) == [True]


def test_summarize_and_axes():
    s = timing.summarize([3.0, 1.0, 2.0, 10.0])
    assert s["median"] == 2.5 and s["min"] == 1.0 and s["max"] == 10.0 and s["n"] == 4
    assert s["q1"] <= s["median"] <= s["q3"]
    axes = configs.parse_axes(["shading=phong,gouraud", "lights=1,16", "size=64x32", "specialise=false"])
    assert axes == {"shading": ["phong", "gouraud"], "lights": [1, 16], "size": [(64, 32)], "specialise": [False]}
    cfgs = configs.product_configs(axes, configs.Config())
    assert len(cfgs) == 4 and {c.width for c in cfgs} == {64} and not any(c.specialise for c in cfgs)
    for bad in (["shading=gooraud"], ["lights=300"], ["nope=1"], ["format=rgb8"], ["samples=2"], ["lights"]):
        with pytest.raises(ValueError):
            configs.parse_axes(bad)
    assert configs.sphere_triangles("80k") == 80_000 and configs.sphere_triangles("1.3M") == 1_280_000
    default = configs.sweep_configs("default", configs.Config())
    assert len(default) == len(set(default))
    assert {c.shading for c in default} == set(configs.SHADING_VALUES)
    assert configs.Config(samples=4).effective_format == "rgba16float"
    # the flat-varyings axis, and the default sweep's point without them
    assert configs.parse_axes(["flat_varyings=true,false,auto"]) == {"flat_varyings": [True, False, None]}
    with pytest.raises(ValueError, match="flat_varyings must be true, false or auto"):
        configs.parse_axes(["flat_varyings=maybe"])
    assert [c.label(configs.Config()) for c in default if c.flat_varyings is False] == ["phong uniform loads"]


def test_bench_scene_is_the_issue_scene():
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.plan.frame import make_plan
    scene = configs.bench_scene()
    plan = make_plan(scene, AssetCache())
    assert (plan.width, plan.height) == (1024, 1024)
    sphere = plan.objects[0].mesh
    assert sphere.faces.shape[0] == 80_000
    kinds = [type(light).__name__ for light in scene.lights]
    assert kinds == ["PointLight", "SpotLight"] and scene.lights[0].attenuation != (1.0, 0.0, 0.0)
    assert len(configs.bench_scene(lights=256).lights) == 256
    assert len(configs.bench_scene(lights=1).lights) == 1


def test_tiny_run_json(tmp_path, ctx):
    out = tmp_path / "b.json"
    rc = bench.main(TINY + ["--axes", "shading=phong,gouraud,flat", "format=rgba32float,rgba8unorm",
                            "--peers", "floor", "--json", str(out), "--no-plot"])
    assert rc == 0
    data = json.loads(out.read_text())
    assert data["meta"]["frames"] == 2 and "f16" in data["meta"] and data["meta"]["total_s"] > 0
    assert len(data["configs"]) == 6
    for rec in data["configs"]:
        assert set(rec["config"]) == {"shading", "density", "width", "height", "lights", "specular", "format",
                                      "samples", "specialise", "cull", "auto_error", "flat_varyings", "rt_samples"}
        assert rec["peak_rss_mib"] > 0 and rec["cull_bound"] is None and "err_exact" not in rec
        w = rec["wall_ms"]
        assert w["n"] == 2 and len(w["samples"]) == 2 and w["min"] <= w["median"] <= w["max"]
        for key in ("err_ref", "err_gt"):
            e = rec[key]
            assert e["pixels"] > 0 and 0 <= e["rms"] <= e["max"] <= 1
        assert isinstance(rec["pareto"], bool)
        if "timestamp-query" in ctx.features:
            assert rec["gpu_ms"]["total"] > 0 and rec["gpu_ms"]["per_pass"]
    assert any(r["pareto"] for r in data["configs"])
    # the float32 formats are close to the float64 twin; rgba8 is off by about its quantisation
    f32 = [r for r in data["configs"] if r["config"]["format"] == "rgba32float"]
    u8 = [r for r in data["configs"] if r["config"]["format"] == "rgba8unorm"]
    assert max(r["err_ref"]["max"] for r in f32) < 1e-3
    assert all(1e-4 < r["err_ref"]["rms"] and r["err_ref"]["max"] <= 0.5 / 255 + 1e-6 for r in u8)
    floor = data["peers"]["contestants"]["fill floor"]
    assert floor["wall_ms"]["n"] == 1
    # one interleaved group per ratio: each contestant timed in its own comparison's rounds
    c = data["peers"]["contestants"]
    assert floor["group"] == c["ours phong 1 light"]["group"] == "1-light Phong vs the floor"
    assert c["ours phong 1 light all-features"]["group"] == c["ours phong 1 light specialised"]["group"]
    assert c["ours phong 8-bit"]["group"] == "Phong vs pygfx" and c["ours phong 8-bit"]["dtype"] == "uint8"
    assert c["ours gouraud 8-bit as float32"]["dtype"] == "float32"
    assert c["ours phong 8-bit, uniform loads"]["dtype"] == "uint8" and c["ours phong"]["dtype"] == "float32"
    assert c["ours phong 8-bit, uniform loads"]["config"]["flat_varyings"] is False
    assert data["ratios"]["specialisation_gain"] > 0
    assert set(data["ratios"]) >= {"phong_vs_pygfx", "gouraud_vs_mesa_gl", "phong1_over_fill_floor",
                                   "specialisation_gain"}
    assert data["ratios"]["phong_vs_pygfx"] is None          # pygfx not asked for


def test_fill_floor_draws_the_geometry(ctx):
    scene = configs.bench_scene(size=(40, 40), density="1k")
    floor = FillFloor(ctx, scene)
    img, gpu_ms = floor.frame(gpu_timing=True)
    assert img.shape == (40, 40, 4) and img.dtype == np.float32
    grey = np.all(np.isclose(img[..., :3], 0.5), axis=-1)
    assert 0.3 < grey.mean() < 1.0                            # sphere + ground, background above the horizon
    assert np.all(img[0, :, :3] == 0.0)                       # the top row is sky
    if "timestamp-query" in ctx.features:
        assert gpu_ms is not None and gpu_ms >= 0


def test_plot(tmp_path, ctx):
    pytest.importorskip("matplotlib")
    png = tmp_path / "b.png"
    rc = bench.main(TINY + ["--axes", "shading=phong,gouraud", "--peers", "floor", "--json", str(tmp_path / "b.json"),
                            "--plot", str(png)])
    assert rc == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_peer_mesa_gl_is_our_gouraud(ctx):
    """Fixed-function GL, configured by the README's table, is our Gouraud model: the images agree
    to GL's 8-bit rounding."""
    pytest.importorskip("OpenGL")
    from wgpu_illum.bench import peers
    from wgpu_illum.gpu.renderer import Renderer
    scene = configs.bench_scene("gouraud", "1k", (64, 64))
    try:
        gl = peers.MesaGLPeer(scene)
    except peers.PeerUnavailable as e:
        pytest.skip(str(e))
    try:
        img = gl.frame().astype(np.float32) / 255
    finally:
        gl.close()
    res = Renderer(ctx).render_frame(scene, visibility=True)
    inner = (res.visibility[..., 0] > 0)
    from wgpu_illum.reference.image import edge_mask
    inner &= ~edge_mask(res.visibility)
    d = np.abs(img[..., :3][inner] - np.clip(res.color[..., :3][inner], 0, 1))
    assert inner.sum() > 500
    assert d.max() <= 1.5 / 255


def test_peer_pygfx_frame():
    pytest.importorskip("pygfx")
    pytest.importorskip("rendercanvas.offscreen")
    from wgpu_illum.bench import peers
    p = peers.PygfxPeer(configs.bench_scene("phong", "1k", (32, 32)))
    try:
        img = p.frame()
    finally:
        p.close()
    assert img.shape == (32, 32, 4) and img.dtype == np.uint8
    assert img[..., :3].max() > 50                            # something is lit


def test_peer_pygfx_camera_spans_our_height_on_non_square_images():
    """pygfx's fov spans (width + height) / 2: the peer converts our fov_y (bench/peers.pygfx_fov),
    so its vertical half-angle is ours (projection[1, 1] = 1 / tan(fov_y / 2)) on a 48x24 image too."""
    pytest.importorskip("pygfx")
    pytest.importorskip("rendercanvas.offscreen")
    import math
    from wgpu_illum.bench import peers
    scene = configs.bench_scene("phong", "1k", (48, 24))
    p = peers.PygfxPeer(scene)
    try:
        p.frame()                    # pygfx sets the camera's view size from the canvas when it draws
        proj = np.asarray(p.camera.projection_matrix)
    finally:
        p.close()
    assert proj[1, 1] == pytest.approx(1 / math.tan(math.radians(scene.camera.fov_y) / 2), rel=1e-6)
    assert proj[0, 0] == pytest.approx(proj[1, 1] / 2, rel=1e-6)      # aspect 2


def test_missing_peer_is_reported(monkeypatch, tmp_path, ctx):
    """A peer whose package is missing is named, and the bench goes on."""
    import builtins
    real_import = builtins.__import__

    def fake_import(name, *a, **kw):
        if name == "pygfx" or name.startswith("pygfx."):
            raise ImportError("No module named 'pygfx'")
        return real_import(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    out = tmp_path / "b.json"
    rc = bench.main(TINY + ["--axes", "shading=phong", "--no-errors", "--peers", "pygfx", "--json", str(out),
                            "--no-plot"])
    assert rc == 0
    data = json.loads(out.read_text())
    assert "pygfx" in data["peers"]["unavailable"] and "pip install" in data["peers"]["unavailable"]["pygfx"]


def test_bad_arguments():
    assert bench.main(TINY + ["--axes", "shading=nope", "--no-plot", "--json", ""]) == 2
    assert bench.main(TINY + ["--peers", "vulkan", "--no-plot", "--json", ""]) == 2


def test_register_adds_bench_subcommand():
    import argparse
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="command")
    bench.register(sub)
    args = p.parse_args(["bench", "--sweep", "quick", "--frames", "3"])
    assert args.func is bench.run_cli and args.frames == 3 and args.sweep == "quick"


# ------------------------------------------------------------------------------------------------
# light culling, shading = "auto", peak memory
# ------------------------------------------------------------------------------------------------

def test_axes_cull_and_auto():
    axes = configs.parse_axes(["cull=none,1e-2", "shading=auto,phong", "auto_error=4/255,none"])
    assert axes == {"cull": [None, 0.01], "shading": ["auto", "phong"], "auto_error": [4 / 255, None]}
    cfgs = configs.product_configs(axes, configs.Config())
    # auto_error only applies to auto: the phong duplicates it would make are dropped
    assert len(cfgs) == 6 and len(set(cfgs)) == 6
    assert all(c.auto_error is None for c in cfgs if c.shading != "auto")
    for bad in (["cull=-1e-2"], ["cull=abc"], ["cull=inf"], ["cull=nan"], ["auto_error=x/255"], ["auto_error=1/0"],
                ["shading=auto2"]):
        with pytest.raises(ValueError):
            configs.parse_axes(bad)
    assert bench.main(TINY + ["--axes", "cull=lots", "--no-plot", "--json", ""]) == 2


def test_config_name_label_cull_auto():
    base = configs.Config()
    exact, cull = base.replace(lights=32), base.replace(lights=32, cull=1e-2)
    auto4, auto16 = base.replace(shading="auto", auto_error=4 / 255), base.replace(shading="auto", auto_error=16 / 255)
    names = {c.name() for c in (base, exact, cull, base.replace(lights=32, cull=3e-2), auto4, auto16,
                                base.replace(shading="auto"))}
    assert len(names) == 7
    assert cull.label(base) == "phong 32 lights cull 1e-2" and exact.label(base) == "phong 32 lights"
    assert base.replace(cull=3e-2).label(base) == "phong cull 3e-2"
    assert auto4.label(base) == "auto 4/255" and auto16.label(base) == "auto 16/255"
    assert base.replace(shading="auto").label(base) == "auto"
    assert cull.varied(base) == "cull" and exact.varied(base) == "lights" and auto4.varied(base) == "density"
    assert cull.scene().auto_error is None and auto4.scene().auto_error == 4 / 255
    assert report.record_label({"config": dataclasses.asdict(auto4), "shadings": ["gouraud", "phong"]}, base) == \
        "auto 4/255->gouraud,phong"
    default = configs.sweep_configs("default", base)
    for s in ("phong", "gouraud"):
        assert {c.cull for c in default if c.shading == s and c.lights == 32} == {None, *configs.CULL_THRESHOLDS}
    assert sorted(c.auto_error for c in default if c.shading == "auto") == sorted(configs.AUTO_ERRORS)
    full = configs.sweep_configs("full", base)
    for n in (64, 256):
        assert {c.cull for c in full if c.shading == "phong" and c.lights == n} == {None, *configs.CULL_THRESHOLDS}
    assert len(full) == len(set(full))


def test_tiny_run_cull_auto_memory(tmp_path, capsys, ctx):
    """32 lights, culled at 3e-2 (the dim ring lights go) or not, in phong and auto: the bound the
    renderer reports covers what culling changed, auto's modes and the peak memory are recorded."""
    out, png = tmp_path / "b.json", tmp_path / "b.png"
    rc = bench.main(TINY + ["--axes", "shading=phong,auto", "lights=32", "cull=none,3e-2", "auto_error=4/255",
                            "--peers", "none", "--json", str(out), "--plot", str(png)])
    assert rc == 0
    data = json.loads(out.read_text())
    recs = {(r["config"]["shading"], r["config"]["cull"]): r for r in data["configs"]}
    assert set(recs) == {("phong", None), ("phong", 3e-2), ("auto", None), ("auto", 3e-2)}
    for (shading, cull), rec in recs.items():
        assert rec["config"]["auto_error"] == (4 / 255 if shading == "auto" else None)
        assert len(rec["shadings"]) == len(rec["culled"]) == len(rec["objects"]) == 2
        if cull is None:
            assert rec["cull_bound"] is None and "err_exact" not in rec and rec["culled"] == [0, 0]
        else:
            assert rec["cull_bound"] >= 0 and sum(rec["culled"]) > 0
            assert rec["cull_bound"] == max(o["cull_error"] for o in rec["objects"])
            # rgba32float: the only other difference is float32 rounding of the kept lights' sum
            assert 0 < rec["err_exact"]["max"] <= rec["cull_bound"] + 1e-5
            assert rec["err_ref"]["max"] <= rec["cull_bound"] + 1e-5      # the twin shades every light
        if shading == "auto":
            assert set(rec["shadings"]) <= {"gouraud", "phong"}
            assert all(isinstance(p, float) and p >= 0 for p in rec["auto_predicted"])
        else:
            assert rec["shadings"] == ["phong", "phong"] and rec["auto_predicted"] == [None, None]
        assert rec["peak_rss_mib"] > 0 and rec["rss_before_mib"] > 0
        assert rec["peak_rss_kind"] in (timing.PEAK_RSS_RESET, timing.PEAK_RSS_PROCESS)
    assert "peak_rss" in data["meta"] and "cull" in data["meta"]
    table = capsys.readouterr().out
    assert "peak MiB" in table and "cull bd" in table and "cull 3e-2" in table
    auto_label = report.record_label(recs[("auto", None)], configs.Config(**data["base"]))
    assert "->" in auto_label and auto_label[:40] in table
    if png.exists():
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_peak_rss_resets_and_falls_back(monkeypatch):
    assert timing.peak_rss_mib(False) > 0
    if timing.reset_peak_rss():
        before = timing.rss_mib()
        a = np.ones(64 << 17)                       # 64 MiB, touched
        peak = timing.peak_rss_mib(True)
        del a
        assert peak >= before + 60
        assert timing.reset_peak_rss() and timing.peak_rss_mib(True) < peak - 30   # reset: the 64 MiB are gone
    import builtins
    real_open = builtins.open

    def no_clear_refs(path, *a, **kw):
        if str(path).endswith("clear_refs"):
            raise PermissionError(13, "Permission denied", str(path))
        return real_open(path, *a, **kw)

    monkeypatch.setattr(builtins, "open", no_clear_refs)
    assert timing.reset_peak_rss() is False
    assert timing.peak_rss_mib(False) > 0            # the process's peak (ru_maxrss)


def test_plot_synthetic_sweep(tmp_path):
    """The plot of a made-up default-like sweep (no GPU): scaling panels with the peak memory on a
    second axis, auto points and the light-culling panel."""
    pytest.importorskip("matplotlib")
    base = configs.Config(width=64, height=64, density="1k")
    cfgs = [base.replace(shading=s) for s in ("phong", "gouraud")]
    cfgs += [base.replace(shading=s, lights=n) for s in ("phong", "gouraud") for n in (1, 8, 32)]
    cfgs += [base.replace(shading=s, lights=32, cull=t) for s in ("phong", "gouraud") for t in configs.CULL_THRESHOLDS]
    cfgs += [base.replace(shading=s, width=w, height=w) for s in ("phong", "gouraud") for w in (32, 128)]
    cfgs += [base.replace(shading="auto", auto_error=e) for e in configs.AUTO_ERRORS]
    recs = []
    for i, c in enumerate(cfgs):
        ms = 5.0 + c.lights * (0.3 if c.cull is None else 0.05) + c.width * c.height / 2000 + 0.1 * i
        err = 1e-3 * (2 if c.shading == "gouraud" else 1) + (c.cull or 0)
        recs.append({"config": dataclasses.asdict(c), "wall_ms": timing.summarize([ms, ms * 1.1]),
                     "err_gt": {"rms": err}, "err_ref": {"rms": 1e-7 + (c.cull or 0)},
                     "peak_rss_mib": 150 + c.width * c.height / 1e3,
                     "shadings": ["gouraud", "phong"] if c.shading == "auto" else [c.shading] * 2})
    result = {"meta": {"adapter": "made up", "frames": 2, "warmup": 1}, "base": dataclasses.asdict(base),
              "configs": recs, "peers": None}
    png = tmp_path / "s.png"
    assert bench_plot(result, str(png)) == str(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_head_to_head_shuffles_the_order_per_round():
    """Every round times each contestant once, in a seeded order that changes between rounds
    (a frame's time depends on the frame before it; a fixed order would bias the same ones)."""
    seen = []
    fns = {n: (lambda n=n: seen.append(n)) for n in "abcde"}
    times = timing.head_to_head(fns, rounds=6, warmup=1, seed=3)
    timed = seen[5:]                                       # after one warm-up frame each, in dict order
    assert seen[:5] == list("abcde")
    # every timed frame follows an untimed (settling) frame of the same contestant
    assert len(timed) == 60 and all(timed[2 * k] == timed[2 * k + 1] for k in range(30))
    rounds = [tuple(timed[10 * i: 10 * i + 10: 2]) for i in range(6)]
    assert all(sorted(r) == list("abcde") for r in rounds)
    assert len(set(rounds)) > 1
    assert {n: len(v) for n, v in times.items()} == {n: 6 for n in "abcde"}
    seen.clear()
    timing.head_to_head(fns, rounds=6, warmup=1, seed=3)
    assert [tuple(seen[5:][10 * i: 10 * i + 10: 2]) for i in range(6)] == rounds      # seeded: reproducible
    seen.clear()
    got = []
    timing.head_to_head({n: (lambda n=n: (seen.append(n), n * 2)[1]) for n in "abcde"}, rounds=2, warmup=0,
                       settle=0, on_result=lambda name, value: got.append((name, value)))
    assert len(seen) == 10 and sorted(got) == sorted((n, n * 2) for n in "abcde" for _ in range(2))


def test_fill_floor_uint8_is_its_float_frame(ctx):
    scene = configs.bench_scene(size=(40, 40), density="1k")
    floor = FillFloor(ctx, scene, "rgba8unorm")
    b, _ = floor.frame(dtype="uint8")
    f, _ = floor.frame()
    assert b.dtype == np.uint8 and np.array_equal(b.astype(np.float32) / np.float32(255), f)
    assert set(np.unique(b[..., :3])) <= {0, 128}          # constant 0.5 grey on black


def test_peer_groups_name_real_contestants():
    """Every name in a comparison group is a contestant run_peers can make, and no contestant of
    ours is left out of every group (it would not be timed)."""
    import inspect
    src = "".join(inspect.getsource(f) for f in (contest.run_peers, contest._add_ours, contest._add_pygfx,
                                                  contest._add_mesa_gl))
    names = [n for g in contest.PEER_GROUPS.values() for n in g]
    assert len(names) == len(set(names))
    for n in names:
        assert f'"{n}"' in src
    for n in ("ours phong", "ours gouraud", "ours phong 8-bit", "ours gouraud 8-bit", "ours phong 1 light",
              "ours phong 1 light specialised", "ours phong 1 light all-features", "fill floor", "pygfx", "Mesa GL",
              "Mesa GL (cull)", "ours gouraud 8-bit as float32", "ours phong 8-bit, uniform loads"):
        assert n in names


def test_pareto_flags_compare_only_the_same_image(tmp_path, ctx):
    """The table's and JSON's Pareto flags rank the configurations that render the plot's image
    (same lights, specular model, size); a cost-scaling point of another size is not ranked
    against them (None), whatever its time."""
    out = tmp_path / "p.json"
    rc = bench.main(TINY + ["--axes", "shading=phong,gouraud", "size=48x48,32x32", "--peers", "none",
                            "--json", str(out), "--no-plot"])
    assert rc == 0
    recs = json.loads(out.read_text())["configs"]
    same = [r for r in recs if (r["config"]["width"], r["config"]["height"]) == (48, 48)]
    other = [r for r in recs if (r["config"]["width"], r["config"]["height"]) == (32, 32)]
    assert len(same) == 2 and len(other) == 2
    assert all(r["pareto"] is None and r["pareto_ref"] is None for r in other)
    assert all(isinstance(r["pareto"], bool) for r in same) and any(r["pareto"] for r in same)


def test_raytrace_samples_axis():
    """rt_samples: the ray tracer (max_depth 0) with n stratified samples per pixel, 0 = raster."""
    axes = configs.parse_axes(["rt_samples=0,4"])
    assert axes == {"rt_samples": [0, 4]}
    with pytest.raises(ValueError, match="rt_samples"):
        configs.parse_axes(["rt_samples=300"])
    base = configs.Config()
    c = base.replace(rt_samples=4)
    s = c.scene()
    assert (s.method, s.raytrace.samples, s.raytrace.max_depth) == ("raytrace", 4, 0)
    assert base.scene().method == "raster"
    assert c.varied(base) == "rt_samples" and "raytrace 4 spp" in c.label(base) and c.name().endswith("/raytrace=4spp")
    assert c in configs.sweep_configs("full", base)
