"""The bench scene and the configurations it is timed in: the scene built in code, one
:class:`Config` per point (shading mode, density, size, lights, specular model, format, MSAA,
specialisation, light culling, auto's budget, flat varyings), the ``--axes`` parser, the named
sweeps, and which configurations compare on one Pareto front (the same image)."""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
from collections import Counter
from dataclasses import dataclass

import numpy as np

from wgpu_illum.core.text import parse_size


SHADINGS = ("flat", "gouraud", "phong")      # the plotted modes; "auto" is accepted on the shading axis too
SHADING_VALUES = SHADINGS + ("auto",)
CULL_THRESHOLDS = (1e-3, 1e-2, 3e-2)        # light_cull thresholds of the sweeps (absolute linear intensities)
AUTO_ERRORS = (1 / 255, 4 / 255, 16 / 255)  # Scene.auto_error budgets of the sweeps
FORMATS = ("rgba32float", "rgba16float", "rgba8unorm")
SPECULARS = ("blinn", "phong")
# sphere (segments, rings) per density label: 2 * segments * (rings - 1) triangles
DENSITIES = {"1k": (32, 17), "4k": (64, 33), "16k": (128, 65), "80k": (200, 201), "320k": (400, 401),
             "1.3M": (800, 801)}
PLANE_DIVISIONS_80K = 32            # the ground plane's divisions per side at the 80k sphere (2048 triangles);
                                    # scaled with the square root of the sphere's triangles (see plane_divisions)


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
    # method = "raytrace" with this many stratified primary rays per pixel (0: the rasteriser);
    # max_depth 0 (the bench scene has no k_r or k_t): the Phong model at each ray's hit
    rt_samples: int = 0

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
        s = bench_scene(self.shading, self.density, self.size, self.lights, self.specular, self.samples,
                        self.auto_error)
        if self.rt_samples:
            s.method = "raytrace"
            s.raytrace.samples, s.raytrace.max_depth = self.rt_samples, 0
        return s

    def name(self) -> str:
        return (f"{self.shading}/{self.density}/{self.width}x{self.height}/L{self.lights}/{self.specular}/"
                f"{self.format}/x{self.samples}" + ("" if self.specialise else "/all-features")
                + ("" if self.cull is None else f"/cull={self.cull:g}")
                + ("" if self.auto_error is None else f"/auto_error={self.auto_error:.4g}")
                + ("" if self.flat_varyings is None else f"/flat_varyings={self.flat_varyings}")
                + (f"/raytrace={self.rt_samples}spp" if self.rt_samples else ""))

    def label(self, base: "Config") -> str:
        """Short label: the shading mode (with auto's budget) and what differs from ``base``."""
        parts = [self.shading if self.shading != "auto" or self.auto_error is None
                 else f"auto {fmt_budget(self.auto_error)}"]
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
            parts.append("exact" if self.cull is None else f"cull {fmt_cull(self.cull)}")
        if self.rt_samples != base.rt_samples:
            parts.append(f"raytrace {self.rt_samples} spp" if self.rt_samples else "raster")
        return " ".join(parts)

    def varied(self, base: "Config") -> str:
        """Which axis this configuration varies against base (for the plot's markers)."""
        for axis in ("rt_samples", "cull", "samples", "format", "lights", "specular", "size", "specialise", "flat_varyings"):
            if axis == "size":
                if self.size != base.size:
                    return axis
            elif getattr(self, axis) != getattr(base, axis):
                return axis
        return "density"


def fmt_cull(t: float) -> str:
    """A culling threshold, short: 0.01 -> '1e-2', 0.025 -> '2.5e-2', 0 -> '0'."""
    if t == 0:
        return "0"
    m, e = f"{t:.1e}".split("e")
    return f"{m.rstrip('0').rstrip('.')}e{int(e)}"


def fmt_budget(e: float) -> str:
    """An error budget in 8-bit steps where it is one (4/255 -> '4/255'), else '2.0e-3'."""
    if e == 0:
        return "0"
    k = e * 255
    return f"{round(k):d}/255" if abs(k - round(k)) < 1e-6 and k >= 0.5 else f"{e:.1e}"


AXES = ("shading", "density", "size", "lights", "specular", "format", "samples", "specialise", "cull", "auto_error",
        "flat_varyings", "rt_samples")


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
            if name == "rt_samples":
                v = int(v)
                if not 0 <= v <= 256:
                    raise ValueError(f"--axes: rt_samples must be in [0, 256] (0: the rasteriser; got {v})")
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
        cfgs += [base.replace(rt_samples=n) for n in (1, 4, 16)]
    else:
        raise ValueError(f"unknown sweep {name!r}")
    seen, out = set(), []
    for c in cfgs:
        if c not in seen:
            seen.add(c)
            out.append(c)
    return out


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


def same_image(cfg: Config, base: Config) -> bool:
    """True when ``cfg`` renders the bench image itself (same lights, specular model and size), so
    that its errors and times compete on one Pareto front; the other axes are cost scaling."""
    return (cfg.lights, cfg.specular, cfg.size) == (base.lights, base.specular, base.size)


def image_base(recs: list, base: Config) -> Config:
    """The image the Pareto panels compare: the bench image where some configuration renders it,
    else the (lights, specular, size) most configurations share (an --axes run off the base)."""
    cfgs = [Config(**r["config"]) for r in recs]
    if not cfgs or any(same_image(c, base) for c in cfgs):
        return base
    lights, specular, (w, h) = Counter((c.lights, c.specular, c.size) for c in cfgs).most_common(1)[0][0]
    return base.replace(lights=lights, specular=specular, width=w, height=h)


def mark_pareto(records: list, base: Config) -> None:
    """Pareto flags (ours, time vs GT error: ``pareto``; vs the twin: ``pareto_ref``) for the table
    and JSON, among the configurations that render the same image as the plot's front (same lights,
    specular model, size); the others (cost-scaling points: another image, another ground truth)
    get None, not a comparison."""
    img = image_base(records, base)
    same = [r for r in records if same_image(Config(**r["config"]), img)]
    for key, flag in (("err_gt", "pareto"), ("err_ref", "pareto_ref")):
        front = pareto_front([((r.get(key) or {}).get("rms"), r["wall_ms"]["median"]) for r in same])
        for r in records:
            r[flag] = None
        for r, f in zip(same, front):
            r[flag] = f
