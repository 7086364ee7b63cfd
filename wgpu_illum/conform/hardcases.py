"""The hard-case suite: named numerically hard inputs, each with its intended behaviour, plus
seeded property-based generation, all compared GPU vs float64 against the derived bounds.

Run with ``wgpu-illum conform --suite hard``.  Every case reports the values tried, the NaN/Inf
found in the GPU output (which must be 0), and the worst error/bound.  A case passes when the GPU
is within the bound everywhere, has no NaN/Inf, and its intended behaviour holds (``check``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wgpu_illum.core import layout
from wgpu_illum.core import enums
from wgpu_illum.reference import bounds as B
from wgpu_illum.reference import lighting as ref

ALL_TERMS = ("total", "ambient", "diffuse", "specular")


@dataclass
class PointCase:
    name: str
    intended: str
    points: np.ndarray
    materials: np.ndarray
    lights: np.ndarray
    frame: np.ndarray
    check: object = None          # fn(gpu, ref) -> str | None (a failure message)


@dataclass
class CaseResult:
    name: str
    intended: str
    level: str
    values: int
    nonfinite: int
    worst_ratio: float
    ambiguous: int = 0
    failure: str | None = None

    @property
    def ok(self) -> bool:
        return self.nonfinite == 0 and self.worst_ratio <= 1 and self.failure is None


def _setup(n, light=None, material=None, viewer=enums.VIEWER_LOCAL, n_lights=1, ambient=0.05):
    """Inputs for cs_shade_points / shade_points: n zero points, n_lights point lights (white,
    unattenuated, then ``light`` applied), one Blinn material (then ``material``), a frame."""
    lights = layout.zeros("Light", n_lights)
    lights["kind"] = enums.LIGHT_POINT
    lights["diffuse"] = 1.0
    lights["specular"] = 1.0
    lights["attenuation"] = (1, 0, 0)
    lights["cos_cutoff"] = -1.0
    for k, v in (light or {}).items():
        lights[k] = v
    mats = layout.zeros("Material", 1)
    mats["k_a"] = 0.1
    mats["k_d"] = 0.8
    mats["k_s"] = 0.5
    mats["n_s"] = 32.0
    mats["specular_model"] = enums.SPECULAR_BLINN
    for k, v in (material or {}).items():
        mats[k] = v
    pts = layout.zeros("ShadePoint", n)
    frame = layout.zeros("Frame")
    frame["num_lights"] = n_lights
    frame["viewer"] = viewer
    frame["ambient"] = ambient
    return pts, mats, lights, frame


def _two_models(case_fn):
    """The same case for Phong and for Blinn."""
    out = []
    for model, mname in ((enums.SPECULAR_PHONG, "phong"), (enums.SPECULAR_BLINN, "blinn")):
        c = case_fn()
        c.materials["specular_model"] = model
        c.name = f"{c.name} ({mname})"
        out.append(c)
    return out


def _grazing() -> PointCase:
    """Grazing light: N.L = +1e-7, -1e-7, 0 exactly and +-1e-4 (N = +y, the light's direction tilted)."""
    eps = np.array([1e-7, -1e-7, 0.0, 1e-4, -1e-4])
    pts, mats, lights, frame = _setup(len(eps), {"kind": enums.LIGHT_DIRECTIONAL})
    d = np.stack([np.sqrt(1 - eps ** 2), eps, np.zeros_like(eps)], -1)
    pts["position"] = (0, 0, -3)
    pts["normal"] = (0, 1, 0)
    pts["light"] = np.arange(len(eps))
    lights = np.repeat(lights, len(eps))
    lights["direction"] = d
    frame["num_lights"] = len(eps)

    def check(g, r):
        if (g["diffuse"][[1, 2, 4], :3] != 0).any():
            return "diffuse must be 0 for N.L <= 0"
        if (g["specular"][[2, 4], :3] != 0).any():
            return "specular must be 0 for N.L <= 0"
    return PointCase("grazing light N.L = +-1e-7, 0, +-1e-4",
                     "diffuse = k_d I_l max(N.L, 0): 0 or ~1e-7 k_d I_l; specular only where N.L > 0 "
                     "(at |N.L| within the dot product's error either side is accepted)",
                     pts, mats, lights, frame, check)


def _l_minus_v() -> PointCase:
    """L = -V: the half vector is 0, so Blinn's specular is 0 even for n_s = 0."""
    pts, mats, lights, frame = _setup(2, {"position": (0, 0, -10)}, {"n_s": 0.0})
    pts["position"] = (0, 0, -5)
    pts["normal"] = [(0, 0, -1), (0, 0.6, -0.8)]

    def check(g, r):
        if (g["specular"][:, :3] != 0).any():
            return "Blinn specular must be 0 when H = 0"
    return PointCase("L = -V (H = 0)", "H = safe_normalize(0) = 0: N.H = 0, Blinn specular 0 even for n_s = 0",
                     pts, mats, lights, frame, check)


def _shininess() -> PointCase:
    """n_s from 0 to 1e4 near the highlight's peak."""
    ns = np.array([0.0, 1e-3, 1.0, 10.0, 128.0, 1000.0, 1e4])
    n_ang = 16
    pts, mats, lights, frame = _setup(len(ns) * n_ang, {"position": (0, 4, -4)})
    mats = np.repeat(mats, len(ns))
    mats["n_s"] = ns
    mats["k_d"] = 0.0
    pts["material"] = np.repeat(np.arange(len(ns)), n_ang)
    pts["position"] = (0, 0, -4)
    a = np.tile(np.linspace(-0.2, 0.2, n_ang), len(ns))
    pts["normal"] = np.stack([np.sin(a), np.cos(a), np.zeros_like(a)], -1)
    return PointCase("n_s from 0 to 1e4", "(x)^n_s with x near the highlight peak; the bound grows "
                     "~ ln2 n_s 2^-21 (pow = exp2(n log2 x)); n_s = 0 gives k_s I_l wherever x > 0",
                     pts, mats, lights, frame)


def _cone(cutoff_deg, exponents, name, intended) -> PointCase:
    """Points around a spotlight's cone boundary (``cutoff_deg``), one light per spot exponent."""
    from wgpu_illum.plan.frame import cos_degrees
    angles = np.array([0.0, cutoff_deg * 0.5, cutoff_deg - 1e-3, cutoff_deg, cutoff_deg + 1e-3, 120.0, 180.0])
    m = len(angles)
    pts, mats, lights, frame = _setup(m * len(exponents), {
        "kind": enums.LIGHT_SPOT, "position": (0, 0, -5), "direction": (0, 0, -1),
        "cos_cutoff": cos_degrees(cutoff_deg)}, n_lights=len(exponents))
    lights["spot_exponent"] = exponents
    pts["light"] = np.repeat(np.arange(len(exponents)), m)
    a = np.radians(np.tile(angles, len(exponents)))
    dirs = np.stack([np.sin(a), np.zeros_like(a), -np.cos(a)], -1)
    dirs[np.isclose(np.tile(angles, len(exponents)), 90.0)] = (1, 0, 0)   # exact rim
    pts["position"] = dirs * 2.0 + (0, 0, -5)
    pts["normal"] = -dirs
    return PointCase(name, intended, pts, mats, lights, frame)
def _distance() -> PointCase:
    """The light at the point (d = 0) and far away (d = 1e6), under each attenuation."""
    d = np.array([0.0, 1e-30, 1e-20, 1e-7, 1e-3, 1.0, 1e3, 1e6])
    k = len(d)
    atts = np.array([(1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0.5, 0.5), (0.5, 0.5, 0.5)], float)
    pts, mats, lights, frame = _setup(k * len(atts), {"position": (1, 2, -3), "ambient": 0.2}, n_lights=len(atts))
    lights["attenuation"] = atts
    pts["light"] = np.repeat(np.arange(len(atts)), k)
    dd = np.tile(d, len(atts))
    pts["position"] = np.asarray((1.0, 2.0, -3.0)) + dd[:, None] * np.array([0.0, 0.6, 0.8])
    pts["normal"] = (0, 0.6, 0.8)

    def check(g, r):
        at_light = dd == 0
        if (g["diffuse"][at_light, :3] != 0).any() or (g["specular"][at_light, :3] != 0).any():
            return "a light at the point (L = 0) gives no diffuse or specular"
        if (g["factors"][:, 0] > 1.0000001e6).any():
            return "f_rad must stay <= 1e6 (denominator floor)"
    return PointCase("d -> 0 and d = 1e6; a0 = 0 with a1, a2 > 0",
                     "f_rad = 1/max(a0 + a1 d + a2 d^2, 1e-6): finite, <= 1e6; L = 0 at d = 0 (no diffuse, "
                     "no specular, per-light ambient attenuated)", pts, mats, lights, frame, check)


def _intensities() -> PointCase:
    """Light intensities 1e-6 .. 1e6 (HDR)."""
    I = 10.0 ** np.arange(-6, 7)
    pts, mats, lights, frame = _setup(len(I), {"position": (0, 3, -2)}, n_lights=len(I))
    lights["diffuse"] = I[:, None]
    lights["specular"] = I[:, None]
    lights["ambient"] = I[:, None] * 1e-2
    pts["light"] = np.arange(len(I))
    pts["position"] = (0.2, 0, -3)
    pts["normal"] = (0, 1, 0.3)
    return PointCase("light intensities 1e-6 .. 1e6 (HDR)", "linear in I_l: the same relative error at every "
                     "intensity, no overflow, no flush of the small ones", pts, mats, lights, frame)


def _normals() -> PointCase:
    """Zero, tiny, huge and NaN normals."""
    pts, mats, lights, frame = _setup(6, {"position": (0, 3, -2)})
    pts["position"] = (0, 0, -3)
    pts["normal"] = [(0, 0, 0), (1e-30, 0, 0), (1e30, 1e30, 0), (np.nan, 0, 0), (np.inf, 0, 0), (-0.0, 1e-38, 0)]

    def check(g, r):
        if (g["diffuse"][[0, 3, 4], :3] != 0).any():
            return "a zero or non-finite normal shades with emission + ambient only"
    return PointCase("zero, tiny, huge and NaN normals", "safe_normalize: zero and non-finite -> 0 "
                     "(ambient + emission only); tiny and huge keep their direction", pts, mats, lights, frame, check)


def point_cases() -> list[PointCase]:
    """The hand-made point cases: each of the model's edges, in both specular models where it matters."""
    return (_two_models(_grazing) + [_l_minus_v()] + _two_models(_shininess) + [
        _cone(30.0, [0.0, 1.0, 20.0, 128.0, 200.0, 1000.0], "points on the cone boundary, exponents 0..1000",
              "inside iff V_obj . V_light >= cos theta_l; on the boundary either side is accepted "
              "within cos_alpha's error; exponent 0 gives f_ang = 1 inside"),
        _cone(0.0, [0.0, 10.0], "cutoff 0", "only the cone axis is lit (cos_alpha >= 1)"),
        _cone(90.0, [0.0, 3.0], "cutoff 90", "the half space; the rim (cos_alpha = 0) is inside, "
              "f_ang = 1 there for exponent 0, 0^a = 0 for a > 0"),
        _distance(), _intensities(), _normals()])


def generated_cases(n: int = 20_000, seed: int = 7) -> PointCase:
    """Seeded random inputs concentrated on the hard regions (hypothesis would shrink a failure;
    the sampler is NumPy so 10^4+ values go to the GPU in one dispatch)."""
    from wgpu_illum.conform.modelcheck import random_case
    rng = np.random.default_rng(seed)
    pts, mats, lights, frame = random_case(n, seed=seed)
    k = n // 4
    li = pts["light"]
    pts["position"][:k] = lights["position"][li[:k]] + rng.normal(size=(k, 3)) * 10.0 ** rng.uniform(-30, 0, (k, 1))
    pts["normal"][k:2 * k] *= 10.0 ** rng.uniform(-35, 35, (k, 1))
    mats["n_s"][::3] = 10.0 ** rng.uniform(3, 4, len(mats["n_s"][::3]))
    return PointCase(f"generated ({n} points, seed {seed})", "all of the above regimes at random: within bounds, finite",
                     pts, mats, lights, frame)


def run_point_case(case: PointCase, ctx=None) -> CaseResult:
    from wgpu_illum.gpu.points import shade_points_gpu
    g = shade_points_gpu(case.points, case.materials, case.lights, case.frame, ctx)
    with np.errstate(all="ignore"):
        r = ref.shade_points(case.points, case.materials, case.lights, case.frame)
        b = B.shade_points_bounds(case.points, case.materials, case.lights, case.frame)
    worst = 0.0
    nonfinite = 0
    for t in ALL_TERMS:
        gv = g[t][:, :3].astype(np.float64)
        nonfinite += int((~np.isfinite(gv)).sum())
        worst = max(worst, float(np.nan_to_num(np.abs(gv - r[t][:, :3]) / np.maximum(b[t], 1e-300), nan=np.inf).max()))
    failure = case.check(g, r) if case.check else None
    return CaseResult(case.name, case.intended, "points", int(len(case.points)), nonfinite, worst,
                      int(b["ambiguous"].sum()), failure)


# -- image-level hard cases ------------------------------------------------------------------------

def image_cases(tmp_dir):
    """(ImageCase, intended) pairs: meshes and transforms that stress the pipeline."""
    from pathlib import Path

    from wgpu_illum.conform.suites import ImageCase
    from wgpu_illum.scene.model import (Camera, Material, Object, Output, PointLight, Primitive, Scene, SpotLight, Transform)
    tmp = Path(tmp_dir)
    tmp.mkdir(parents=True, exist_ok=True)
    light = [PointLight(position=(1.5, 2.0, 3.0), attenuation=(1, 0.1, 0.02)),
             SpotLight(position=(0, 3, 1), direction=(0, -1, -0.3), cutoff=30, exponent=5)]
    mat = {"default": Material(k_s=(0.5, 0.5, 0.5), n_s=40)}

    def scene(objects, w=64, h=48, cam=None):
        # the target is off the primitives' symmetry lines, so no pixel centre sits on a mesh edge
        return Scene(camera=cam or Camera(eye=(0, 0.5, 4), target=(0.0123, 0.0456, 0)), lights=light, materials=mat, objects=objects,
                     ambient=(0.05,) * 3, output=Output(width=w, height=h))

    sliver = tmp / "sliver.obj"
    sliver.write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nv 0 0 0\nv 1e-4 1 0\nv -1 1.0000001 0\nv 1 1.0000001 0\n"
                      "f 1 2 3\nf 1 3 4\nf 5 6 5\nf 4 3 7\nf 7 3 8\nf 1 1 2\n")
    badn = tmp / "bad_normals.obj"
    badn.write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvn 0 0 0\nvn nan 0 1\nvn 0 0 1\nvn inf 0 0\n"
                    "f 1//1 2//2 3//3\nf 1//1 3//3 4//4\n")
    dup = tmp / "duplicates.obj"
    dup.write_text("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nv 1 -1 0\nv 1 1 0\nf 1 2 3\nf 1 6 4\nf 1 5 6\n")
    cases = []
    for shading in ("flat", "gouraud", "phong"):
        cases.append((ImageCase(f"zero-area-and-sliver-{shading}", "hard", scene([Object(mesh=str(sliver), shading=shading, normals="uniform")])),
                      "zero-area faces get zero normals (ambient + emission), slivers shade finite"))
        cases.append((ImageCase(f"zero-nan-normals-{shading}", "hard", scene([Object(mesh=str(badn), shading=shading)])),
                      "zero/NaN/Inf normals in the file are recomputed at load (uniform weighting)"))
        cases.append((ImageCase(f"duplicate-vertices-{shading}", "hard", scene([Object(mesh=str(dup), shading=shading)])),
                      "duplicate vertices render as separate vertices; no NaN"))
        cases.append((ImageCase(f"non-uniform-negative-scale-{shading}", "hard", scene([
            Object(primitive=Primitive("sphere", {"segments": 24, "rings": 12}), shading=shading,
                   transform=Transform(translate=(-0.8, 0, 0), scale=(-0.6, 1.2, 0.4))),
            Object(primitive=Primitive("torus"), shading=shading,
                   transform=Transform(translate=(0.9, 0, 0), rotate=(50, 20, 0), scale=(0.5, -0.8, 0.5)))])),
            "inverse-transpose normals, outward; winding reversed on upload for det < 0"))
        far = 1e5
        cases.append((ImageCase(f"far-from-origin-1e5-{shading}", "hard", Scene(
            camera=Camera(eye=(far, far + 0.5, far + 4), target=(far, far, far)),
            lights=[PointLight(position=(far + 1.5, far + 2, far + 3))], materials=mat, ambient=(0.05,) * 3,
            objects=[Object(primitive=Primitive("sphere", {"segments": 24, "rings": 12}), shading=shading,
                            transform=Transform(translate=(far, far, far)))], output=Output(width=64, height=48))),
            "eye-space shading: model-view composed in float64 cancels the 1e5 offset"))
    cases.append((ImageCase("1x1-image", "hard", scene([Object(primitive=Primitive("plane", {"size": [40, 40]}),
                                                                transform=Transform(rotate=(90, 0, 0)))], 1, 1,
                                                        Camera(eye=(0, 0.5, 4), target=(3, 7, 0)))),
                  "one pixel, its centre well inside one triangle of a plane facing the camera"))
    cases.append((ImageCase("max-width-16384x1", "hard", scene([Object(primitive=Primitive("plane", {"size": [40, 40]}),
                                                                        transform=Transform(rotate=(90, 0, 0)))], 16384, 1)),
                  "the maximum texture width, one row"))
    cases.append((ImageCase("max-height-1x16384", "hard", scene([Object(primitive=Primitive("plane", {"size": [40, 40]}),
                                                                         transform=Transform(rotate=(90, 0, 0)))], 1, 16384)),
                  "the maximum texture height, one column"))
    return cases


