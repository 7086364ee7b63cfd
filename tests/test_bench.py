"""The bench (wgpu_illum/bench.py, peers.py): a tiny run through the same code path, the JSON's
fields, the Pareto front, and the optional peers (skipped where their packages are missing)."""

import json

import numpy as np
import pytest

from wgpu_illum import bench

TINY = ["--size", "48x48", "--density", "1k", "--gt-density", "1k", "--gt-ss", "2", "--frames", "2",
        "--warmup", "1", "--gpu-frames", "1", "--rounds", "1"]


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
    assert bench.pareto_front(pts) == [True, True, False, True, False, True, False, False, False]
    assert bench.pareto_front([]) == []
    assert bench.pareto_front([(1.0, 1.0)]) == [True]


def test_summarize_and_axes():
    s = bench.summarize([3.0, 1.0, 2.0, 10.0])
    assert s["median"] == 2.5 and s["min"] == 1.0 and s["max"] == 10.0 and s["n"] == 4
    assert s["q1"] <= s["median"] <= s["q3"]
    axes = bench.parse_axes(["shading=phong,gouraud", "lights=1,16", "size=64x32", "specialise=false"])
    assert axes == {"shading": ["phong", "gouraud"], "lights": [1, 16], "size": [(64, 32)], "specialise": [False]}
    cfgs = bench.product_configs(axes, bench.Config())
    assert len(cfgs) == 4 and {c.width for c in cfgs} == {64} and not any(c.specialise for c in cfgs)
    for bad in (["shading=gooraud"], ["lights=300"], ["nope=1"], ["format=rgb8"], ["samples=2"], ["lights"]):
        with pytest.raises(ValueError):
            bench.parse_axes(bad)
    assert bench.sphere_triangles("80k") == 80_000 and bench.sphere_triangles("1.3M") == 1_280_000
    default = bench.sweep_configs("default", bench.Config())
    assert len(default) == len(set(default))
    assert {c.shading for c in default} == set(bench.SHADINGS)
    assert bench.Config(samples=4).effective_format == "rgba16float"


def test_bench_scene_is_the_issue_scene():
    from wgpu_illum.plan import MeshCache, make_plan
    scene = bench.bench_scene()
    plan = make_plan(scene, MeshCache())
    assert (plan.width, plan.height) == (1024, 1024)
    sphere = plan.objects[0].mesh
    assert sphere.faces.shape[0] == 80_000
    kinds = [type(light).__name__ for light in scene.lights]
    assert kinds == ["PointLight", "SpotLight"] and scene.lights[0].attenuation != (1.0, 0.0, 0.0)
    assert len(bench.bench_scene(lights=256).lights) == 256
    assert len(bench.bench_scene(lights=1).lights) == 1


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
                                      "samples", "specialise"}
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
    assert set(data["ratios"]) >= {"phong_vs_pygfx", "gouraud_vs_mesa_gl", "phong1_over_fill_floor",
                                   "specialisation_gain"}
    assert data["ratios"]["phong_vs_pygfx"] is None          # pygfx not asked for


def test_fill_floor_draws_the_geometry(ctx):
    scene = bench.bench_scene(size=(40, 40), density="1k")
    floor = bench.FillFloor(ctx, scene)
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
    from wgpu_illum import peers
    from wgpu_illum.renderer import Renderer
    scene = bench.bench_scene("gouraud", "1k", (64, 64))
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
    from wgpu_illum import peers
    p = peers.PygfxPeer(bench.bench_scene("phong", "1k", (32, 32)))
    try:
        img = p.frame()
    finally:
        p.close()
    assert img.shape == (32, 32, 4) and img.dtype == np.uint8
    assert img[..., :3].max() > 50                            # something is lit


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
