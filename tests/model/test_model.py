"""The WGSL model against its float64 twin, at identical inputs, through cs_shade_points.

Every comparison uses the bounds of wgpu_illum/reference/bounds.py, derived from WGSL's accuracy
rules (the specular bound grows with n_s); none is tuned here.
"""

import inspect
import math
import re

import numpy as np

np.seterr(all="ignore")  # extremes below are meant to overflow in intermediate bounds
import pytest

from wgpu_illum.core import layout
from wgpu_illum.core import enums
from wgpu_illum.conform import modelcheck
from wgpu_illum.conform.hardcases import _setup
from wgpu_illum.gpu.points import shade_points_gpu
from wgpu_illum.reference import bounds as B
from wgpu_illum.reference import lighting as ref
from wgpu_illum.gpu.shaders import read_source


def _case(n_points, light_kw, mat_kw=None, viewer=enums.VIEWER_LOCAL, ambient=(0, 0, 0)):
    """hardcases._setup with a unit material (k_a 0, k_d = k_s = 1, n_s 10) and no ambient light."""
    return _setup(n_points, light_kw, {"k_a": 0.0, "k_d": 1.0, "k_s": 1.0, "n_s": 10.0, **(mat_kw or {})},
                  viewer, ambient=ambient)


def _run(ctx, pts, mats, lights, frame):
    g = shade_points_gpu(pts, mats, lights, frame, ctx)
    r = ref.shade_points(pts, mats, lights, frame)
    b = B.shade_points_bounds(pts, mats, lights, frame)
    return g, r, b


# -- random points over the whole domain -------------------------------------------------------------

@pytest.mark.parametrize("viewer", [enums.VIEWER_LOCAL, enums.VIEWER_INFINITE])
def test_random_points_within_derived_bounds(ctx, viewer):
    pts, mats, lights, frame = modelcheck.random_case(100_000, seed=11 + viewer, viewer=viewer)
    g, r, b = _run(ctx, pts, mats, lights, frame)
    assert np.isfinite(g["total"]).all()
    stats = modelcheck.compare(g, r, b, pts, mats)
    for s in stats:
        assert s.violations == 0, f"{s.term}: {s.violations} points over the bound (worst err/bound {s.worst_ratio:.3g})"
    # the bounds are not vacuous: the worst point of each term uses a real share of its bound
    for s in stats:
        assert s.worst_ratio > 0.01, f"{s.term}: bound suspiciously loose ({s.worst_ratio:.3g})"


def test_all_lights_sum_within_bounds(ctx):
    pts, mats, lights, frame = modelcheck.random_case(20_000, seed=5)
    pts["light"] = layout.ALL_LIGHTS
    g, r, b = _run(ctx, pts, mats, lights, frame)
    err = np.abs(g["total"][:, :3] - r["total"][:, :3])
    assert (err <= b["total"]).all(), float((err / b["total"]).max())


def test_specular_bound_grows_with_shininess():
    # the allowance for pow(x, n) near x = 1 is ~ ln2 n 2^-21: proportional to n
    e = [B.pow_error(0.999, n) for n in (10, 100, 1000, 10000)]
    assert all(b > a for a, b in zip(e, e[1:]))
    assert 80 < e[3] / e[1] < 120


# -- closed forms -----------------------------------------------------------------------------------

@pytest.mark.parametrize("att", [(1, 0, 0), (0.5, 0.25, 0.125), (0, 0, 1), (0, 2, 0), (2, 0.3, 0.05)])
@pytest.mark.parametrize("d", [0.25, 1.0, 3.0, 10.0, 100.0])
def test_radial_attenuation_closed_form(ctx, att, d):
    pts, mats, lights, frame = _case(1, {"position": (0, 0, -5), "attenuation": att})
    pts["position"] = (0, 0, -5 - d)          # d exactly representable along z
    pts["normal"] = (0, 0, 1)
    g, r, b = _run(ctx, pts, mats, lights, frame)
    a = np.float32(att).astype(np.float64)        # the coefficients as the GPU holds them
    exact = 1.0 / (a[0] + a[1] * d + a[2] * d * d)
    assert r["factors"][0, 0] == pytest.approx(exact, rel=1e-15)
    assert abs(g["factors"][0, 0] - exact) <= b["f_rad"][0]
    # diffuse = k_d I_l f_rad (N.L = 1)
    assert abs(g["diffuse"][0, 0] - exact) <= b["diffuse"][0, 0]


