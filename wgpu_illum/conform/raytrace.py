"""The ray tracer's conformance (``wgpu-illum conform --suite raytrace``).

Depth 0 against the rasteriser: with ``max_depth = 0`` and no shadows, the ray-traced image is the
Phong raster image sampled at the ray's hit instead of the rasteriser's interpolation.  Both are
checked against the float64 twin at their own sample points (reference/image.py reshade on each
one's visibility: the ray tracer's is its primary hits), each with reshade's derived bound B_r,
B_t; the two images then differ by at most

    |R - T| <= B_r + B_t + |ref_R - ref_T|

on the fully covered pixels where both sampled the same triangle (the last term: the exact model
at the two sample points, i.e. what the two barycentrics of one pixel centre mean).  Pixels no
ray hits are the escaping primary rays' environment (cs_rt_background), checked against the
background pass's twin and bound (reshade: the cube along the pixel centre's view ray), plus the
float32 rounding of the stored value (u |ref|, u = 2^-24: all a constant background has).

Deeper rays: every wave's shading is re-evaluated in float64 at the GPU's own rays and hits
(reference/raytrace.py reshade_hits, whose docstring derives the bounds: w I_local, the children's
directions and weights), hits near a shadow edge or at the onset of total internal reflection
counted apart (:func:`hits_case`).  Whole images against the twin ray tracer, which casts its own
float64 rays (the same waves), are reported too (max, 99th percentile, share over 1/255, over the
pixels whose primary hit agrees): there two rays that part at an edge may see different things,
which no rounding bound covers.
"""

from __future__ import annotations

import copy

import numpy as np

from wgpu_illum.conform.report import figures
from wgpu_illum.reference.image import reshade
from wgpu_illum.reference.raycast import F32_U
from wgpu_illum.reference.raster import FULL, rasterize
from wgpu_illum.reference.raytrace import trace
from wgpu_illum.scene.model import (Camera, DirectionalLight, Material, Object, Output, PointLight, Primitive, Scene,
                                    SpotLight, Transform)


def depth0_scenes(size=(64, 48)) -> dict:
    """The depth-0 cases: a Phong sphere over a plane under a point light (local viewer), a torus
    under a spotlight and a directional light (infinite viewer, Blinn)."""
    w, h = size
    mats = {"red": Material(k_d=(0.8, 0.2, 0.2), k_s=(0.5,) * 3, n_s=40.0, specular_model="phong"),
            "floor": Material(k_d=(0.6,) * 3), "gold": Material(k_d=(0.7, 0.5, 0.1), k_s=(0.6,) * 3, n_s=80.0)}
    floor = Object(primitive=Primitive("plane", {"size": (6.0, 6.0)}), material="floor",
                   transform=Transform(translate=(0.0, -1.0, 0.0)), shading="phong")
    cam = Camera(eye=(0.0, 1.5, 5.0), target=(0.0, 0.0, 0.0), fov_y=40.0)
    a = Scene(camera=cam, ambient=(0.05,) * 3, lights=[PointLight(position=(3.0, 4.0, 4.0))], materials=mats,
              objects=[Object(primitive=Primitive("sphere", {"segments": 16, "rings": 8}), material="red",
                              shading="phong"), floor], output=Output(width=w, height=h))
    b = Scene(camera=cam, ambient=(0.05,) * 3, viewer="infinite", materials=mats, output=Output(width=w, height=h),
              lights=[SpotLight(position=(2.0, 4.0, 3.0), direction=(-2.0, -4.0, -3.0), cutoff=35.0, exponent=4.0),
                      DirectionalLight(direction=(1.0, -1.0, -0.5), intensity=0.5)],
              objects=[Object(primitive=Primitive("torus", {"major_segments": 24, "minor_segments": 12}),
                              material="gold", shading="phong", transform=Transform(rotate=(60.0, 0.0, 0.0))),
                       floor])
    return {"sphere-point": a, "torus-spot-directional": b}


MAP_SCENES = ("textures.toml", "bump.toml", "envmap.toml", "whitted.toml")


def map_scenes(size=(64, 36)) -> dict:
    """The example scenes with maps (textures, bump maps, environment maps on objects and as the
    background) as depth-0 cases; every texture's filter "linear" (the ray tracer samples level 0,
    and so does the rasteriser then)."""
    from pathlib import Path
    from wgpu_illum.scene.files import load_scene
    folder = Path(__file__).resolve().parents[2] / "assets" / "scenes"
    out = {}
    for name in MAP_SCENES:
        if (folder / name).is_file():
            s = load_scene(folder / name).with_overrides(width=size[0], height=size[1])
            for m in s.materials.values():
                if m.texture is not None:
                    m.texture.filter = "linear"
            out[name.removesuffix(".toml")] = s
    return out


