"""Conformance as a product: coverage vs an independent NumPy rasteriser, the report, the hard-case
suite, precision with distance, determinism across processes."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wgpu_illum.conform import suites as C
from wgpu_illum.conform.report import figures
from wgpu_illum.conform import hardcases, precision
from wgpu_illum.reference.raster import EMPTY, FULL, PARTIAL, compare_coverage, rasterize
from wgpu_illum.scene.model import (Camera, Object, Output, PointLight, Primitive, Scene, Transform)

ROOT = Path(__file__).resolve().parents[2]


def _scenes():
    yield C.default_suite((96, 72))[5].scene                       # diffuse, phong
    # a camera inside a big plane's extent, looking along it: near-plane clipping
    yield Scene(camera=Camera(eye=(0, 0.3, 0), target=(0.3, 0.0, -3), near=0.05),
                lights=[PointLight(position=(0, 2, -2))],
                objects=[Object(primitive=Primitive("plane", {"size": [60, 60], "divisions": [3, 3]})),
                         Object(primitive=Primitive("box"), transform=Transform(translate=(0.5, 0.2, -2.5)))],
                output=Output(width=80, height=60))
    yield Scene(camera=Camera(type="orthographic", eye=(1, 2, 5), height=3.0), lights=[PointLight()],
                objects=[Object(primitive=Primitive("torus"), transform=Transform(rotate=(40, 10, 0), scale=(1, -1, 1)))],
                output=Output(width=70, height=50))


@pytest.mark.parametrize("k", range(3))
def test_gpu_coverage_matches_numpy_rasteriser(renderer, k):
    scene = list(_scenes())[k]
    res = renderer.render_frame(scene, visibility=True)
    cov = rasterize(res.plan)
    cmp = compare_coverage(cov, res.visibility)
    assert cmp["full_mismatch"] == 0 and cmp["empty_mismatch"] == 0, cmp
    # near-clipped triangles (scene 1) reach huge window coordinates whose float32 rounding widens
    # the coverage uncertainty, so more of their pixels are PARTIAL (conservative, not wrong)
    assert cmp["full"] > 0 and cmp["partial"] < (0.3 if k == 1 else 0.05) * cmp["full"]
    # the check can fail: the visibility buffer shifted by one pixel disagrees
    shifted = np.roll(res.visibility, 1, axis=1)
    bad = compare_coverage(cov, shifted)
    assert bad["full_mismatch"] + bad["empty_mismatch"] > 0


def test_rasteriser_classifies_a_known_triangle():
    # an orthographic view of a box face: pixels well inside FULL, outside EMPTY, on the edge PARTIAL
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.plan.frame import make_plan
    s = Scene(camera=Camera(type="orthographic", eye=(0, 0, 5), height=4.0),
              objects=[Object(primitive=Primitive("plane", {"size": [2, 2]}), transform=Transform(rotate=(90, 0, 0)))],
              output=Output(width=40, height=40))
    cov = rasterize(make_plan(s, AssetCache()))
    assert cov.kind[20 - 5, 20 + 5] in (FULL, PARTIAL) and cov.kind[20 - 5, 20 + 4] == FULL
    assert cov.kind[2, 2] == EMPTY
    # the square spans pixels 10..29: its boundary x = 10 passes through no pixel centre
    assert (cov.kind[15, 10:30] != EMPTY).all() and (cov.kind[15, :10] == EMPTY).all()


def test_conform_report_on_part_of_the_default_suite(tmp_path, renderer):
    cases = [c for c in C.default_suite((64, 48)) if c.feature in ("spot", "specular blinn")]
    report = C.run(cases, tmp_path, points=5000, renderer=renderer)
    assert report.ok
    data = json.loads((tmp_path / "report.json").read_text())
    assert data["ok"] and len(data["images"]) == len(cases)
    for img in data["images"]:
        f = img["figures"]
        assert f["over"] == 0 and f["worst_ratio"] <= 1 and f["max_abs"] <= f["max_abs_tol"]
        assert img["coverage"]["full_mismatch"] == 0
        assert Path(img["heatmap"]).stat().st_size > 0
        if f["flip"] is not None:
            assert f["flip"] <= f["flip_tol"]
    for term in ("diffuse", "specular phong", "specular blinn", "attenuation f_rad", "spot factor f_ang"):
        assert data["terms"]["local"][term]["worst_ratio"] <= 1
    md = (tmp_path / "report.md").read_text()
    assert "| spot-phong |" in md and "conforms" in md


def test_figures_flag_a_violation():
    r = np.linspace(0.1, 1.0, 50)
    b = np.full(50, 1e-6)
    assert figures(r + 5e-7, r, b).ok
    f = figures(r + 2e-6, r, b)
    assert not f.ok and f.over == 1.0 and f.worst_ratio == pytest.approx(2.0, rel=1e-3)


def test_hard_case_suite(tmp_path, renderer):
    results, images = hardcases.run(tmp_path, renderer=renderer, generated=5000)
    assert len(results) >= 25
    for r in results:
        assert r.nonfinite == 0, r.name
        assert r.ok, (r.name, r.worst_ratio, r.failure)


def test_precision_flat_with_distance(renderer):
    rows = precision.run(renderer, offsets=(1.0, 1e3, 1e6))
    errs = [r["max_abs"] for r in rows]
    assert max(errs) <= 2 * min(errs) + 1e-7                       # eye space: flat
    assert all(r["max_abs"] <= r["max_bound"] for r in rows)
    assert rows[-1]["world_f32_max_abs"] > 100 * rows[-1]["max_abs"]   # world space would not be


_RENDER = """
import sys, hashlib
import wgpu_illum as wi
s = wi.load_scene(sys.argv[1]).with_overrides(width=96, height=54)
for mode in ("flat", "gouraud", "phong"):
    img = wi.Renderer().render(s, shading=mode)
    print(mode, hashlib.sha256(img.tobytes()).hexdigest())
