"""The scene that shadow rays are cast against: a renderer's SceneBVH of every object, kept
across frames.

A frame whose plan has a light with shadows (FramePlan.shadow_lights) has its Phong render passes
and its Gouraud/flat compute passes compiled with RAYCAST (gpu/pipelines.py) and bound to group 2
of the :class:`~wgpu_illum.gpu.raycast.SceneBVH` of all the plan's objects (displaced meshes after
displacement, mirrored ones with their reversed winding: a ray hits both windings).  The BVH is
built once per set of meshes (their mesh keys, which name a displaced mesh's map, scale and
level too); a frame with the same meshes moved rewrites only the instance transforms
(SceneBVH.update_transforms), and moving the camera or a light changes neither: the rays are cast
in world space (wgsl/shadows.wgsl moves the eye-space point back by Frame.eye_to_world).

A traversal that lavapipe's loop limit cut off in a shading pass, or a loop around the traversals
(a sphere light's samples, the lights; wgsl/raycast.wgsl counts each in rc_unfinished, per object
the rays left from, rc_cut_off), is reported after the frame by
:meth:`ShadowScene.check_unfinished`: a GPUError naming the object, its pass and the count, since
its V_l would be partial (an image that looks right and is not), as SceneBVH.cast does.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core.errors import GPUError
from wgpu_illum.gpu.context import Context
from wgpu_illum.gpu.raycast import SceneBVH
from wgpu_illum.plan.frame import FramePlan


def shadow_objects(plan: FramePlan) -> list:
    """The (positions, triangles, model) of every object of ``plan``, as SceneBVH takes them."""
    return [(o.mesh.positions, o.mesh.faces, o.model) for o in plan.objects]


def shadow_normals(plan: FramePlan) -> list:
    """Each object's vertex normals as its shading interpolates them, for the convex certificate
    (mesh/occlusion.py); None for a displaced mesh (its normals are made on the GPU)."""
    return [None if o.displace is not None else o.mesh.normals for o in plan.objects]


# what each shading mode's pass casts its shadow rays from (check_unfinished's message)
_PASSES = {"phong": "Phong render pass (per fragment)", "gouraud": "Gouraud compute pass (per vertex)",
           "flat": "flat compute pass (per face)"}


class ShadowScene:
    """A renderer's ray-casting scene: :meth:`for_plan` gives the SceneBVH of a plan's objects
    (None when no light of the plan casts shadows), rebuilt only when the meshes change;
    :meth:`group` the group-2 bind group of a pipeline, cached per pipeline."""

    def __init__(self, ctx: Context):
        self.ctx = ctx
        self.bvh: SceneBVH | None = None
        self.keys: tuple | None = None
        self.models: list | None = None
        self.builds = 0               # BVH builds (tests: moving the camera or a light adds none)
        self.transform_updates = 0
        self._groups: dict = {}

    def for_plan(self, plan: FramePlan) -> SceneBVH | None:
        if not plan.shadow_lights:
            return None
        return self.scene_for(plan)

    def scene_for(self, plan: FramePlan) -> SceneBVH:
        """The SceneBVH of the plan's objects whether or not a light casts shadows (the ray
        tracer, gpu/raytrace.py, casts its own rays against it), rebuilt only when the meshes change."""
        keys = tuple(o.mesh_key for o in plan.objects)
        models = [o.model for o in plan.objects]
        if self.bvh is None or keys != self.keys:
            self.release()
            self.bvh = SceneBVH(self.ctx, shadow_objects(plan), shadow_normals(plan))
            self.keys, self.models = keys, models
            self.builds += 1
        elif any(not np.array_equal(a, b) for a, b in zip(models, self.models)):
            self.bvh.update_transforms(models)
            self.models = models
            self.transform_updates += 1
        return self.bvh

    def group(self, pipeline, feats):
        """The group-2 bind group of ``pipeline`` (compiled with ``feats``, RAYCAST among them)."""
        key = id(pipeline)
        hit = self._groups.get(key)
        if hit is None or hit[0] is not pipeline:
            hit = (pipeline, self.bvh.bind_group(pipeline, feats))
            self._groups[key] = hit
        return hit[1]

    def check_unfinished(self, plan: FramePlan, what: str = "") -> None:
        """Raise a GPUError if any shadow ray of the frame just drawn had its traversal cut off
        (lavapipe's loop limit), naming each object's pass and count; then zero the counters."""
        if self.bvh is None:
            return
        counts = self.bvh.unfinished()
        if not counts.any():
            return
        self.bvh.reset_unfinished()
        parts = []
        for o in plan.objects:
            if o.index < len(counts) - 1 and counts[o.index]:
                where = what or _PASSES.get(o.shading, f"{o.shading} pass")
                parts.append(f"{counts[o.index]} from object {o.index} ({o.name!r}, {where})")
        if counts[-1]:
            parts.append(f"{counts[-1]} of cast rays")
        raise GPUError("shadow rays were cut off before their traversal, or the loop over a light's samples or the "
                       "lights, finished (lavapipe ends loops after 65535 iterations of 8 invocations together), so "
                       f"their visibility would be partial: {'; '.join(parts)}")

    def release(self) -> None:
        if self.bvh is not None:
            self.bvh.destroy()
        self.bvh, self.keys, self.models = None, None, None
        self._groups.clear()
