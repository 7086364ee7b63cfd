"""Whole frames: each shading mode against the image-level reference (re-shading the GPU's own
visibility buffer in float64), transforms, precision far from the origin, MSAA, depth."""


import numpy as np
import pytest

import wgpu_illum as wi
from wgpu_illum.core import camera as cam
from wgpu_illum.core import layout
from wgpu_illum.core import enums
from wgpu_illum.reference.image import edge_mask, reshade
from wgpu_illum.scene.model import (Camera, DirectionalLight, Material, Object, Output, PointLight, Primitive, Scene, SpotLight, Transform)
from wgpu_illum.scene.files import load_scene

ASSETS = __import__("pathlib").Path(__file__).resolve().parents[2] / "assets"


def make_scene(w=160, h=120, shading="phong"):
    return Scene(
        camera=Camera(eye=(0.5, 1.5, 5.0), target=(0, 0, 0), fov_y=45),
        ambient=(0.05, 0.05, 0.05),
        lights=[PointLight(position=(3, 4, 3), attenuation=(1, 0.05, 0.01), ambient=(0.05, 0.05, 0.05)),
                SpotLight(position=(-2, 4, 2), direction=(0.4, -1, -0.4), cutoff=25, exponent=10,
                          color=(0.3, 0.5, 1.0)),
                DirectionalLight(direction=(0, -1, -1), intensity=0.2)],
        materials={"default": Material(),
                   "shiny": Material(k_a=(0.3, 0.05, 0.05), k_d=(0.8, 0.1, 0.1), k_s=(0.6, 0.6, 0.6), n_s=64,
                                     specular_model="phong"),
                   "blinn": Material(k_d=(0.2, 0.6, 0.3), k_s=(0.8, 0.8, 0.8), n_s=200, specular_model="blinn")},
        objects=[Object(primitive=Primitive("sphere", {"segments": 32, "rings": 16}), material="shiny",
                        shading=shading, transform=Transform(translate=(-1.2, 0, 0))),
                 Object(primitive=Primitive("torus"), material="blinn", shading=shading,
                        transform=Transform(translate=(1.2, 0, 0), rotate=(60, 0, 0), scale=(0.8, 0.6, 0.8))),
                 Object(primitive=Primitive("plane", {"size": [8, 8], "divisions": [4, 4]}), shading=shading,
                        transform=Transform(translate=(0, -1, 0)))],
        output=Output(width=w, height=h, background=(0.1, 0.2, 0.3, 1.0)))


def check_against_reference(res, perturb=0.0):
    """Every covered pixel within the derived bound of the float64 re-shading of the GPU's own
    visibility buffer (samples = 1: the visibility and shading passes cover identically, so no
    pixel needs masking; edge pixels are counted).  Background pixels exact."""
    ref, bound, covered = reshade(res.plan, res.visibility)
    g = res.color[..., :3].astype(np.float64) * (1.0 + perturb)
    err = np.abs(g - ref)
    ratio = err / np.maximum(bound, 1e-300)
    assert covered.sum() > 0
    assert (ratio[covered] <= 1).all(), f"max err/bound {ratio[covered].max():.3g} over {(ratio[covered] > 1).sum()} values"
    bg = np.asarray(res.plan.background[:3], np.float32)
    assert (res.color[~covered][:, :3] == bg).all()
    edges = edge_mask(res.visibility) & covered
    return float(ratio[covered].max()), int(covered.sum()), int(edges.sum())


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_image_matches_reference(renderer, shading):
    res = renderer.render_frame(make_scene(shading=shading), visibility=True)
    assert np.isfinite(res.color).all()
    worst, n_covered, n_edge = check_against_reference(res)
    assert worst > 1e-3   # the bound is used, not vacuous
    # and it can fail: a 0.1% error in every pixel is caught
    with pytest.raises(AssertionError):
        check_against_reference(res, perturb=1e-3)


def test_infinite_viewer_and_mixed_modes(renderer):
    s = make_scene()
    s.viewer = "infinite"
    s.objects[0].shading, s.objects[1].shading, s.objects[2].shading = "flat", "phong", "gouraud"
    check_against_reference(renderer.render_frame(s, visibility=True))


def test_default_scene_matches_reference(renderer):
    s = load_scene(ASSETS / "scenes" / "default.toml").with_overrides(width=192, height=108)
    check_against_reference(renderer.render_frame(s, visibility=True))


def test_modes_differ_where_they_should(renderer):
    imgs = {m: renderer.render(make_scene(shading=m)) for m in ("flat", "gouraud", "phong")}
    d_fg = np.abs(imgs["flat"] - imgs["gouraud"]).mean()
    d_gp = np.abs(imgs["gouraud"] - imgs["phong"]).mean()
    assert d_fg > 1e-3 and d_gp > 1e-4 and d_fg > d_gp