def test_spot_cone_inside_and_outside(ctx):
    theta = 30.0
    cosc = math.cos(math.radians(theta))
    angles = np.array([theta - 0.01, theta - 1e-3, theta + 1e-3, theta + 0.01, 0.0, 89.0])
    pts, mats, lights, frame = _case(len(angles), {"kind": enums.LIGHT_SPOT, "position": (0, 0, 0),
                                                   "direction": (0, 0, -1), "cos_cutoff": cosc,
                                                   "spot_exponent": 5.0})
    a = np.radians(angles)
    pts["position"] = np.stack([np.sin(a), np.zeros_like(a), -np.cos(a)], -1) * 4.0
    pts["normal"] = -pts["position"]
    g, r, b = _run(ctx, pts, mats, lights, frame)
    f_ang = g["factors"][:, 1]
    assert (f_ang[[0, 1, 4]] > 0).all()            # inside
    assert (f_ang[[2, 3, 5]] == 0).all()            # outside
    assert r["factors"][4, 1] == pytest.approx(1.0)
    assert f_ang[0] == pytest.approx(math.cos(a[0]) ** 5, rel=1e-5)
    assert (g["diffuse"][[2, 3, 5], :3] == 0).all() and (g["specular"][[2, 3, 5], :3] == 0).all()


def test_no_specular_when_n_dot_l_nonpositive(ctx):
    # light behind the surface, viewer in front (N.V > 0, N.L <= 0): diffuse and specular both 0
    n = 64
    pts, mats, lights, frame = _case(n, {"position": (0, 0, -10)}, {"n_s": 1.0})
    rng = np.random.default_rng(3)
    pts["position"] = np.c_[rng.uniform(-1, 1, (n, 2)), np.full(n, -5.0)]
    pts["normal"] = (0, 0, 1)
    for model in (enums.SPECULAR_PHONG, enums.SPECULAR_BLINN):
        mats["specular_model"] = model
        g, r, b = _run(ctx, pts, mats, lights, frame)
        assert (g["factors"][:, 2] < 0).all()
        assert (g["specular"] == 0).all() and (g["diffuse"] == 0).all()
    # grazing exactly: N.L = 0
    pts["position"] = (0, 0, -5)
    pts["normal"] = (0, 1, 0)
    lights["position"] = (0, 0, -10)
    g, r, b = _run(ctx, pts, mats, lights, frame)
    assert (g["specular"] == 0).all() and (g["diffuse"] == 0).all()


def test_phong_and_blinn_highlight_peak(ctx):
    # mirror configuration: L = V = N -> V.R = N.H = 1 -> specular = k_s I_l exactly (any n_s)
    pts, mats, lights, frame = _case(1, {"position": (0, 0, 0)}, {"n_s": 500.0, "k_d": 0.0},
                                     viewer=enums.VIEWER_INFINITE)
    pts["position"] = (0, 0, -3)
    pts["normal"] = (0, 0, 1)
    for model in (enums.SPECULAR_PHONG, enums.SPECULAR_BLINN):
        mats["specular_model"] = model
        g, r, b = _run(ctx, pts, mats, lights, frame)
        assert r["specular"][0, 0] == pytest.approx(1.0, abs=1e-12)
        assert abs(g["specular"][0, 0] - 1.0) <= b["specular"][0, 0]


# -- hard cases: the behaviour written down in lighting.wgsl, the same on both sides ---------------