def _raster_twin(scene: Scene) -> Scene:
    """The scene as the depth-0 comparison draws it: Phong, one sample, no shadows, no k_r / k_t."""
    s = scene.with_overrides(shading="phong", samples=1, method="raster")
    for light in s.lights:
        light.shadows = False
    for m in s.materials.values():
        m.k_r, m.k_t = (0.0,) * 3, (0.0,) * 3
    return s


def depth0_case(renderer, scene: Scene) -> dict:
    """The depth-0 comparison of the module docstring: figures of R and T against their twins and
    of T against R with the derived bound, over the fully covered pixels on the same triangle."""
    s = _raster_twin(scene)
    r = renderer.render_frame(s, visibility=True, method="raster")
    st = copy.deepcopy(s)
    st.raytrace.max_depth, st.raytrace.samples = 0, 1
    t = renderer.render_frame(st, visibility=True, method="raytrace")
    ref_r, b_r, cov_r = reshade(r.plan, r.visibility)
    ref_t, b_t, cov_t = reshade(t.plan, t.visibility)
    same = np.all(r.visibility[..., :2] == t.visibility[..., :2], -1)
    full = (rasterize(r.plan).kind == FULL) & cov_r & cov_t & same
    R, T = (x.color[..., :3].astype(np.float64) for x in (r, t))
    bound = b_r + b_t + np.abs(ref_r - ref_t)
    bg = ~cov_r & ~cov_t
    # + the float32 rounding of the image (a constant background's value, once)
    b_bg = b_r[bg] + F32_U * np.abs(ref_r[bg])
    return {"background": figures(T[bg], ref_r[bg], b_bg),"pixels": int(full.sum()), "covered": int(cov_r.sum()),
            "other_triangle": int((cov_r & cov_t & ~same).sum()),
            "raster_vs_twin": figures(R[full], ref_r[full], b_r[full]),
            "raytrace_vs_twin": figures(T[full], ref_t[full], b_t[full]),
            "raytrace_vs_raster": figures(T[full], R[full], bound[full]),
            "sample_point_term_max": float(np.abs(ref_r - ref_t)[full].max()) if full.any() else 0.0}


def hits_case(renderer, scene: Scene) -> dict:
    """Every wave's shading re-evaluated at the GPU's own hits (reference/raytrace.py reshade_hits):
    the hits compared and in an ambiguity band, and the worst err/bound of w I_local, of the
    children's directions and weights (<= 1 conforms)."""
    from wgpu_illum.gpu.raytrace import trace_frame
    from wgpu_illum.plan.frame import make_plan
    from wgpu_illum.reference.raytrace import reshade_hits, scene_casters
    plan = make_plan(scene.with_overrides(method="raytrace"), renderer.assets)
    record: list = []
    renderer.ctx.checked("ray tracing (recorded)", lambda: trace_frame(renderer, plan, record))
    _, occluded = scene_casters(plan)
    worst = {"shading": 0.0, "dir_r": 0.0, "dir_t": 0.0, "weights": 0.0}
    n = amb = 0
    for entry in record:
        h = reshade_hits(plan, entry, occluded)
        ok = ~h["ambiguous"]
        n += int(ok.sum())
        amb += int((~ok).sum())
        if not ok.any():
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            worst["shading"] = max(worst["shading"], float(np.nan_to_num(
                np.abs(h["gpu"] - h["twin"]) / h["bound"], nan=np.inf)[ok].max()))
            worst["dir_r"] = max(worst["dir_r"], float(np.nan_to_num(h["dir_r"] / h["dir_r_bound"])[ok].max()))
            worst["dir_t"] = max(worst["dir_t"], float(np.nan_to_num(h["dir_t"] / h["dir_t_bound"])[ok].max()))
            wb = np.maximum(h["w_bound"], 1e-300)
            worst["weights"] = max(worst["weights"], float((np.maximum(h["w_r"], h["w_t"]) / wb)[ok].max()))
    return {"hits": n, "ambiguous": amb, "worst": worst, "ok": all(v <= 1.0 for v in worst.values())}