def run(tmp_dir, ctx=None, renderer=None, progress=None, generated: int = 20_000):
    """All hard cases; returns (list of CaseResult, list of conformance.ImageResult)."""
    from wgpu_illum.conform.suites import image_report
    from wgpu_illum.gpu.renderer import Renderer
    renderer = renderer or Renderer(ctx)
    results = []
    pcs = point_cases() + ([generated_cases(generated)] if generated else [])
    for i, c in enumerate(pcs):
        r = run_point_case(c, renderer.ctx)
        results.append(r)
        if progress:
            progress(f"[points {i + 1}/{len(pcs)}] {c.name}: err/bound {r.worst_ratio:.3f}, NaN/Inf {r.nonfinite}"
                     f"{'' if r.ok else ' FAILED ' + (r.failure or '')}")
    images = []
    ics = image_cases(tmp_dir)
    for i, (c, intended) in enumerate(ics):
        r = image_report(renderer, c)
        r.note = intended
        results.append(CaseResult(c.name, intended, "image", r.figures.n, r.nonfinite, r.figures.worst_ratio,
                                  r.coverage["partial"],
                                  None if (r.coverage["full_mismatch"] + r.coverage["empty_mismatch"]) == 0
                                  else f"coverage mismatches: {r.coverage}"))
        images.append(r)
        if progress:
            progress(f"[images {i + 1}/{len(ics)}] {c.name}: err/bound {r.figures.worst_ratio:.3f}")
    return results, images


def format_table(results) -> str:
    lines = ["| case | level | values | NaN/Inf | err/bound | ambiguous | ok | intended behaviour |",
             "|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r.name} | {r.level} | {r.values} | {r.nonfinite} | {r.worst_ratio:.3f} | {r.ambiguous} | "
                     f"{'yes' if r.ok else 'NO: ' + (r.failure or 'bound')} | {r.intended} |")
    return "\n".join(lines)