def test_zero_normal_gives_ambient_and_emission_only(ctx):
    pts, mats, lights, frame = _case(3, {"position": (0, 0, 0)}, {"k_a": 0.5, "emission": 0.1}, ambient=(0.2, 0.2, 0.2))
    pts["position"] = (0, 0, -2)
    pts["normal"] = [(0, 0, 0), (1e-30, 0, 0), (np.nan, 0, 0)]
    g, r, b = _run(ctx, pts, mats, lights, frame)
    assert np.isfinite(g["total"]).all()
    np.testing.assert_allclose(g["diffuse"][[0, 2]], 0)
    np.testing.assert_allclose(g["specular"][[0, 2]], 0)
    np.testing.assert_allclose(g["total"][0, :3], 0.1 + 0.5 * 0.2, rtol=1e-6)
    # a tiny but non-zero normal is still a direction (scaled normalise)
    assert g["diffuse"][1, 0] == pytest.approx(r["diffuse"][1, 0], rel=1e-5) or abs(g["diffuse"][1, 0] - r["diffuse"][1, 0]) <= b["diffuse"][1, 0]


@pytest.mark.parametrize("a0", [0.0, 1.0])
def test_light_at_the_shaded_point(ctx, a0):
    pts, mats, lights, frame = _case(1, {"position": (1, 2, -3), "attenuation": (a0, 1.0, 1.0),
                                         "ambient": 0.5}, {"k_a": 1.0})
    pts["position"] = (1, 2, -3)
    pts["normal"] = (0, 0, 1)
    g, r, b = _run(ctx, pts, mats, lights, frame)
    assert np.isfinite(g["total"]).all()
    assert g["diffuse"][0, 0] == 0 and g["specular"][0, 0] == 0        # L = 0
    f = 1.0 / max(a0, ref.ATTEN_DENOM_MIN)
    assert g["factors"][0, 0] == pytest.approx(f, rel=1e-6)            # denominator floor 1e-6
    assert g["ambient"][0, 0] == pytest.approx(0.5 * f, rel=1e-6)


def test_half_vector_zero_when_l_is_minus_v(ctx):
    # light exactly behind the point as seen from the eye (L = -V): H = 0 -> Blinn specular 0
    pts, mats, lights, frame = _case(1, {"position": (0, 0, -10)}, {"n_s": 0.0})
    pts["position"] = (0, 0, -5)
    pts["normal"] = (0, 0, -1)                                          # faces the light: N.L = 1
    g, r, b = _run(ctx, pts, mats, lights, frame)
    assert g["factors"][0, 2] == pytest.approx(1.0)
    assert g["factors"][0, 3] == 0.0 and g["specular"][0, 0] == 0.0 and r["specular"][0, 0] == 0.0


def test_shininess_zero_is_constant_specular(ctx):
    # n_s = 0: (x)^0 = 1 for x > 0, and 0 for x <= 0 (pow(0,0) decided as 0, lavapipe's value)
    pts, mats, lights, frame = _case(3, {"position": (0, 5, -5)}, {"n_s": 0.0, "k_d": 0.0})
    pts["position"] = (0, 0, -5)
    pts["normal"] = [(0, 1, 0), (0, 1, 0.2), (1, 0.05, 0)]
    for model in (enums.SPECULAR_PHONG, enums.SPECULAR_BLINN):
        mats["specular_model"] = model
        g, r, b = _run(ctx, pts, mats, lights, frame)
        np.testing.assert_array_equal(g["specular"][:, 0] > 0, r["specular"][:, 0] > 0)
        np.testing.assert_allclose(g["specular"][:, 0], r["specular"][:, 0], atol=1e-6)
    assert ref.specular_power(0.0, 0.0) == 0.0 and ref.specular_power(0.5, 0.0) == 1.0
    assert ref.specular_power(-0.5, 2.0) == 0.0                         # negative base: 0, not NaN


