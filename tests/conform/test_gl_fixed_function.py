"""wgpu-illum against an independent implementation: Mesa's OpenGL 1.x fixed-function lighting
(llvmpipe through PyOpenGL + OSMesa, float32 colour buffer; ``wgpu_illum/conform/glref.py``).

Per vertex, Mesa's lit colours (GL_FEEDBACK of GL_POINTS) are held to the bound a float32
evaluation of the model must meet (``glref.vertex_bounds``: reference/bounds.py's WGSL-rule bound
plus Mesa's own normal matrix and renormalised spot axis), against the float64 reference, and
against the GPU's own cs_shade_vertices colours (the sum of both bounds).  Per pixel, Mesa's
GL_SMOOTH image on pixels off face/object edges is held to the interpolated vertex bound plus the
float32 interpolation allowance (``glref.pixel_reference``).  No tolerance is picked by hand; each
test also checks that the bound would catch what it is meant to catch (a 0.1 % error, the old
swtnl lookup tables, swtnl's skipping of faint lights).

Needs PyOpenGL and libOSMesa (``apt-get install libosmesa6``; ``pip install PyOpenGL``); skipped
otherwise.
"""

import os

os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from wgpu_illum.conform import glref  # noqa: E402


def _gl_available() -> tuple[bool, str]:
    """(True, "<GL_RENDERER>, <GL_VERSION>") when Mesa's fixed-function GL can render here into a
    float32 colour buffer, else (False, the reason and what to install)."""
    try:
        ctx = glref.GLContext.get()
        return True, f"{ctx.renderer}, {ctx.version}"
    except glref.GLUnavailable as e:
        return False, str(e)
    except Exception as e:  # noqa: BLE001 - whatever PyOpenGL/OSMesa raise, say it and go on
        first = str(e).splitlines()[0] if str(e) else ""
        return False, f"OSMesa context failed ({type(e).__name__}: {first}); apt-get install libosmesa6"


_OK, _WHY = _gl_available()
if not _OK:
    pytest.skip(f"Mesa fixed-function GL (PyOpenGL + OSMesa) unavailable: {_WHY}", allow_module_level=True)

from wgpu_illum.plan.assets import AssetCache  # noqa: E402
from wgpu_illum.plan.frame import make_plan  # noqa: E402
from wgpu_illum.core.enums import LIGHT_SPOT  # noqa: E402
from wgpu_illum.scene.model import (Camera, DirectionalLight, Material, Object, Output, PointLight, Primitive, Scene, SpotLight, Transform)  # noqa: E402


def gl_scene(viewer="local", spot=True, spot_exponent=0.0, n_s=32.0, attenuation=(1.0, 0.1, 0.02)):
    """Three Gouraud objects (a sphere, a mirrored non-uniformly scaled torus, a floor; 697
    vertices), a point light with per-light ambient and attenuation, a directional light (w = 0)
    and optionally an attenuated spotlight whose cone edge crosses the sphere and the torus.
    Every vertex value stays below 1, so GL's clamping is inert; 64x48 pixels."""
    lights = [PointLight(position=(2, 3, 2), attenuation=attenuation, color=(0.6, 0.55, 0.5),
                         ambient=(0.1, 0.1, 0.1)),
              DirectionalLight(direction=(-1, -0.5, -1), color=(0.2, 0.25, 0.3))]
    if spot:
        lights.append(SpotLight(position=(-1.5, 2.5, 1.5), direction=(0.5, -1, -0.4), cutoff=18,
                                exponent=spot_exponent, color=(0.4, 0.4, 0.5), attenuation=attenuation,
                                ambient=(0.05, 0.05, 0.05)))
    return Scene(
        camera=Camera(eye=(0.3, 1.2, 4.0), target=(0, 0, 0), fov_y=45, near=0.5, far=20),
        ambient=(0.05, 0.05, 0.05), viewer=viewer, lights=lights,
        materials={"a": Material(k_a=(0.2, 0.2, 0.2), k_d=(0.6, 0.3, 0.2), k_s=(0.4, 0.4, 0.4), n_s=n_s,
                                 emission=(0.02, 0.0, 0.0)),
                   "b": Material(k_a=(0.1, 0.2, 0.1), k_d=(0.2, 0.5, 0.3), k_s=(0.3, 0.3, 0.3), n_s=n_s)},
        objects=[Object(primitive=Primitive("sphere", {"segments": 24, "rings": 12}), material="a",
                        shading="gouraud", transform=Transform(translate=(-0.6, 0, 0), scale=(0.9, 0.9, 0.9))),
                 Object(primitive=Primitive("torus", {"major_segments": 24, "minor_segments": 12}), material="b",
                        shading="gouraud", transform=Transform(translate=(0.9, 0.1, -0.3), rotate=(60, 20, 0),
                                                               scale=(-0.6, 0.5, 0.6))),
                 Object(primitive=Primitive("plane", {"size": [6, 6], "divisions": [6, 6]}), material="b",
                        shading="gouraud", transform=Transform(translate=(0, -1, 0)))],
        output=Output(width=64, height=48, background=(0, 0, 0, 1)))


