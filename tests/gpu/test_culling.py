"""Back-face culling: only where it provably changes no pixel (closed outward meshes, seen from
outside, not cut by the near plane), with the NumPy rasteriser culling the same faces."""

import numpy as np
import pytest

from wgpu_illum.mesh.data import MeshData
from wgpu_illum.mesh.normals import closed_orientation
from wgpu_illum.mesh.primitives import make_primitive
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.frame import make_plan
from wgpu_illum.reference.raster import compare_coverage, rasterize
from wgpu_illum.gpu.renderer import Renderer
from wgpu_illum.scene.model import (Camera, Material, Object, Output, PointLight, Primitive, Scene, SpotLight, Transform)


@pytest.mark.parametrize("kind", ["sphere", "box", "cylinder", "torus"])
def test_primitives_are_closed_and_outward(kind):
    m = make_primitive(kind, {})
    assert closed_orientation(m.positions, m.faces) == 1
    # every face turned round: closed, inward
    assert closed_orientation(m.positions, m.faces[:, [0, 2, 1]]) == -1


def test_open_inconsistent_and_flat_meshes_are_not_closed():
    box = make_primitive("box", {})
    assert closed_orientation(box.positions, box.faces[1:]) == 0          # a hole
    bad = box.faces.copy()
    bad[0] = bad[0, [0, 2, 1]]                                             # one face flipped
    assert closed_orientation(box.positions, bad) == 0
    plane = make_primitive("plane", {"divisions": [4, 4]})
    assert closed_orientation(plane.positions, plane.faces) == 0
    # a doubled plane (both sides, closed by index but no volume)
    f = np.concatenate([plane.faces, plane.faces[:, [0, 2, 1]]])
    assert closed_orientation(plane.positions, f) == 0
    # a sphere with its seam vertices duplicated (uv seam) is still closed: positions are welded
    s = make_primitive("sphere", {"segments": 12, "rings": 6})
    assert len(np.unique(s.positions, axis=0)) < len(s.positions)
    assert closed_orientation(s.positions, s.faces) == 1
    # a crack: one vertex moved off its welded twins
    p = s.positions.copy()
    _, first, counts = np.unique(p, axis=0, return_index=True, return_counts=True)
    seam = first[(counts == 2)][0]                 # a seam vertex (not a pole): it has one twin
    p[seam] += 1e-3
    assert closed_orientation(p, s.faces) == 0


def _scene(eye=(0.0, 1.2, 4.0), near=0.1, scale=(1, 1, 1), w=96, h=72, shading="phong"):
    return Scene(
        camera=Camera(eye=eye, target=(0, 0, 0), fov_y=50, near=near),
        lights=[PointLight(position=(2, 3, 2), attenuation=(1, 0.05, 0.02)),
                SpotLight(position=(-2, 3, 1), direction=(1.5, -3, -1), cutoff=30, exponent=4)],
        materials={"m": Material(k_d=(0.7, 0.2, 0.1), k_s=(0.5, 0.5, 0.5), n_s=40), "default": Material()},
        objects=[Object(primitive=Primitive("sphere", {"segments": 48, "rings": 24}), material="m",
                        shading=shading, transform=Transform(translate=(-0.8, 0, 0), scale=scale)),
                 Object(primitive=Primitive("torus"), material="m", shading=shading,
                        transform=Transform(translate=(0.9, 0, 0), rotate=(70, 0, 20))),
                 Object(primitive=Primitive("plane", {"size": [8, 8], "divisions": [4, 4]}), shading=shading,
                        transform=Transform(translate=(0, -1, 0)))],
        output=Output(width=w, height=h))


def test_plan_culls_only_closed_objects_seen_from_outside():
    plan = make_plan(_scene(), AssetCache())
    assert [o.cull_back for o in plan.objects] == [True, True, False]
    # a mirroring scale reverses the winding on upload: still cullable, and still exact (below)
    plan = make_plan(_scene(scale=(1, -1, 1)), AssetCache())
    assert plan.objects[0].cull_back
    # the eye inside the sphere's bounds: near clipping could open it, no culling
    plan = make_plan(_scene(eye=(-0.8, 0.0, 0.5)), AssetCache())
    assert not plan.objects[0].cull_back
    # the near plane reaching into the sphere's bounding sphere
    plan = make_plan(_scene(eye=(-0.8, 0.0, 1.8), near=0.5), AssetCache())
    assert not plan.objects[0].cull_back
    assert not any(o.cull_back for o in make_plan(_scene(), AssetCache(), cull_backfaces=False).objects)