@pytest.mark.parametrize("cutoff,exponent", [(90.0, 0.0), (90.0, 3.0), (0.0, 0.0), (45.0, 0.0), (60.0, 200.0)])
def test_spot_edge_cases(ctx, cutoff, exponent):
    from wgpu_illum.plan.frame import cos_degrees
    cosc = cos_degrees(cutoff)
    angles = np.array([0.0, 30.0, 89.9, 90.0, 90.1, 135.0])
    pts, mats, lights, frame = _case(len(angles), {"kind": enums.LIGHT_SPOT, "position": (0, 0, -5),
                                                   "direction": (0, 0, -1), "cos_cutoff": cosc,
                                                   "spot_exponent": exponent})
    a = np.radians(angles)
    pts["position"] = np.stack([np.sin(a), np.zeros_like(a), -np.cos(a)], -1) * 2.0 + (0, 0, -5)
    pts["position"][3] = (2.0, 0.0, -5.0)                              # exactly on the 90-degree rim
    pts["normal"] = (0, 1, 0)
    g, r, b = _run(ctx, pts, mats, lights, frame)
    assert np.isfinite(g["total"]).all()
    amb = b["ambiguous"]
    np.testing.assert_array_equal((g["factors"][:, 1] > 0)[~amb], (r["factors"][:, 1] > 0)[~amb])
    assert (np.abs(g["factors"][:, 1] - r["factors"][:, 1]) <= b["f_ang"]).all()
    if exponent == 0.0 and cutoff == 90.0:
        assert r["factors"][3, 1] == 1.0                               # on the rim, inside, a = 0


def test_cutoff_180_is_a_point_light():
    # OpenGL: GL_SPOT_CUTOFF = 180 disables the cone; the plan uploads such a spot as a point light
    from wgpu_illum.core.camera import look_at
    from wgpu_illum.plan.frame import light_records
    from wgpu_illum.scene.model import Scene, SpotLight
    recs = light_records(Scene(lights=[SpotLight(cutoff=180.0, exponent=50.0)]), look_at((0, 0, 5), (0, 0, 0), (0, 1, 0)))
    assert recs["kind"][0] == enums.LIGHT_POINT


