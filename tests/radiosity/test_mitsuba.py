"""Mitsuba 3 as the outside reference (wgpu_illum/bench/mitsuba.py): the Cornell box's direct light
(our bake with 0 bounces: the point light and the area light, ray-cast shadows) against Mitsuba's
path tracer at max_depth 2, pixel by pixel over the pixels inside one object.  The bound: three
times Mitsuba's own noise (two renders with different seeds: rms(m1 - m2) / sqrt(2) per render,
/ sqrt(2) again for their mean) plus our texel discretisation (first order in the texel size, so
about |ours_8 - ours_4| at 8 texels per unit).  And benchmarks/mitsuba_cornell.py end to end at a tiny
size: errors against Mitsuba per bounce count as the physics says.  Skip where Mitsuba cannot be
installed."""

from pathlib import Path

import numpy as np
import pytest

import wgpu_illum as wi
from wgpu_illum.bench.mitsuba import compare, face_normals, import_mitsuba, interior, mitsuba_scene, reference

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.gpu
@pytest.mark.slow
def test_direct_light_matches_mitsuba(tmp_path):
    mi = pytest.importorskip("mitsuba", reason="Mitsuba 3 is not installed (pip install mitsuba, the bench "
                             "extra): no outside reference")
    mi.set_variant("scalar_rgb")
    scene = wi.load_scene(ROOT / "assets/scenes/cornell.toml").with_overrides(width=48, height=48)
    r = wi.Renderer()
    ours = {}
    for res in (4.0, 8.0):
        wi.bake(scene, tmp_path / f"r{res}", bounces=0, resolution=res)
        frame = r.render_frame(wi.load_scene(tmp_path / f"r{res}" / "baked.toml").with_overrides(width=48, height=48),
                               visibility=True)
        ours[res] = frame.color[..., :3].astype(np.float64)
    same = interior(frame.visibility, face_normals(frame))
    d = mitsuba_scene(mi, scene, tmp_path, 64, 2)
    m1, m2 = (np.asarray(mi.render(mi.load_dict(d), seed=s), np.float64)[..., :3] for s in (0, 1))
    ref = (m1 + m2) / 2
    noise = compare(m1, m2, same) / np.sqrt(2) / np.sqrt(2)
    disc = compare(ours[8.0], ours[4.0], same)
    err = compare(ours[8.0], ref, same)
    assert err <= 3 * (noise + disc), (err, noise, disc)
    assert err < 0.2                                      # and the bound is not vacuous


@pytest.mark.gpu
def test_interior_pixels_see_no_crease():
    """The comparison's pixels measure light, not coverage: over interior(vis, face_normals) our
    pixel-centre sample equals the pixel's mean (what Mitsuba's box filter integrates; here the
    mean of a 4 x 4 render's sub-pixel centres) to second order.  The midpoint rule's error is
    (h^2 / 24) |laplacian f| for a pixel footprint h; for f = I cos / d^2 the relative laplacian is
    at most ~6 / d^2, so per object the mean relative difference is under h^2 / (4 d^2), with h =
    the footprint at the far wall (2 z tan(fov / 2) / 64) and d = 1.35, the point light's nearest
    surface (the ceiling).  With objects only (no crease test) the short block, whose top is seen
    almost edge-on and whose front is unlit, fails by ~9 % (its lit pixels were the crease's row):
    the -7 % of docs/cornell-mitsuba.md's direct-light row."""
    scene = wi.load_scene(ROOT / "assets/scenes/cornell.toml")
    r = wi.Renderer()
    f = r.render_frame(scene.with_overrides(width=64, height=64), visibility=True)
    fine = r.render_frame(scene.with_overrides(width=256, height=256)).color[..., :3].astype(np.float64)
    centre, mean = f.color[..., :3].astype(np.float64), fine.reshape(64, 4, 64, 4, 3).mean((1, 3))
    h = 2 * (scene.camera.eye[2] - 0.0) * np.tan(np.radians(scene.camera.fov_y) / 2) / 64
    bound = h * h / (4 * 1.35 ** 2)
    obj = f.visibility[..., 0].astype(np.int64) - 1

    def worst(same):
        rel = {}
        for i, o in enumerate(scene.objects):
            m = same & (obj == i)
            if m.any() and mean[m].mean() > 0:
                rel[o.name] = abs((centre[m] - mean[m]).mean() / mean[m].mean())
        return rel
    faces = worst(interior(f.visibility, face_normals(f)))
    assert len(faces) >= 7 and max(faces.values()) <= bound, (faces, bound)
    objects = worst(interior(f.visibility))
    assert objects["short block"] > 10 * bound, (objects, bound)        # the crease test is what holds it


