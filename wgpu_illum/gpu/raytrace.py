"""The Whitted ray tracer (method = "raytrace") on the GPU, in waves.

A frame:

    primary rays        core/pixelrays.py: per pixel sample, near plane to far plane (float64 -> f32)
    each wave           cast (SceneBVH.cast, raycast.wgsl ray_closest) -> per hit object one
                        cs_rt_shade dispatch (cs_raytrace.wgsl: the Phong model at the hit with
                        shadow rays, the reflected and refracted children) -> escaping rays through
                        cs_rt_background (the environment) or the background colour
    host                adds each ray's weighted contribution to its pixel (float64, np.add.at),
                        keeps the children with a nonzero weight for the next wave

so the depth of the tree is the number of waves (max_depth + 1) and nothing recurses on the GPU.
Each wave's children are at most twice its rays; the arrays are sized from the count read back, so
no queue can overflow.  The twin is reference/raytrace.py (the same waves in float64).
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core.constants import DISPATCH_GROUPS_MAX, RAY_T_FAR, WORKGROUP_SIZE, workgroups
from wgpu_illum.core.errors import InputError
from wgpu_illum.core.pixelrays import primary_rays
from wgpu_illum.gpu import bindings
from wgpu_illum.gpu.pipelines import fixed_kinds, light_constants, map_features, shading_features

ENTRY = "cs_raytrace.wgsl"
BACKGROUND_ENTRY = "cs_rt_background.wgsl"
IN_VEC4 = 3          # rt_in records per ray
OUT_VEC4 = 7         # rt_out records per ray
FLAG_PRIMARY = 1
# the most rays one wave may hold (each costs about 200 host bytes in flight); a tree that grows
# past it (glass under glass to a deep max_depth) is refused, not cut short
MAX_WAVE_RAYS = 1 << 24


def shade_features(pipes, obj, plan) -> tuple[frozenset, int]:
    """The WGSL features of ``obj``'s cs_rt_shade pass (the Phong pass's, maps included, with
    RAYCAST and the mesh arrays the hit needs) and its fixed light count.  The lights come from
    the storage array, never LIGHTS_UNIFORM: lavapipe inlines the uniform values a large shader
    branches on and compiles it again for each new camera or light (as for the shadowed raster
    passes, gpu/pipelines.py SHADOWED_UNIFORM_LIGHTS); its parameters (rt_params) are storage too."""
    feats = shading_features("phong", obj.specular_model, plan, pipes.specialise)
    feats |= {"NEEDS_NORMALS", "NEEDS_INDICES", "RAYCAST"} | map_features("phong", obj)
    n_fixed = pipes.fix_light_count(feats, plan, uniform_lights=False)
    return frozenset(feats), n_fixed


def _shade_pipeline(pipes, obj, plan):
    ctx = pipes.ctx
    feats, n_fixed = shade_features(pipes, obj, plan)
    module, _ = ctx.shader(ENTRY, feats)

    def create():
        constants = {"constants": light_constants(plan, n_fixed)} if n_fixed else {}
        return ctx.device.create_compute_pipeline(layout="auto", compute={
            "module": module, "entry_point": "cs_rt_shade", **constants})
    return ctx.pipeline(("cs_rt_shade", feats, n_fixed, fixed_kinds(plan, n_fixed)), create), feats


class Waves:
    """One ray-traced frame's state on the host: the current wave's rays and the image sum."""

    def __init__(self, plan):
        self.plan = plan
        o, d, pix = primary_rays(plan.view, plan.projection, plan.width, plan.height, plan.rt_samples)
        self.origins, self.dirs, self.pixel = o, d, pix
        self.t_max = np.ones(len(o))
        self.weights = np.full((len(o), 3), 1.0 / plan.rt_samples)
        self.primary = True
        self.sum = np.zeros((plan.width * plan.height, 3))
        self.hit_any = np.zeros(plan.width * plan.height, bool)
        self.first_hits = None

    def add(self, sel, contrib) -> None:
        np.add.at(self.sum, self.pixel[sel], contrib)

    def next_wave(self, children) -> None:
        """children: (origins, dirs, weights, parent index) of the reflected and refracted rays."""
        o, d, w, parent = children
        keep = (w.max(1) > 0) & (np.abs(d).max(1) > 0)
        self.origins, self.dirs, self.weights = o[keep], d[keep], w[keep]
        self.pixel = self.pixel[parent[keep]]
        self.t_max = np.full(len(self.origins), RAY_T_FAR)
        self.primary = False


def shade_records(waves: Waves, hits, sel) -> np.ndarray:
    """rt_in for the rays ``sel`` (see cs_raytrace.wgsl)."""
    h = hits[sel]
    rec = np.zeros((len(h), IN_VEC4, 4), np.float32)
    rec[:, 0, :3] = waves.dirs[sel] @ waves.plan.view[:3, :3].T
    rec[:, 0, 3] = h["triangle"].astype(np.uint32).view(np.float32)
    rec[:, 1, :3] = waves.weights[sel]
    rec[:, 1, 3] = h["b1"]
    rec[:, 2, 0] = h["b2"]
    flags = np.full(len(h), FLAG_PRIMARY if waves.primary else 0, np.uint32)
    rec[:, 2, 1] = flags.view(np.float32)
    return rec


def _params(obj, n: int, spawn: bool) -> np.ndarray:
    p = np.zeros((3, 4), np.float32)
    p[0, :2] = np.array([n, int(spawn)], np.uint32).view(np.float32)
    p[1, :3], p[1, 3] = obj.k_r, obj.ior
    p[2, :3] = obj.k_t
    return p


def ray_chunks(ctx, n: int, bytes_per_ray: int):
    """Slices of at most as many rays as one dispatch and one storage binding hold."""
    limit = int(ctx.limits.get("max-storage-buffer-binding-size", 128 << 20)) // bytes_per_ray
    step = max(1, min(DISPATCH_GROUPS_MAX * WORKGROUP_SIZE, limit))
    return [slice(s, min(n, s + step)) for s in range(0, n, step)]


def shade_object(renderer, plan, entry, records, spawn: bool) -> np.ndarray:
    """cs_rt_shade for the object of ``entry`` (obj, slot, mesh), in as many dispatches as the
    limits ask: (n, 7, 4) float32."""
    obj, slot, mesh = entry
    ctx, res = renderer.ctx, renderer.resources
    S = ctx.wgpu.BufferUsage
    pipe, feats = _shade_pipeline(renderer.pipelines, obj, plan)
    groups = [res.frame_group(pipe, feats), res.object_group(pipe, feats, obj, slot, mesh, ENTRY),
              renderer.shadow_scene.group(pipe, feats)]
    outs = []
    for sl in ray_chunks(ctx, len(records), OUT_VEC4 * 16):
        sub = records[sl]
        n = len(sub)
        params = ctx.buffer(_params(obj, n, spawn), S.STORAGE)
        rin = ctx.buffer(sub, S.STORAGE)
        out_bytes = n * OUT_VEC4 * 16
        rout = ctx.buffer(size=out_bytes, usage=S.STORAGE | S.COPY_SRC)
        g3 = ctx.device.create_bind_group(layout=pipe.get_bind_group_layout(3), entries=bindings.set_entries(
            "rt_rays", feats, {"rt_params": params, "rt_in": rin, "rt_out": {"buffer": rout, "size": out_bytes}}))
        ctx.run_compute(pipe, groups + [g3], workgroups(n), f"ray tracing: shading the hits on {obj.name}")
        outs.append(np.frombuffer(ctx.read_buffer(rout, out_bytes), np.float32).reshape(n, OUT_VEC4, 4).copy())
        for b in (params, rin, rout):
            b.destroy()
    return np.concatenate(outs)


def background_rays(renderer, plan, dirs, weights) -> np.ndarray:
    """What the escaping rays see: w x the background colour, or w x the environment
    (cs_rt_background) with a background_env.  (n, 3) float64."""
    if plan.background_env is None or len(dirs) == 0:
        return weights * np.asarray(plan.background[:3], np.float64)
    ctx = renderer.ctx
    S = ctx.wgpu.BufferUsage
    module, _ = ctx.shader(BACKGROUND_ENTRY, ())
    pipe = ctx.pipeline(("cs_rt_background",), lambda: ctx.device.create_compute_pipeline(
        layout="auto", compute={"module": module, "entry_point": "cs_rt_background"}))
    cube = renderer.resources.cube(env=plan.background_env)
    outs = []
    for sl in ray_chunks(ctx, len(dirs), 32):
        n = sl.stop - sl.start
        rec = np.zeros((n, 2, 4), np.float32)
        rec[:, 0, :3], rec[:, 1, :3] = dirs[sl], weights[sl]
        rin = ctx.buffer(rec, S.STORAGE)
        rout = ctx.buffer(size=16 * n, usage=S.STORAGE | S.COPY_SRC)
        bg = ctx.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=bindings.entries(
            BACKGROUND_ENTRY, 0, (), {"env_map": cube.view, "rt_miss_in": rin,
                                      "rt_miss_out": {"buffer": rout, "size": 16 * n}}))
        ctx.run_compute(pipe, [bg], workgroups(n), "ray tracing: the environment of escaping rays")
        outs.append(np.frombuffer(ctx.read_buffer(rout, 16 * n), np.float32).reshape(n, 4)[:, :3].astype(np.float64))
        rin.destroy()
        rout.destroy()
    return np.concatenate(outs)


def _children(out: np.ndarray, idx: np.ndarray):
    o = np.concatenate([out[:, 1, :3], out[:, 4, :3]]).astype(np.float64)
    d = np.concatenate([out[:, 2, :3], out[:, 5, :3]]).astype(np.float64)
    w = np.concatenate([out[:, 3, :3], out[:, 6, :3]]).astype(np.float64)
    return o, d, w, np.concatenate([idx, idx])


def trace_frame(renderer, plan, record: list | None = None):
    """Ray-trace ``plan``: (linear RGBA (H, W, 4) float32, the primary hits (RayRecord per pixel
    sample), rays cast per wave).  ``record``: a list that gets, per wave and hit object, what
    its cs_rt_shade dispatch read and wrote ({"object", "wave", "rt_in", "rt_out"}), for the
    twin to re-shade the GPU's own hits (reference/raytrace.py reshade_hits)."""
    renderer.resources.upload_frame(plan)
    entries = renderer.resources.objects(plan)
    # the renderer's SceneBVH (gpu/shadows.py ShadowScene): built once per set of meshes, a moved
    # object rewrites the instances only, the camera and the lights change nothing
    bvh = renderer.shadow_scene.scene_for(plan)
    bvh.reset_unfinished()
    waves = Waves(plan)
    counts = []
    for depth in range(plan.max_depth + 1):
        if len(waves.origins) == 0:
            break
        counts.append(len(waves.origins))
        if counts[-1] > MAX_WAVE_RAYS:
            raise InputError(plan.source or "<scene>", "raytrace.max_depth",
                             f"wave {depth} of the ray tree has {counts[-1]} rays, more than {MAX_WAVE_RAYS} "
                             f"(lower max_depth, samples or the image size)")
        hits = bvh.cast(waves.origins, waves.dirs, waves.t_max, "closest")
        hit = hits["hit"].astype(bool)
        if waves.primary:
            waves.first_hits = hits
            np.logical_or.at(waves.hit_any, waves.pixel[hit], True)
        miss = ~hit
        waves.add(miss, background_rays(renderer, plan, waves.dirs[miss], waves.weights[miss]))
        kids = []
        for entry in entries:
            sel = np.nonzero(hit & (hits["object"] == entry[0].index))[0]
            if len(sel) == 0:
                continue
            rec = shade_records(waves, hits, sel)
            out = shade_object(renderer, plan, entry, rec, depth < plan.max_depth)
            if record is not None:
                record.append({"object": entry[0].index, "wave": depth, "rt_in": rec, "rt_out": out,
                               "spawn": depth < plan.max_depth})
            waves.add(sel, out[:, 0, :3].astype(np.float64))
            kids.append(_children(out, sel))
        if not kids:
            break
        waves.next_wave(tuple(np.concatenate(k) for k in zip(*kids)))
    # the shading passes' shadow rays (cs_rt_shade's light loop) cut off by lavapipe's loop limit
    renderer.shadow_scene.check_unfinished(plan, "ray tracer's shading pass, cs_rt_shade")
    h, w = plan.height, plan.width
    rgba = np.empty((h * w, 4), np.float32)
    rgba[:, :3] = waves.sum
    rgba[:, 3] = np.where(waves.hit_any, 1.0, plan.background[3])
    return rgba.reshape(h, w, 4), waves.first_hits, counts


def visibility_of(plan, hits) -> np.ndarray | None:
    """The primary hits as the visibility pass's (H, W, 4) uint32 (object id + 1, face, b1 bits,
    b2 bits); None with more than one sample per pixel."""
    if plan.rt_samples != 1 or hits is None:
        return None
    vis = np.zeros((plan.height * plan.width, 4), np.uint32)
    hit = hits["hit"].astype(bool)
    vis[hit, 0] = hits["object"][hit] + 1
    vis[hit, 1] = hits["triangle"][hit]
    vis[hit, 2] = hits["b1"][hit].astype(np.float32).view(np.uint32)
    vis[hit, 3] = hits["b2"][hit].astype(np.float32).view(np.uint32)
    return vis.reshape(plan.height, plan.width, 4)