CONFIGS = {
    # exponent 0 and integer shininess: where a table would be exact at the nodes, pow is not needed
    "infinite": dict(viewer="infinite", spot=False),
    "local": dict(viewer="local", spot=False),
    "infinite+spot": dict(viewer="infinite", spot=True),
    "local+spot": dict(viewer="local", spot=True),
    # non-integer exponents (a lookup table would be off by ~1e-4 here) and GL's maxima
    "local+spot, a=7.3, n_s=37.7": dict(viewer="local", spot=True, spot_exponent=7.3, n_s=37.7),
    "infinite+spot, a=128, n_s=128": dict(viewer="infinite", spot=True, spot_exponent=128.0, n_s=128.0),
}


@pytest.fixture(scope="module")
def results(renderer):
    return {name: glref.compare(gl_scene(**kw), renderer) for name, kw in CONFIGS.items()}


@pytest.mark.parametrize("name", list(CONFIGS))
def test_per_vertex_agreement(results, name):
    out = results[name]
    v = out["vertex"]
    assert v["ref_over_1"] == 0                          # clamping inert: the comparison is of lighting
    assert v["gl_vs_ref"]["n"] >= 600                    # vertices that survived GL's clipping
    assert v["gl_vs_ref"]["err_over_bound"] <= 1, v
    assert v["gl_vs_gpu"]["err_over_bound"] <= 1, v
    # not vacuous: a 0.1 % error on Mesa's side would exceed the bound at some vertex
    a = out["_arrays"]
    vb = a["vertex_bounds"]
    ratio = max(float(np.nanmax(1e-3 * np.abs(np.clip(x["color"], 0, 1)) / x["bound_gl"])) for x in vb)
    assert ratio > 1, f"bound too loose to see a 0.1% error (best ratio {ratio:.3g})"


@pytest.mark.parametrize("name", list(CONFIGS))
def test_per_pixel_agreement(results, name):
    p = results[name]["pixel"]
    assert p["interior"] >= 200
    assert p["gl_vs_ref"]["err_over_bound"] <= 1, p
    assert p["gl_vs_gpu"]["err_over_bound"] <= 1, p


# What Mesa's old software T&L (swtnl) would have computed: for showing the tolerance would see it

SHINE_TABLE_SIZE = 256      # src/mesa/main/light.c (before the swtnl removal): pow(x, n) sampled
EXP_TABLE_SIZE = 512        # ... and the spot exponent table, both linearly interpolated


def table_pow(x, n, size: int):
    """Linear interpolation of x^n in a table of ``size`` entries over [0, 1] (swtnl style)."""
    x = np.clip(np.asarray(x, np.float64), 0.0, 1.0)
    f = x * (size - 1)
    k = np.minimum(np.floor(f).astype(np.int64), size - 2)
    t = f - k
    lo, hi = (k / (size - 1)) ** n, ((k + 1) / (size - 1)) ** n
    return lo + t * (hi - lo)