def test_mirrored_object_keeps_outward_normals_and_winding(renderer):
    light = [PointLight(position=(0, 0, 5))]
    for shading in ("phong", "gouraud", "flat"):
        imgs = []
        for sx in (1.0, -1.0):
            s = Scene(camera=Camera(eye=(0, 0, 4)), lights=light,
                      objects=[Object(primitive=Primitive("sphere", {"segments": 32, "rings": 16}), shading=shading,
                                      transform=Transform(scale=(sx, 1.0, 1.0)))],
                      output=Output(width=64, height=64))
            res = renderer.render_frame(s, visibility=True)
            check_against_reference(res)
            imgs.append(res.color)
        # the mirrored sphere is the same surface: lit the same (outward normals), centre bright
        assert imgs[1][32, 32, 0] > 0.5
        assert np.abs(imgs[0] - imgs[1]).mean() < 2e-3, shading


def test_normal_matrix_is_the_inverse_transpose():
    # ellipsoid x^2/a^2 + y^2/b^2 + z^2/c^2 = 1: the outward normal is (x/a^2, y/b^2, z/c^2)
    from wgpu_illum.mesh.primitives import make_primitive
    m = make_primitive("sphere", {"segments": 16, "rings": 8})
    a, b, c = 2.0, 0.5, -1.5            # non-uniform and mirroring
    model = cam.model_matrix((0, 0, 0), (0, 0, 0), (a, b, c))
    p = m.positions.astype(float) @ model[:3, :3].T
    n = m.normals.astype(float) @ cam.normal_matrix(model).T
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    expect = p / np.array([a * a, b * b, c * c])
    expect /= np.linalg.norm(expect, axis=1, keepdims=True)
    np.testing.assert_allclose(n, expect, atol=1e-6)


def test_far_from_origin_keeps_precision(renderer):
    base = make_scene(96, 72)
    ref_img = renderer.render(base)
    from wgpu_illum.conform.precision import translated
    for offset in (1e3, 1e5):
        s = translated(base, np.array([offset, -offset, offset]))
        res = renderer.render_frame(s, visibility=True)
        check_against_reference(res)
        # eye-space shading: the image hardly changes (float64 composition cancels the offset)
        diff = np.abs(res.color - ref_img)
        assert np.median(diff) == 0.0 and (diff > 1e-3).mean() < 0.01, (offset, diff.max())


def test_msaa_antialiases_edges_and_keeps_interiors(renderer):
    s = make_scene(96, 72)
    one = renderer.render_frame(s, visibility=True)
    four = renderer.render_frame(s, samples=4)
    interior = ~edge_mask(one.visibility) & (one.visibility[..., 0] > 0)
    a, b = four.color[interior][:, :3], one.color[interior][:, :3]
    assert (np.abs(a - b) <= 2.0 ** -10 * np.abs(b) + 2.0 ** -24).all()      # rgba16float rounding
    # silhouette pixels take intermediate values between object and background
    sil = edge_mask(one.visibility) & (one.visibility[..., 0] == 0)
    bg = np.asarray(s.output.background[:3], np.float32)
    mixed = np.abs(four.color[sil][:, :3] - bg).max(-1) > 1e-3
    assert mixed.mean() > 0.2


def test_depth_readback(renderer):
    s = Scene(camera=Camera(eye=(0, 0, 4), near=0.5, far=20.0), lights=[PointLight()],
              objects=[Object(primitive=Primitive("sphere", {"segments": 64, "rings": 32}))],
              output=Output(width=64, height=64))
    for samples in (1, 4):
        res = renderer.render_frame(s, depth=True, samples=samples)
        d = res.depth
        assert d.shape == (64, 64) and d[0, 0] == 1.0
        # nearest point z_eye = -3 -> z_ndc = far (z + near) / (z (near - far))... for WebGPU [0, 1]
        z = -3.0
        expect = (20.0 / (0.5 - 20.0) * z + 0.5 * 20.0 / (0.5 - 20.0)) / -z
        assert d[32, 32] == pytest.approx(expect, abs=2e-3)
        assert d[32, 32] < d[32, 50] < 1.0


def test_deterministic_frames(renderer):
    s = make_scene(64, 48)
    a = renderer.render(s)
    b = renderer.render(s)
    assert a.tobytes() == b.tobytes()


@pytest.mark.gpu
def test_api_render_and_empty_scene():
    img = wi.render(Scene(output=Output(width=8, height=4, background=(0.25, 0.5, 0.75, 1.0))))
    assert img.shape == (4, 8, 4) and img.dtype == np.float32
    assert (img == np.float32([0.25, 0.5, 0.75, 1.0])).all()


def test_scene_without_lights_is_emission_plus_ambient(renderer):
    s = Scene(camera=Camera(eye=(0, 0, 4)), ambient=(0.5, 0.5, 0.5),
              materials={"default": Material(k_a=(0.2, 0.4, 0.6), emission=(0.1, 0.0, 0.0))},
              objects=[Object(primitive=Primitive("box"), shading=m) for m in ("phong",)],
              output=Output(width=16, height=16))
    img = renderer.render(s)
    np.testing.assert_allclose(img[8, 8, :3], [0.2, 0.2, 0.3], rtol=1e-6)