def twin_case(renderer, scene: Scene) -> dict:
    """A ray-traced image against the twin ray tracer: the figures over the pixels whose primary
    hit (object, triangle) agrees, and the count of those that disagree."""
    g = renderer.render_frame(scene, visibility=scene.raytrace.samples == 1, method="raytrace")
    ref, first = trace(g.plan)
    diff = np.abs(g.color[..., :3].astype(np.float64) - ref).max(-1)
    agree = np.ones(diff.shape, bool)
    if g.visibility is not None:
        vis = g.visibility.reshape(-1, 4)
        hit = first["hit"].astype(bool)
        agree = ((vis[:, 0] == np.where(hit, first["object"] + 1, 0))
                 & (~hit | (vis[:, 1] == first["triangle"]))).reshape(diff.shape)
    d = diff[agree]
    return {"pixels": int(agree.sum()), "primary_disagree": int((~agree).sum()), "max": float(d.max()),
            "p99": float(np.quantile(d, 0.99)), "over_1_255": float((d > 1 / 255).mean()),
            "rays_per_wave": g.timings.get("rays_per_wave")}


def glass_scene(depth: int, ior: float = 1.5, size=(48, 36)) -> Scene:
    """The sphere-point scene with a mirror floor (k_r 0.4), a glass sphere (k_t 0.9, k_r 0.1,
    ``ior``) and the point light's shadows, ray traced to ``depth``."""
    s = depth0_scenes(size)["sphere-point"]
    s.method = "raytrace"
    s.raytrace.max_depth = depth
    s.lights[0].shadows = True
    s.materials["floor"].k_r = (0.4,) * 3
    s.materials["glass"] = Material(k_a=(0.0,) * 3, k_d=(0.0,) * 3, k_s=(0.5,) * 3, n_s=60.0, k_t=(0.9,) * 3,
                                    k_r=(0.1,) * 3, ior=ior)
    s.objects.append(Object(primitive=Primitive("sphere", {"segments": 12, "rings": 6, "radius": 0.5}),
                            material="glass", transform=Transform(translate=(1.2, -0.4, 1.2))))
    return s


def twin_scenes(size=(48, 36)) -> dict:
    """The deeper cases: :func:`glass_scene` at max_depth 0, 4 and 16, and at ior 1 (no bending)."""
    return {f"glass-depth{d}-ior{ior:g}": glass_scene(d, ior, size) for d, ior in ((0, 1.5), (4, 1.5), (16, 1.5), (4, 1.0))}


def run(renderer, progress=None) -> tuple[str, bool]:
    """The suite: a text table and whether every depth-0 case is within its bound."""
    lines = ["depth 0 vs raster Phong (fully covered, same triangle): pixels, worst err/bound R-twin, T-twin, T-R; "
             "background pixels, worst err/bound"]
    ok = True
    for name, s in {**depth0_scenes(), **map_scenes()}.items():
        r = depth0_case(renderer, s)
        ok &= all(r[k].ok for k in ("raster_vs_twin", "raytrace_vs_twin", "raytrace_vs_raster", "background"))
        lines.append(f"  {name:26} {r['pixels']:6d}  {r['raster_vs_twin'].worst_ratio:.4f}  "
                     f"{r['raytrace_vs_twin'].worst_ratio:.4f}  {r['raytrace_vs_raster'].worst_ratio:.4f}; "
                     f"{r['background'].n // 3:6d}  {r['background'].worst_ratio:.4f}")
        if progress:
            progress(f"raytrace depth 0: {name}")
    lines.append("each wave at the GPU's hits: hits, ambiguous, worst err/bound of w I, reflected and refracted "
                 "directions, weights")
    for name, s in twin_scenes().items():
        r = hits_case(renderer, s)
        ok &= r["ok"]
        w = r["worst"]
        lines.append(f"  {name:26} {r['hits']:6d} {r['ambiguous']:4d}  {w['shading']:.4f}  {w['dir_r']:.4f}  "
                     f"{w['dir_t']:.4f}  {w['weights']:.4f}")
    lines.append("GPU vs twin ray tracer (pixels with the same primary hit): pixels, disagree, max, p99, rays per wave")
    for name, s in twin_scenes().items():
        r = twin_case(renderer, s)
        lines.append(f"  {name:26} {r['pixels']:6d} {r['primary_disagree']:4d}  {r['max']:.2e}  {r['p99']:.2e}  "
                     f"{r['rays_per_wave']}")
        if progress:
            progress(f"raytrace twin: {name}")
    return "\n".join(lines), bool(ok)