def swtnl_vertex_colors(plan, obj) -> np.ndarray:
    """The model with (N.H)^n_s and cos_alpha^a from swtnl-style interpolated tables (and lights
    with f_rad f_ang < 1e-3 skipped, as swtnl's t_vb_lighttmp.h did)."""
    from wgpu_illum.reference import lighting as ref
    from wgpu_illum.reference.image import vertex_stage
    P, N, _, _ = vertex_stage(obj)
    m = obj.record["material"]
    g = ref.make_geometry(plan.frame["viewer"], P, N)
    c = ref.ambient_emission(m, plan.frame["ambient"]) + np.zeros_like(P)
    for light in np.asarray(plan.lights)[: int(plan.frame["num_lights"])]:
        inc = ref.get_incident_light(light, P)
        if int(light["kind"]) == LIGHT_SPOT and float(light["spot_exponent"]) > 0:
            cos_a = np.sum(-inc.direction * ref._f(light["direction"]), -1)
            f_ang = np.where(cos_a >= float(light["cos_cutoff"]),
                             table_pow(cos_a, float(light["spot_exponent"]), EXP_TABLE_SIZE), 0.0)
        else:
            f_ang = inc.f_ang
        att = inc.f_rad * f_ang
        ndl = np.sum(g.normal * inc.direction, -1)
        nh = np.sum(g.normal * ref.safe_normalize(inc.direction + g.view), -1)
        spec = np.where(ndl > 0, table_pow(nh, float(m["n_s"]), SHINE_TABLE_SIZE), 0.0)
        term = (m["k_a"] * inc.ambient + m["k_d"] * inc.diffuse * np.maximum(ndl, 0)[:, None]
                + m["k_s"] * inc.specular * spec[:, None])
        c += np.where((att >= 1e-3)[:, None], att[:, None] * term, 0.0)
    return c


def test_no_lookup_tables(results):
    """Mesa's old swtnl took (N.H)^n_s and cos^a from 256- and 512-entry interpolated tables; at
    non-integer exponents that is 5x - 90x our bound, so agreement within it shows Mesa (gallium,
    ffvertex_prog + llvmpipe) evaluates pow."""
    for name in ("local+spot, a=7.3, n_s=37.7", "infinite+spot, a=128, n_s=128"):
        a = results[name]["_arrays"]
        worst = 0.0
        for obj, vb in zip(a["plan"].objects, a["vertex_bounds"]):
            sw = np.clip(swtnl_vertex_colors(a["plan"], obj), 0, 1)
            worst = max(worst, float(np.max(np.abs(sw - np.clip(vb["color"], 0, 1)) / vb["bound_gl"])))
        assert worst > 3, f"{name}: the table emulation stays within the bound ({worst:.3g})"
        assert results[name]["vertex"]["gl_vs_ref"]["err_over_bound"] <= 1


def _vertex_check(scene, clamp=True):
    plan = make_plan(scene, AssetCache())
    gl = glref.gl_render(scene, plan=plan, image=False, clamp=clamp)
    out = []
    for obj, glv in zip(plan.objects, gl.vertex_colors):
        vb = glref.vertex_bounds(plan, obj)
        ok = ~np.isnan(glv[:, 0])
        out.append((glv[ok, :3].astype(np.float64), vb["color"][ok], vb["bound_gl"][ok], vb["ambiguous"][ok],
                    plan, obj, ok))
    return out


def _single_sphere(light, material=None):
    return Scene(camera=Camera(eye=(0, 0, 4)), viewer="local", ambient=(0, 0, 0), lights=[light],
                 materials={"m": material or Material(k_a=(0, 0, 0), k_d=(0.5, 0.5, 0.5), k_s=(0.3, 0.3, 0.3),
                                                      n_s=16)},
                 objects=[Object(primitive=Primitive("sphere", {"segments": 16, "rings": 8}), material="m",
                                 shading="gouraud")],
                 output=Output(width=64, height=48))