def test_degenerate_triangles_and_zero_normals_render_finite(renderer, tmp_path):
    # a quad, a zero-area triangle and an isolated sliver; normals computed (uniform weighting):
    # the vertex only touched by the zero-area face gets the zero normal -> ambient + emission
    obj = tmp_path / "degenerate.obj"
    obj.write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nv 0 0 0\nv 0.5 0.5 0\nv 2 2 0\n"
                   "f 1 2 3\nf 1 3 4\nf 5 6 7\nf 1 2 2\n")
    s = Scene(camera=Camera(eye=(0, 0, 4)), ambient=(0.1, 0.1, 0.1), lights=[PointLight(position=(0, 0, 3))],
              materials={"default": Material(k_s=(0.5, 0.5, 0.5), emission=(0.05, 0.0, 0.0))},
              objects=[Object(mesh=str(obj), normals="uniform")], output=Output(width=48, height=48))
    for shading in ("flat", "gouraud", "phong"):
        res = renderer.render_frame(s, shading=shading, visibility=True)
        assert np.isfinite(res.color).all()
        check_against_reference(res)


@pytest.mark.parametrize("viewer", ["local", "infinite"])
def test_orthographic_camera(renderer, viewer):
    s = make_scene(96, 72)
    s.camera = Camera(type="orthographic", eye=(0, 2, 6), target=(0, 0, 0), height=4.0, near=0.1, far=20)
    s.viewer = viewer
    res = renderer.render_frame(s, visibility=True)
    check_against_reference(res)
    # an orthographic sphere's silhouette is a circle of the sphere's radius in view units
    vis = res.visibility[..., 0] == 1
    ys, xs = np.nonzero(vis)
    assert (xs.max() - xs.min() + 1) == pytest.approx(72 / 4.0 * 2.0, abs=2.5)


def test_light_culling_error_within_its_bound(renderer):
    import math
    s = make_scene(96, 72)
    for k in range(24):
        s.lights.append(PointLight(position=(8 * math.cos(k), 1 + 0.05 * k, 8 * math.sin(k)), intensity=0.3,
                                   attenuation=(1, 0.5, 0.5)))
    # a spotlight pointing away from everything: culled exactly (its cone misses every object)
    s.lights.append(SpotLight(position=(0, 5, 0), direction=(0, 1, 0), cutoff=20))
    exact = renderer.render_frame(s, visibility=True)
    ref, bound, covered = reshade(exact.plan, exact.visibility)
    for t in (0.0, 1e-3, 3e-2):
        res = renderer.render_frame(s, light_cull=t, visibility=True)
        assert (res.visibility == exact.visibility).all()
        n = len(s.lights)
        assert all(n - 1 in o.culled for o in res.plan.objects)         # the spot, whatever t
        for o in res.plan.objects:
            sel = res.visibility[..., 0] == o.index + 1
            err = np.abs(res.color[..., :3] - ref)[sel]
            assert (err <= bound[sel] + o.cull_error + 1e-7).all(), (t, o.name, err.max(), o.cull_error)
        if t == 0.0:
            assert all(o.cull_error == 0 for o in res.plan.objects)
    assert any(o.culled for o in res.plan.objects if len(o.culled) > 1)


def test_auto_shading_meets_its_budget(renderer):
    from wgpu_illum.conform import autocheck as auto
    rows = auto.validate(renderer, budgets=(auto.DEFAULT_BUDGET, 0.02), segments=(24, 192), shininess=(5.0, 200.0))
    assert all(r["met"] for r in rows), auto.format_table(rows)
    assert any(r["choice"] == "gouraud" for r in rows) and any(r["choice"] == "phong" for r in rows)
    # in a scene: a coarse shiny sphere goes Phong, a dense matte one Gouraud
    s = Scene(camera=Camera(eye=(0, 0, 6)), lights=[PointLight(position=(2, 2, 4))], auto_error=0.02,
              materials={"shiny": Material(k_s=(0.8, 0.8, 0.8), n_s=200), "matte": Material(k_s=(0, 0, 0))},
              objects=[Object(primitive=Primitive("sphere", {"segments": 16, "rings": 8}), material="shiny",
                              shading="auto", transform=Transform(translate=(-1.2, 0, 0))),
                       Object(primitive=Primitive("sphere", {"segments": 192, "rings": 96}), material="matte",
                              shading="auto", transform=Transform(translate=(1.2, 0, 0)))],
              output=Output(width=64, height=32))
    res = renderer.render_frame(s)
    assert [o.shading for o in res.plan.objects] == ["phong", "gouraud"]
    assert res.plan.objects[1].auto_predicted <= 0.02 < res.plan.objects[0].auto_predicted


def scene_with_lights(n: int, w=96, h=72):
    """make_scene with n lights: its point, spot and directional light, then more of each in turn
    (dimmer, elsewhere)."""
    scene = make_scene(w, h)
    base = list(scene.lights)
    extra = []
    for i in range(max(n - 3, 0)):
        a = 2.0 * np.pi * i / 5.0
        pos = (3.0 * np.cos(a), 2.5 + 0.3 * i, 3.0 * np.sin(a))
        kind = i % 3
        if kind == 0:
            extra.append(PointLight(position=pos, color=(0.9, 0.6, 0.3), intensity=0.3, attenuation=(1, 0.1, 0.02)))
        elif kind == 1:
            extra.append(SpotLight(position=pos, direction=(-pos[0], -pos[1], -pos[2]), cutoff=30 + 5 * i,
                                   exponent=2.0 + i, intensity=0.4, ambient=(0.02, 0.0, 0.01)))
        else:
            extra.append(DirectionalLight(direction=(np.cos(a), -1.0, np.sin(a)), intensity=0.1, color=(0.3, 1, 0.5)))
    scene.lights = (base + extra)[:n]
    return scene