def _cornell_bench():
    import importlib.util
    import sys
    path = ROOT / "benchmarks" / "mitsuba_cornell.py"
    spec = importlib.util.spec_from_file_location("mitsuba_cornell", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["mitsuba_cornell"] = mod            # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.gpu
@pytest.mark.slow
def test_cornell_bench_end_to_end_errors_shrink_with_bounces(tmp_path):
    """benchmarks/mitsuba_cornell.py at a tiny size (32^2, 2 texels per unit, 16-32 rays, <= 1024
    spp): it writes its table, plot and side-by-side image, and the errors behave as the
    physics says.  Against the converged path tracer our bake with b bounces misses the light of
    the paths with more than b + 1 reflections, which falls geometrically in b (about rho^(b+1) of
    the interreflected light, rho ~ 0.7 on most of the box): the error falls strictly from 0 to 1
    to 2 bounces to converged.  Against Mitsuba at max_depth = b + 2 the same light paths are on
    both sides, so what is left is the same discretisation and noise as in the converged
    comparison: within 2x of it for every b (a max_depth of b + 1 or b + 3 makes the 0-bounce
    error the missing or the extra bounce, 5-10x that)."""
    pytest.importorskip("mitsuba", reason="Mitsuba 3 is not installed (pip install mitsuba, the bench extra): "
                        "no outside reference")
    pytest.importorskip("matplotlib", reason="matplotlib is not installed (the test extra): the command's plot "
                        "and image need it")
    import io
    import json
    mc = _cornell_bench()
    cfg = mc.Config(size=32, display=48, pilot_spp=16, max_spp=1024, base=(2.0, 32), bounces=(0, 1, 2, "converge"),
                    grid_res=(2.0,), grid_rays=(16,), ref_res=4.0, ref_rays=64, sweep_spp=(1, 4, 16, 64),
                    display_spp=16, cache=tmp_path / "cache", plot=tmp_path / "gi",
                    docs=tmp_path / "docs", prefer_llvm=False, log=io.StringIO())
    out = mc.run(cfg)
    for name in ("speed_error.png", "results.json", "results.md"):
        assert (tmp_path / "gi" / name).stat().st_size > 0
    assert (tmp_path / "docs" / "cornell-compare.png").stat().st_size > 0
    assert len(json.loads((tmp_path / "gi" / "results.json").read_text())["rows"]) == 5
    rows = {r["bounces"]: r for r in out["rows"] if r["kind"] == "bounces"}
    conv = [rows[b]["err_mi_conv"] for b in (0, 1, 2, "converge")]
    assert conv[0] > conv[1] > conv[2] > conv[3], conv
    for b in (0, 1, 2):
        assert rows[b]["mi_depth"] == b + 2
        assert rows[b]["err_mi"] <= 2 * rows["converge"]["err_mi"], (b, rows[b]["err_mi"], rows["converge"]["err_mi"])
    shares = rows["converge"]["per_object"]
    assert sum(v["share"] for v in shares.values()) == pytest.approx(1.0) and "short block" in shares
    # our own converged bake as the reference: the same fall with bounces
    ours = [rows[b]["err_ours"] for b in (0, 1, 2, "converge")]
    assert ours[0] > ours[1] > ours[2] > ours[3], ours
    # Mitsuba's spp sweep: noise ~ 1 / sqrt(spp), so 64x the samples is about 1/8 the error
    sweep = {s["spp"]: s["err_mi"] for s in out["sweep"]}
    assert sweep[64] < 0.35 * sweep[1], sweep
    # the references are cached by scene hash, depth and spp: asked again, the same image from the cache
    scene = wi.load_scene(ROOT / "assets/scenes/cornell.toml").with_overrides(width=32, height=32)
    mi, variant, _ = import_mitsuba(prefer_llvm=False)
    d = out["mitsuba_refs"][2]
    again = reference(mi, scene, tmp_path, variant, 2, d["spp"], cfg.runs, cfg.cache)
    assert again.cached and again.spp == d["spp"] and again.wall_s == d["wall_s"]