"""


@pytest.mark.gpu
def test_bit_identical_across_processes():
    scene = str(ROOT / "assets" / "scenes" / "default.toml")
    outs = [subprocess.run([sys.executable, "-c", _RENDER, scene], capture_output=True, text=True, check=True,
                           env={**__import__("os").environ, "XDG_RUNTIME_DIR": "/tmp"}).stdout for _ in range(2)]
    assert outs[0] == outs[1] and len(outs[0].splitlines()) == 3


# -- seeded property-based generation of hard inputs (hypothesis) -----------------------------------

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from wgpu_illum.core import layout  # noqa: E402
from wgpu_illum.core import enums
from wgpu_illum.gpu.points import shade_points_gpu  # noqa: E402
from wgpu_illum.reference import bounds as B  # noqa: E402
from wgpu_illum.reference import lighting as R  # noqa: E402

finite = st.floats(-1e3, 1e3, allow_nan=False, width=32)
vec = st.tuples(finite, finite, finite)
tiny_or_big = st.sampled_from([0.0, 1e-30, 1e-7, 1e-3, 1.0, 1e3, 1e6])


@settings(max_examples=150, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(p=vec, n=vec, light=vec, axis=vec, scale=tiny_or_big, n_s=st.sampled_from([0.0, 0.5, 1.0, 64.0, 128.0, 1e3, 1e4]),
       exponent=st.sampled_from([0.0, 1.0, 129.0, 1000.0]), cutoff=st.sampled_from([0.0, 30.0, 90.0]),
       kind=st.sampled_from([enums.LIGHT_POINT, enums.LIGHT_DIRECTIONAL, enums.LIGHT_SPOT]),
       model=st.sampled_from([enums.SPECULAR_PHONG, enums.SPECULAR_BLINN]),
       att=st.sampled_from([(1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0.3, 0.7)]), viewer=st.sampled_from([0, 1]),
       intensity=st.sampled_from([1e-6, 1.0, 1e6]))
def test_property_hard_inputs_within_bounds(ctx, p, n, light, axis, scale, n_s, exponent, cutoff, kind, model, att,
                                            viewer, intensity):
    from wgpu_illum.plan.frame import cos_degrees
    pts = layout.zeros("ShadePoint", 2)
    pts["position"] = [p, np.add(light, np.float32(scale) * np.array([0.6, 0.0, 0.8]))]    # also near the light
    pts["normal"] = [n, np.multiply(n, scale)]
    lights = layout.zeros("Light", 1)
    lights["kind"] = kind
    lights["position"] = light
    a = np.asarray(axis, np.float64)
    lights["direction"] = a / np.linalg.norm(a) if np.linalg.norm(a) > 0 else (0, 0, -1)
    lights["cos_cutoff"] = cos_degrees(cutoff) if kind == enums.LIGHT_SPOT else -1.0
    lights["spot_exponent"] = exponent
    lights["diffuse"] = lights["specular"] = intensity
    lights["ambient"] = 0.1 * intensity
    lights["attenuation"] = att
    mats = layout.zeros("Material", 1)
    mats["k_a"], mats["k_d"], mats["k_s"], mats["n_s"], mats["specular_model"] = 0.2, 0.7, 0.5, n_s, model
    frame = layout.zeros("Frame")
    frame["num_lights"], frame["viewer"], frame["ambient"] = 1, viewer, 0.05
    g = shade_points_gpu(pts, mats, lights, frame, ctx)
    assert np.isfinite(g["total"]).all()
    with np.errstate(all="ignore"):
        r = R.shade_points(pts, mats, lights, frame)
        b = B.shade_points_bounds(pts, mats, lights, frame)
    for t in ("total", "ambient", "diffuse", "specular"):
        assert (np.abs(g[t][:, :3] - r[t][:, :3]) <= b[t]).all(), t