@pytest.mark.parametrize("n_lights", [3, 8])
def test_fixed_light_count_pipeline_matches_the_loop(monkeypatch, pipelines_asked, n_lights):
    """Phong pipelines compiled for their light count (LIGHT_COUNT_FIXED, an override constant;
    light_loop.wgsl unrolls the loop into FIXED_LIGHT_COUNT_MAX slots, 8 lights fill them all)
    compute what the loop over frame.num_lights computes; above FIXED_LIGHT_COUNT_MAX the loop is
    used, and light culling keeps its per-object list."""
    import wgpu_illum.gpu.pipelines as P
    import wgpu_illum.gpu.renderer as R
    from wgpu_illum.gpu.context import Context
    ctx = Context.default()
    scene = scene_with_lights(n_lights)
    fixed = R.Renderer(ctx).render_frame(scene)
    fixed_keys = pipelines_asked.take("render_phong")
    monkeypatch.setattr(P, "FIXED_LIGHT_COUNT_MAX", 0)
    loop = R.Renderer(ctx).render_frame(scene)
    loop_keys = pipelines_asked.take("render_phong")
    kinds = tuple(int(k) for k in fixed.plan.lights["kind"])
    assert kinds[:3] == (enums.LIGHT_POINT, enums.LIGHT_SPOT, enums.LIGHT_DIRECTIONAL)
    assert len(kinds) == n_lights and set(kinds) == {enums.LIGHT_POINT, enums.LIGHT_SPOT, enums.LIGHT_DIRECTIONAL}
    # keyed (and compiled) by the light count and each light's kind (LIGHT_KIND_i)
    assert fixed_keys and all("LIGHT_COUNT_FIXED" in k[1] and k[-2:] == (len(scene.lights), kinds)
                              for k in fixed_keys)
    assert loop_keys and all("LIGHT_COUNT_FIXED" not in k[1] and k[-2:] == (0, ()) for k in loop_keys)
    # the same operations in the same order, unrolled: equal to the last bit (up to 1 ulp of
    # contraction freedom, WGSL lets the compiler fuse a*b+c)
    np.testing.assert_allclose(fixed.color, loop.color, rtol=2.5e-7, atol=1e-7)
    assert np.abs(fixed.color - loop.color).max() <= 1e-6


@pytest.mark.parametrize("n_lights", [0, 1, 3, 4, 5])
def test_flat_varyings_give_the_same_image(monkeypatch, pipelines_asked, n_lights):
    """Phong passes that hand their lights and material to the fragment stage as flat varyings
    (Renderer(flat_varyings=True): FLAT_LIGHTS for 1-4 lights, FLAT_MATERIAL unless 4 lights
    take its locations) render what the uniform loads render: flat inputs are not interpolated,
    and the arithmetic is the same (on lavapipe the images are equal to the bit; the bound is the
    other fixed-count tests' 1 ulp of contraction freedom)."""
    import wgpu_illum.gpu.pipelines as P
    import wgpu_illum.gpu.renderer as R
    from wgpu_illum.gpu.context import Context
    monkeypatch.setattr(P, "FLAT_MIN_PIXELS_PER_TRIANGLE", 0.0)     # every object, however small
    ctx = Context.default()
    scene = scene_with_lights(n_lights)
    flat = R.Renderer(ctx, flat_varyings=True).render_frame(scene)
    with_flat = [k[1] for k in pipelines_asked.take("render_phong")]
    plain = R.Renderer(ctx, flat_varyings=False).render_frame(scene)
    without = [k[1] for k in pipelines_asked.take("render_phong")]
    np.testing.assert_allclose(flat.color, plain.color, rtol=2.5e-7, atol=1e-7)
    assert with_flat and without and not any(x.startswith("FLAT_") for f in without for x in f)
    for f in with_flat:
        assert ("FLAT_LIGHTS" in f) == (1 <= n_lights <= P.FLAT_LIGHTS_MAX)
        assert {x for x in f if x.startswith("FLAT_LIGHT_")} == \
            ({f"FLAT_LIGHT_{i}" for i in range(n_lights)} if "FLAT_LIGHTS" in f else set())
        assert ("FLAT_MATERIAL" in f) == (n_lights != 4)


@pytest.mark.parametrize("scene_file", ["textures.toml", "bump.toml", "envmap.toml", "lightmap.toml",
                                        "displacement.toml", "default.toml"])
@pytest.mark.gpu
def test_flat_varyings_beside_the_map_varyings(monkeypatch, scene_file):
    """With texture, bump, environment and light maps (their varyings at locations 2-8) and MSAA
    (default.toml), flat lights and material give the uniform loads' image."""
    import wgpu_illum.gpu.pipelines as P
    import wgpu_illum.gpu.renderer as R
    from wgpu_illum.gpu.context import Context
    monkeypatch.setattr(P, "FLAT_MIN_PIXELS_PER_TRIANGLE", 0.0)
    scene = load_scene(ASSETS / "scenes" / scene_file).with_overrides(width=96, height=64)
    ctx = Context.default()
    flat = R.Renderer(ctx, flat_varyings=True).render_frame(scene)
    plain = R.Renderer(ctx, flat_varyings=False).render_frame(scene)
    np.testing.assert_allclose(flat.color, plain.color, rtol=2.5e-7, atol=1e-7)


