"""The self-occlusion certificates and shortcuts of the shadow rays (mesh/occlusion.py, issue 14):
which meshes are certified flat or closed and convex, and that every shortcut agrees with full
traversal (reference/raycast.py, the GPU caster's float64 twin): rays that skip their own object
hit none of its triangles, outside the grazing band; segments passed over by the balls hit
nothing; certain hits hit."""

from __future__ import annotations

import numpy as np
import pytest

from wgpu_illum.core.constants import RC_CONVEX, RC_PLANAR, RC_VERTEX_OUT, RC_WOUND_OUT
from wgpu_illum.mesh.occlusion import ball_answer, occlusion, skips_own
from wgpu_illum.mesh.primitives import icosphere, make_primitive
from wgpu_illum.reference.raycast import ray_occluded, ray_offset

EYE = np.eye(4)


def _model(scale=(1.0, 1.0, 1.0), seed=3):
    """A rotation, a translation and ``scale``."""
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    m = np.eye(4)
    m[:3, :3] = q @ np.diag(scale)
    m[:3, 3] = (0.3, -1.2, 2.0)
    return m


def _flags(mesh, model=EYE, normals=True):
    return occlusion(mesh.positions, mesh.faces, mesh.normals if normals else None).flags(model)


def test_certificates_of_the_primitives():
    sphere = make_primitive("sphere", {"segments": 16, "rings": 8})
    assert _flags(sphere) == RC_CONVEX | RC_WOUND_OUT | RC_VERTEX_OUT
    # a box's and a cylinder's vertex normals are their faces': a neighbour on the plane, no RC_VERTEX_OUT
    assert _flags(make_primitive("box")) == RC_CONVEX | RC_WOUND_OUT
    assert _flags(make_primitive("cylinder")) == RC_CONVEX | RC_WOUND_OUT
    assert _flags(make_primitive("plane", {"divisions": (5, 3)})) == RC_PLANAR
    assert _flags(make_primitive("torus")) == 0
    # uncertified (SceneBVH.cast's callers, meshes over CERTIFY_MAX): no flag, a ball that still holds every vertex
    plain = occlusion(sphere.positions, sphere.faces, sphere.normals, certify=False)
    assert plain.flags(EYE) == 0 and plain.r_in == 0.0
    assert np.linalg.norm(sphere.positions - plain.centre, axis=1).max() <= plain.r_out
    # without normals the winding still certifies the flat pass's sign, not the Phong pass's
    assert _flags(sphere, normals=False) == RC_WOUND_OUT
    # a mirroring model turns the winding (the plan reverses a mirrored mesh's faces), not the normals
    assert _flags(sphere, np.diag([-1.0, 1.0, 1.0, 1.0])) == RC_CONVEX | RC_VERTEX_OUT
    # a strongly non-uniform scale may turn an interpolated normal's sign: RC_CONVEX dropped
    # (a supporting plane stays one under any map)
    assert _flags(sphere, _model((1000.0, 1.0, 1.0))) == RC_WOUND_OUT | RC_VERTEX_OUT
    assert _flags(sphere, _model((2.0, 1.0, 1.0))) == RC_CONVEX | RC_WOUND_OUT | RC_VERTEX_OUT
    assert _flags(make_primitive("sphere", {"segments": 400, "rings": 100})) == RC_CONVEX | RC_WOUND_OUT | RC_VERTEX_OUT


def test_what_is_not_certified_convex():
    p, f = icosphere(2)
    normals = p / np.linalg.norm(p, axis=1, keepdims=True)
    assert occlusion(p, f, normals).flags(EYE) == RC_CONVEX | RC_WOUND_OUT | RC_VERTEX_OUT
    tilted = normals.copy()
    tilted[0] = normals[0] + 0.5 * np.cross(normals[0], (0.0, 0.0, 1.0)) / np.linalg.norm(np.cross(normals[0], (0.0, 0.0, 1.0)))
    assert occlusion(p, f, tilted).flags(EYE) == RC_CONVEX | RC_WOUND_OUT     # one normal no supporting plane
    dent = p.copy()
    dent[0] *= 0.9                                    # one vertex pushed in: a concave edge
    assert occlusion(dent, f, normals).flags(EYE) == 0
    assert occlusion(p, f[1:], normals).flags(EYE) == 0            # open: a face missing
    assert occlusion(p, f, -normals).flags(EYE) == RC_WOUND_OUT    # normals inward: their sign is no guide
    # two nested spheres as one mesh: closed, every edge convex, the centroid inside every face,
    # but the surface covers the sphere of directions twice (the solid angles' sum): not convex
    both = np.concatenate([p, 0.5 * p]), np.concatenate([f, f + len(p)])
    assert occlusion(*both, np.concatenate([normals, normals])).flags(EYE) == 0