def test_faint_light_is_not_skipped():
    """swtnl skipped a light whose f_rad f_ang < 1e-3; Mesa's vertex program does not: a light
    with f_rad = 5e-4 and intensity 100 contributes up to 0.04, as in our model."""
    s = _single_sphere(PointLight(position=(0, 0, 3), attenuation=(2000.0, 0, 0), intensity=100.0))
    ((glc, ref, bound, _, _, _, _),) = _vertex_check(s)
    assert ref.max() > 0.03
    assert (np.abs(glc - ref) <= bound).all()


def test_clamping():
    """GL clamps lit colours to [0, 1]; clamping is 1-Lipschitz, so clamp(ours) keeps the bound.
    With ARB_color_buffer_float's GL_CLAMP_VERTEX_COLOR off, Mesa's unclamped values match ours."""
    s = _single_sphere(PointLight(position=(0, 0, 3), intensity=3.0))
    ((glc, ref, bound, _, _, _, _),) = _vertex_check(s)
    assert (ref > 1).any() and glc.max() == 1.0
    assert (np.abs(glc - np.clip(ref, 0, 1)) <= bound).all()
    if glref.GLContext.get().has_clamp_control:
        ((glc, ref, bound, _, _, _, _),) = _vertex_check(s, clamp=False)
        assert glc.max() > 2
        assert (np.abs(glc - ref) <= bound).all()


@pytest.mark.parametrize("viewer", ["infinite", "local"])
def test_shininess_zero(viewer):
    """n_s = 0 is where GL and wgpu-illum differ: ours is 0 where N.H <= 0 (x^0 = 0 at x <= 0).  GL
    says (N.H)^0 = 1 (specular wherever N.L > 0); Mesa 22 gives that for unattenuated lights but
    (N.L)^(N.L) for attenuated ones (ffvertex_prog.c writes N.L into the LIT operand's exponent).
    Mesa must match one of the two readings on every unambiguous vertex (N.L clear of 0)."""
    s = gl_scene(viewer, spot=True, n_s=0.0)
    rows = _vertex_check(s)
    assert max(float(np.max(np.abs(glc - np.clip(ref, 0, 1)))) for glc, ref, *_ in rows) > 0.05
    matched = []
    for variant in ("gl_spec", "mesa"):
        worst = 0.0
        for glc, _, bound, amb, plan, obj, ok in rows:
            c, allow = glref.shininess_zero_colors(plan, obj, variant)
            err = np.abs(glc - np.clip(c[ok], 0, 1))
            worst = max(worst, float(np.max((err / (bound + allow[ok]))[~amb])))
        if worst <= 1:
            matched.append(variant)
    assert matched, "Mesa's n_s = 0 result matches neither GL's equation nor Mesa 22's ffvertex_prog"


def test_bench_gl_peer_with_face_culling():
    """The bench's Mesa GL peer with GL_CULL_FACE on the objects we cull draws the same image as
    without (a closed sphere seen from outside), and two peers interleaved each keep their own
    OSMesa context (the plain peer's frames do not change when the culling peer draws between)."""
    import numpy as np

    from wgpu_illum.bench.configs import bench_scene
    from wgpu_illum.bench.peers import MesaGLPeer
    scene = bench_scene("gouraud", density="4k", size=(96, 96))
    plain = MesaGLPeer(scene)
    culling = MesaGLPeer(scene, cull_faces=True)
    try:
        assert [o[-1] for o in culling.objects] == [True, False]     # sphere culled, ground not
        a = plain.frame()
        b = culling.frame()
        assert np.array_equal(plain.frame(), a)
        assert np.abs(a.astype(int) - b).max() <= 1 and (a[..., :3] > 0).mean() > 0.5
    finally:
        plain.close()
        culling.close()