@pytest.mark.gpu
def test_flat_varyings_stay_within_the_device_limit(monkeypatch):
    """The renderer adds FLAT_LIGHTS / FLAT_MATERIAL only where every location they take is below
    the device's max-inter-stage-shader-variables, and only to specialised passes; the default
    follows the adapter (on for a CPU adapter such as lavapipe)."""
    import wgpu_illum.gpu.pipelines as P
    import wgpu_illum.gpu.renderer as R
    from wgpu_illum.gpu.context import Context
    ctx = Context.default()
    r = R.Renderer(ctx)
    assert r.flat_varyings == (str(ctx.adapter.info.get("adapter_type", "")).upper() == "CPU")
    r = R.Renderer(ctx, flat_varyings=True)
    for limit, n, want in [(31, 2, {"FLAT_LIGHTS", "FLAT_LIGHT_0", "FLAT_LIGHT_1", "FLAT_MATERIAL"}),
                           (16, 2, set()),                     # WebGPU's default limit: nothing fits
                           (19, 2, {"FLAT_LIGHTS", "FLAT_LIGHT_0", "FLAT_LIGHT_1"}),
                           (18, 2, set()),
                           (31, 4, {"FLAT_LIGHTS"} | {f"FLAT_LIGHT_{i}" for i in range(4)}),
                           (30, 9, set()),                     # material at 27-30 needs 31
                           (31, 9, {"FLAT_MATERIAL"})]:
        monkeypatch.setitem(ctx.limits, "max-inter-stage-shader-variables", limit)
        feats = set()
        r.pipelines.add_flat_varyings(feats, n if n <= P.FIXED_LIGHT_COUNT_MAX else 0)
        assert feats == want, (limit, n, feats)
    feats = set()
    R.Renderer(ctx, flat_varyings=True, specialise=False).pipelines.add_flat_varyings(feats, 2)
    assert feats == set()


@pytest.mark.gpu
def test_flat_varyings_only_for_objects_of_large_triangles():
    """Flat varyings cost the rasteriser's set-up per triangle and save uniform loads per
    fragment: an object gets them when plan.pixels_per_triangle (its projected bounding box over
    its drawn triangles) reaches FLAT_MIN_PIXELS_PER_TRIANGLE.  In a 256x256 frame the
    80k-triangle sphere goes without, the ground plane (2,048 triangles) with; both in a
    1024x1024 frame (measured: flat varyings make the 256x256 frame 1.5x slower for the sphere
    and the 1024x1024 one 1.55x faster)."""
    import wgpu_illum.gpu.pipelines as P
    import wgpu_illum.gpu.renderer as R
    from wgpu_illum.bench.configs import bench_scene
    from wgpu_illum.gpu.context import Context
    from wgpu_illum.plan.frame import pixels_per_triangle
    ctx = Context.default()
    r = R.Renderer(ctx, flat_varyings=True)
    for size, want in ((256, {"sphere": False, "ground": True}), (1024, {"sphere": True, "ground": True})):
        scene = bench_scene("phong", size=(size, size))
        plan = r.render_frame(scene).plan
        for o in plan.objects:
            px = pixels_per_triangle(o, plan)
            assert (px >= P.FLAT_MIN_PIXELS_PER_TRIANGLE) == want[o.name], (size, o.name, px)
            _, feats = r.pipelines.render("phong", o.specular_model, plan, "rgba32float", 1, o, o.cull_back)
            assert ("FLAT_LIGHTS" in feats) == want[o.name] and ("FLAT_MATERIAL" in feats) == want[o.name]


def test_pixels_per_triangle_estimate():
    """A 2 x 2 square of 2 triangles facing the camera: its projected box over its triangles;
    the whole frame when the box reaches behind the eye; halved triangle count with back faces
    culled doubles it."""
    import dataclasses

    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.plan.frame import make_plan, pixels_per_triangle
    s = Scene(camera=Camera(eye=(0, 0, 4), target=(0, 0, 0), fov_y=90.0),
              objects=[Object(primitive=Primitive("plane", {"size": (2.0, 2.0), "divisions": (1, 1)}),
                              transform=Transform(rotate=(90, 0, 0)))],
              output=Output(width=100, height=100))
    plan = make_plan(s, AssetCache())
    o = plan.objects[0]
    assert o.mesh.faces.shape[0] == 2 and not o.cull_back
    # tan(45 deg) = 1: the square spans ndc [-1/4, 1/4]^2, a 25 x 25 pixel box
    assert pixels_per_triangle(o, plan) == pytest.approx(25 * 25 / 2, rel=1e-9)
    assert pixels_per_triangle(dataclasses.replace(o, cull_back=True), plan) == pytest.approx(25 * 25, rel=1e-9)
    # moved 5 along the eye's +z: the square now lies behind the eye (or straddles it at 4)
    for dz in (5.0, 4.0):
        moved = dataclasses.replace(o, model_view=cam.model_matrix((0, 0, dz), (0, 0, 0), (1, 1, 1)) @ o.model_view)
        assert pixels_per_triangle(moved, plan) == 100 * 100 / 2