def _surface_rays(mesh, model, n, rng):
    """Shadow rays from n random points of random faces, as the Phong pass makes them: the
    interpolated normal N_s, the face normal turned to its side, the origin ray_offset(P, N_s);
    half the directions uniform, half near the face's plane (the shadow terminator)."""
    tri = np.asarray(mesh.faces, np.int64)[rng.integers(0, len(mesh.faces), n)]
    w = rng.dirichlet((1.0, 1.0, 1.0), n)
    v = (np.asarray(mesh.positions, np.float64) @ model[:3, :3].T + model[:3, 3])[tri]
    nm = np.linalg.inv(model[:3, :3]).T
    ns = (np.asarray(mesh.normals, np.float64) @ nm.T)[tri]
    p = np.einsum("ij,ijk->ik", w, v)
    n_s = np.einsum("ij,ijk->ik", w, ns)
    n_s /= np.linalg.norm(n_s, axis=1, keepdims=True)
    g = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    g *= np.where(np.einsum("ij,ij->i", g, n_s) < 0, -1.0, 1.0)[:, None]
    g_hat = g / np.linalg.norm(g, axis=1, keepdims=True)
    o = ray_offset(p, n_s)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    half = n // 2
    t = d[half:] - np.einsum("ij,ij->i", d[half:], g_hat[half:])[:, None] * g_hat[half:]
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    d[half:] = t + rng.uniform(-0.05, 0.05, (n - half, 1)) * g_hat[half:]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return p, g_hat, o, d, v


@pytest.mark.parametrize("kind, params, face_flag", [
    ("sphere", {"segments": 16, "rings": 8}, RC_CONVEX),
    ("box", {}, RC_CONVEX),
    ("plane", {"divisions": (4, 4)}, RC_CONVEX),
])
def test_skipping_the_own_object_agrees_with_full_traversal(kind, params, face_flag):
    rng = np.random.default_rng(7)
    mesh = make_primitive(kind, params)
    model = _model((1.5, 1.5, 1.5))
    flags = occlusion(mesh.positions, mesh.faces, mesh.normals).flags(model)
    assert flags
    p, n, o, d, _ = _surface_rays(mesh, model, 1500, rng)
    tris = (np.asarray(mesh.positions, np.float64) @ model[:3, :3].T + model[:3, 3])[np.asarray(mesh.faces, np.int64)]
    skip = skips_own(flags, face_flag, n, o, p, d)
    hit = ray_occluded(o, d, np.full(len(o), 10.0), tris)
    # the grazing band: a direction within the rounding of the face's plane (the shader's normal
    # from position derivatives, relative error ~1e-4 at 256 px; the vertices' f32 rounding)
    band = np.abs(np.einsum("ij,ij->i", n, d)) < 1e-4
    wrong = skip & hit & ~band
    assert not wrong.any(), f"{wrong.sum()} skipped rays hit their own object outside the band"
    assert skip.sum() > 300                                  # the test exercises the skip
    if kind != "plane":
        # the rays the skip leaves to the traversal include the terminator's, which hit
        assert (hit & ~skip).sum() > 50