def test_output_never_nan_or_inf_on_extremes(ctx):
    rng = np.random.default_rng(9)
    n = 4096
    pts, mats, lights, frame = modelcheck.random_case(n, seed=2)
    pts["position"][: n // 4] = lights["position"][pts["light"][: n // 4]]      # d = 0
    pts["normal"][n // 4: n // 2] = 0.0
    pts["position"][n // 2:] *= 10.0 ** rng.uniform(-20, 6, (n - n // 2, 1))
    lights["diffuse"][::2] = 1e6
    lights["specular"][1::2] = 1e-6
    g, r, b = _run(ctx, pts, mats, lights, frame)
    assert np.isfinite(g["total"]).all() and np.isfinite(r["total"]).all()
    for k in ("total", "ambient", "diffuse", "specular"):
        assert np.isfinite(g[k]).all()


# -- the twin is function-for-function -------------------------------------------------------------

_FN = re.compile(r"^fn\s+(\w+)\s*\(([^)]*)\)", re.M)


def _twin_module(wgsl_file):
    from wgpu_illum.reference import bump, cubemap, shadows, texture, uvmap
    return {"lighting.wgsl": ref, "light_loop.wgsl": ref, "textures.wgsl": texture, "uvmap.wgsl": uvmap,
            "cubemap.wgsl": cubemap, "bump.wgsl": bump, "shadows.wgsl": shadows}[wgsl_file]


@pytest.mark.parametrize("wgsl_file", ["lighting.wgsl", "light_loop.wgsl", "textures.wgsl", "uvmap.wgsl", "cubemap.wgsl",
                                       "bump.wgsl", "shadows.wgsl"])
def test_reference_is_a_twin_of_the_wgsl(wgsl_file):
    src = read_source(wgsl_file)
    fns = _FN.findall(src)
    assert fns
    twin = _twin_module(wgsl_file)
    for name, args in fns:
        if (wgsl_file, name) == ("textures.wgsl", "level_size"):
            continue            # the twin's level_size(w, h, k) works on sizes: a texture is a list there
        assert hasattr(twin, name), f"{twin.__name__} lacks {name} (twin of wgsl/{wgsl_file})"
        while re.search(r"<[^<>]*>", args):           # ptr<function, T>: drop the type's own commas
            args = re.sub(r"<[^<>]*>", "", args)
        wgsl_args = [a.split(":")[0].strip() for a in args.split(",") if a.strip()]
        # a texture_2d argument `t` is the list of mip levels `levels` in the twin
        # (and `mips`, its levels 1.., part of that list)
        wgsl_args = ["levels" if a == "t" else a for a in wgsl_args if a != "mips"]
        py_args = list(inspect.signature(getattr(twin, name)).parameters)
        # what the WGSL reads from bindings is an argument of the twin: the frame and its lights, and
        # the ray caster of the shadow term (the scene's triangles behind ray_occluded, group 2)
        if name == "shade":
            assert py_args[:2] == wgsl_args and py_args[2:] == ["frame", "lights", "shadow"]
        elif name in ("add_light", "apply_shadow"):
            assert py_args == wgsl_args + ["shadow"]
        elif name == "texel_value":  # the WGSL reads the code table from a binding
            assert py_args[:2] == wgsl_args and py_args[2:] == ["lut"]
        elif name == "shadow_visibility":
            assert py_args == wgsl_args + ["eye_to_world", "occluded", "ray_offset"]
        elif name == "shadow_skip":   # the object binding's id and set_shadow_face's private flag
            assert py_args == wgsl_args + ["object_id", "face_flag"]
        elif name == "get_directional_light":
            assert py_args[0] == wgsl_args[0]
        else:
            assert py_args == wgsl_args, f"{name}: WGSL ({wgsl_args}) vs NumPy ({py_args})"
        assert name in (getattr(twin, name).__doc__ or ""), f"{name}: docstring must name its WGSL twin"


# -- glTF's range window ----------------------------------------------------------------------------

def test_range_window_closed_form():
    d = np.array([0.0, 1.0, 2.0, 4.0, 5.0, 1e30])
    w = ref.range_window(4.0, d)
    np.testing.assert_allclose(w, [1.0, (1 - 1 / 256) ** 2, (1 - 1 / 16) ** 2, 0.0, 0.0, 0.0], rtol=1e-15)
    assert (ref.range_window(0.0, d) == 1.0).all()          # no range: exactly 1


@pytest.mark.parametrize("kind", [enums.LIGHT_POINT, enums.LIGHT_SPOT])
def test_range_window_on_the_gpu_within_bounds(ctx, kind):
    """Points from the light out past its range (d in [0, 1.3 range], many near d = range, where
    w ~ 16 (1 - d/range)^2): the GPU's f_rad and terms within the derived bound, 0 beyond it."""
    rng = 3.0
    d = np.concatenate([np.linspace(0.01, 1.3 * rng, 400), rng * (1 + np.linspace(-1e-3, 1e-3, 200))])
    pts, mats, lights, frame = _case(len(d), {"kind": kind, "position": (0, 0, -1), "direction": (0, 0, -1),
                                              "cos_cutoff": 0.5, "spot_exponent": 2.0,
                                              "attenuation": (0, 0, 1), "range": rng})
    pts["position"] = np.stack([np.zeros_like(d), np.zeros_like(d), -1 - d], -1)
    pts["normal"] = (0, 0, 1)
    g, r, b = _run(ctx, pts, mats, lights, frame)
    d64 = -1.0 - pts["position"][:, 2].astype(np.float64)        # d as the float32 positions hold it
    exact = ref.range_window(np.float32(rng), d64) / np.maximum(d64 * d64, 1e-6)
    assert r["factors"][:, 0] == pytest.approx(exact, rel=1e-12, abs=1e-300)
    assert (np.abs(g["factors"][:, 0] - r["factors"][:, 0]) <= b["f_rad"]).all()
    assert (np.abs(g["diffuse"][:, :3] - r["diffuse"][:, :3]) <= b["diffuse"]).all()
    assert (g["factors"][d64 > rng * 1.0001, 0] == 0).all() and (g["factors"][d64 < rng * 0.999, 0] > 0).all()
    assert r["factors"][10, 0] < 1 / d64[10] ** 2                                   # the window is on