def test_flat_varying_locations_match_the_renderer():
    """The assembled PhongVarying: the flat fields at wgpu_illum/gpu/varyings.py's locations (light i
    at light_locations(i), the material at FLAT_MATERIAL_LOCATIONS), every hand-written varying of
    render_mesh.wgsl below FLAT_LIGHT_LOCATION0, no location twice in any pipeline the renderer can
    ask for, and the WGSL's FLAT_LIGHTS_MAX the module's."""
    import re

    from wgpu_illum.gpu import varyings as V
    from wgpu_illum.gpu.shaders import assemble

    def fields(features):
        src = assemble("render_mesh.wgsl", features).code
        struct = src[src.index("struct PhongVarying {"):]
        struct = struct[:struct.index("\n}\n")]
        return [(int(n), name) for n, name in re.findall(r"@location\((\d+)\)(?: @interpolate\(flat\))? (\w+):", struct)]

    base = {"SHADING_PHONG", "HAS_LIGHTS", "LIGHT_COUNT_FIXED", "LIGHTS_UNIFORM", "NEEDS_NORMALS", "SPECULAR_BLINN",
            "HAS_TEXTURE", "UV_MESH", "HAS_BUMP", "HAS_LIGHTMAP"}
    own = fields(base)
    assert own and max(n for n, _ in own) < V.FLAT_LIGHT_LOCATION0
    for n_lights in range(V.FLAT_LIGHTS_MAX + 1):
        feats = base | {f"FLAT_LIGHT_{i}" for i in range(n_lights)} | ({"FLAT_LIGHTS"} if n_lights else set())
        if n_lights < V.FLAT_LIGHTS_MAX:
            feats |= {"FLAT_MATERIAL"}
        got = fields(feats)
        locs = [n for n, _ in got]
        assert len(locs) == len(set(locs)), (n_lights, sorted(locs))
        for i in range(n_lights):
            assert sorted(n for n, name in got if name.startswith(f"light{i}_")) == list(V.light_locations(i))
        if "FLAT_MATERIAL" in feats:
            assert sorted(n for n, name in got if name.startswith("material_")) == list(V.FLAT_MATERIAL_LOCATIONS)
    src = assemble("render_mesh.wgsl", base | {"FLAT_LIGHTS", "FLAT_LIGHT_0"}).code
    assert re.search(r"const FLAT_LIGHTS_MAX: u32 = (\d+)u;", src).group(1) == str(V.FLAT_LIGHTS_MAX)


def test_uniform_light_array_matches_the_limits():
    """The frame's uniform array<Light, N> holds UNIFORM_LIGHTS_MAX lights, within
    WebGPU's guaranteed 64 KiB uniform binding and at least the fixed-count slots; one
    LIGHT_KIND_i override per fixed light."""
    import re

    import wgpu_illum.gpu.pipelines as P
    from wgpu_illum.gpu.shaders import read_source
    assert "var<uniform> lights: array<Light, UNIFORM_LIGHTS_MAX>;" in read_source("bindings/frame.wgsl")
    m = re.search(r"const UNIFORM_LIGHTS_MAX: u32 = (\d+)u;", read_source("layout.wgsl"))
    assert m and int(m.group(1)) == P.UNIFORM_LIGHTS_MAX >= P.FIXED_LIGHT_COUNT_MAX
    assert P.UNIFORM_LIGHTS_MAX * layout.dtype("Light").itemsize <= 65536 < (P.UNIFORM_LIGHTS_MAX + 1) * layout.dtype("Light").itemsize
    loop = read_source("fixed_light_kinds.wgsl")
    kinds = sorted(int(i) for i in re.findall(r"override LIGHT_KIND_(\d+): u32", loop))
    assert kinds == list(range(P.FIXED_LIGHT_COUNT_MAX))
    assert sorted(int(i) for i in re.findall(r"return LIGHT_KIND_(\d+);", loop)) == kinds


@pytest.mark.parametrize("shading", ["phong", "gouraud"])
def test_uniform_lights_in_the_run_time_loop(monkeypatch, pipelines_asked, shading):
    """Beyond the fixed count (12 lights) and with light culling's per-object lists, specialised
    passes still read the uniform array (LIGHTS_UNIFORM) in their run-time loop, and render what
    the storage array renders; the all-features pipeline keeps the storage array."""
    import wgpu_illum.gpu.pipelines as P
    import wgpu_illum.gpu.renderer as R
    from wgpu_illum.gpu.context import Context
    ctx = Context.default()
    scene = scene_with_lights(12, 64, 48)
    entry = "render_phong" if shading == "phong" else "cs_shade_vertices"
    for o in scene.objects:
        o.shading = shading
    for cull in (None, 1e-3):
        a = R.Renderer(ctx).render_frame(scene, light_cull=cull)
        feats = [k[1] for k in pipelines_asked.take(entry)]
        assert feats and all("LIGHTS_UNIFORM" in f and "LIGHT_COUNT_FIXED" not in f
                             and ("LIGHT_LIST" in f) == (cull is not None) for f in feats)
        with monkeypatch.context() as m:
            m.setattr(P, "LIGHTS_UNIFORM", False)
            b = R.Renderer(ctx).render_frame(scene, light_cull=cull)
        assert not any("LIGHTS_UNIFORM" in k[1] for k in pipelines_asked.take(entry))
        np.testing.assert_allclose(a.color, b.color, rtol=2.5e-7, atol=1e-7)
    R.Renderer(ctx, specialise=False).render_frame(scene)
    feats = [k[1] for k in pipelines_asked.take(entry)]
    assert feats and not any("LIGHTS_UNIFORM" in f or "SPECULAR_PHONG" in f or "SPECULAR_BLINN" in f for f in feats)