@pytest.mark.gpu
@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
@pytest.mark.parametrize("scale", [(1, 1, 1), (1, -1, 1)])
def test_culling_changes_no_pixel(shading, scale):
    """The same frame with and without culling: the visibility buffers agree except where a back
    face tied a front face at a silhouette; the colours agree wherever the visibility does."""
    from wgpu_illum.gpu.context import Context
    ctx = Context.default()
    scene = _scene(scale=scale, shading=shading)
    a = Renderer(ctx).render_frame(scene, visibility=True)
    b = Renderer(ctx, cull_backfaces=False).render_frame(scene, visibility=True)
    assert a.plan.objects[0].cull_back and not b.plan.objects[0].cull_back
    same = (a.visibility == b.visibility).all(-1)
    # where they differ, the unculled frame shows a back face of a culled object there (a depth
    # tie at a silhouette): the only pixels culling may change.  Back-facing in eye space (eye at
    # the origin): the face's normal points away from the eye, n . centroid >= 0.
    ys, xs = np.nonzero(~same)
    for y, x in zip(ys, xs):
        oid, fid = int(b.visibility[y, x, 0]) - 1, int(b.visibility[y, x, 1])
        obj = b.plan.objects[oid]
        assert a.plan.objects[oid].cull_back, (y, x, obj.name)
        p = obj.mesh.positions[obj.mesh.faces[fid]].astype(np.float64) @ obj.mv32[:3, :3].T + obj.mv32[:3, 3]
        nrm = np.cross(p[1] - p[0], p[2] - p[0])
        c = p.mean(0)
        assert nrm @ c >= -1e-6 * np.linalg.norm(nrm) * np.linalg.norm(c), (y, x, obj.name, fid)
    assert np.array_equal(a.color[same], b.color[same])
    # the culled frame's coverage agrees with the NumPy rasteriser culling the same faces
    cmp = compare_coverage(rasterize(a.plan), a.visibility)
    assert cmp["full_mismatch"] == 0 and cmp["empty_mismatch"] == 0, cmp


@pytest.mark.gpu
def test_culling_is_not_applied_when_the_camera_is_inside():
    from wgpu_illum.gpu.context import Context
    scene = _scene(eye=(-0.8, 0.0, 0.3))
    res = Renderer(Context.default()).render_frame(scene, visibility=True)
    assert not res.plan.objects[0].cull_back
    # from inside the sphere every ray meets its inside (or the torus that passes through it):
    # no pixel is background, as it would be had the sphere's (all back-facing) faces been culled
    assert (res.visibility[..., 0] > 0).all() and (res.visibility[..., 0] == 1).mean() > 0.3


def test_rasteriser_culls_back_faces_of_a_culled_object():
    """With cull_back set by hand on an inward (turned-round) box, the NumPy rasteriser drops the
    faces turned towards the eye and shows the far inside faces instead: the stage does cull."""
    box = make_primitive("box", {})
    scene = Scene(camera=Camera(eye=(0.6, 0.8, 4.0), target=(0, 0, 0)), lights=[PointLight()],
                  objects=[Object(primitive=Primitive("box"))], output=Output(width=48, height=48))
    plan = make_plan(scene, AssetCache())
    assert plan.objects[0].cull_back
    front = rasterize(plan)
    o = plan.objects[0]
    o.mesh = MeshData(box.positions, box.normals, box.faces[:, [0, 2, 1]], box.uvs)
    inside = rasterize(plan)
    both = (front.face >= 0) & (inside.face >= 0)
    assert both.sum() > 100
    # the faces seen now are others (the far faces): no FULL pixel shows the same face
    assert not (front.face[both] == inside.face[both]).any()
