"""Shadow rays whose traversal lavapipe's loop limit cuts off are reported, not drawn (issue 14):
the shading passes count them per object (wgsl/raycast.wgsl rc_unfinished) and the renderer
raises a GPUError naming the object, its pass and the count (gpu/shadows.py check_unfinished).

The pathological comb of tests/raycast (thin tilted triangles along x whose boxes a ray along x at
(y, z) = (0.9, 0.4) enters one after another, missing every one: some 4n / 3 loop passes) lies
between a small lit square and its point light.  The loops around the traversals (a sphere light's
samples, the lights) are cut by the same limit and reported the same way."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from wgpu_illum.core.errors import GPUError
from wgpu_illum.scene import model as wi


def _comb_file(path, n):
    x = np.arange(n, dtype=np.float64) * 1e-3
    p = np.stack([np.stack([x, np.zeros(n), np.full(n, -0.5)], 1), np.stack([x + 5e-4, np.zeros(n), np.full(n, 0.5)], 1),
                  np.stack([x, np.ones(n), np.zeros(n)], 1)], 1).reshape(-1, 3)
    trimesh.Trimesh(p, np.arange(3 * n).reshape(n, 3), process=False).export(path)
    return path


def _scene(comb, shading, shadows=True, method="raster", comb_shading="flat", light_x=60.0):
    """A 0.1-wide square at x = -1 facing +x, centred on the comb's pathological line, lit along
    that line by a point light beyond the comb's far end; the camera sees the square from the side
    of the light, off the comb."""
    return wi.Scene(
        method=method,
        camera=wi.Camera(eye=(-0.6, 0.9, 0.6), target=(-1.0, 0.9, 0.4), fov_y=30.0, near=0.01, far=100.0),
        output=wi.Output(width=16, height=16),
        lights=[wi.PointLight(position=(light_x, 0.9, 0.4), shadows=shadows)],
        objects=[wi.Object(primitive=wi.Primitive("plane", {"size": (0.1, 0.1), "divisions": (2, 2)}), shading=shading,
                           name="square", transform=wi.Transform(translate=(-1.0, 0.9, 0.4), rotate=(0.0, 0.0, -90.0))),
                 wi.Object(mesh=str(comb), name="comb", shading=comb_shading)])


@pytest.mark.parametrize("shading, method, comb_shading, named", [
    ("phong", "raster", "flat", "Phong render pass"), ("gouraud", "raster", "flat", "Gouraud compute pass"),
    ("phong", "raytrace", "flat", "ray tracer's shading pass"),
    # every object Phong: the rays are cast in the deferred compute pass (gpu/passes.py encode_deferred_shading)
    ("phong", "raster", "phong", "Phong shadow compute pass")])
def test_cut_off_shadow_rays_are_reported_with_their_pass(renderer, tmp_path, shading, method, comb_shading, named):
    # 150k teeth to x = 150, the light beyond them: some 200k loop passes (a triangle or a node a
    # pass), three times the limit
    comb = _comb_file(tmp_path / "comb.obj", 150_000)
    with pytest.raises(GPUError, match=r"cut off.* from object 0 \('square', " + named):
        renderer.render(_scene(comb, shading, method=method, comb_shading=comb_shading, light_x=160.0))
    # the counters start from zero each frame: the same scene without shadows draws
    img = renderer.render(_scene(comb, shading, shadows=False))
    assert np.isfinite(img).all()


def test_short_shadow_rays_past_the_comb_are_not_reported(renderer, tmp_path):
    # the same comb, 2000 teeth: the rays finish, nothing is raised, and the square is lit
    comb = _comb_file(tmp_path / "short.obj", 2_000)
    res = renderer.render_frame(_scene(comb, "phong"), visibility=True)
    square = res.visibility[..., 0] == 1
    assert square.any() and (res.color[..., :3][square].max(-1) > 0.05).any()


def _lit_square(method, shading, lights, shadows=True):
    """A lone square under ``lights`` sphere lights of 256 samples each, nothing between them:
    V_l = 1 for every light, and each shadow ray's traversal ends in a few passes (the square's
    own bottom level skipped in raster, its two triangles tested in the ray tracer)."""
    return wi.Scene(
        method=method,
        camera=wi.Camera(eye=(0.0, 1.0, 0.0), target=(0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0), fov_y=20.0, near=0.01, far=10.0),
        output=wi.Output(width=4, height=4),
        lights=[wi.PointLight(position=(0.1 * np.cos(k), 2.0, 0.1 * np.sin(k)), intensity=1.0 / lights, shadows=shadows,
                              radius=0.05, shadow_samples=256) for k in range(lights)],
        objects=[wi.Object(primitive=wi.Primitive("plane", {"size": (1.0, 1.0), "divisions": (1, 1)}), shading=shading,
                           name="square")])


@pytest.mark.parametrize("shading, method", [("phong", "raster"), ("gouraud", "raster"), ("flat", "raster"),
                                             ("phong", "raytrace")])
def test_cut_sample_and_light_loops_are_reported(renderer, shading, method):
    """100 lights of 256 samples: more loop passes than lavapipe allows an 8-lane group (65535,
    every loop counted together), spent in the sample loops (wgsl/shadows.wgsl) and the loop over
    the lights (light_loop.wgsl) around traversals that all finish.  Those loops ended early with
    nothing reported before (the frame drawn with the last lights' samples left out: 0.016 off
    the unshadowed image at 65 lights, 0.29 at 100, when a traversal took one more loop pass a
    node); now their early end is counted as a cut-off traversal is and the frame refused.  80
    lights stay within the limit (about 3 passes a sample: cut from 85 on, measured): the frame
    equals the unshadowed one (V_l = 1 exactly)."""
    with pytest.raises(GPUError, match=r"cut off.* from object 0 \('square', "):
        renderer.render(_lit_square(method, shading, 100))
    assert np.array_equal(renderer.render(_lit_square(method, shading, 80)),
                          renderer.render(_lit_square(method, shading, 80, shadows=False)))