def test_uniform_lights_match_storage_lights(monkeypatch, pipelines_asked):
    """The uniform light array (LIGHTS_UNIFORM) and the storage array give the same image."""
    import wgpu_illum.gpu.pipelines as P
    import wgpu_illum.gpu.renderer as R
    from wgpu_illum.gpu.context import Context
    ctx = Context.default()
    scene = make_scene(96, 72)
    a = R.Renderer(ctx).render_frame(scene).color
    uniform = pipelines_asked.take("render_phong")
    monkeypatch.setattr(P, "LIGHTS_UNIFORM", False)
    b = R.Renderer(ctx).render_frame(scene).color
    storage = pipelines_asked.take("render_phong")
    assert uniform and all("LIGHTS_UNIFORM" in k[1] and "LIGHT_COUNT_FIXED" in k[1] for k in uniform)
    assert storage and all("LIGHTS_UNIFORM" not in k[1] and "LIGHT_COUNT_FIXED" in k[1] for k in storage)
    assert np.abs(a - b).max() <= 1e-6


@pytest.mark.gpu
def test_few_lights_after_many_on_one_renderer():
    """A renderer that held 1024 lights (a 96 KiB light buffer, beyond the 64 KiB uniform binding
    limit) then draws a 3-light scene: the uniform binding covers the first UNIFORM_LIGHTS_MAX
    records only."""
    from wgpu_illum.gpu.context import Context
    r = wi.Renderer(Context.default())
    many = make_scene(32, 24)
    many.lights = [PointLight(position=(3, 4, 3), intensity=1e-3) for _ in range(1024)]
    r.render(many)
    few = make_scene(32, 24)
    np.testing.assert_allclose(r.render(few), wi.Renderer(Context.default()).render(few), atol=1e-6)


@pytest.mark.parametrize("shading", ["gouraud", "flat"])
def test_fixed_light_count_compute_pass_matches_the_loop(monkeypatch, pipelines_asked, shading):
    """The Gouraud and flat compute passes are specialised like the Phong render pass
    (Pipelines.fix_light_count: LIGHT_COUNT_FIXED + LIGHTS_UNIFORM): the per-vertex / per-face
    intensities equal the run-time loop's, to WGSL's contraction freedom (1 ulp), and light
    culling keeps the loop over the object's own list.  The frames interpolate those intensities
    with the rasteriser's own rounding, which a 1-ulp change of a vertex can move by more than an
    ulp (reference/image.py: INTERP_EPS), so each frame is held to the image-level reference."""
    import wgpu_illum.gpu.pipelines as P
    import wgpu_illum.gpu.renderer as R
    from wgpu_illum.gpu.context import Context
    ctx = Context.default()
    scene = make_scene(64, 48, shading=shading)
    fixed = R.Renderer(ctx).render_frame(scene, vertex_colors=True, visibility=True)
    entry = "cs_shade_vertices" if shading == "gouraud" else "cs_shade_faces"
    keys = pipelines_asked.take(entry)
    kinds = tuple(int(k) for k in fixed.plan.lights["kind"])
    assert keys and all("LIGHT_COUNT_FIXED" in k[1] and "LIGHTS_UNIFORM" in k[1]
                        and k[-2:] == (len(scene.lights), kinds) for k in keys)
    culled = R.Renderer(ctx, light_cull=1e-3).render_frame(scene)
    keys = pipelines_asked.take(entry)
    assert keys and all("LIGHT_LIST" in k[1] and "LIGHT_COUNT_FIXED" not in k[1] and k[-2:] == (0, ()) for k in keys)
    assert culled.color.shape == fixed.color.shape
    monkeypatch.setattr(P, "FIXED_LIGHT_COUNT_MAX", 0)
    loop = R.Renderer(ctx).render_frame(scene, vertex_colors=True, visibility=True)
    keys = pipelines_asked.take(entry)
    assert keys and all("LIGHT_COUNT_FIXED" not in k[1] and k[-2:] == (0, ()) for k in keys)
    for a, b in zip(fixed.vertex_colors, loop.vertex_colors):
        np.testing.assert_allclose(a, b, rtol=2.5e-7, atol=1e-7)
    check_against_reference(fixed)
    check_against_reference(loop)


@pytest.mark.parametrize("fmt,dtype", [("rgba8unorm", "uint8"), ("rgba8unorm", np.uint8),
                                       ("rgba16float", "float16"), ("rgba16float", np.float16)])
