"""Conformance suites: how far every GPU number is from its float64 twin, against derived bounds.

Two levels, both at identical inputs:

- **terms** (``point_report``): the WGSL model on random shading points (``cs_shade_points``) vs
  ``reference.lighting.shade_points``, per term (ambient+emission, diffuse, specular per model,
  f_rad, f_ang, total), each error against ``reference.bounds`` point by point.
- **images** (``image_report``): a frame's colour vs the float64 re-shading of its own visibility
  buffer (``reference.image.reshade``), on the pixels the NumPy rasteriser
  (``reference.raster``) classifies as FULL; its FULL/EMPTY pixels must also have the GPU's object
  and face.  PARTIAL pixels are counted, not held to the bound (dEQP's rule).

Every measured figure is printed beside its tolerance, the same figure computed from the bound
(:mod:`wgpu_illum.conform.report` lists them).

``run`` writes a JSON and a Markdown report and one heat map of err/bound per image case, and
returns whether everything conformed (the CLI exits 1 otherwise).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wgpu_illum.conform.report import Figures, Report, figures, flip_mean, heatmap_rgba, write_report
from wgpu_illum.core import enums
from wgpu_illum.reference import bounds as B
from wgpu_illum.reference import lighting as ref_lighting
from wgpu_illum.reference.image import edge_mask, reshade
from wgpu_illum.reference.raster import FULL, compare_coverage, rasterize
from wgpu_illum.scene.model import (Camera, DirectionalLight, Material, Object, Output, PointLight, Primitive, Scene, SpotLight, Transform)


# -- term level -----------------------------------------------------------------------------------

def point_report(n: int = 100_000, seed: int = 0, ctx=None) -> dict:
    """Per viewer mode and term: Figures of cs_shade_points vs the float64 twin."""
    from wgpu_illum.conform.modelcheck import random_case
    from wgpu_illum.gpu.points import shade_points_gpu
    out = {}
    for viewer, vname in ((enums.VIEWER_LOCAL, "local"), (enums.VIEWER_INFINITE, "infinite")):
        pts, mats, lights, frame = random_case(n, seed + viewer, viewer)
        g = shade_points_gpu(pts, mats, lights, frame, ctx)
        r = ref_lighting.shade_points(pts, mats, lights, frame)
        b = B.shade_points_bounds(pts, mats, lights, frame)
        model = mats["specular_model"][pts["material"]]
        terms = {
            "ambient+emission": (g["ambient"][:, :3], r["ambient"][:, :3], b["ambient"]),
            "diffuse": (g["diffuse"][:, :3], r["diffuse"][:, :3], b["diffuse"]),
            "specular phong": tuple(x[model == enums.SPECULAR_PHONG] for x in (g["specular"][:, :3], r["specular"][:, :3], b["specular"])),
            "specular blinn": tuple(x[model == enums.SPECULAR_BLINN] for x in (g["specular"][:, :3], r["specular"][:, :3], b["specular"])),
            "attenuation f_rad": (g["factors"][:, 0], r["factors"][:, 0], b["f_rad"]),
            "spot factor f_ang": (g["factors"][:, 1], r["factors"][:, 1], b["f_ang"]),
            "total": (g["total"][:, :3], r["total"][:, :3], b["total"]),
        }
        out[vname] = {k: figures(*v) for k, v in terms.items()}
        out[vname]["_meta"] = {"points": n, "ambiguous": int(b["ambiguous"].sum()),
                               "nonfinite": int((~np.isfinite(g["total"])).sum())}
    return out


# -- image level ----------------------------------------------------------------------------------

@dataclass
class ImageCase:
    name: str
    feature: str
    scene: Scene
    note: str = ""


@dataclass
class ImageResult:
    name: str
    feature: str
    shading: str
    size: tuple
    figures: Figures
    coverage: dict
    edge_pixels: int
    heatmap: str | None = None
    seconds: float = 0.0
    note: str = ""
    nonfinite: int = 0

    @property
    def ok(self) -> bool:
        return self.nonfinite == 0 and self.figures.ok and self.coverage["full_mismatch"] == 0 and self.coverage["empty_mismatch"] == 0


def image_report(renderer, case: ImageCase, heatmap_dir: Path | None = None) -> ImageResult:
    t0 = time.perf_counter()
    res = renderer.render_frame(case.scene, visibility=True, samples=1)
    ref, bound, covered = reshade(res.plan, res.visibility)
    cov = rasterize(res.plan)
    cmp = compare_coverage(cov, res.visibility)
    full = (cov.kind == FULL) & covered
    g = res.color[..., :3].astype(np.float64)
    fig = figures(g[full], ref[full], bound[full])
    # FLIP over the whole frame (partial and background pixels as rendered in both images)
    ref_img = np.where(covered[..., None], ref, ref if res.plan.background_env is not None else g)
    fig.flip = flip_mean(ref_img, g)
    if fig.flip is not None:
        fig.flip_tol = max(flip_mean(ref_img, ref_img + bound * covered[..., None]),
                           flip_mean(ref_img, np.maximum(ref_img - bound * covered[..., None], 0.0)))
    shading = ",".join(sorted({o.shading for o in case.scene.objects})) or "-"
    out = ImageResult(case.name, case.feature, shading, (res.plan.width, res.plan.height), fig, cmp,
                      int((edge_mask(res.visibility) & covered).sum()), note=case.note,
                      nonfinite=int((~np.isfinite(res.color)).sum()))
    if heatmap_dir is not None:
        from wgpu_illum.images.write import write_image
        ratio = np.where(covered[..., None], np.abs(g - ref) / np.maximum(bound, 1e-300), 0.0).max(-1)
        path = Path(heatmap_dir) / f"{case.name}.png"
        write_image(path, heatmap_rgba(ratio, covered, covered & (cov.kind != FULL)))
        out.heatmap = str(path)
    out.seconds = time.perf_counter() - t0
    return out


def _base_scene(w: int, h: int, lights, material: Material, shading: str, viewer="local", ambient=(0.05,) * 3):
    return Scene(
        camera=Camera(eye=(0.4, 1.6, 4.6), target=(0, -0.1, 0), fov_y=45),
        ambient=ambient, viewer=viewer, lights=lights,
        materials={"default": Material(k_a=(0.3, 0.3, 0.3), k_d=(0.6, 0.6, 0.6)), "m": material},
        objects=[Object(primitive=Primitive("sphere", {"segments": 40, "rings": 20}), material="m", shading=shading,
                        transform=Transform(translate=(-0.9, 0, 0))),
                 Object(primitive=Primitive("torus", {"major_segments": 40, "minor_segments": 16}), material="m",
                        shading=shading, transform=Transform(translate=(1.0, 0, 0), rotate=(70, 0, 10), scale=(0.7, 0.7, 0.7))),
                 Object(primitive=Primitive("plane", {"size": [6, 6], "divisions": [6, 6]}), shading=shading,
                        transform=Transform(translate=(0, -1, 0)))],
        output=Output(width=w, height=h, background=(0.02, 0.02, 0.03, 1.0)))


def default_suite(size=(128, 96)) -> list[ImageCase]:
    """Scenes that each isolate one feature of the model, in every shading mode."""
    w, h = size
    point = PointLight(position=(2.5, 3.0, 2.5))
    features = {
        "ambient+emission": ([], Material(k_a=(0.5, 0.3, 0.2), k_d=(0.7, 0.7, 0.7), emission=(0.05, 0.1, 0.0)),
                             "no lights: I = emission + k_a I_a", {"ambient": (0.3, 0.3, 0.3)}),
        "diffuse": ([point], Material(k_a=(0, 0, 0), k_d=(0.8, 0.5, 0.3)), "Lambert only (k_s = 0)", {}),
        "specular phong": ([point], Material(k_a=(0, 0, 0), k_d=(0, 0, 0), k_s=(1, 1, 1), n_s=50, specular_model="phong"),
                           "Phong (V.R)^50 only", {}),
        "specular blinn": ([point], Material(k_a=(0, 0, 0), k_d=(0, 0, 0), k_s=(1, 1, 1), n_s=200, specular_model="blinn"),
                           "Blinn (N.H)^200 only", {}),
        "attenuation": ([PointLight(position=(0.2, 1.2, 0.8), attenuation=(0.1, 0.8, 1.5), intensity=3.0,
                                    ambient=(0.1, 0.1, 0.1))],
                        Material(k_d=(0.7, 0.7, 0.7), k_s=(0.3, 0.3, 0.3), n_s=20), "close light, a0 small, per-light ambient", {}),
        "spot": ([SpotLight(position=(0.0, 3.0, 1.0), direction=(0.0, -1.0, -0.3), cutoff=25.0, exponent=20.0)],
                 Material(k_d=(0.7, 0.7, 0.7), k_s=(0.5, 0.5, 0.5), n_s=30), "cone edge and exponent 20", {}),
        "directional, infinite viewer": ([DirectionalLight(direction=(-0.3, -1.0, -0.5))],
                                         Material(k_d=(0.6, 0.6, 0.7), k_s=(0.6, 0.6, 0.6), n_s=40),
                                         "w = 0 light, V = +z", {"viewer": "infinite"}),
        "16 lights": ([PointLight(position=(3 * math.cos(k), 2.0 + 0.1 * k, 3 * math.sin(k)), intensity=0.2,
                                  color=(1.0, 0.6 + 0.02 * k, 0.4)) for k in range(16)],
                      Material(k_d=(0.7, 0.7, 0.7), k_s=(0.4, 0.4, 0.4), n_s=60), "sum over lights", {}),
    }
    cases = []
    for fname, (lights, mat, note, extra) in features.items():
        for shading in ("flat", "gouraud", "phong"):
            s = _base_scene(w, h, lights, mat, shading, **extra)
            cases.append(ImageCase(f"{fname.replace(' ', '-').replace(',', '')}-{shading}", fname, s, note))
    # maps: the example scenes, each loaded once; shadings None = as written (Phong-only maps)
    from pathlib import Path
    from wgpu_illum.scene.files import load_scene
    scenes = Path(__file__).resolve().parents[2] / "assets" / "scenes"
    map_cases = (
        ("textures.toml", "texture-maps", "texture map", ("flat", "gouraud", "phong"),
         "base-colour texture: mesh uvs, cylindrical, box, planar; trilinear"),
        ("bump.toml", "bump-map", "bump map", (None,), "height map, Blinn's perturbation, tangent frames from uvs"),
        ("displacement.toml", "displacement", "displacement map", ("phong",),
         "GPU subdivision level 3, crack-free; bump map beside it (Phong-only)"),
        ("lightmap.toml", "light-map", "light map", ("flat", "gouraud", "phong"),
         "xatlas uv2, dilation; multiply (texture x light map) and add"),
        ("envmap.toml", "environment-map", "environment map", (None,), "equirect sky to cube on the GPU; mix, add, refraction"),
    )
    for fname, prefix, feature, shadings, note in map_cases:
        if not (scenes / fname).is_file():
            continue
        base = load_scene(scenes / fname).with_overrides(width=w, height=h * 9 // 12 if w == 128 else h)
        for shading in shadings:
            scene = base if shading is None else base.with_overrides(shading=shading)
            cases.append(ImageCase(f"{prefix}-{shading or 'phong'}", feature, scene, note))
    return cases


def scene_cases(paths, size=None) -> list[ImageCase]:
    from wgpu_illum.scene.files import load_scene
    cases = []
    for p in paths:
        s = load_scene(p)
        if size:
            s = s.with_overrides(width=size[0], height=size[1])
        cases.append(ImageCase(Path(p).stem, "scene file", s.with_overrides(samples=1), str(p)))
    return cases


def run(cases: list[ImageCase], out_dir: Path | None, points: int = 100_000, renderer=None, progress=None) -> Report:
    from wgpu_illum.gpu.renderer import Renderer
    renderer = renderer or Renderer()
    report = Report(adapter=renderer.ctx.adapter.summary)
    if points:
        report.terms = point_report(points, ctx=renderer.ctx)
    heat_dir = None
    if out_dir is not None:
        heat_dir = Path(out_dir) / "heatmaps"
        heat_dir.mkdir(parents=True, exist_ok=True)
    for i, case in enumerate(cases):
        r = image_report(renderer, case, heat_dir)
        report.images.append(r)
        if progress:
            progress(f"[{i + 1}/{len(cases)}] {case.name}: err/bound {r.figures.worst_ratio:.3f}, "
                     f"{r.coverage['partial']} partial px, {'ok' if r.ok else 'VIOLATED'} ({r.seconds:.1f} s)")
    if out_dir is not None:
        write_report(report, Path(out_dir))
    return report
