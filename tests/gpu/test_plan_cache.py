"""The renderer's plan cache (plan/cache.py): reused only while the scene's value is unchanged (the
camera's half apart), never stale, never skipping a check of new input."""

import copy
import dataclasses

import numpy as np
import pytest

from wgpu_illum.bench.configs import bench_scene
from wgpu_illum.core.errors import InputError
from wgpu_illum.gpu.renderer import Renderer
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.cache import PlanCache, Uncacheable, _scene_keys, value_key
from wgpu_illum.plan.frame import make_plan


def _leaves(v, path=()):
    """(path, value) of every leaf of a scene value (dataclass fields, list/tuple items, dict values)."""
    if dataclasses.is_dataclass(v):
        for f in dataclasses.fields(v):
            yield from _leaves(getattr(v, f.name), path + (f.name,))
    elif isinstance(v, (list, tuple)):
        for i, x in enumerate(v):
            yield from _leaves(x, path + (i,))
    elif isinstance(v, dict):
        for k, x in v.items():
            yield from _leaves(x, path + (k,))
    else:
        yield path, v


def _set(scene, path, value):
    """``scene`` with the leaf at ``path`` replaced in place (tuples rebuilt)."""
    def put(obj, path):
        k = path[0]
        if len(path) == 1:
            new = value
        else:
            child = obj[k] if isinstance(obj, (list, tuple, dict)) else getattr(obj, k)
            new = put(child, path[1:])
        if isinstance(obj, tuple):
            return obj[:k] + (new,) + obj[k + 1:]
        if isinstance(obj, (list, dict)):
            obj[k] = new
        else:
            setattr(obj, k, new)
        return obj
    put(scene, path)


def _changed(v):
    if isinstance(v, bool):
        return not v
    if isinstance(v, (int, float)):
        return v + 1
    if isinstance(v, str):
        return v + "x"
    return 0.5                     # None -> a number


def _same_plan(a, b):
    return (np.array_equal(a.frame, b.frame) and np.array_equal(a.lights, b.lights)
            and len(a.objects) == len(b.objects)
            and all(np.array_equal(x.record, y.record) and x.mesh_key == y.mesh_key and x.cull_back == y.cull_back
                    and x.shading == y.shading for x, y in zip(a.objects, b.objects)))


def test_value_key_tells_apart_what_python_counts_equal():
    assert len({value_key(1), value_key(1.0), value_key(True)}) == 3
    assert value_key(0.0) != value_key(-0.0)
    assert value_key([1.0, 2.0]) != value_key((1.0, 2.0))
    assert value_key({"a": 1}) != value_key({"a": 1.0})
    with pytest.raises(Uncacheable):
        value_key(np.zeros(3))


def test_every_leaf_of_the_scene_is_in_its_key():
    """Changing any one field anywhere in the bench scene (camera, lights, materials, objects,
    primitive parameters, output, ...) changes the scene's key."""
    scene = bench_scene("gouraud", "1k", size=(32, 32))
    base = _scene_keys(scene)
    leaves = list(_leaves(scene))
    assert len(leaves) > 100
    for path, v in leaves:
        s = copy.deepcopy(scene)
        _set(s, path, _changed(v))
        assert _scene_keys(s) != base, path


@pytest.mark.parametrize("change", [
    lambda s: setattr(s.camera, "eye", (0.4, 1.7, 4.4)),
    lambda s: setattr(s.camera, "fov_y", 40.0),
    lambda s: setattr(s.lights[0], "intensity", 0.7),
    lambda s: setattr(s.lights[1], "position", (-2.0, 3.0, 1.0)),
    lambda s: setattr(s.materials["sphere"], "k_d", (0.2, 0.5, 0.1)),
    lambda s: setattr(s.objects[0].transform, "translate", (0.1, 0.0, 0.0)),
    lambda s: s.objects[0].primitive.params.update(segments=40),
    lambda s: setattr(s.objects[1], "shading", "phong"),
    lambda s: setattr(s.output, "width", 48),
    lambda s: setattr(s, "ambient", (0.1, 0.1, 0.1)),
    lambda s: setattr(s, "viewer", "infinite"),
    lambda s: s.lights.pop(),
])
def test_a_changed_scene_gets_the_plan_make_plan_makes(change):
    """Mutated in place between two frames: the plan is a new one, equal to a fresh make_plan's."""
    assets = AssetCache()
    cache = PlanCache()
    scene = bench_scene("gouraud", "1k", size=(32, 32))
    first = cache.plan(scene, assets)
    assert cache.plan(scene, assets) is first and cache.hits == 1
    change(scene)
    plan = cache.plan(scene, assets)
    assert plan is not first
    assert _same_plan(plan, make_plan(scene, assets))
    assert not _same_plan(plan, first)


@pytest.mark.parametrize("change, field", [
    (lambda s: setattr(s.camera, "near", -1.0), "camera.near"),                    # the camera's half
    (lambda s: setattr(s.camera, "up", (0.0, 0.0, 0.0)), "camera.up"),
    (lambda s: setattr(s.camera, "eye", s.camera.target), "camera"),
    (lambda s: setattr(s.lights[0], "intensity", -1.0), "lights[0].intensity"),    # the rest
    (lambda s: setattr(s.output, "samples", True), "output.samples"),
])
def test_new_input_is_checked_as_make_plan_checks_it(change, field):
    """A cached plan never stands in for a check: the same error (file, field, message)."""
    assets = AssetCache()
    cache = PlanCache()
    scene = bench_scene("gouraud", "1k", size=(32, 32))
    cache.plan(scene, assets)
    change(scene)
    with pytest.raises(InputError) as fresh:
        make_plan(scene, assets)
    with pytest.raises(InputError) as cached:
        cache.plan(scene, assets)
    assert str(cached.value) == str(fresh.value)
    assert field in str(cached.value)


def test_a_scene_that_names_a_file_is_planned_afresh(tmp_path):
    """A mesh file's stamp, path and restricted-mode checks are make_plan's every frame."""
    obj = tmp_path / "tri.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = bench_scene("gouraud", "1k", size=(32, 32))
    scene.objects[0].primitive, scene.objects[0].mesh = None, str(obj)
    assets, cache = AssetCache(), PlanCache()
    a = cache.plan(scene, assets)
    obj.write_text("v 0 0 0\nv 2 0 0\nv 0 2 0\nv 1 1 1\nf 1 2 3\nf 1 2 4\n")
    b = cache.plan(scene, assets)
    assert cache.hits == cache.camera_hits == 0 and cache.misses == 2
    assert b is not a and b.objects[0].mesh.faces.shape[0] == 2


def test_cached_frames_equal_uncached_frames(ctx):
    """Byte for byte, an unchanged scene and a camera-only change, cached against make_plan."""
    cached, plain = Renderer(ctx), Renderer(ctx, plan_cache=False)
    scenes = [bench_scene("gouraud", "1k", size=(48, 32)) for _ in range(2)]
    for step in range(3):
        for s in scenes:
            if step == 2:
                s.camera.eye = (0.6, 1.5, 4.0)
        a = cached.render_frame(scenes[0], color_format="rgba8unorm", dtype="uint8").color
        b = plain.render_frame(scenes[1], color_format="rgba8unorm", dtype="uint8").color
        assert np.array_equal(a, b)
    assert (cached.plans.misses, cached.plans.hits, cached.plans.camera_hits) == (1, 1, 1)
    assert plain.plans is None