def test_color_dtype_is_the_targets_own_values(renderer, fmt, dtype):
    """render_frame(dtype=...) hands back the target's values unconverted: bytes k with the
    float32 frame equal to k/255 exactly; halves with the float32 frame their exact widening."""
    scene = make_scene(80, 60)
    raw = renderer.render_frame(scene, color_format=fmt, dtype=dtype).color
    f32 = renderer.render_frame(scene, color_format=fmt).color
    assert raw.dtype == np.dtype(dtype) and raw.shape == (60, 80, 4) and raw.flags.writeable
    assert f32.dtype == np.float32
    if fmt == "rgba8unorm":
        assert np.array_equal(raw.astype(np.float32) / np.float32(255), f32)
        assert len(np.unique(raw)) > 50                  # a shaded image, not a constant
    else:
        assert np.array_equal(raw.astype(np.float32), f32)
    raw[:] = 0                                            # the caller's own array, not a view of a mapping
    again = renderer.render_frame(scene, color_format=fmt, dtype=dtype).color
    assert again.any()


def test_color_dtype_errors_name_the_field(renderer):
    scene = make_scene(16, 12)
    with pytest.raises(wi.InputError, match=r"dtype: uint8 needs color_format='rgba8unorm' \(got None\)"):
        renderer.render_frame(scene, dtype="uint8")
    with pytest.raises(wi.InputError, match=r"dtype: float16 needs color_format='rgba16float' \(got 'rgba8unorm'\)"):
        renderer.render_frame(scene, color_format="rgba8unorm", dtype="float16")
    with pytest.raises(wi.InputError, match=r"dtype: must be one of float32, float16, uint8 \(got 'int8'\)"):
        renderer.render_frame(scene, dtype="int8")


@pytest.mark.parametrize("fmt", ["rgba32float", "rgba16float", "rgba8unorm"])
@pytest.mark.parametrize("size", [(64, 48), (1024, 3)])      # rows padded to 256 bytes, and not padded
def test_staged_readback_equals_read_texture(renderer, fmt, size):
    """The colour readback copied in the frame's own submission into the target's staging
    buffer gives the bytes queue.read_texture gives of the same target."""
    from wgpu_illum.gpu.readback import CHANNEL_DTYPE, read_texture
    w, h = size
    scene = make_scene(w, h)
    res = renderer.render_frame(scene, color_format=fmt, dtype={"rgba8unorm": "uint8", "rgba16float": "float16"}
                                .get(fmt, "float32"))
    key = next(k for k in renderer.targets.cache if k[:2] == (w, h) and k[4] == fmt)
    target = renderer.targets.cache[key]
    assert "stage" in target
    kind = CHANNEL_DTYPE[fmt]
    direct = read_texture(renderer.ctx, target["color"], w, h, 4 * kind.itemsize, kind)
    assert np.array_equal(res.color.view(np.uint8), direct.view(np.uint8))


def test_staging_buffer_goes_with_its_target(renderer):
    """A renderer re-used at a new size destroys the old target's staging buffer with it."""
    a = renderer.render_frame(make_scene(40, 30)).color
    old = [t for k, t in renderer.targets.cache.items() if k[:2] == (40, 30)]
    assert old and all("stage" in t for t in old)
    stage = old[0]["stage"]
    renderer.render_frame(make_scene(48, 36))
    assert not any(k[:2] == (40, 30) for k in renderer.targets.cache)
    with pytest.raises(Exception):
        stage.map_sync(renderer.ctx.wgpu.MapMode.READ)     # destroyed
    assert np.array_equal(renderer.render_frame(make_scene(40, 30)).color, a)


@pytest.mark.parametrize("shading,visibility,names", [("phong", False, ["render"]),
                                                      ("flat", True, ["compute", "render", "visibility"]),
                                                      ("gouraud", False, ["render"])])
def test_gpu_timing_names_the_frames_passes(ctx, shading, visibility, names):
    """render_frame(gpu_timing=True): GPU milliseconds per pass that ran (no compute pass
    without a flat object or a Gouraud one lit in compute: an untextured Gouraud object is lit in
    the render pass's vertex stage, gpu/pipelines.py VERTEX_LIGHTING), from one query set that the
    renderer keeps: a second timed frame adds no buffer; without the adapter's timestamp-query,
    no gpu_ms."""
    from wgpu_illum.gpu.renderer import Renderer
    r = Renderer(ctx)
    scene = make_scene(48, 36, shading=shading)
    first = r.render_frame(scene, gpu_timing=True, visibility=visibility)
    buffers = r.stats()["buffers"]
    second = r.render_frame(scene, gpu_timing=True, visibility=visibility)
    assert r.stats()["buffers"] == buffers
    assert np.array_equal(first.color, second.color)
    if "timestamp-query" not in ctx.features:
        assert "gpu_ms" not in second.timings
        return
    for res in (first, second):
        assert list(res.timings["gpu_ms"]) == names
        assert all(ms >= 0 for ms in res.timings["gpu_ms"].values())
    assert "gpu_ms" not in r.render_frame(scene, visibility=visibility).timings