def test_skipping_from_a_vertex_agrees_with_full_traversal():
    # Gouraud's rays: from each vertex along random and near-tangent directions
    rng = np.random.default_rng(5)
    mesh = make_primitive("sphere", {"segments": 16, "rings": 8})
    model = _model((1.0, 2.0, 1.5))
    flags = occlusion(mesh.positions, mesh.faces, mesh.normals).flags(model)
    assert flags & RC_VERTEX_OUT
    world = np.asarray(mesh.positions, np.float64) @ model[:3, :3].T + model[:3, 3]
    normal = np.asarray(mesh.normals, np.float64) @ np.linalg.inv(model[:3, :3])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    k = rng.integers(0, len(world), 2000)
    p, n = world[k], normal[k]
    o = ray_offset(p, n)
    d = rng.normal(size=(len(k), 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    half = len(k) // 2
    d[half:] -= np.einsum("ij,ij->i", d[half:], n[half:])[:, None] * n[half:]
    d[half:] += rng.uniform(-0.05, 0.05, (len(k) - half, 1)) * n[half:]
    tris = world[np.asarray(mesh.faces, np.int64)]
    skip = skips_own(flags, RC_VERTEX_OUT, n, o, p, d)
    hit = ray_occluded(o, d, np.full(len(o), 10.0), tris)
    band = np.abs(np.einsum("ij,ij->i", n, d)) < 1e-4
    assert not (skip & hit & ~band).any()
    assert skip.sum() > 400 and (hit & ~skip).sum() > 50


@pytest.mark.parametrize("kind", ["sphere", "torus"])
def test_the_balls_agree_with_full_traversal(kind):
    rng = np.random.default_rng(11)
    mesh = make_primitive(kind, {"segments": 16, "rings": 8} if kind == "sphere" else {})
    model = _model((2.0, 2.0, 2.0))
    c, r_in, r_out = occlusion(mesh.positions, mesh.faces, mesh.normals).world_balls(model)
    assert (r_in > 0) == (kind == "sphere") and r_out > 0
    n = 4000
    o = c + rng.normal(size=(n, 3)) * 2.0 * r_out
    e = c + rng.normal(size=(n, 3)) * 2.0 * r_out
    t_max = np.where(rng.random(n) < 0.2, 1e30, 1.0)
    d = e - o
    tris = (np.asarray(mesh.positions, np.float64) @ model[:3, :3].T + model[:3, 3])[np.asarray(mesh.faces, np.int64)]
    answer = ball_answer(c, r_in, r_out, o, d, t_max)
    hit = ray_occluded(o, d, np.minimum(t_max, 1e30), tris)
    assert not (hit & (answer == -1)).any()
    assert (hit | (answer != 1)).all()
    assert (answer == -1).sum() > 200 and (kind == "torus" or (answer == 1).sum() > 200)


def _shadow_scene(shading):
    """tests/gpu/test_shadows.py's sphere over a plane under a point, a spot and a directional light."""
    from wgpu_illum.scene import model as wi
    lights = [wi.PointLight(position=(0.8, 3.0, 0.5), shadows=True),
              wi.SpotLight(position=(-1.5, 2.5, 1.0), direction=(1.5, -2.5, -1.0), cutoff=30, exponent=2,
                           color=(0.4, 0.5, 0.9), shadows=True),
              wi.DirectionalLight(direction=(0.5, -1.0, -0.3), intensity=0.4, shadows=True)]
    return wi.Scene(
        camera=wi.Camera(eye=(0, 2.5, 3.5), target=(0, 0.3, 0), fov_y=45), ambient=(0.05, 0.05, 0.05),
        output=wi.Output(width=96, height=72), lights=lights,
        materials={"default": wi.Material(k_s=(0.4, 0.4, 0.4), n_s=20)},
        objects=[wi.Object(primitive=wi.Primitive("plane", {"size": (4, 4), "divisions": (8, 8)}), shading=shading),
                 wi.Object(primitive=wi.Primitive("sphere", {"radius": 0.5, "segments": 16, "rings": 8}),
                           shading=shading, transform=wi.Transform(translate=(0.0, 0.8, 0.0)))])


@pytest.mark.parametrize("shading", ["phong", "flat", "gouraud"])
def test_the_shortcuts_leave_the_shadowed_image_as_full_traversal_draws_it(ctx, shading):
    from wgpu_illum.gpu.renderer import Renderer
    from wgpu_illum.mesh.occlusion import Occlusion
    r = Renderer(ctx)
    try:
        scene = _shadow_scene(shading)
        fast = r.render(scene)
        bvh = r.shadow_scene.bvh
        assert bvh.flags == [RC_PLANAR, RC_CONVEX | RC_WOUND_OUT | RC_VERTEX_OUT]
        # no certificate, balls that hold everything: every ray traverses every bottom level it enters
        bvh.occlusion = [Occlusion(False, 0, 0.0, o.centre, 0.0, 1e30) for o in bvh.occlusion]
        bvh.update_transforms(r.shadow_scene.models)
        assert bvh.flags == [0, 0]
        full = r.render(scene)
        assert r.shadow_scene.builds == 1
        differ = (fast != full).any(-1)
        # exact but for the grazing band (mesh/occlusion.py): a handful of pixels at most
        assert differ.sum() <= 3, f"{differ.sum()} pixels differ"
    finally:
        r.shadow_scene.release()
