"""``wgpu-illum bench``: speed against error, beside the peers, on one bench scene.

    python -m wgpu_illum.bench.run                      # the bench scene with the peers (< 10 min on 2 cores)
    python -m wgpu_illum.bench.run --sweep full         # every axis over its whole range (long)
    python -m wgpu_illum.bench.run --axes shading=phong,gouraud lights=1,16,256 --peers none
    python -m wgpu_illum.bench.run --axes shading=phong,auto lights=32 cull=none,1e-2 auto_error=4/255 --peers none

The bench scene (built in code, :func:`bench_scene`): 1024x1024, a sphere of 80,000 triangles on a
ground plane, one point light with radial attenuation and one spotlight.  A frame is
``Renderer.render_frame`` (render + readback into NumPy).

For each configuration (shading mode, with ``auto`` and its error budget, sphere density,
resolution, number of lights, specular model, output format, MSAA samples, specialised or
all-features pipelines, light-culling threshold, flat varyings or uniform loads in the Phong
fragment stage):

- wall time per frame: the median of ``--frames`` frames after ``--warmup`` frames, with the spread
  (min, max, quartiles) in the JSON;
- GPU time per pass, from timestamp queries (``render_frame(gpu_timing=True)``), the median of
  ``--gpu-frames`` separate frames (so the query readback is not in the wall time);
- error against the float64 twin at the same resolution (``reference.image.reshade`` of the
  frame's own visibility buffer, on at most ``--ref-budget`` pixel-lights, a seeded random subset
  of the covered pixels beyond that) and against the ground truth: a per-fragment Phong image of the
  densest sphere, rendered ``--gt-ss`` x ``--gt-ss`` times larger and box-downsampled.  Errors are
  on linear RGB clamped to [0, 1] (what a display shows; rgba8unorm clamps anyway), RMS and max
  over the covered pixels; a separate frame (with the visibility pass) gives them;
- with light culling (``render_frame(light_cull=t)``): the renderer's bound on what culling dropped
  (``cull_bound``, the max over objects of ``plan.objects[i].cull_error``), the lights culled per
  object, and the measured error against the exact (unculled) frame of the same configuration;
- with ``shading = "auto"``: the mode each object resolved to and its predicted Gouraud error;
- peak memory: the process's peak RSS (VmHWM, reset through /proc/self/clear_refs) over two frames
  of the configuration; with lavapipe the GPU's memory is the process's, so this is the frame's
  whole footprint (and everything else the process holds).

Then the peers (``peers.py``): pygfx's MeshPhongMaterial, Mesa's fixed-function GL (Gouraud) on
llvmpipe, the float64 NumPy reference, and the fill-rate floor (a constant-colour pass of the same
geometry plus the renderer's own readback, raw wgpu, below).  They are timed in one group per
comparison (:data:`PEER_GROUPS`), each in interleaved rounds, shuffled per round, so that the
machine's noise and the frame-before effects hit each comparison's contestants alike.  The ratios
against the issue's targets are printed either way.  Our 8-bit contestants hand back uint8 arrays
(``render_frame(dtype="uint8")``), as the peers do.

f16 shader arithmetic is not implemented by the renderer (``f16probe.py`` measures why): the bench
says so and does not fake it.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import itertools
import json
import math
import os
import platform
import random
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wgpu_illum.core.text import parse_size, size_argument

SHADINGS = ("flat", "gouraud", "phong")      # the plotted modes; "auto" is accepted on the shading axis too
SHADING_VALUES = SHADINGS + ("auto",)
CULL_THRESHOLDS = (1e-3, 1e-2, 3e-2)        # light_cull thresholds of the sweeps (absolute linear intensities)
AUTO_ERRORS = (1 / 255, 4 / 255, 16 / 255)  # Scene.auto_error budgets of the sweeps
MEMORY_FRAMES = 2                           # frames of each configuration under the peak-RSS probe
FORMATS = ("rgba32float", "rgba16float", "rgba8unorm")
SPECULARS = ("blinn", "phong")
# sphere (segments, rings) per density label: 2 * segments * (rings - 1) triangles
DENSITIES = {"1k": (32, 17), "4k": (64, 33), "16k": (128, 65), "80k": (200, 201), "320k": (400, 401),
             "1.3M": (800, 801)}
PLANE_DIVISIONS_80K = 32            # the ground plane's divisions per side at the 80k sphere (2048 triangles);
                                    # scaled with the square root of the sphere's triangles (see plane_divisions)
GT_MAX_SIDE = 8192                  # ground-truth supersampling is lowered to keep within this
GT_MAX_PIXELS = 2 * 4096 * 4096     # ... and this many pixels
F16_NOTE = ("f16 shader arithmetic: the renderer has no f16 pipeline variant (the f16 probe below says why); "
            "rgba16float is measured as an output format")


# ------------------------------------------------------------------------------------------------
# The bench scene and its configurations
# ------------------------------------------------------------------------------------------------

def density_segments(density: str) -> tuple[int, int]:
    """(segments, rings) of a density label ('80k') or of 'SEGxRINGS'."""
    if density in DENSITIES:
        return DENSITIES[density]
    m = re.fullmatch(r"(\d+)x(\d+)", density)
    if not m:
        raise ValueError(f"density must be one of {', '.join(DENSITIES)} or SEGMENTSxRINGS (got {density!r})")
    return int(m.group(1)), int(m.group(2))


def sphere_triangles(density: str) -> int:
    seg, rings = density_segments(density)
    return 2 * seg * (rings - 1)


def plane_divisions(density: str) -> int:
    """Ground plane divisions per side: the mesh density axis refines the ground with the sphere
    (32 x 32 quads at the 80k sphere), so that per-vertex shading of the ground improves with it."""
    return max(2, round(PLANE_DIVISIONS_80K * math.sqrt(sphere_triangles(density) / 80_000)))


def scene_triangles(density: str) -> int:
    return sphere_triangles(density) + 2 * plane_divisions(density) ** 2


def bench_scene(shading: str = "phong", density: str = "80k", size=(1024, 1024), lights: int = 2,
                specular: str = "blinn", samples: int = 1, auto_error: float | None = None):
    """The bench scene: a red plastic sphere of ``density`` on a grey ground plane (divided in
    :func:`plane_divisions` squares per side: 32 at the 80k sphere).

    lights = 1: the point light (attenuation 1 + 0.05 d + 0.02 d^2); 2: plus the spotlight (the
    bench scene); n > 2: plus n - 2 dim coloured point lights on a ring (total power kept).
    auto_error: ``Scene.auto_error``, the budget of shading = "auto" (None: the default, 1/255)."""
    from wgpu_illum.scene import model as wi
    seg, rings = density_segments(density)
    nd = plane_divisions(density)
    ls = [wi.PointLight(position=(2.5, 3.0, 2.5), color=(1.0, 0.95, 0.9), intensity=1.0,
                        attenuation=(1.0, 0.05, 0.02))]
    if lights >= 2:
        ls.append(wi.SpotLight(position=(-2.5, 3.5, 1.5), direction=(1.7, -4.3, -1.4), color=(0.45, 0.6, 1.0),
                               intensity=1.0, cutoff=22.0, exponent=8.0, attenuation=(1.0, 0.0, 0.01)))
    extra = max(lights - 2, 0)
    # graded, so that a culling threshold drops some of them and not all or none: intensities fall
    # geometrically over two decades (total 0.8) while the ring's radius grows from 3 to 6
    q = 100.0 ** (-1.0 / max(extra - 1, 1))
    total = sum(q ** j for j in range(extra))
    for i in range(extra):
        a = 2 * math.pi * (i + 0.5) / extra
        rad = 3.0 + 3.0 * i / max(extra - 1, 1)
        hue = (0.5 + 0.5 * math.cos(a), 0.5 + 0.5 * math.cos(a - 2.1), 0.5 + 0.5 * math.cos(a + 2.1))
        ls.append(wi.PointLight(position=(rad * math.cos(a), 2.0 + 0.5 * math.sin(3 * a), rad * math.sin(a)),
                                color=hue, intensity=0.8 * q ** i / total, attenuation=(1.0, 0.1, 0.02)))
    w, h = size
    return wi.Scene(
        camera=wi.Camera(eye=(0.0, 1.8, 4.6), target=(0.0, -0.35, 0.0), fov_y=45.0, near=0.1, far=50.0),
        ambient=(0.05, 0.05, 0.06),
        viewer="local",
        auto_error=auto_error,
        lights=ls,
        materials={
            "sphere": wi.Material(k_a=(0.6, 0.1, 0.08), k_d=(0.7, 0.12, 0.1), k_s=(0.6, 0.6, 0.6), n_s=64.0,
                                  specular_model=specular),
            "ground": wi.Material(k_a=(0.5, 0.5, 0.5), k_d=(0.55, 0.55, 0.55), k_s=(0.25, 0.25, 0.25), n_s=16.0,
                                  specular_model=specular),
        },
        objects=[
            wi.Object(name="sphere", material="sphere", shading=shading,
                      primitive=wi.Primitive("sphere", {"radius": 1.0, "segments": seg, "rings": rings})),
            wi.Object(name="ground", material="ground", shading=shading,
                      primitive=wi.Primitive("plane", {"size": (10.0, 10.0), "divisions": (nd, nd)}),
                      transform=wi.Transform(translate=(0.0, -1.0, 0.0))),
        ],
        output=wi.Output(width=w, height=h, samples=samples, background=(0.0, 0.0, 0.0, 1.0)),
    )


@dataclass(frozen=True)
class Config:
    shading: str = "phong"
    density: str = "80k"
    width: int = 1024
    height: int = 1024
    lights: int = 2
    specular: str = "blinn"
    format: str = "rgba32float"
    samples: int = 1
    specialise: bool = True
    cull: float | None = None           # render_frame(light_cull=...): None = exact, no culling
    auto_error: float | None = None     # Scene.auto_error of shading = "auto" (None: the default 1/255)
    # Renderer(flat_varyings=...): None = the renderer's choice (on for a CPU adapter); False reads
    # the lights and material from uniform buffers in the fragment stage
    flat_varyings: bool | None = None

    def replace(self, **kw) -> "Config":
        return dataclasses.replace(self, **kw)

    @property
    def size(self) -> tuple[int, int]:
        return self.width, self.height

    @property
    def effective_format(self) -> str:
        # the renderer resolves MSAA into rgba16float when rgba32float is asked (not resolvable on lavapipe)
        return "rgba16float" if self.samples > 1 and self.format == "rgba32float" else self.format

    def scene(self):
        return bench_scene(self.shading, self.density, self.size, self.lights, self.specular, self.samples,
                           self.auto_error)

    def name(self) -> str:
        return (f"{self.shading}/{self.density}/{self.width}x{self.height}/L{self.lights}/{self.specular}/"
                f"{self.format}/x{self.samples}" + ("" if self.specialise else "/all-features")
                + ("" if self.cull is None else f"/cull={self.cull:g}")
                + ("" if self.auto_error is None else f"/auto_error={self.auto_error:.4g}")
                + ("" if self.flat_varyings is None else f"/flat_varyings={self.flat_varyings}"))

    def label(self, base: "Config") -> str:
        """Short label: the shading mode (with auto's budget) and what differs from ``base``."""
        parts = [self.shading if self.shading != "auto" or self.auto_error is None
                 else f"auto {_fmt_budget(self.auto_error)}"]
        if self.density != base.density:
            parts.append(self.density)
        if self.size != base.size:
            parts.append(f"{self.width}x{self.height}")
        if self.lights != base.lights:
            parts.append(f"{self.lights} light{'s' if self.lights != 1 else ''}")
        if self.specular != base.specular:
            parts.append(f"spec {self.specular}")
        if self.format != base.format:
            parts.append({"rgba16float": "f16 out", "rgba8unorm": "8-bit out"}.get(self.format, self.format))
        if self.samples != base.samples:
            parts.append(f"MSAA{self.samples}")
        if not self.specialise:
            parts.append("all-features")
        if self.flat_varyings != base.flat_varyings:
            parts.append({None: "flat varyings auto", True: "flat varyings", False: "uniform loads"}[self.flat_varyings])
        if self.cull != base.cull:
            parts.append("exact" if self.cull is None else f"cull {_fmt_cull(self.cull)}")
        return " ".join(parts)

    def varied(self, base: "Config") -> str:
        """Which axis this configuration varies against base (for the plot's markers)."""
        for axis in ("cull", "samples", "format", "lights", "specular", "size", "specialise", "flat_varyings"):
            if axis == "size":
                if self.size != base.size:
                    return axis
            elif getattr(self, axis) != getattr(base, axis):
                return axis
        return "density"


def _fmt_cull(t: float) -> str:
    """A culling threshold, short: 0.01 -> '1e-2', 0.025 -> '2.5e-2', 0 -> '0'."""
    if t == 0:
        return "0"
    m, e = f"{t:.1e}".split("e")
    return f"{m.rstrip('0').rstrip('.')}e{int(e)}"


def _fmt_budget(e: float) -> str:
    """An error budget in 8-bit steps where it is one (4/255 -> '4/255'), else '2.0e-3'."""
    if e == 0:
        return "0"
    k = e * 255
    return f"{round(k):d}/255" if abs(k - round(k)) < 1e-6 and k >= 0.5 else f"{e:.1e}"


AXES = ("shading", "density", "size", "lights", "specular", "format", "samples", "specialise", "cull", "auto_error",
        "flat_varyings")


def _number(name: str, v: str, allow_fraction: bool = False) -> float | None:
    """An --axes value of cull / auto_error: 'none', a number >= 0, or (auto_error) 'K/255'."""
    if v.lower() == "none":
        return None
    try:
        if allow_fraction and "/" in v:
            num, _, den = v.partition("/")
            x = float(num) / float(den)
        else:
            x = float(v)
    except (ValueError, ZeroDivisionError):
        raise ValueError(f"--axes: {name} must be none or a number >= 0 (got {v!r})") from None
    if not (math.isfinite(x) and x >= 0):
        raise ValueError(f"--axes: {name} must be none or a finite number >= 0 (got {v!r})")
    return x


def parse_axes(items) -> dict:
    """['shading=phong,gouraud', 'lights=1,8'] -> {'shading': ['phong', 'gouraud'], 'lights': [1, 8]}."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--axes: expected AXIS=V1,V2,... (got {item!r})")
        name, _, vals = item.partition("=")
        name = name.strip()
        values = [v.strip() for v in vals.split(",") if v.strip()]
        if name not in AXES:
            raise ValueError(f"--axes: unknown axis {name!r} (axes: {', '.join(AXES)})")
        if not values:
            raise ValueError(f"--axes: {name} has no values")
        conv = []
        for v in values:
            if name == "shading" and v not in SHADING_VALUES:
                raise ValueError(f"--axes: shading must be one of {', '.join(SHADING_VALUES)} (got {v!r})")
            if name == "density":
                density_segments(v)
            if name == "size":
                v = parse_size(v)
            if name == "lights":
                v = int(v)
                if not 0 <= v <= 256:
                    raise ValueError(f"--axes: lights must be in [0, 256] (got {v})")
            if name == "specular" and v not in SPECULARS:
                raise ValueError(f"--axes: specular must be one of {', '.join(SPECULARS)} (got {v!r})")
            if name == "format" and v not in FORMATS:
                raise ValueError(f"--axes: format must be one of {', '.join(FORMATS)} (got {v!r})")
            if name == "samples":
                v = int(v)
                if v not in (1, 4):
                    raise ValueError(f"--axes: samples must be 1 or 4 (got {v})")
            if name == "specialise":
                if v.lower() not in ("true", "false", "1", "0", "yes", "no"):
                    raise ValueError(f"--axes: specialise must be true or false (got {v!r})")
                v = v.lower() in ("true", "1", "yes")
            if name == "flat_varyings":
                if v.lower() not in ("true", "false", "auto"):
                    raise ValueError(f"--axes: flat_varyings must be true, false or auto (got {v!r})")
                v = {"true": True, "false": False, "auto": None}[v.lower()]
            if name in ("cull", "auto_error"):
                v = _number(name, v, allow_fraction=name == "auto_error")
            conv.append(v)
        out[name] = conv
    return out


def product_configs(axes: dict, base: Config) -> list[Config]:
    """The product of the axes around ``base``; auto_error only applies to shading = "auto" (dropped
    elsewhere, and the duplicates this makes with it)."""
    names = list(axes)
    out = []
    for combo in itertools.product(*(axes[n] for n in names)):
        kw = {}
        for n, v in zip(names, combo):
            if n == "size":
                kw["width"], kw["height"] = v
            else:
                kw[n] = v
        cfg = base.replace(**kw)
        if cfg.shading != "auto" and cfg.auto_error is not None:
            cfg = cfg.replace(auto_error=None)
        if cfg not in out:
            out.append(cfg)
    return out


def sweep_configs(name: str, base: Config) -> list[Config]:
    """The named sweep around ``base`` (order kept, duplicates dropped)."""
    cfgs: list[Config] = []
    if name == "quick":
        cfgs = [base.replace(shading=s) for s in SHADINGS]
    elif name == "default":
        for d in ("4k", "16k", base.density, "320k"):
            cfgs += [base.replace(shading=s, density=d) for s in SHADINGS]
        cfgs += [base.replace(shading=s, samples=4) for s in SHADINGS]
        for s in ("gouraud", "phong"):
            cfgs += [base.replace(shading=s, format=f) for f in ("rgba16float", "rgba8unorm")]
            cfgs += [base.replace(shading=s, specular="phong")]
            cfgs += [base.replace(shading=s, lights=n) for n in (1, 8, 32)]
            cfgs += [base.replace(shading=s, lights=32, cull=t) for t in CULL_THRESHOLDS]
            cfgs += [base.replace(shading=s, width=w, height=w) for w in (512, 2048)]
        cfgs += [base.replace(shading="auto", auto_error=e) for e in AUTO_ERRORS]
        cfgs += [base.replace(specialise=False)]
        cfgs += [base.replace(flat_varyings=False)]
    elif name == "full":
        for d in DENSITIES:
            cfgs += [base.replace(shading=s, density=d) for s in SHADINGS]
        for s in SHADINGS:
            cfgs += [base.replace(shading=s, width=w, height=h) for w, h in ((512, 512), (2048, 2048), (3840, 2160))]
            cfgs += [base.replace(shading=s, lights=n) for n in (1, 4, 8, 16, 32, 64, 128, 256)]
            cfgs += [base.replace(shading=s, specular="phong")]
            cfgs += [base.replace(shading=s, format=f) for f in ("rgba16float", "rgba8unorm")]
            cfgs += [base.replace(shading=s, samples=4)]
            cfgs += [base.replace(shading=s, lights=1, specialise=False), base.replace(shading=s, specialise=False)]
        cfgs += [base.replace(shading="phong", lights=n, flat_varyings=False) for n in (1, 2, 4)]
        cfgs += [base.replace(shading="phong", lights=n, cull=t) for n in (32, 64, 256) for t in CULL_THRESHOLDS]
        cfgs += [base.replace(shading="auto", auto_error=e) for e in AUTO_ERRORS]
    else:
        raise ValueError(f"unknown sweep {name!r}")
    seen, out = set(), []
    for c in cfgs:
        if c not in seen:
            seen.add(c)
            out.append(c)
    return out


# ------------------------------------------------------------------------------------------------
# Statistics and the Pareto front
# ------------------------------------------------------------------------------------------------

def summarize(ms) -> dict:
    """Median, min, max, quartiles and count of a list of milliseconds."""
    a = np.asarray(ms, dtype=np.float64)
    if a.size == 0:
        return {"median": None, "min": None, "max": None, "q1": None, "q3": None, "n": 0, "samples": []}
    q1, med, q3 = np.percentile(a, [25, 50, 75])
    return {"median": float(med), "min": float(a.min()), "max": float(a.max()), "q1": float(q1), "q3": float(q3),
            "n": int(a.size), "samples": [round(float(x), 3) for x in a]}


def pareto_front(points) -> list[bool]:
    """For (x, y) points, both to be minimised: True where no other point is at least as good in
    both and strictly better in one.  Points with a None/NaN/inf coordinate are never on it;
    duplicates of a front point are all on it."""
    pts = []
    for p in points:
        ok = p is not None and len(p) == 2 and all(v is not None and np.isfinite(v) for v in p)
        pts.append((float(p[0]), float(p[1])) if ok else None)
    out = []
    for i, p in enumerate(pts):
        if p is None:
            out.append(False)
            continue
        dominated = any(q is not None and q[0] <= p[0] and q[1] <= p[1] and (q[0] < p[0] or q[1] < p[1])
                        for j, q in enumerate(pts) if j != i)
        out.append(not dominated)
    return out


def head_to_head(contestants: dict, rounds: int, warmup: int, progress=None, seed: int = 0,
                 settle: int = 1, on_result=None) -> dict:
    """Interleaved timing: every round times one frame of every contestant, so that slow phases of
    a noisy machine hit all alike, in an order shuffled per round (seeded).  Each timed frame
    follows ``settle`` untimed frames of the same contestant: a frame's time depends on the frame
    before it (caches, the JIT code and the buffers of another renderer or driver; on lavapipe the
    same Phong frame measured 49 ms right after a Gouraud frame and 54 ms right after itself, in
    one fixed-order run), so what is timed is the steady state a renderer reused across frames
    sees, not the cost of switching.  Returns name -> list of wall ms; ``on_result(name, value)`` gets what each timed
    call returned."""
    for name, fn in contestants.items():
        for _ in range(warmup):
            fn()
    gc.collect()
    out = {n: [] for n in contestants}
    rng = random.Random(seed)
    order = list(contestants)
    for r in range(rounds):
        rng.shuffle(order)
        for name in order:
            fn = contestants[name]
            for _ in range(settle):
                fn()
            t0 = time.perf_counter()
            value = fn()
            out[name].append(1e3 * (time.perf_counter() - t0))
            if on_result is not None:
                on_result(name, value)
        if progress:
            progress(f"  round {r + 1}/{rounds}: " + ", ".join(f"{n} {v[-1]:.0f}" for n, v in out.items()) + " ms")
    return out


# ------------------------------------------------------------------------------------------------
# The fill-rate floor: a constant-colour pass of the same geometry, plus readback (raw wgpu)
# ------------------------------------------------------------------------------------------------

FLOOR_WGSL = """
struct U { mvp: mat4x4f, color: vec4f }
@group(0) @binding(0) var<uniform> u: U;

@vertex
fn vs_main(@location(0) p: vec3f) -> @builtin(position) vec4f {
    return u.mvp * vec4f(p, 1.0);
}

@fragment
fn fs_main() -> @location(0) vec4f {
    return u.color;
}
"""


class FillFloor:
    """The cheapest frame of the same geometry: depth-tested, constant colour, the same target
    format and the same readback into NumPy as the renderer.  Vertex + index buffers (the
    conventional fast path), one uniform (MVP, colour) per object, front to back."""

    def __init__(self, ctx, scene, color_format: str = "rgba32float"):
        from wgpu_illum.plan.assets import AssetCache
        from wgpu_illum.plan.frame import make_plan
        from wgpu_illum.gpu.readback import stage_buffer
        self.ctx = ctx
        wgpu = ctx.wgpu
        device = ctx.device
        plan = make_plan(scene, AssetCache())
        self.w, self.h = plan.width, plan.height
        self.format = color_format
        module = device.create_shader_module(code=FLOOR_WGSL, label="fill floor")

        def pipeline(cull):
            return device.create_render_pipeline(
                layout="auto",
                vertex={"module": module, "entry_point": "vs_main",
                        "buffers": [{"array_stride": 12, "step_mode": "vertex",
                                     "attributes": [{"format": "float32x3", "offset": 0, "shader_location": 0}]}]},
                primitive={"topology": "triangle-list", "cull_mode": "back" if cull else "none", "front_face": "ccw"},
                depth_stencil={"format": "depth32float", "depth_write_enabled": True, "depth_compare": "less"},
                multisample={"count": 1},
                fragment={"module": module, "entry_point": "fs_main", "targets": [{"format": color_format}]},
            )
        # the same faces as the renderer draws: back faces culled where it culls them (plan.cull_back)
        self.pipelines = {False: pipeline(False), True: pipeline(True)}
        B = wgpu.BufferUsage
        self.draws = []
        for obj in sorted(plan.objects, key=lambda o: -o.model_view[2, 3]):
            mvp = (plan.projection @ obj.model_view).astype(np.float32)
            u = np.zeros(20, np.float32)
            u[:16] = mvp.T.ravel()                      # column-major for WGSL
            u[16:] = (0.5, 0.5, 0.5, 1.0)
            ubuf = device.create_buffer_with_data(data=u.tobytes(), usage=B.UNIFORM)
            vbuf = device.create_buffer_with_data(data=np.ascontiguousarray(obj.mesh.positions, np.float32).tobytes(),
                                                  usage=B.VERTEX)
            ibuf = device.create_buffer_with_data(data=np.ascontiguousarray(obj.mesh.faces, np.uint32).tobytes(),
                                                  usage=B.INDEX)
            pipe = self.pipelines[bool(obj.cull_back)]
            bg = device.create_bind_group(layout=pipe.get_bind_group_layout(0),
                                          entries=[{"binding": 0, "resource": {"buffer": ubuf}}])
            self.draws.append((pipe, vbuf, ibuf, int(obj.mesh.faces.size), bg))
        T = wgpu.TextureUsage
        self.color = device.create_texture(size=(self.w, self.h, 1), format=color_format,
                                           usage=T.RENDER_ATTACHMENT | T.COPY_SRC)
        self.stage = stage_buffer(ctx, color_format, self.w, self.h)    # the renderer's readback path
        self.depth = device.create_texture(size=(self.w, self.h, 1), format="depth32float", usage=T.RENDER_ATTACHMENT)
        self.query = None
        if "timestamp-query" in ctx.features:
            self.query = (device.create_query_set(type="timestamp", count=2),
                          device.create_buffer(size=16, usage=B.QUERY_RESOLVE | B.COPY_SRC))

    def frame(self, gpu_timing: bool = False, dtype: str = "float32"):
        """One frame: (image as ``dtype``, as Renderer.render_frame(dtype=), GPU ms or None)."""
        from wgpu_illum.gpu.readback import copy_to_stage, read_stage
        device, queue = self.ctx.device, self.ctx.queue
        enc = device.create_command_encoder(label="fill floor")
        ts = None
        if gpu_timing and self.query is not None:
            ts = {"query_set": self.query[0], "beginning_of_pass_write_index": 0, "end_of_pass_write_index": 1}
        rp = enc.begin_render_pass(
            color_attachments=[{"view": self.color.create_view(), "clear_value": (0, 0, 0, 1), "load_op": "clear",
                                "store_op": "store"}],
            depth_stencil_attachment={"view": self.depth.create_view(), "depth_clear_value": 1.0,
                                      "depth_load_op": "clear", "depth_store_op": "store"},
            timestamp_writes=ts)
        for pipe, vbuf, ibuf, n, bg in self.draws:
            rp.set_pipeline(pipe)
            rp.set_bind_group(0, bg)
            rp.set_vertex_buffer(0, vbuf)
            rp.set_index_buffer(ibuf, "uint32")
            rp.draw_indexed(n)
        rp.end()
        if ts is not None:
            enc.resolve_query_set(self.query[0], 0, 2, self.query[1], 0)
        copy_to_stage(enc, self.color, self.stage, self.format, self.w, self.h)
        queue.submit([enc.finish()])
        img = read_stage(self.ctx, self.stage, self.format, self.w, self.h, dtype)
        gpu_ms = None
        if ts is not None:
            t = np.frombuffer(queue.read_buffer(self.query[1], 0, 16), dtype=np.uint64)
            gpu_ms = float(t[1] - t[0]) * 1e-6
        return img, gpu_ms


# ------------------------------------------------------------------------------------------------
# Errors
# ------------------------------------------------------------------------------------------------

def _clamp01(x):
    return np.clip(x, 0.0, 1.0)


def _err(a, b):
    d = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    if d.size == 0:
        return {"rms": None, "max": None, "pixels": 0}
    return {"rms": float(np.sqrt(np.mean(d * d))), "max": float(np.abs(d).max()), "pixels": int(d.shape[0])}


class GroundTruth:
    """Per-fragment Phong of the densest sphere, k x k supersampled and box-downsampled; cached by
    (size, lights, specular model)."""

    def __init__(self, renderer, density: str, ss: int, progress=None):
        self.renderer = renderer
        self.density = density
        self.ss = ss
        self.progress = progress
        self._cache = {}

    def factor(self, w: int, h: int) -> int:
        k = max(1, self.ss)
        while k > 1 and (k * max(w, h) > GT_MAX_SIDE or k * k * w * h > GT_MAX_PIXELS):
            k -= 1
        return k

    def get(self, cfg: Config):
        key = (cfg.width, cfg.height, cfg.lights, cfg.specular)
        if key not in self._cache:
            w, h = cfg.size
            k = self.factor(w, h)
            t0 = time.perf_counter()
            scene = bench_scene("phong", self.density, (k * w, k * h), cfg.lights, cfg.specular, 1)
            res = self.renderer.render_frame(scene, depth=True, color_format="rgba32float")
            col = res.color[..., :3].reshape(h, k, w, k, 3).mean(axis=(1, 3), dtype=np.float64)
            cov = (res.depth < 1.0).reshape(h, k, w, k).any(axis=(1, 3))
            del res
            secs = time.perf_counter() - t0
            self._cache[key] = {"color": _clamp01(col), "covered": cov, "ss": k, "seconds": secs,
                                "density": self.density, "triangles": sphere_triangles(self.density)}
            if self.progress:
                self.progress(f"  ground truth {w}x{h} L{cfg.lights} {cfg.specular}: phong {self.density}, "
                              f"{k}x{k} supersampled ({k * w}x{k * h}) in {secs:.1f} s")
        return self._cache[key]


def error_vs_gt(color, covered, gt) -> dict:
    mask = covered | gt["covered"]
    e = _err(_clamp01(color[..., :3][mask]), gt["color"][mask])
    e["ss"] = gt["ss"]
    return e


def error_vs_reference(res, cfg: Config, budget: int, rng) -> dict:
    """Error of a frame (rendered with visibility=True) against the float64 twin, on at most
    ``budget`` pixel-lights (a random subset of the covered pixels; under MSAA without the
    face/object edges, where the single-sample visibility does not describe the resolved pixel).
    The twin shades every light, so under light culling this error includes what culling dropped."""
    from wgpu_illum.bench.peers import numpy_reference
    from wgpu_illum.reference.image import edge_mask
    vis = res.visibility
    sel = vis[..., 0] > 0
    n_covered = int(sel.sum())
    if cfg.samples > 1:
        sel &= ~edge_mask(vis)
    idx = np.flatnonzero(sel)
    m = max(1000, budget // max(cfg.lights, 1))
    if idx.size > m:
        idx = np.sort(rng.choice(idx, m, replace=False))
        sel = np.zeros(sel.shape, bool)
        sel.flat[idx] = True
    vis2 = vis.copy()
    vis2[..., 0][~sel] = 0
    ref, bound, _, secs = numpy_reference(res.plan, vis2)
    c = res.color[..., :3][sel].astype(np.float64)
    r = ref[sel]
    e = _err(_clamp01(c), _clamp01(r))
    e.update(covered=n_covered, seconds=secs, sampled=bool(idx.size < n_covered))
    if cfg.effective_format == "rgba32float" and idx.size:
        # the twin shades every light: under culling, what the culled lights could add joins the bound
        b = bound[sel] + max((float(ob.cull_error) for ob in res.plan.objects), default=0.0)
        e["max_err_over_bound"] = float((np.abs(c - r) / np.maximum(b, 1e-300)).max())
    return e


# ------------------------------------------------------------------------------------------------
# Peak memory
# ------------------------------------------------------------------------------------------------

def _proc_status_kib(field: str) -> int | None:
    """A 'VmXXX:  1234 kB' line of /proc/self/status, in KiB (None where there is none)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return None


def reset_peak_rss() -> bool:
    """Reset the process's peak RSS (VmHWM) to its current RSS: '5' into /proc/self/clear_refs
    (Linux).  False where that file is not writable (then only the process's peak is known)."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        return False
    return _proc_status_kib("VmHWM") is not None


def rss_mib() -> float | None:
    """The current RSS in MiB (None off Linux)."""
    k = _proc_status_kib("VmRSS")
    return None if k is None else k / 1024


def peak_rss_mib(resettable: bool) -> float:
    """The peak RSS in MiB: VmHWM (since the last reset_peak_rss) where ``resettable``, else the
    process's peak since it started (getrusage ru_maxrss: KiB on Linux, bytes on macOS)."""
    if resettable:
        k = _proc_status_kib("VmHWM")
        if k is not None:
            return k / 1024
    import resource
    m = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return m / (1024 * 1024) if sys.platform == "darwin" else m / 1024


PEAK_RSS_RESET = f"VmHWM reset through /proc/self/clear_refs: peak RSS during {MEMORY_FRAMES} frames of this configuration"
PEAK_RSS_PROCESS = "process peak, not resettable (getrusage ru_maxrss since the process started)"


# ------------------------------------------------------------------------------------------------
# The run
# ------------------------------------------------------------------------------------------------

class Bench:
    """One device, and one Renderer per (specialise, size, samples, format): a Renderer keeps the
    render targets of one size and format only, so configurations timed in interleaved rounds each
    keep theirs (no re-allocation inside a timed frame)."""

    def __init__(self, opts, log):
        from wgpu_illum.gpu.context import Context
        from wgpu_illum.gpu.renderer import Renderer
        self.opts = opts
        self.log = log
        self.ctx = Context.default()
        self._renderers = {}
        self._Renderer = Renderer
        self._scenes = {}
        self.rng = np.random.default_rng(opts.seed)

    def renderer(self, specialise: bool = True, key=None, flat_varyings: bool | None = None):
        k = (specialise, flat_varyings, key)
        if k not in self._renderers:
            self._renderers[k] = self._Renderer(self.ctx, specialise=specialise, flat_varyings=flat_varyings)
        return self._renderers[k]

    def renderer_for(self, cfg: Config):
        return self.renderer(cfg.specialise, (cfg.size, cfg.samples, cfg.format), cfg.flat_varyings)

    def scene(self, cfg: Config):
        if cfg not in self._scenes:
            self._scenes[cfg] = cfg.scene()
        return self._scenes[cfg]

    def frame_fn(self, cfg: Config, dtype: str = "float32"):
        """One frame of ``cfg``: render + readback into NumPy, as ``dtype`` (render_frame(dtype=))."""
        r = self.renderer_for(cfg)
        scene = self.scene(cfg)
        fmt, cull = cfg.format, cfg.cull
        return lambda: r.render_frame(scene, color_format=fmt, light_cull=cull, dtype=dtype)

    def time_all(self, cfgs, frames: int, warmup: int) -> dict:
        """Wall ms per configuration, in interleaved rounds (one timed frame of each per round, in a
        shuffled order, after one untimed frame of the same configuration: see head_to_head), so
        that the machine's slow and fast phases spread over all of them."""
        fns = {cfg: self.frame_fn(cfg) for cfg in cfgs}
        t0 = time.perf_counter()
        for cfg, fn in fns.items():
            for _ in range(warmup):
                fn()
        self.log(f"warm-up: {warmup} frame(s) of each of {len(cfgs)} configurations in {time.perf_counter() - t0:.1f} s")
        out = {cfg: [] for cfg in cfgs}
        prep = {cfg: [] for cfg in cfgs}
        rng = random.Random(self.opts.seed)      # each round in a new order (see head_to_head)
        order = list(cfgs)
        for r in range(frames):
            t1 = time.perf_counter()
            gc.collect()
            rng.shuffle(order)
            for cfg in order:
                fn = fns[cfg]
                fn()                              # settle: time the frame after one of its own
                t = time.perf_counter()
                res = fn()
                out[cfg].append(1e3 * (time.perf_counter() - t))
                prep[cfg].append(1e3 * res.timings.get("prepare_s", float("nan")))
            self.log(f"timing round {r + 1}/{frames}: one frame of each configuration, {time.perf_counter() - t1:.1f} s")
        return {cfg: (out[cfg], prep[cfg]) for cfg in cfgs}

    def details(self, cfg: Config, ms, prep, gt: GroundTruth, errors: bool = True) -> dict:
        """The record of one configuration: its wall times, then GPU times and errors from separate frames."""
        o = self.opts
        r = self.renderer_for(cfg)
        scene = self.scene(cfg)
        t0 = time.perf_counter()
        rec = {"name": cfg.name(), "config": dataclasses.asdict(cfg), "effective_format": cfg.effective_format,
               "sphere_triangles": sphere_triangles(cfg.density), "triangles": scene_triangles(cfg.density),
               "wall_ms": summarize(ms), "prepare_ms": float(np.nanmedian(prep)) if prep else None}
        # peak memory over this configuration's frames alone (the timed ones were interleaved)
        gc.collect()
        before = rss_mib()
        resettable = reset_peak_rss()
        res = None
        for _ in range(MEMORY_FRAMES):
            res = r.render_frame(scene, color_format=cfg.format, light_cull=cfg.cull)
        rec["peak_rss_mib"] = peak_rss_mib(resettable)
        rec["rss_before_mib"] = before
        rec["peak_rss_kind"] = PEAK_RSS_RESET if resettable else PEAK_RSS_PROCESS
        # what the plan made of it: the modes auto chose, the lights culled and the bound on what they add
        objs = [{"name": ob.name, "shading": ob.shading, "auto_predicted": ob.auto_predicted,
                 "culled": len(ob.culled), "cull_error": float(ob.cull_error)} for ob in res.plan.objects]
        rec["objects"] = objs
        rec["shadings"] = [ob["shading"] for ob in objs]
        rec["auto_predicted"] = [ob["auto_predicted"] for ob in objs]
        rec["culled"] = [ob["culled"] for ob in objs]
        rec["cull_bound"] = max((ob["cull_error"] for ob in objs), default=0.0) if cfg.cull is not None else None
        del res
        gpu = []
        for _ in range(o.gpu_frames):
            res = r.render_frame(scene, color_format=cfg.format, gpu_timing=True, light_cull=cfg.cull)
            if "gpu_ms" in res.timings:
                gpu.append(res.timings["gpu_ms"])
        if gpu:
            passes = sorted({k for g in gpu for k in g})
            rec["gpu_ms"] = {"total": float(np.median([sum(g.values()) for g in gpu])),
                             "per_pass": {k: float(np.median([g.get(k, 0.0) for g in gpu])) for k in passes},
                             "n": len(gpu)}
        else:
            rec["gpu_ms"] = None
        if errors:
            res = r.render_frame(scene, color_format=cfg.format, visibility=True, light_cull=cfg.cull)
            rec["err_ref"] = error_vs_reference(res, cfg, o.ref_budget, self.rng)
            cov = res.visibility[..., 0] > 0
            rec["err_gt"] = error_vs_gt(res.color, cov, gt.get(cfg))
            if cfg.cull is not None:
                # what culling changed: against the exact frame of this configuration (linear, unclamped,
                # same format), to set beside cull_bound
                exact = r.render_frame(scene, color_format=cfg.format, light_cull=None)
                rec["err_exact"] = _err(res.color[..., :3][cov], exact.color[..., :3][cov])
                del exact
            del res
        rec["seconds"] = time.perf_counter() - t0
        return rec


def _fmt_e(x, width=8):
    return f"{'-':>{width}}" if x is None else f"{x:{width}.1e}"


def _fmt_ms(x, width=8):
    return f"{'-':>{width}}" if x is None else (f"{x:{width}.1f}" if x < 1000 else f"{x:{width}.0f}")


def record_label(rec: dict, base: Config) -> str:
    """A record's label: the configuration's, and for shading = "auto" the modes its objects got
    ('auto 4/255->gouraud,phong')."""
    c = Config(**rec["config"])
    lab = c.label(base)
    if c.shading == "auto" and rec.get("shadings"):
        lab += "->" + ",".join(rec["shadings"])
    return lab


def _fmt_mib(x, width=6):
    return f"{'-':>{width}}" if x is None else f"{x:{width}.0f}"


def format_table(records, base: Config) -> str:
    head = (f"{'configuration':42} {'tris':>6} {'size':>9} {'L':>3} {'spec':5} {'format':11} {'AA':>2} | "
            f"{'wall ms':>8} {'min-max':>15} {'GPU ms':>8} {'peak MiB':>8} | {'ref RMS':>8} {'ref max':>8} | "
            f"{'GT RMS':>8} {'GT max':>8} | {'culled':>7} {'cull bd':>8} {'vs exact':>8} | P")
    lines = [head, "-" * len(head)]
    for rec in records:
        c = Config(**rec["config"])
        culled = "-" if c.cull is None or not rec.get("culled") else ",".join(str(n) for n in rec["culled"])
        w = rec["wall_ms"]
        g = rec.get("gpu_ms") or {}
        er, eg = rec.get("err_ref") or {}, rec.get("err_gt") or {}
        spread = f"{w['min']:.0f}-{w['max']:.0f}" if w["n"] else "-"
        tris = rec["sphere_triangles"]
        tris_s = f"{tris / 1e6:.1f}M" if tris >= 1e6 else f"{tris / 1e3:.0f}k"
        lines.append(
            f"{record_label(rec, base)[:42]:42} {tris_s:>6} {f'{c.width}x{c.height}':>9} {c.lights:3d} {c.specular:5} "
            f"{c.effective_format:11} {c.samples:2d} | {_fmt_ms(w['median'])} {spread:>15} {_fmt_ms(g.get('total'))} "
            f"{_fmt_mib(rec.get('peak_rss_mib'), 8)} | "
            f"{_fmt_e(er.get('rms'))} {_fmt_e(er.get('max'))} | {_fmt_e(eg.get('rms'))} {_fmt_e(eg.get('max'))} | "
            f"{culled[:7]:>7} {_fmt_e(rec.get('cull_bound'))} {_fmt_e((rec.get('err_exact') or {}).get('max'))} | "
            f"{'*' if rec.get('pareto') else ''}")
    return "\n".join(lines)


def _ratio_line(what, ours_name, ours, peer_name, peer, target, better="faster"):
    if ours is None or peer is None:
        return f"{what}: not measured ({ours_name if ours is None else peer_name} missing)", None
    ratio = peer / ours
    met = ratio >= target
    return (f"{what}: {ours_name} {ours:.1f} ms vs {peer_name} {peer:.1f} ms (medians) -> "
            f"{ratio:.2f}x {'faster' if ratio >= 1 else 'slower (' + f'{1 / ratio:.2f}x' + ')'}; "
            f"target >= {target}x: {'met' if met else 'MISSED'}", ratio)


# The head-to-head runs in groups, one per comparison the issue names: each ratio's contestants
# are interleaved with each other (shuffled rounds) and with nothing else, so that an unrelated
# heavy frame (pygfx: 150 ms, its own device) cannot land before one member more often than the
# other.  A choice of method more than a measured correction: Mesa GL's median was 32 ms in the
# mixed group and 23-29 ms in Gouraud-only runs, but those were different runs, and GL's frame
# ranged 23-47 ms over the session.
PEER_GROUPS = {
    "Phong vs pygfx": ("ours phong 8-bit", "ours phong", "ours phong 8-bit, uniform loads", "pygfx"),
    "Gouraud vs Mesa GL": ("ours gouraud 8-bit", "ours gouraud 8-bit as float32", "ours gouraud", "Mesa GL",
                           "Mesa GL (cull)"),
    "1-light Phong vs the floor": ("ours phong 1 light", "fill floor"),
    # the same specialised frame again, timed beside the all-features one (one group per ratio)
    "specialisation": ("ours phong 1 light specialised", "ours phong 1 light all-features"),
}


# our 8-bit contestants timed with the frame delivered as float32 (k/255), informative
FLOAT32_DELIVERY = {"ours gouraud 8-bit as float32"}


def run_peers(bench: Bench, base: Config, which: set, gt: GroundTruth, log, errors: bool = True) -> dict:
    """Head-to-head timing of ours against the peers on the bench scene, interleaved rounds."""
    from wgpu_illum.bench import peers
    o = bench.opts
    out = {"contestants": {}, "unavailable": {}, "errors": {}, "images": {}}
    ours = {
        "ours phong": base.replace(shading="phong"),
        "ours gouraud": base.replace(shading="gouraud"),
        # the peers read back 8 bits per channel into a uint8 array: the same readback and the same
        # delivery (render_frame(dtype="uint8")), for like-for-like ratios
        "ours phong 8-bit": base.replace(shading="phong", format="rgba8unorm"),
        # ... without the flat varyings that carry lights and material to the fragment stage on a
        # CPU adapter (Renderer(flat_varyings=False)), informative
        "ours phong 8-bit, uniform loads": base.replace(shading="phong", format="rgba8unorm", flat_varyings=False),
        "ours gouraud 8-bit": base.replace(shading="gouraud", format="rgba8unorm"),
        # ... and the same frames delivered as float32 (k/255), informative
        "ours gouraud 8-bit as float32": base.replace(shading="gouraud", format="rgba8unorm"),
        "ours phong 1 light": base.replace(shading="phong", lights=1),
        "ours phong 1 light specialised": base.replace(shading="phong", lights=1),
        "ours phong 1 light all-features": base.replace(shading="phong", lights=1, specialise=False),
    }
    contestants = {}
    meta = {}
    for name, cfg in ours.items():
        # 8-bit frames come back as uint8, as the peers' do, except the one timed as float32 on purpose
        dtype = "uint8" if cfg.format == "rgba8unorm" and name not in FLOAT32_DELIVERY else "float32"
        contestants[name] = bench.frame_fn(cfg, dtype)
        meta[name] = {"config": dataclasses.asdict(cfg), "dtype": dtype}
    floor = None
    if "floor" in which:
        floor = FillFloor(bench.ctx, base.scene(), base.format)
        contestants["fill floor"] = lambda: floor.frame()
        meta["fill floor"] = {"what": f"constant colour, same geometry, depth-tested, {base.format}, + readback"}
    scene_phong = bench.scene(base.replace(shading="phong"))
    scene_gouraud = bench.scene(base.replace(shading="gouraud"))
    peer_objs = {}
    side = {}      # informative contestants, timed apart (briefly) after the interleaved rounds
    if "pygfx" in which:
        for key, kw in (("pygfx", {"pixel_scale": 1, "ppaa": "none"}), ("pygfx (defaults)", {"pixel_scale": 2, "ppaa": "default"})):
            try:
                p = peers.PygfxPeer(scene_phong, **kw)
                peer_objs[key] = p
                (contestants if key == "pygfx" else side)[key] = p.frame
                meta[key] = {"settings": p.settings, "adapter": p.adapter,
                             "what": "MeshPhongMaterial, PointLight + SpotLight, offscreen, draw + readback (uint8)"}
            except peers.PeerUnavailable as e:
                out["unavailable"][key] = str(e)
                log(f"peer {key}: unavailable - {e}")
                break
            except Exception as e:   # noqa: BLE001 - a broken peer must not stop the bench
                out["unavailable"][key] = f"failed: {type(e).__name__}: {e}"
                log(f"peer {key}: failed - {type(e).__name__}: {e}")
                break
    if "gl" in which:
        try:
            p = peers.MesaGLPeer(scene_gouraud)
            peer_objs["Mesa GL"] = p
            contestants["Mesa GL"] = p.frame
            meta["Mesa GL"] = {"renderer": p.renderer_name, "version": p.version,
                               "what": "fixed-function glLight/glMaterial, GL_SMOOTH, client vertex arrays, glReadPixels (uint8)"}
            pc = peers.MesaGLPeer(scene_gouraud, cull_faces=True)    # its own context: GL_CULL_FACE as we cull
            peer_objs["Mesa GL (cull)"] = pc
            contestants["Mesa GL (cull)"] = pc.frame
            meta["Mesa GL (cull)"] = dict(meta["Mesa GL"], what=meta["Mesa GL"]["what"] + ", GL_CULL_FACE on the "
                                          "objects we cull (the same triangles drawn)")
        except peers.PeerUnavailable as e:
            out["unavailable"]["Mesa GL"] = str(e)
            log(f"peer Mesa GL: unavailable - {e}")
        except Exception as e:   # noqa: BLE001
            out["unavailable"]["Mesa GL"] = f"failed: {type(e).__name__}: {e}"
            log(f"peer Mesa GL: failed - {type(e).__name__}: {e}")
    times = {}
    for group, names in PEER_GROUPS.items():
        members = {n: contestants[n] for n in names if n in contestants}
        if not members:
            continue
        log(f"head to head, {group}: {', '.join(members)}; {o.rounds} interleaved rounds after {o.warmup} warm-up")
        times.update(head_to_head(members, o.rounds, o.warmup, progress=log if o.verbose else None, seed=o.seed))
        for n in members:
            meta.setdefault(n, {})["group"] = group
    for name, fn in side.items():
        n = min(3, o.rounds)
        log(f"{name}: {n} frames after 1 warm-up (informative, not interleaved)")
        times[name] = head_to_head({name: fn}, n, min(1, o.warmup), settle=0)[name]
    for name, ms in times.items():
        out["contestants"][name] = dict(meta.get(name, {}), wall_ms=summarize(ms))
    if floor is not None and "timestamp-query" in bench.ctx.features:
        g = [floor.frame(gpu_timing=True)[1] for _ in range(o.gpu_frames)]
        out["contestants"]["fill floor"]["gpu_ms"] = float(np.median(g))

    # images and errors of the peers whose model is ours
    gt_base = gt.get(base) if errors else None
    if errors and "Mesa GL" in peer_objs:
        gl_img = peer_objs["Mesa GL"].frame().astype(np.float32) / np.float32(255)
        res = bench.renderer_for(base.replace(shading="gouraud")).render_frame(scene_gouraud, visibility=True)
        cov = res.visibility[..., 0] > 0
        out["errors"]["Mesa GL"] = {"vs_gt": error_vs_gt(gl_img, cov, gt_base),
                                    "vs_ours_gouraud": _err(gl_img[..., :3][cov], _clamp01(res.color[..., :3][cov]))}
        out["images"]["Mesa GL (Gouraud)"] = gl_img[..., :3]
        out["images"]["ours Gouraud"] = _clamp01(res.color[..., :3])
    if errors and "pygfx" in peer_objs:
        out["images"]["pygfx (its own light model)"] = peer_objs["pygfx"].frame()[..., :3]
    if errors and "numpy" in which:
        res = bench.renderer_for(base.replace(shading="phong")).render_frame(scene_phong, visibility=True)
        ref, bound, cov, secs = peers.numpy_reference(res.plan, res.visibility)
        c = res.color[..., :3].astype(np.float64)
        out["contestants"]["NumPy float64 reference"] = {
            "what": "reference.image.reshade of the visibility buffer (phong, every covered pixel), 1 run",
            "wall_ms": summarize([1e3 * secs]), "pixels": int(cov.sum())}
        out["errors"]["NumPy float64 reference"] = {"vs_gt": error_vs_gt(ref, cov, gt_base),
                                                    "ours_phong_vs_it": _err(_clamp01(c[cov]), _clamp01(ref[cov]))}
        out["images"]["ours Phong"] = _clamp01(c)
        out["images"]["ground truth (Phong, SS)"] = gt_base["color"]
    for p in peer_objs.values():
        p.close()
    return out


def peer_ratios(peer_out: dict) -> tuple[list, dict]:
    c = peer_out["contestants"]

    def med(name):
        return c[name]["wall_ms"]["median"] if name in c and c[name]["wall_ms"]["n"] else None

    lines, ratios = [], {}
    s, r = _ratio_line("Phong vs pygfx (same pixel count, both 8-bit readback into uint8)", "ours phong 8-bit",
                       med("ours phong 8-bit"), "pygfx", med("pygfx"), 3.0)
    lines.append(s)
    ratios["phong_vs_pygfx"] = r
    s, r = _ratio_line("Phong vs pygfx, ours reading back rgba32float", "ours phong", med("ours phong"), "pygfx",
                       med("pygfx"), 3.0)
    lines.append(s)
    ratios["phong_vs_pygfx_f32"] = r
    if med("ours phong 8-bit, uniform loads") is not None:
        s, r = _ratio_line("Phong vs pygfx, ours without flat varyings (uniform loads per fragment)",
                           "ours phong 8-bit, uniform loads", med("ours phong 8-bit, uniform loads"), "pygfx",
                           med("pygfx"), 3.0)
        lines.append(s + "  [informative]")
        ratios["phong_vs_pygfx_uniform_loads"] = r
    if med("pygfx (defaults)") is not None:
        s, r = _ratio_line("Phong vs pygfx defaults (2x2 SSAA + DDAA)", "ours phong", med("ours phong"),
                           "pygfx (defaults)", med("pygfx (defaults)"), 3.0)
        lines.append(s + "  [informative: pygfx shades 4x the pixels]")
        ratios["phong_vs_pygfx_defaults"] = r
    s, r = _ratio_line("Gouraud vs Mesa GL fixed-function", "ours gouraud", med("ours gouraud"), "Mesa GL",
                       med("Mesa GL"), 1.5)
    lines.append(s + "  [ours reads back rgba32float, 4x GL's bytes]")
    ratios["gouraud_vs_mesa_gl_f32"] = r
    s, r = _ratio_line("Gouraud vs Mesa GL, both 8-bit readback into uint8", "ours gouraud 8-bit",
                       med("ours gouraud 8-bit"), "Mesa GL", med("Mesa GL"), 1.5)
    lines.append(s)
    ratios["gouraud_vs_mesa_gl"] = r
    if med("ours gouraud 8-bit as float32") is not None:
        s, r = _ratio_line("Gouraud vs Mesa GL, ours 8-bit delivered as float32", "ours gouraud 8-bit as float32",
                           med("ours gouraud 8-bit as float32"), "Mesa GL", med("Mesa GL"), 1.5)
        lines.append(s + "  [informative: GL's frame stays uint8]")
        ratios["gouraud_vs_mesa_gl_8bit_float32"] = r
    if med("Mesa GL (cull)") is not None:
        s, r = _ratio_line("Gouraud vs Mesa GL with GL_CULL_FACE (the same triangles), 8-bit", "ours gouraud 8-bit",
                           med("ours gouraud 8-bit"), "Mesa GL (cull)", med("Mesa GL (cull)"), 1.5)
        lines.append(s + "  [informative: GL culls nothing unless asked]")
        ratios["gouraud_vs_mesa_gl_cull"] = r
    ours1, fl = med("ours phong 1 light"), med("fill floor")
    if ours1 is not None and fl is not None:
        q = ours1 / fl
        lines.append(f"1-light Phong vs fill-rate floor (constant colour + readback): {ours1:.1f} ms vs {fl:.1f} ms "
                     f"-> {q:.2f}x the floor; target <= 2x: {'met' if q <= 2 else 'MISSED'}")
        ratios["phong1_over_fill_floor"] = q
    else:
        lines.append("1-light Phong vs fill-rate floor: not measured")
        ratios["phong1_over_fill_floor"] = None
    spec, allf = med("ours phong 1 light specialised"), med("ours phong 1 light all-features")
    if spec is not None and allf is not None:
        g = allf / spec
        lines.append(f"specialisation gain, 1 point light, Phong: all-features {allf:.1f} ms vs specialised {spec:.1f} ms "
                     f"-> {g:.2f}x ({100 * (1 - spec / allf):+.1f} % time saved)")
        ratios["specialisation_gain"] = g
    npr = med("NumPy float64 reference")
    if npr is not None and med("ours phong") is not None:
        ratios["numpy_reference_over_ours_phong"] = npr / med("ours phong")
        lines.append(f"NumPy float64 reference (reshade, 1 run): {npr / 1e3:.2f} s per frame = "
                     f"{npr / med('ours phong'):.0f}x our Phong frame")
    return lines, ratios


# ------------------------------------------------------------------------------------------------
# The plot
# ------------------------------------------------------------------------------------------------

COLORS = {"flat": "tab:orange", "gouraud": "tab:green", "phong": "tab:blue",
          "auto": "tab:brown"}             # not purple: the NumPy float64 reference peer is purple
COLOR_TEXT = {"auto": "auto (Gouraud or Phong per object, by budget)"}
MARKERS = {"density": "o", "samples": "s", "format": "D", "lights": "^", "specular": "v", "size": "P",
           "specialise": "X", "cull": "<", "flat_varyings": "*"}
MARKER_TEXT = {"density": "sphere density", "samples": "MSAA 4", "format": "output format", "lights": "lights",
               "specular": "specular model", "size": "resolution", "specialise": "all-features pipeline",
               "cull": "light culling", "flat_varyings": "lights and material per fragment from uniforms"}


def same_image(cfg: Config, base: Config) -> bool:
    """True when ``cfg`` renders the bench image itself (same lights, specular model and size), so
    that its errors and times compete on one Pareto front; the other axes are cost scaling."""
    return (cfg.lights, cfg.specular, cfg.size) == (base.lights, base.specular, base.size)


def _place_labels(ax, items, fontsize=7.5, avoid=()):
    """Annotate points without overlaps: each label takes the first of a few offsets around its
    point whose box overlaps no label placed before (and stays inside the axes); else the last."""
    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    placed = [a.get_window_extent(renderer) for a in avoid]
    axbox = ax.get_window_extent(renderer)
    offsets = [(5, 4), (5, -11), (-5, 4), (-5, -11), (6, 14), (6, -21), (-6, 14), (-6, -21), (12, -4), (-12, -4),
               (8, 25), (8, -32), (-8, 25), (-8, -32)]
    for x, y, text, bold in sorted(items, key=lambda t: (not t[3], t[1])):
        best = None
        for dx, dy in offsets:
            ann = ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points", fontsize=fontsize,
                              ha="left" if dx >= 0 else "right", fontweight="bold" if bold else "normal",
                              color="black" if bold else "0.25", zorder=4)
            bb = ann.get_window_extent(renderer).expanded(1.02, 1.08)
            inside = axbox.x0 <= bb.x0 and bb.x1 <= axbox.x1 and axbox.y0 <= bb.y0 and bb.y1 <= axbox.y1
            if inside and not any(bb.overlaps(o) for o in placed):
                best = (ann, bb)
                break
            ann.remove()
        if best is None:
            ann = ax.annotate(text, (x, y), xytext=(5, 4), textcoords="offset points", fontsize=fontsize - 1,
                              color="0.45", zorder=4)
            best = (ann, ann.get_window_extent(renderer))
        placed.append(best[1])


