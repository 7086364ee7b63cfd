"""Displacement mapping: the GPU subdivision against its float64 twin, no cracks, a changed
silhouette, every shading mode against the image reference."""

from pathlib import Path

import numpy as np
import pytest

from wgpu_illum.core.geometry import surface_derivatives
from wgpu_illum.mesh.primitives import make_primitive
from wgpu_illum.reference.displace import displace
from wgpu_illum.core.geometry import subdivision_pattern
from wgpu_illum.scene.model import (Camera, Displacement, Material, Object, Output, PointLight, Primitive, Scene)
from wgpu_illum.scene.files import load_scene
from wgpu_illum.images.read import load_image

ROOT = Path(__file__).resolve().parents[2]
STUDS = str(ROOT / "assets" / "textures" / "studs.exr")
EPS = 2.0 ** -23


def _scene(shading="phong", disp=True, level=2):
    return Scene(camera=Camera(eye=(0, 0.4, 3.2)), lights=[PointLight(position=(2, 3, 3))], ambient=(0.05,) * 3,
                 materials={"default": Material(k_d=(0.7, 0.5, 0.4), k_s=(0.4, 0.4, 0.4), n_s=30)},
                 objects=[Object(primitive=Primitive("sphere", {"segments": 24, "rings": 12}), shading=shading,
                                 displacement=Displacement(path=STUDS, scale=0.08, level=level) if disp else None)],
                 output=Output(width=96, height=72))


def test_gpu_displacement_matches_twin(renderer):
    res = renderer.render_frame(_scene(), visibility=True)
    g = res.plan.objects[0].mesh
    m = make_primitive("sphere", {"segments": 24, "rings": 12})
    pu, pv = surface_derivatives(m)
    f32 = lambda a: np.asarray(a, np.float32).astype(np.float64)
    levels = [load_image(STUDS).astype(np.float64)]
    P, N, UV, F = displace(f32(m.positions), f32(m.normals), f32(m.uvs), f32(pu), f32(pv), m.faces, levels, np.float32(0.08), 2)
    assert g.positions.shape == P.shape and (g.faces == F).all()
    # positions: the interpolation's rounding (a few eps of the magnitudes) plus scale x the height
    # lookup's spread over the uv's rounding (perturbation of the twin by 8 eps)
    rng = np.random.default_rng(0)
    spread = np.zeros(len(P))
    from wgpu_illum.reference.texture import LINEAR_RGBA, sample_bilinear
    for _ in range(4):
        UVp = UV * (1 + 8 * EPS * rng.choice([-1, 1], UV.shape))
        spread = np.maximum(spread, np.abs(sample_bilinear(levels, LINEAR_RGBA, 0, UVp, (0, 0))[:, 0]
                                           - sample_bilinear(levels, LINEAR_RGBA, 0, UV, (0, 0))[:, 0]))
    bound = 32 * EPS * (np.abs(P).max(-1) + 0.08) + 0.08 * (2 * spread + 16 * EPS)
    assert (np.abs(g.positions - P).max(-1) <= bound).all()
    np.testing.assert_allclose(g.uvs, UV, atol=1e-6)


def test_no_cracks_shared_edges_are_bit_identical(renderer):
    res = renderer.render_frame(_scene(level=3), visibility=True)
    g = res.plan.objects[0].mesh
    m = make_primitive("sphere", {"segments": 24, "rings": 12})
    n = 8
    pts, _ = subdivision_pattern(n)
    per = len(pts)
    seen = {}
    for fi, (a, b, c) in enumerate(m.faces.astype(int)):
        for (u, w), sel in (((a, b), pts[:, 1] == 0), ((a, c), pts[:, 0] == 0), ((b, c), pts[:, 0] + pts[:, 1] == n)):
            ks = np.nonzero(sel)[0]
            # the points along the edge, in the canonical order (from the lower vertex index)
            order = ks[np.argsort(pts[ks, 0] if (u, w) == (a, b) else pts[ks, 1])]
            p = g.positions[fi * per + order]
            if u > w:
                p = p[::-1]
            key = (min(u, w), max(u, w))
            if key in seen:
                np.testing.assert_array_equal(p, seen[key])      # bitwise: no crack
            else:
                seen[key] = p
    assert len(seen) > 100


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_displaced_frames_match_reference(renderer, shading, within_reference):
    res = renderer.render_frame(_scene(shading), visibility=True)
    within_reference(res)


def test_silhouette_changes_unlike_bump(renderer):
    a = renderer.render_frame(_scene(disp=False), visibility=True)
    b = renderer.render_frame(_scene(disp=True), visibility=True)
    assert ((a.visibility[..., 0] > 0) != (b.visibility[..., 0] > 0)).sum() > 50


def test_example_scene(renderer, within_reference):
    s = load_scene(ROOT / "assets" / "scenes" / "displacement.toml").with_overrides(width=160, height=90)
    res = renderer.render_frame(s, visibility=True)
    within_reference(res)


def test_adaptive_level_follows_the_view(renderer, within_reference):
    levels = []
    for dist in (2.5, 8.0, 30.0):
        s = _scene()
        s.camera.eye = (0, 0.4, dist)
        s.objects[0].displacement = Displacement(path=STUDS, scale=0.08, level=5, adaptive=True, tolerance=2.0)
        res = renderer.render_frame(s, visibility=True)
        levels.append(res.plan.objects[0].displace.level)
        within_reference(res)
    assert levels[0] > levels[1] >= levels[2] and levels[0] <= 5
