"""PlanCache: a renderer's frame plan reused while the scene's value has not changed, and the
checked, loaded half of it while only the camera changed (docs/raster-profile.md, issue 18).

The key is the scene's value, never its identity: :func:`value_key` turns it into nested tuples
of (type, value) leaves, so that a scene mutated in place between two frames has a new key, and
so do values Python counts as equal that the validator or the records tell apart (1, 1.0 and
True; 0.0 and -0.0; the float's bits via ``float.hex``).  Anything else it does not know (NumPy
arrays, MeshData, custom objects) makes the scene uncacheable: make_plan runs as without a cache.

Only scenes whose plan is a function of that value are cached: every object a primitive, no map,
environment, light map or background file, no [[gltf]] import.  A scene that names a file is
planned afresh each frame (its files' stamps, paths and restricted-mode checks are make_plan's,
every time).

- The whole key unchanged: the same :class:`FramePlan` object again (``hits``).
- Only ``camera`` changed: the camera alone is validated with the validator's own checks
  (scene.validate.validate_scene_field: the same messages), then
  :func:`~wgpu_illum.plan.frame.assemble_plan` runs on the loaded assets kept from the last
  prepare (``camera_hits``); a scene whose camera fails its checks raises as make_plan would.
- Anything else: make_plan's two halves afresh (``misses``).

A plan returned twice is shared: the renderer does not change a cached plan (displacement, which
does, names a map file and is never cached); callers must treat ``RenderResult.plan`` as read-only.
"""

from __future__ import annotations

import dataclasses
from pathlib import PurePath

from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.frame import FramePlan, assemble_plan, prepare_scene
from wgpu_illum.scene.model import Scene
from wgpu_illum.scene.validate import validate_scene_field


class Uncacheable(Exception):
    """A value :func:`value_key` cannot key by value."""


def value_key(v):
    """``v`` as nested tuples with a (type, value) pair at each leaf; raises Uncacheable."""
    t = type(v)
    if v is None or t is bool or t is int or t is str:
        return (t, v)
    if t is float:
        return (t, v.hex())
    if t is list or t is tuple:
        return (t, tuple(value_key(x) for x in v))
    if t is dict:
        return (t, tuple((value_key(k), value_key(x)) for k, x in v.items()))
    if isinstance(v, PurePath):
        return (t, str(v))
    names = _FIELDS.get(t)
    if names is None:
        if not (dataclasses.is_dataclass(v) and not isinstance(v, type)):
            raise Uncacheable(t.__name__)
        names = _FIELDS[t] = tuple(f.name for f in dataclasses.fields(v))
    return (t, tuple(value_key(getattr(v, n)) for n in names))


_FIELDS: dict = {}       # dataclass type -> its field names (dataclasses.fields is slow per call)


def _scene_keys(scene: Scene) -> tuple:
    """(the camera's key, every other field's key)."""
    key = value_key(scene)
    names = _FIELDS[type(scene)]
    k = names.index("camera")
    return key[1][k], (key[0], names, key[1][:k] + key[1][k + 1:])


def _names_no_file(scene: Scene, plan: FramePlan) -> bool:
    """The plan is a function of the scene's value: no object reads a file, no map, no background."""
    if getattr(scene, "gltf", None) or plan.background_env is not None:
        return False
    return all(o.mesh_key[0] == "primitive" and o.texture is None and o.env is None and o.bump is None
               and o.displace is None and o.lightmap is None and o.emission_map is None for o in plan.objects)


class PlanCache:
    """The last frame's plan and prepared scene, by value (see the module docstring)."""

    def __init__(self):
        self.hits = self.camera_hits = self.misses = 0
        self._args = None          # (max_texture, light_cull, cull_backfaces) keys
        self._camera = None        # the camera's key of the cached plan
        self._rest = None          # every other field's key
        self._prepared = None      # (scene as planned, loaded, background) of prepare_scene
        self._plan: FramePlan | None = None

    def clear(self) -> None:
        self._args = self._camera = self._rest = self._prepared = self._plan = None

    def plan(self, scene: Scene, assets: AssetCache, max_texture: int = 16384, light_cull: float | None = None,
             cull_backfaces: bool = True) -> FramePlan:
        """make_plan(scene, assets, max_texture, light_cull, cull_backfaces), reused where its
        inputs' values are those of the last call."""
        try:
            camera, rest = _scene_keys(scene)
            args = (value_key(max_texture), value_key(light_cull), value_key(cull_backfaces), id(assets))
        except Uncacheable:
            self.clear()
            self.misses += 1
            scene_, loaded, background = prepare_scene(scene, assets, max_texture)
            return assemble_plan(scene_, loaded, background, assets, light_cull, cull_backfaces)
        if self._plan is not None and args == self._args and rest == self._rest:
            if camera == self._camera:
                self.hits += 1
                return self._plan
            validate_scene_field(scene, "camera")
            _, loaded, background = self._prepared      # every field but the camera equals the prepared scene's
            plan = assemble_plan(scene, loaded, background, assets, light_cull, cull_backfaces)
            self._camera, self._plan = camera, plan
            self.camera_hits += 1
            return plan
        self.clear()
        self.misses += 1
        prepared = prepare_scene(scene, assets, max_texture)
        plan = assemble_plan(*prepared, assets, light_cull, cull_backfaces)
        if _names_no_file(scene, plan):
            self._args, self._camera, self._rest, self._prepared, self._plan = args, camera, rest, prepared, plan
        return plan