def _logfmt(ax):
    """Plain numbers on a log y axis: the decades, and the 2s and 5s between them (every minor
    tick where the axis spans less than 3x, else a narrow range would show no number)."""
    from matplotlib.ticker import FuncFormatter

    def minor(v, _):
        lo, hi = sorted(ax.get_ylim())
        return f"{v:g}" if (lo > 0 and hi / lo < 3) or f"{v:.0e}"[0] in "25" else ""
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(FuncFormatter(minor))


def cull_panel(ax, recs: list, base: Config) -> None:
    """Light culling: wall ms against the error vs the float64 twin (which shades every light), one
    line per configuration from exact through the thresholds, each point labelled."""
    from matplotlib.ticker import FuncFormatter
    groups: dict = {}
    for r in recs:
        c = Config(**r["config"])
        groups.setdefault(c.replace(cull=None), []).append((c.cull, r))
    items, pts = [], []
    for key, rows in groups.items():
        if all(t is None for t, _ in rows):
            continue
        rows.sort(key=lambda tr: -1.0 if tr[0] is None else tr[0])
        line = []
        for t, r in rows:
            x = (r.get("err_ref") or {}).get("rms")
            y = r["wall_ms"]["median"]
            line.append((x, y))
            n = r.get("culled") or []
            text = record_label(r, base) + " exact" if t is None else \
                f"cull {_fmt_cull(t)} ({','.join(map(str, n)) if any(n) else 'none'} culled)"
            items.append((x, y, text, t is None, key.shading))
        pts.append((key.shading, line))
    xs = [x for _, line in pts for x, _ in line if x is not None and x > 0]
    zero_x = min(xs) / 3 if xs else 1e-9
    label_items = []
    for shading, line in pts:
        line = [((x if x > 0 else zero_x), y) for x, y in line if x is not None]
        if line:
            ax.plot([x for x, _ in line], [y for _, y in line], "-", color=COLORS.get(shading, "k"), lw=1.2, alpha=0.6,
                    zorder=2)
    for x, y, text, exact, shading in items:
        if x is None:
            continue
        x = x if x > 0 else zero_x
        ax.scatter([x], [y], c=COLORS.get(shading, "k"), marker="o" if exact else MARKERS["cull"], s=40, zorder=3)
        label_items.append((x, y, text, exact))
    ax.set_xscale("log")
    ax.set_yscale("log")
    _logfmt(ax)
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.0e}".replace("e-0", "e-")))
    ax.tick_params(axis="both", which="both", labelsize=7.5)
    ax.set_xlabel("RMS error vs the float64 twin, all lights (log)", fontsize=9)
    ax.set_ylabel("wall ms, median", fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.set_title("light culling: exact, then each threshold", fontsize=10)
    ax.autoscale_view()
    ax.margins(x=0.25, y=0.2)
    ax.figure.canvas.draw()
    _place_labels(ax, label_items, fontsize=7)


def image_base(recs: list, base: Config) -> Config:
    """The image the Pareto panels compare: the bench image where some configuration renders it,
    else the (lights, specular, size) most configurations share (an --axes run off the base)."""
    cfgs = [Config(**r["config"]) for r in recs]
    if not cfgs or any(same_image(c, base) for c in cfgs):
        return base
    from collections import Counter
    lights, specular, (w, h) = Counter((c.lights, c.specular, c.size) for c in cfgs).most_common(1)[0][0]
    return base.replace(lights=lights, specular=specular, width=w, height=h)


def plot(result: dict, path: str) -> str:
    """Speed vs error (two panels: against the ground truth, against the float64 twin), the Pareto
    front of the bench image's configurations marked; three scaling panels (lights, pixels, triangles) with the
    peak memory on a second axis; and, where the sweep culls lights, speed vs error per threshold."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FuncFormatter, NullFormatter

    base = Config(**result["base"])
    recs = result["configs"]
    peers_c = (result.get("peers") or {}).get("contestants", {})
    peer_err = (result.get("peers") or {}).get("errors", {})
    has_cull = any(Config(**r["config"]).cull is not None for r in recs)
    has_mem = any(r.get("peak_rss_mib") is not None for r in recs)
    rows = 4 if has_cull else 3
    fig = plt.figure(figsize=(21, 14.5 if has_cull else 12), dpi=100)
    gs = fig.add_gridspec(rows, 3, width_ratios=(1.0, 1.0, 0.62), hspace=0.5 if has_cull else 0.42,
                          wspace=0.22 if has_mem else 0.18)
    ax_gt, ax_ref = fig.add_subplot(gs[:, 0]), fig.add_subplot(gs[:, 1])
    ax_l, ax_p, ax_t = fig.add_subplot(gs[0, 2]), fig.add_subplot(gs[1, 2]), fig.add_subplot(gs[2, 2])
    ax_c = fig.add_subplot(gs[3, 2]) if has_cull else None
    fig.canvas.draw()

    logfmt = _logfmt

    img = image_base(recs, base)       # base, unless no configuration renders the bench image
    on_base = img == base               # the peers render the bench image: drawn only beside it
    group = [r for r in recs if same_image(Config(**r["config"]), img)]
    panels = ((ax_gt, "err_gt", "RMS error vs ground truth (per-fragment Phong, densest sphere, supersampled)",
               "the error a user sees: tessellation, aliasing, shading, format"),
              (ax_ref, "err_ref", "RMS error vs the float64 twin at the same resolution and coverage",
               "shading arithmetic and output format only"))
    for ax, key, xlabel, title in panels:
        pts, labels, styles = [], [], []
        for rec in group:
            c = Config(**rec["config"])
            pts.append(((rec.get(key) or {}).get("rms"), rec["wall_ms"]["median"]))
            labels.append(record_label(rec, base))
            styles.append((COLORS.get(c.shading, "k"), MARKERS[c.varied(img)]))
        if key == "err_gt" and on_base:       # peers whose image is our model's
            for name, col, marker in (("Mesa GL", "black", "*"), ("NumPy float64 reference", "tab:purple", "h")):
                if name in peer_err and name in peers_c:
                    pts.append((peer_err[name]["vs_gt"]["rms"], peers_c[name]["wall_ms"]["median"]))
                    labels.append(name + (" Gouraud" if name == "Mesa GL" else ""))
                    styles.append((col, marker))
        xs = [p[0] for p in pts if p[0] is not None and p[0] > 0]
        zero_x = min(xs) / 3 if xs else 1e-9          # an exact 0 error is drawn at the left edge
        pts = [((p[0] if p[0] is None or p[0] > 0 else zero_x), p[1]) for p in pts]
        front = pareto_front(pts)
        items = []
        for (x, y), lab, (col, mk), f in zip(pts, labels, styles, front):
            if x is None:
                continue
            ax.scatter([x], [y], c=col, marker=mk, s=160 if mk == "*" else 60, zorder=3,
                       edgecolors="crimson" if f else "none", linewidths=2.2 if f else 0)
            items.append((x, y, lab, f))
        fp = sorted((p for p, f in zip(pts, front) if f), key=lambda p: p[0])
        if fp:
            sx, sy = [fp[0][0]], [fp[0][1]]
            for x, y in fp[1:]:
                sx += [x, x]
                sy += [sy[-1], y]
            ax.plot(sx, sy, color="crimson", lw=1.8, alpha=0.7, zorder=2)
        line_labels = []
        for name, ls in (("pygfx", "--"), ("pygfx (defaults)", ":"), ("fill floor", "-.")):
            if on_base and name in peers_c and peers_c[name]["wall_ms"]["n"]:
                y = peers_c[name]["wall_ms"]["median"]
                ax.axhline(y, color="0.45", ls=ls, lw=1.2, zorder=1)
                txt = {"pygfx": "pygfx MeshPhong, same pixels (time only: its own light model)",
                       "pygfx (defaults)": "pygfx MeshPhong, its defaults: 2x2 SSAA + DDAA (time only)",
                       "fill floor": "fill-rate floor: constant colour, same geometry, + readback"}[name]
                line_labels.append(ax.annotate(
                    f"{txt}: {y:.0f} ms", (0.99, y), xycoords=("axes fraction", "data"), xytext=(0, 3),
                    textcoords="offset points", fontsize=8, color="0.3", ha="right", zorder=2,
                    bbox={"fc": "white", "ec": "none", "alpha": 0.75, "pad": 0.5}))
        ax.set_xscale("log")
        ax.set_yscale("log")
        logfmt(ax)
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.0e}".replace("e-0", "e-")))
        ax.xaxis.set_minor_formatter(FuncFormatter(
            lambda v, _: f"{v:.0e}".replace("e-0", "e-") if f"{v:.0e}"[0] in "25" else ""))
        ax.tick_params(axis="x", which="minor", labelsize=7.5)
        ax.set_xlabel(xlabel + " (log)")
        ax.set_ylabel("wall ms per frame: render + readback into NumPy, median (log)")
        ax.grid(True, which="both", alpha=0.25)
        ax.set_title(title + "; Pareto front in red", fontsize=10)
        ax.autoscale_view()
        fig.canvas.draw()
        _place_labels(ax, items, avoid=line_labels)

    # scaling panels: one axis at a time, the others at the base
    def scaling(ax, axis, xval, xlabel):
        xs_all = set()
        mem = []
        for shading in SHADINGS:
            rows = []
            for r in recs:
                c = Config(**r["config"])
                others = dataclasses.replace(c, **{k: getattr(base, k) for k in axis})
                if c.shading == shading and others == base.replace(shading=shading):
                    rows.append((xval(c), r["wall_ms"]["median"], r.get("peak_rss_mib")))
            rows.sort()
            if len(rows) >= 2:
                xs_all.update(x for x, _, _ in rows)
                ax.plot([x for x, _, _ in rows], [y for _, y, _ in rows], "o-", color=COLORS[shading], label=shading)
                m = [(x, v) for x, _, v in rows if v is not None]
                if len(m) >= 2:
                    mem.append((shading, m))
        if mem:    # peak memory on a second axis, dotted
            ax2 = ax.twinx()
            for shading, m in mem:
                ax2.plot([x for x, _ in m], [v for _, v in m], ":", marker=".", color=COLORS[shading], alpha=0.75)
            ax2.set_ylabel("peak RSS MiB (dotted)", fontsize=8)
            ax2.tick_params(axis="y", labelsize=7.5)
            ax2.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.0f}"))
        ax.set_xscale("log")
        ax.set_yscale("log")
        logfmt(ax)
        if xs_all:
            ax.set_xticks(sorted(xs_all))
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.2g}"))
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(xlabel, fontsize=9)
        ax.set_ylabel("wall ms, median", fontsize=9)
        ax.grid(True, which="both", alpha=0.25)
        if ax.get_lines():
            h, _ = ax.get_legend_handles_labels()
            if mem:
                h = h + [Line2D([], [], color="0.4", ls=":", marker=".", label="peak RSS (right axis)")]
            ax.legend(handles=h, fontsize=8, loc="upper left")
        else:
            ax.text(0.5, 0.5, "not in this sweep", transform=ax.transAxes, ha="center", color="0.5")
    scaling(ax_l, ("lights",), lambda c: c.lights, "number of lights (base scene otherwise)")
    ax_l.set_title("cost scaling", fontsize=10)
    scaling(ax_p, ("width", "height"), lambda c: c.width * c.height / 1e6, "megapixels (base scene otherwise)")
    scaling(ax_t, ("density",), lambda c: scene_triangles(c.density) / 1e3,
            "thousand triangles, sphere + ground (base scene otherwise)")
    if ax_c is not None:
        cull_panel(ax_c, recs, base)

    shown = {Config(**r["config"]).shading for r in recs}
    handles = [Line2D([], [], color=c, marker="o", ls="none", label=COLOR_TEXT.get(s, s)) for s, c in COLORS.items()
               if s in SHADINGS or s in shown]
    handles += [Line2D([], [], color="0.4", marker=m, ls="none", label=f"varied: {MARKER_TEXT[k]}")
                for k, m in MARKERS.items() if k not in ("lights", "specular", "size")]
    handles += [Line2D([], [], color="black", marker="*", ls="none", markersize=11, label="Mesa GL fixed-function (Gouraud)"),
                Line2D([], [], color="tab:purple", marker="h", ls="none", label="NumPy float64 reference"),
                Line2D([], [], color="crimson", lw=1.8, marker="o", mfc="none", mec="crimson",
                       label="Pareto front (red ring: on it)")]
    fig.legend(handles=handles, loc="lower center", ncol=6, fontsize=9, frameon=False)
    m = result["meta"]
    fig.suptitle(f"wgpu-illum bench on {m['adapter']}: the {'bench ' if on_base else ''}image ({img.width}x{img.height}, "
                 f"sphere {base.density} triangles on a ground plane, {img.lights} lights, {img.specular}) per shading "
                 f"mode, density, format, MSAA{', light culling' if has_cull else ''};\n{m['frames']} frames per point "
                 f"in interleaved rounds after {m['warmup']} warm-up, medians", fontsize=11)
    fig.subplots_adjust(left=0.045, right=0.965 if has_mem else 0.99, top=0.92 if not has_cull else 0.93,
                        bottom=0.10 if not has_cull else 0.09)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_peer_images(images: dict, path: str) -> str | None:
    """The peers' images side by side (sRGB-encoded for the screen), for a look."""
    if not images:
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from wgpu_illum.images.write import linear_to_srgb
    n = len(images)
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 4.0), dpi=100)
    axes = np.atleast_1d(axes)
    for ax, (name, img) in zip(axes, images.items()):
        img = np.asarray(img)
        shown = img if img.dtype == np.uint8 else linear_to_srgb(np.clip(img, 0, 1))
        ax.imshow(shown)
        ax.set_title(name, fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


# ------------------------------------------------------------------------------------------------
# The command
# ------------------------------------------------------------------------------------------------



PEERS = ("pygfx", "gl", "numpy", "floor")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sweep", choices=("quick", "default", "full"), default="default",
                   help="quick: the bench point in each shading mode; default: densities x modes and one-axis "
                        "variations (< 10 min with the peers); full: every axis over its range (long)")
    p.add_argument("--axes", nargs="+", metavar="AXIS=V1,V2",
                   help=f"instead of --sweep, the product of these axes around the base ({', '.join(AXES)}); "
                        "e.g. shading=phong,gouraud lights=1,16,256 size=512x512,2048x2048 format=rgba8unorm; "
                        "shading=phong,auto cull=none,1e-2 auto_error=4/255 (auto_error applies to auto only)")
    p.add_argument("--size", type=size_argument, default=(1024, 1024), help="base resolution WxH (default 1024x1024)")
    p.add_argument("--density", default="80k", help=f"base sphere density: {', '.join(DENSITIES)} or SEGxRINGS (default 80k)")
    p.add_argument("--frames", type=int, default=9, help="timed frames per configuration (default 9)")
    p.add_argument("--warmup", type=int, default=2, help="warm-up frames before timing (default 2)")
    p.add_argument("--gpu-frames", type=int, default=3, help="separate frames with GPU timestamp queries (default 3)")
    p.add_argument("--rounds", type=int, default=None, help="interleaved rounds of the peer comparison (default: --frames)")
    p.add_argument("--gt-ss", type=int, default=4, help="ground truth supersampling per axis (default 4)")
    p.add_argument("--gt-density", default="320k", help="ground truth sphere density (default 320k, or the densest swept)")
    p.add_argument("--ref-budget", type=int, default=1_000_000,
                   help="pixel-lights re-shaded in float64 per configuration (default 1M; a seeded random subset "
                        "of the covered pixels beyond)")
    p.add_argument("--no-errors", action="store_true", help="time only")
    p.add_argument("--no-f16-probe", action="store_false", dest="f16_probe",
                   help="skip the f16-vs-f32 arithmetic probe (wgpu_illum/bench/f16probe.py)")
    p.add_argument("--cold-runs", type=int, default=3,
                   help="fresh `wgpu-illum render` processes per cold-start condition (default 3; 0: skip)")
    p.add_argument("--peers", default="all", help=f"comma list of {', '.join(PEERS)}, or all / none (default all)")
    p.add_argument("--no-peers", action="store_const", const="none", dest="peers", help="same as --peers none")
    p.add_argument("--json", default="out/bench.json", help="JSON output (default out/bench.json)")
    p.add_argument("--plot", default="out/bench.png", help="speed-vs-error plot, PNG (default out/bench.png)")
    p.add_argument("--no-plot", action="store_const", const="", dest="plot", help="no plot")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--verbose", action="store_true", help="print every peer round")
    p.add_argument("--replot", metavar="JSON", help="only redraw the plot (--plot) from a bench JSON")


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``bench`` sub-command to the ``wgpu-illum`` parser (``func=run_cli``)."""
    p = subparsers.add_parser("bench", help="speed vs error per configuration, beside pygfx, Mesa GL and the NumPy "
                                            "reference; table, JSON and plot")
    add_arguments(p)
    p.set_defaults(func=run_cli)
    return p


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="wgpu-illum bench", description=__doc__.split("\n\n")[0])
    add_arguments(p)
    p.set_defaults(func=run_cli)
    return p


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    return x


def run(opts, log=None) -> dict:
    """Run the bench described by ``opts`` (the parsed arguments); returns the JSON-able result."""
    t_start = time.perf_counter()
    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    if opts.rounds is None:
        opts.rounds = opts.frames
    for name in ("frames", "rounds", "gpu_frames", "warmup"):
        if getattr(opts, name) < (1 if name in ("frames", "rounds") else 0):
            raise ValueError(f"--{name.replace('_', '-')} must be >= {1 if name in ('frames', 'rounds') else 0}")
    density_segments(opts.density)
    density_segments(opts.gt_density)
    which = set(PEERS) if opts.peers == "all" else (set() if opts.peers in ("none", "") else
                                                    {x.strip() for x in opts.peers.split(",") if x.strip()})
    unknown = which - set(PEERS)
    if unknown:
        raise ValueError(f"--peers: unknown {', '.join(sorted(unknown))} (known: {', '.join(PEERS)}, all, none)")
    base = Config(width=opts.size[0], height=opts.size[1], density=opts.density)
    cfgs = product_configs(parse_axes(opts.axes), base) if opts.axes else sweep_configs(opts.sweep, base)
    gt_density = max([opts.gt_density] + [c.density for c in cfgs], key=sphere_triangles)

    bench = Bench(opts, log)
    adapter = bench.ctx.adapter.summary
    f16 = "shader-f16" in bench.ctx.adapter.features
    log(f"wgpu-illum bench on {adapter}: {len(cfgs)} configurations, {opts.frames} frames after {opts.warmup} warm-up"
        f"{'' if which else ', no peers'}")
    gt = GroundTruth(bench.renderer(True, "ground truth"), gt_density, opts.gt_ss, progress=log)
    timed = bench.time_all(cfgs, opts.frames, opts.warmup)
    records = []
    for i, cfg in enumerate(cfgs):
        rec = bench.details(cfg, *timed[cfg], gt, errors=not opts.no_errors)
        records.append(rec)
        w = rec["wall_ms"]
        g = rec.get("gpu_ms") or {}
        er, eg = rec.get("err_ref") or {}, rec.get("err_gt") or {}
        log(f"[{i + 1:2d}/{len(cfgs)}] {cfg.name():58} {w['median']:8.1f} ms (min {w['min']:.1f}, max {w['max']:.1f}, "
            f"n={w['n']}), GPU {_fmt_ms(g.get('total'), 0)} ms, err ref {_fmt_e(er.get('rms'), 0)}, "
            f"GT {_fmt_e(eg.get('rms'), 0)}, peak {_fmt_mib(rec.get('peak_rss_mib'), 0)} MiB"
            + ("" if cfg.cull is None else f", cull bound {_fmt_e(rec.get('cull_bound'), 0)}")
            + ("" if cfg.shading != "auto" else f", auto -> {','.join(rec['shadings'])}")
            + f"  ({rec['seconds']:.1f} s)")
    peer_out = None
    if which:
        peer_out = run_peers(bench, base, which, gt, log, errors=not opts.no_errors)
    ratio_lines, ratios = peer_ratios(peer_out) if peer_out else ([], {})
    f16_probe = None
    if f16 and opts.f16_probe:
        from wgpu_illum.bench import f16probe
        log("f16 probe: the same full-screen Blinn-Phong pass in f32 and in f16")
        f16_probe = f16probe.probe(min(max(base.width, base.height), 2048))
    cold = None
    if opts.cold_runs > 0:
        from wgpu_illum.bench import coldstart
        log(f"cold start: {opts.cold_runs} fresh `wgpu-illum render` processes per condition")
        cold = coldstart.measure(runs=opts.cold_runs, log=log)
        ratio_lines += coldstart.summary_lines(cold)
        ratios["cold_start_s"] = cold["conditions"]["warm"]["median_s"]

    # Pareto flags (ours, time vs GT error) for the table and JSON, among the configurations that
    # render the same image as the plot's front (same lights, specular model, size); the others
    # (cost-scaling points: another image, another ground truth) get None, not a comparison
    if not opts.no_errors:
        img = image_base(records, base)
        same = [r for r in records if same_image(Config(**r["config"]), img)]
        for key, flag in (("err_gt", "pareto"), ("err_ref", "pareto_ref")):
            front = pareto_front([((r.get(key) or {}).get("rms"), r["wall_ms"]["median"]) for r in same])
            for r in records:
                r[flag] = None
            for r, f in zip(same, front):
                r[flag] = f

    images = peer_out.pop("images", {}) if peer_out else {}
    result = {
        "meta": {"adapter": adapter, "features": sorted(bench.ctx.features), "adapter_has_shader_f16": f16,
                 "f16": F16_NOTE, "python": platform.python_version(), "machine": platform.machine(),
                 "cpus": os.cpu_count(), "frames": opts.frames, "warmup": opts.warmup, "gpu_frames": opts.gpu_frames,
                 "rounds": opts.rounds, "sweep": None if opts.axes else opts.sweep, "axes": opts.axes,
                 "gt": {"density": gt_density, "triangles": sphere_triangles(gt_density), "ss": opts.gt_ss,
                        "max_side": GT_MAX_SIDE, "max_pixels": GT_MAX_PIXELS},
                 "ref_budget_pixel_lights": opts.ref_budget,
                 "peak_rss": (f"peak_rss_mib: peak RSS of the process over {MEMORY_FRAMES} frames of the configuration "
                              "(VmHWM reset through /proc/self/clear_refs where writable, else the process's peak, "
                              "not resettable: see each record's peak_rss_kind); lavapipe's GPU memory is process "
                              "memory, so this is the frame's whole footprint plus what the process holds"),
                 "cull": ("cull: render_frame(light_cull=t), t absolute linear intensity, None = exact; cull_bound = "
                          "max over objects of the renderer's bound on what culling dropped (plan.objects[i]."
                          "cull_error), culled = lights culled per object, err_exact = measured against the exact "
                          "frame (linear, unclamped, covered pixels)"),
                 "auto": ("shading = auto: per object Gouraud where its predicted error <= auto_error (None: 1/255), "
                          "else Phong; shadings = the resolved mode per object, auto_predicted = the prediction"),
                 "error_domain": "linear RGB clamped to [0, 1]; RMS over channels of the covered pixels",
                 "frame": "Renderer.render_frame: render + readback into NumPy (float32)",
                 "scene": "bench_scene(): sphere (density axis) + ground plane refined with it (2048 triangles at "
                          "80k), point light with attenuation + spotlight (n > 2: extra dim point lights), viewer local",
                 "time": time.strftime("%Y-%m-%d %H:%M:%S")},
        "base": dataclasses.asdict(base),
        "configs": records,
        "peers": peer_out,
        "ratios": ratios,
        "cold_start": cold,
        "f16_probe": f16_probe,
    }

    # the report
    out = sys.stdout
    print(f"\nwgpu-illum bench on {adapter} ({os.cpu_count()} CPUs)", file=out)
    print(f"scene: sphere (tris column) on a ground plane refined with it (2048 triangles at 80k), point light with "
          f"attenuation + spotlight; "
          f"frame = render + readback into NumPy", file=out)
    print(f"wall ms: median of {opts.frames} frames after {opts.warmup} warm-up, min-max spread; GPU ms: timestamp "
          f"queries, median of {opts.gpu_frames} separate frames", file=out)
    if not opts.no_errors:
        gts = sorted({(k[0], k[1], v["ss"]) for k, v in gt._cache.items()})
        print(f"errors on linear RGB clamped to [0, 1], RMS and max over covered pixels: ref = vs the float64 twin "
              f"(reshade of the frame's visibility buffer, <= {opts.ref_budget:,} pixel-lights sampled); "
              f"GT = vs per-fragment Phong of the {gt_density} sphere, supersampled "
              + ", ".join(f"{k}x{k} at {w}x{h}" for w, h, k in gts), file=out)
    print(f"{F16_NOTE} (adapter shader-f16: {'yes' if f16 else 'no'})", file=out)
    if f16_probe is not None:
        from wgpu_illum.bench.f16probe import summary as f16_summary
        print(f16_summary(f16_probe), file=out)
    kinds = sorted({r.get("peak_rss_kind") for r in records if r.get("peak_rss_kind")})
    print(f"peak MiB: peak RSS during {MEMORY_FRAMES} frames of each configuration ("
          + ("; ".join(PEAK_RSS_RESET.split(": ")[0] if k == PEAK_RSS_RESET else k for k in kinds) or "-")
          + "); lavapipe's GPU memory is process memory", file=out)
    if any(Config(**r["config"]).cull is not None for r in records):
        print("culled: lights culled per object (sphere, ground); cull bd: the renderer's bound on what culling "
              "dropped (max over objects); vs exact: measured max against the exact frame", file=out)
    print(file=out)
    print(format_table(records, base), file=out)
    if not opts.no_errors:
        print("P: on the Pareto front of wall time vs GT error (no configuration of the same image - lights, "
              "specular model, size - both faster and more accurate)",
              file=out)
    if peer_out:
        print(f"\npeers on the bench scene ({base.width}x{base.height}, {base.density} sphere), {opts.rounds} "
              f"interleaved rounds (shuffled) after {opts.warmup} warm-up, within each comparison group:", file=out)
        print(f"{'contestant':34} {'median ms':>10} {'min':>8} {'max':>8} {'IQR':>14}  {'GPU ms':>7}  group", file=out)
        for name, c in peer_out["contestants"].items():
            w = c["wall_ms"]
            gpu = c.get("gpu_ms")
            print(f"{name:34} {_fmt_ms(w['median'], 10)} {_fmt_ms(w['min'])} {_fmt_ms(w['max'])} "
                  f"{w['q1']:6.1f}-{w['q3']:<7.1f}  {_fmt_ms(gpu, 7) if gpu is not None else '':>7}  "
                  f"{c.get('group', 'apart (informative)')}", file=out)
        for name, why in peer_out["unavailable"].items():
            print(f"{name:34} unavailable: {why}", file=out)
        for name, e in peer_out["errors"].items():
            parts = [f"{k} RMS {v['rms']:.2e} max {v['max']:.2e}" for k, v in e.items() if v and v.get("rms") is not None]
            print(f"error of {name}: " + "; ".join(parts), file=out)
    if ratio_lines:
        print("\nratios (same run):", file=out)
        for line in ratio_lines:
            print("  " + line, file=out)
    total = time.perf_counter() - t_start
    result["meta"]["total_s"] = total
    if opts.json:
        Path(opts.json).parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(str(opts.json) + ".tmp")
        tmp.write_text(json.dumps(_jsonable(result), indent=1))
        os.replace(tmp, opts.json)
        print(f"\njson: {opts.json}", file=out)
    if opts.plot:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            print("plot: matplotlib not installed (pip install matplotlib); no plot", file=out)
        else:
            if not opts.no_errors:
                print(f"plot: {plot(_jsonable(result), opts.plot)}", file=out)
            if images:
                ip = str(Path(opts.plot).with_name(Path(opts.plot).stem + "_peers.png"))
                print(f"peer images: {plot_peer_images(images, ip)}", file=out)
    print(f"total {total:.0f} s", file=out)
    return result


def run_cli(args) -> int:
    if getattr(args, "replot", None):
        result = json.loads(Path(args.replot).read_text())
        print(plot(result, args.plot or "out/bench.png"))
        return 0
    try:
        run(args)
    except ValueError as e:
        print(f"wgpu-illum: error: bench: {e}", file=sys.stderr)
        return 2
    return 0


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from wgpu_illum.core.errors import GPUError, InputError, NoAdapterError
    try:
        return args.func(args)
    except InputError as e:
        print(f"wgpu-illum: error: {e}", file=sys.stderr)
        return 2
    except NoAdapterError as e:
        print(f"wgpu-illum: error: {e}", file=sys.stderr)
        return 3
    except GPUError as e:
        print(f"wgpu-illum: error: {e}", file=sys.stderr)
        return 4


if __name__ == "__main__":
    sys.exit(main())
