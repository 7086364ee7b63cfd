"""The renderer: a Scene in, a linear float32 RGBA NumPy image out.

One :class:`Renderer` holds a GPU context and caches everything that survives a frame.  A frame
goes scene -> plan -> passes -> readback, each step in its own module:

- ``plan/frame.py`` (make_plan): the scene as per-object records, meshes and maps, no GPU; a
  displaced object's mesh is then made on the GPU (gpu/displace.py, once per mesh and map);
- ``gpu/pipelines.py``: the WGSL features of each pass and its pipeline (cached in the Context
  by the feature set that defines its WGSL text);
- ``gpu/resources.py`` and ``gpu/targets.py``: mesh buffers (by what defines the mesh), per-object
  uniform and colour buffers, map textures, bind groups, and render targets (by size, samples
  and format);
- ``gpu/passes.py``: the frame's compute and render passes (its docstring lists them);
- ``gpu/readback.py``: the colour through a persistent staging buffer, depth, visibility and
  the compute passes' intensities back to NumPy.

Moving a light or the camera re-uploads a few hundred bytes and reuses everything else.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from wgpu_illum.core.errors import InputError
from wgpu_illum.gpu import passes
from wgpu_illum.gpu.context import Context
from wgpu_illum.gpu.displace import apply_displacement
from wgpu_illum.gpu.pipelines import Pipelines
from wgpu_illum.gpu.readback import copy_to_stage, read_stage, read_texture, read_vertex_colors
from wgpu_illum.gpu.resources import GpuResources
from wgpu_illum.gpu.shadows import ShadowScene
from wgpu_illum.gpu.targets import COLOR_DTYPES, COLOR_FORMATS, RenderTargets, target_bytes
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.cache import PlanCache
from wgpu_illum.plan.frame import FramePlan, make_plan
from wgpu_illum.scene.declaration import RENDER_METHODS
from wgpu_illum.scene.model import Scene


@dataclass
class RenderResult:
    color: np.ndarray                    # (H, W, 4) linear RGBA, row 0 = top: float32, or as render_frame(dtype=)
    depth: np.ndarray | None = None      # (H, W) float32 z-buffer value in [0, 1] (1 = background)
    visibility: np.ndarray | None = None # (H, W, 4) uint32: object id + 1 (0 = background), face, b1, b2 bits
    plan: FramePlan | None = None
    timings: dict = field(default_factory=dict)
    # on request: per object, the compute pass's intensities - (n_vertices, 4) for Gouraud,
    # (n_faces, 4) for flat, None for Phong (evaluated per fragment)
    vertex_colors: list | None = None

    def _repr_png_(self) -> bytes:
        """The colour as a PNG (sRGB, 8-bit): Jupyter shows a RenderResult as its image."""
        from wgpu_illum.images.write import png_bytes
        return png_bytes(np.asarray(self.color, dtype=np.float32))

    def barycentrics(self) -> np.ndarray:
        """(H, W, 3) float32 barycentrics (b0, b1, b2) of the visibility buffer."""
        b12 = self.visibility[..., 2:4].copy().view(np.float32)
        return np.concatenate([1.0 - b12.sum(-1, keepdims=True), b12], axis=-1)


class Renderer:
    """Renders many frames on one device.

    >>> r = Renderer()
    >>> img = r.render(scene)                  # (H, W, 4) float32 linear RGBA
    >>> res = r.render_frame(scene, depth=True, visibility=True)

    assets: the AssetCache that make_plan loads meshes and images through (a new one if None).
    specialise: compile pipelines for what the scene uses (False: the all-features variant, to
    measure the difference).  light_cull: the default ``render_frame(light_cull=)``.
    cull_backfaces: drop back faces where that is exact.  flat_varyings: hand the lights and the
    material of Phong passes from the vertex to the fragment stage as flat varyings (None: on a
    CPU adapter); the image is the same either way.  plan_cache: reuse the frame plan of a scene
    rendered again with the same value, or its checked and loaded half where only the camera
    changed (plan/cache.py; scenes that name files are planned afresh); False: make_plan every frame.

    What it owns: ``pipelines`` (gpu/pipelines.py), ``resources`` (gpu/resources.py), ``targets``
    (gpu/targets.py), the displaced meshes, ``shadow_scene`` (gpu/shadows.py: the SceneBVH shadow
    rays are cast against), and the timestamp queries of timed frames.
    """

    def __init__(self, context: Context | None = None, assets: AssetCache | None = None, specialise: bool = True,
                 light_cull: float | None = None, cull_backfaces: bool = True, flat_varyings: bool | None = None,
                 plan_cache: bool = True):
        self.ctx = context or Context.default()
        # specialised Phong passes: read the lights (at most FLAT_LIGHTS_MAX) and the material in
        # the vertex stage and pass them on as flat varyings (the same image, bit for bit).
        # None: where the adapter is a CPU (lavapipe, whose fragment shaders load every uniform
        # lane by lane); a GPU keeps its uniform loads, which it makes once per wave.
        if flat_varyings is None:
            flat_varyings = str(self.ctx.adapter.info.get("adapter_type", "")).upper() == "CPU"
        self.pipelines = Pipelines(self.ctx, specialise, bool(flat_varyings))
        self.light_cull = light_cull
        # draw only the front faces of closed, outward meshes that the near plane does not cut
        # (plan.backface_cullable: exact); False draws every face of every object
        self.cull_backfaces = cull_backfaces
        self.assets = assets if assets is not None else AssetCache()
        self.plans = PlanCache() if plan_cache else None
        self.resources = GpuResources(self.ctx)
        self.targets = RenderTargets(self.ctx)
        self._displaced: dict = {}
        # the scene shadow rays are cast against, built once per set of meshes (gpu/shadows.py)
        self.shadow_scene = ShadowScene(self.ctx)
        self._timestamps: passes.Timestamps | None = None
        self.frames = 0

    @property
    def specialise(self) -> bool:
        return self.pipelines.specialise

    @property
    def flat_varyings(self) -> bool:
        return self.pipelines.flat_varyings

    # -- public API --------------------------------------------------------------------------------
    def render(self, scene: Scene, **kw) -> np.ndarray:
        """Render ``scene``; returns (H, W, 4) float32 linear RGBA.  Options as render_frame."""
        return self.render_frame(scene, **kw).color

    def render_frame(self, scene: Scene, *, size: tuple[int, int] | None = None, samples: int | None = None,
                     shading: str | None = None, depth: bool = False, visibility: bool = False,
                     color_format: str | None = None, gpu_timing: bool = False,
                     light_cull: float | None = None, vertex_colors: bool = False,
                     dtype: str = "float32", method: str | None = None) -> RenderResult:
        """Render ``scene`` (after ``size=(w, h)``, ``samples`` and ``shading`` overrides).

        color_format: the render target, "rgba32float" (default; with MSAA "rgba16float", since
        rgba32float is not resolvable), "rgba16float" or "rgba8unorm" (linear, quantised to 1/255);
        the result is float32 either way, unless ``dtype`` asks for the target's own values:
        "uint8" with rgba8unorm (byte k is k/255; what PNG writers and video encoders take, and
        4x fewer bytes to touch than float32), "float16" with rgba16float.  gpu_timing: per-pass GPU milliseconds in
        ``timings["gpu_ms"]`` from timestamp queries, where the adapter has them.
        light_cull: drop, per object, the lights whose contribution anywhere on it is provably below
        this (absolute, linear) value, and spotlights whose cone misses it; the error this adds is
        at most ``plan.objects[i].cull_error`` (see plan.cull_lights).  None (default): exact.
        method: "raster" or "raytrace" (None: the scene's ``method``); a ray-traced frame
        (gpu/raytrace.py) has no depth, and its visibility (with 1 sample per pixel) is the
        primary rays' hits, in the visibility pass's layout."""
        t0 = time.perf_counter()
        dtype = _check_color_args(color_format, dtype)
        if size is not None or samples is not None or shading is not None or method is not None:
            if method is not None and method not in RENDER_METHODS:
                raise InputError("<api>", "method", f"must be one of {', '.join(RENDER_METHODS)} (got {method!r})")
            w, h = size if size is not None else (None, None)
            scene = scene.with_overrides(width=w, height=h, shading=shading, samples=samples, method=method)
        plan = (self.plans.plan if self.plans is not None else make_plan)(
            scene, self.assets, self.ctx.limits.get("max-texture-dimension-2d", 8192),
            light_cull if light_cull is not None else self.light_cull, self.cull_backfaces)
        for obj in plan.objects:
            if obj.displace is not None:
                apply_displacement(self.ctx, obj, self._displaced)
        t1 = time.perf_counter()
        self._refuse_oversized(plan, scene.source)
        if plan.method == "raytrace":
            res = self.ctx.checked(f"ray tracing a {plan.width}x{plan.height} frame",
                                   lambda: self._trace(plan, depth, visibility, color_format, dtype))
            res.plan = plan
            res.timings.update(prepare_s=t1 - t0, gpu_and_readback_s=time.perf_counter() - t1)
            self.frames += 1
            return res
        res = self.ctx.checked(f"drawing a {plan.width}x{plan.height} frame", lambda: self._draw(
            plan, depth, visibility, color_format, gpu_timing and "timestamp-query" in self.ctx.features, vertex_colors,
            dtype))
        res.plan = plan
        res.timings.update(prepare_s=t1 - t0, gpu_and_readback_s=time.perf_counter() - t1)
        self.frames += 1
        return res

    def stats(self) -> dict:
        """Cached GPU object counts (for leak checks)."""
        return dict(self.ctx.counters, mesh_buffers=len(self.resources.mesh_buffers), targets=len(self.targets),
                    bind_groups=len(self.resources.bind_groups), meshes=len(self.assets), frames=self.frames)

    # -- the frame ----------------------------------------------------------------------------------
    def _refuse_oversized(self, plan: FramePlan, source: str | None) -> None:
        """Refuse, before allocating, a frame whose targets the device cannot hold."""
        need = target_bytes(plan.width, plan.height, plan.samples)
        limit = int(self.ctx.limits.get("max-buffer-size", 1 << 30))
        if need > limit:
            raise InputError(source or "<scene>", "output",
                             f"a {plan.width}x{plan.height} frame with {plan.samples} sample(s) needs {need >> 20} MiB of "
                             f"render target; this device allows {limit >> 20} MiB (lower the size)")

    def _draw(self, plan: FramePlan, want_depth: bool, want_vis: bool, color_format=None,
              timing: bool = False, want_colors: bool = False, dtype: str = "float32") -> RenderResult:
        """Upload the frame, encode its passes (gpu/passes.py) and the colour's copy into one
        submission, read back what was asked for."""
        ctx = self.ctx
        w, h, samples = plan.width, plan.height, plan.samples
        self.resources.upload_frame(plan)
        target = self.targets.get(w, h, samples, want_vis or (want_depth and samples > 1), color_format)
        fmt = target["format"]
        encoder = ctx.device.create_command_encoder(label="wgpu-illum frame")
        stamps = self._stamps() if timing else None
        objs = self.resources.objects(plan)
        rays = self.shadow_scene if self.shadow_scene.for_plan(plan) is not None else None
        if rays is not None:
            rays.bvh.reset_unfinished()
        # the shadow rays in a compute pass over the pixels where that is exact (gpu/passes.py
        # encode_deferred_shading), else in the Phong fragment stage
        deferred = rays is not None and self.pipelines.deferred_shadows(plan)
        if deferred:
            self.targets.deferred(target, w, h, len(plan.lights))
        passes.encode_frame(encoder, self.pipelines, self.resources, plan, objs, target, stamps, rays, want_colors,
                            deferred, want_depth)
        # the colour readback's copy goes into the frame's own submission, into the target's
        # persistent staging buffer: one submission and one wait per frame, not two (measured on
        # lavapipe, bench scene: 1-light Phong at rgba32float 56 -> 52 ms, Gouraud at 8 bits 25 -> 23)
        stage = self.targets.color_stage(target, w, h)
        copy_to_stage(encoder, target["color"], stage, fmt, w, h)
        if rays is not None:
            rays.bvh.stage_unfinished(encoder)     # the cut-off counters, read by check_unfinished below
        ctx.checked("submitting the frame", lambda: ctx.queue.submit([encoder.finish()]))
        res = RenderResult(color=ctx.checked("reading back the frame", lambda: read_stage(ctx, stage, fmt, w, h, dtype)))
        if rays is not None:
            rays.check_unfinished(plan, "Phong shadow compute pass (per pixel)" if deferred else "")
        if stamps is not None:
            res.timings["gpu_ms"] = stamps.read(ctx)
        if want_depth:
            res.depth = read_texture(ctx, target["depth"], w, h, 4, np.float32, aspect="depth-only")[..., 0]
        if want_vis:
            res.visibility = read_texture(ctx, target["vis"], w, h, 16, np.uint32)
        if want_colors:
            res.vertex_colors = read_vertex_colors(ctx, objs)
        return res

    def _trace(self, plan: FramePlan, want_depth: bool, want_vis: bool, color_format, dtype: str) -> RenderResult:
        """A ray-traced frame (gpu/raytrace.py), its colour as render_frame's color_format and dtype."""
        from wgpu_illum.gpu.raytrace import trace_frame, visibility_of
        if want_depth:
            raise InputError("<api>", "depth", "a ray-traced frame has no depth buffer (method = \"raytrace\")")
        color, hits, counts = trace_frame(self, plan)
        color = _as_format(color, color_format, dtype)
        res = RenderResult(color=color, timings={"rays_per_wave": counts})
        if want_vis:
            res.visibility = visibility_of(plan, hits)
        return res

    def _stamps(self) -> passes.Timestamps:
        if self._timestamps is None:
            self._timestamps = passes.Timestamps(self.ctx)
        return self._timestamps.start()


def _as_format(color: np.ndarray, color_format: str | None, dtype: str) -> np.ndarray:
    """A float32 image as the raster path returns it from a ``color_format`` target: rgba8unorm
    quantised to k/255 (uint8 with dtype="uint8"), rgba16float rounded to half."""
    if color_format == "rgba8unorm":
        q = np.rint(np.clip(color, 0.0, 1.0) * 255.0).astype(np.uint8)
        return q if dtype == "uint8" else np.divide(q, np.float32(255.0), dtype=np.float32)
    if color_format == "rgba16float":
        h = color.astype(np.float16)
        return h if dtype == "float16" else h.astype(np.float32)
    return color


def _check_color_args(color_format: str | None, dtype) -> str:
    """render_frame's color_format and dtype checked together; the dtype's name."""
    if color_format is not None and color_format not in COLOR_FORMATS:
        raise InputError("<api>", "color_format", f"must be one of {', '.join(COLOR_FORMATS)} (got {color_format!r})")
    dtype = np.dtype(dtype).name if not isinstance(dtype, str) else dtype
    if dtype not in COLOR_DTYPES:
        raise InputError("<api>", "dtype", f"must be one of {', '.join(COLOR_DTYPES)} (got {dtype!r})")
    if COLOR_DTYPES[dtype] is not None and color_format != COLOR_DTYPES[dtype]:
        raise InputError("<api>", "dtype", f"{dtype} needs color_format={COLOR_DTYPES[dtype]!r} "
                                           f"(got {color_format!r}); float32 works with every format")
    return dtype


_default_renderer: Renderer | None = None


def render(scene: Scene | str, **kw) -> np.ndarray:
    """Render a Scene (or a scene file path) with a process-wide Renderer; (H, W, 4) float32 RGBA."""
    global _default_renderer
    if not isinstance(scene, Scene):
        from wgpu_illum.scene.files import load_scene
        scene = load_scene(scene)
    if _default_renderer is None:
        _default_renderer = Renderer()
    return _default_renderer.render(scene, **kw)
