"""The ray-tracing hard cases of issue 14 (part 5) that conform/raytrace.py's other cases do not
already cover, each with its intended behaviour (docs/raytrace-hardcases.md says why):

- *light exactly on a surface*: a point light with shadows on the ground plane under a sphere, in
  each shading mode.  Intended: on the ground N.L = 0 exactly (no diffuse, no specular; the f32
  sign of N.L decides, which reshade's bound admits); on the sphere the shadow ray ends on the
  plane at t = 1, so V = 1 exactly and either answer lies within rounding (the ambiguity band).
  Checked: GPU vs twin within the bound outside the band, and no sphere pixel darkened but by
  its own facets' terminator (Phong; the predicted set below).  Before the shadow ray's far end
  was moved off surfaces (shadows.wgsl e(s)), 47 / 165 / 37 sphere pixels (Phong / Gouraud / flat
  at 64x48) were darkened there, in the twin too: a hit on the plane at t = 1 - O(eps).  Reported:
  the ground pixels that N.L's rounding lights (the specular's N.L > 0 step).
- *shadow terminator on a coarse mesh*: a low-poly sphere (8 x 5) with smooth normals under a
  light low over its horizon, in each mode.  Intended: per fragment (Phong), a point on a facet
  whose geometric normal faces away from the light while its interpolated normal faces it sends
  its shadow ray into the mesh: V = 0 (the classic terminator artefact); per vertex (Gouraud) and
  per face (flat) never: a vertex of a convex mesh (or a facet's centroid with the facet's own
  normal) sees every direction above its plane.  Checked: GPU vs twin within the bound outside
  the band, and the darkened sphere pixels are exactly the predicted set n_F.L < 0 < N.L (but for
  pixels where n_F.L is within rounding of 0).
- *total internal reflection at the critical angle*: the camera inside a glass box (ior 1.5,
  k_t = 1) looking at its top face at the critical angle, so that sin(theta) = 1/ior runs through
  the image.  Intended: refracted (to the lit ceiling outside) below, totally reflected above.
  Checked: every wave at the GPU's hits within reshade_hits' derived bounds (hits at the onset
  counted apart), the GPU image against the twin ray tracer on the pixels within 2 degrees of the
  critical angle on each side (max difference), and both sides populated.

ior 1 and max_depth 0 and 16 are conform/raytrace.py's twin_scenes (glass-depth0, -depth16,
-depth4-ior1) and tests/raytrace (test_ior_one_does_not_bend).
"""

from __future__ import annotations

import copy
import math

import numpy as np

from wgpu_illum.reference.image import reshade
from wgpu_illum.reference.shadows import scene_shadow, shadow_ray_delta, shifted_shadows
from wgpu_illum.scene.model import Camera, Material, Object, Output, PointLight, Primitive, Scene, Transform
from wgpu_illum.core.paths import save_figure

SHADINGS = ("phong", "gouraud", "flat")
SPHERE_C, SPHERE_R = (0.0, 0.8, 0.0), 0.6
LIGHT_ON_PLANE = (1.1, 0.0, 0.4)
LIGHT_LOW = (3.0, 1.6, 0.5)
IOR = 1.5


def sphere_over_plane(shading: str, light_pos, size=(64, 48), segments: int = 8, rings: int = 5) -> Scene:
    """A coarse sphere (smooth normals) over the plane y = 0 under one point light with shadows."""
    return Scene(camera=Camera(eye=(0.0, 1.5, 3.2), target=(0.0, 0.5, 0.0), fov_y=40.0), ambient=(0.05,) * 3,
                 output=Output(width=size[0], height=size[1]), lights=[PointLight(position=light_pos, shadows=True)],
                 materials={"default": Material(k_s=(0.3,) * 3, n_s=20.0)},
                 objects=[Object(primitive=Primitive("plane", {"size": (4.0, 4.0), "divisions": (4, 4)}), shading=shading),
                          Object(primitive=Primitive("sphere", {"radius": SPHERE_R, "segments": segments, "rings": rings}),
                                 shading=shading, transform=Transform(translate=SPHERE_C))])


def shadow_case(renderer, scene: Scene) -> dict:
    """The shadowed frame against the twin (reshade with the twin's V_l): pixels beyond the bound,
    of them outside the ambiguity band (must be 0), the band, the worst err/bound outside it; and
    the frame itself (visibility, colour) and its shadow-free twin for the callers' checks."""
    res = renderer.render_frame(scene, visibility=True)
    plan = res.plan
    ref, bound, covered = reshade(plan, res.visibility, shadow=scene_shadow(plan.objects, plan.eye_to_world))
    err = np.abs(res.color[..., :3].astype(np.float64) - ref)
    beyond = covered & (err > bound).any(-1)
    band = np.zeros_like(beyond)
    for term in shifted_shadows(plan.objects, plan.eye_to_world, shadow_ray_delta(plan)):
        moved, _, _ = reshade(plan, res.visibility, shadow=term)
        band |= covered & (np.abs(moved - ref) > 1e-9).any(-1)
    ok_px = covered & ~band
    ratio = float((err / np.maximum(bound, 1e-300))[ok_px].max()) if ok_px.any() else 0.0
    off = copy.deepcopy(scene)
    off.lights[0].shadows = False
    unshadowed = renderer.render_frame(off).color[..., :3].astype(np.float64)
    darkened = covered & (np.abs(unshadowed - res.color[..., :3]).max(-1) > 1e-3)
    return {"beyond": int(beyond.sum()), "outside_band": int((beyond & ~band).sum()), "band": int(band.sum()),
            "worst": ratio, "darkened": darkened, "band_mask": band, "res": res, "unshadowed": unshadowed,
            "ok": int((beyond & ~band).sum()) == 0 and ratio <= 1.0}


def light_on_surface_case(renderer, shading: str, size=(64, 48)) -> dict:
    c = shadow_case(renderer, sphere_over_plane(shading, LIGHT_ON_PLANE, size))
    ids = c["res"].visibility[..., 0]
    sphere_dark = c["darkened"] & (ids == 2)
    pred, unsure = predicted_terminator(c["res"], LIGHT_ON_PLANE)      # the facets' own terminator (Phong)
    other = sphere_dark & ~(pred if shading == "phong" else np.zeros_like(pred)) & ~unsure
    c.update(sphere_darkened=int(sphere_dark.sum()), sphere_darkened_in_band=int((sphere_dark & c["band_mask"]).sum()),
             sphere_terminator=int((sphere_dark & pred).sum()), sphere_darkened_otherwise=int(other.sum()),
             ground_lit=int(((ids == 1) & (c["unshadowed"].max(-1) > 0.05 * 0.2 + 1e-3)).sum()))
    # intended: V = 1 on the sphere but for its own facets' terminator (Phong): the plane through the
    # light shadows nothing (the ray's far end is moved off it, shadows.wgsl e(s))
    c["ok"] = c["ok"] and c["sphere_darkened_otherwise"] == 0
    return c


def predicted_terminator(res, light_pos=LIGHT_LOW) -> tuple[np.ndarray, np.ndarray]:
    """(predicted, unsure) per pixel of the sphere: its facet's geometric normal faces away from the
    light (n_F.L < 0) - the shadow ray enters the mesh - where the pixel is lit at all; unsure
    where |n_F.L| is within rounding (1e-4 of |L|) of 0."""
    plan = res.plan
    vis = res.visibility
    obj = plan.objects[1]
    mesh = obj.mesh
    fid = vis[..., 1].astype(np.int64)
    on = vis[..., 0] == 2
    m = np.asarray(obj.model, np.float64)
    v = mesh.positions.astype(np.float64) @ m[:3, :3].T + m[:3, 3]
    f = mesh.faces[np.where(on, fid, 0)]
    a, b, cc = v[f[..., 0]], v[f[..., 1]], v[f[..., 2]]
    n_f = np.cross(b - a, cc - a)
    n_f /= np.linalg.norm(n_f, axis=-1, keepdims=True)
    bary = res.barycentrics().astype(np.float64)
    p = bary[..., 0:1] * a + bary[..., 1:2] * b + bary[..., 2:3] * cc
    to_l = np.asarray(light_pos, np.float64) - p
    to_l /= np.linalg.norm(to_l, axis=-1, keepdims=True)
    d = np.einsum("...i,...i", n_f, to_l)
    return on & (d < 0), on & (np.abs(d) < 1e-4)


def terminator_case(renderer, shading: str, size=(64, 48)) -> dict:
    c = shadow_case(renderer, sphere_over_plane(shading, LIGHT_LOW, size))
    res = c["res"]
    on = res.visibility[..., 0] == 2
    dark = c["darkened"] & on
    if shading == "phong":
        lit = on & (c["unshadowed"].max(-1) > 0.05 * 0.2 + 1e-3)
        pred, unsure = predicted_terminator(res)
        pred &= lit
        mismatch = (pred != dark) & ~unsure
    else:                          # per vertex and per face: no self-shadow on a convex mesh
        pred = np.zeros_like(dark)
        mismatch = dark
    c.update(sphere_darkened=int(dark.sum()), predicted=int(pred.sum()), mismatch=int(mismatch.sum()))
    c["ok"] = c["ok"] and c["mismatch"] == 0
    return c


# ------------------------------------------------------------------------------------------------
# total internal reflection at the critical angle
# ------------------------------------------------------------------------------------------------

def tir_scene(size=(48, 36), ior: float = IOR) -> Scene:
    """The camera inside a glass box (side 4, centred at the origin), looking at the top face at the
    critical angle from its normal; a lit ceiling above the box outside."""
    th = math.asin(1.0 / ior)
    s = Scene(camera=Camera(eye=(0.0, 0.0, 0.0), target=(math.sin(th), math.cos(th), 0.0), up=(0.0, 0.0, 1.0),
                            fov_y=30.0, near=0.05, far=50.0),
              ambient=(0.05,) * 3, output=Output(width=size[0], height=size[1], background=(0.2, 0.3, 0.5, 1.0)),
              lights=[PointLight(position=(1.5, 2.6, 0.0), intensity=1.0)],
              materials={"glass": Material(k_a=(0.0,) * 3, k_d=(0.0,) * 3, k_s=(0.0,) * 3, k_t=(1.0,) * 3, ior=ior),
                         "ceiling": Material(k_a=(0.3, 0.1, 0.1), k_d=(0.9, 0.5, 0.2))},
              objects=[Object(primitive=Primitive("box", {"size": (4.0, 4.0, 4.0)}), material="glass", shading="phong"),
                       Object(primitive=Primitive("plane", {"size": (30.0, 30.0), "divisions": (4, 4)}), material="ceiling",
                              shading="phong", transform=Transform(translate=(0.0, 3.0, 0.0), rotate=(180.0, 0.0, 0.0)))])
    s.method = "raytrace"
    s.raytrace.max_depth = 4
    return s


def incidence_on_top(plan) -> np.ndarray:
    """Per pixel (centre rays), sin(theta) of the primary ray at the box's top face (NaN where the ray
    leaves through another face first)."""
    from wgpu_illum.core.pixelrays import primary_rays
    _, d, _ = primary_rays(plan.view, plan.projection, plan.width, plan.height, 1)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    top = (d[:, 1] > 0) & (d[:, 1] >= np.abs(d[:, 0])) & (d[:, 1] >= np.abs(d[:, 2]))
    s = np.sqrt(np.maximum(0.0, 1.0 - d[:, 1] ** 2))
    return np.where(top, s, np.nan).reshape(plan.height, plan.width)


def tir_case(renderer, size=(48, 36), window_deg: float = 2.0) -> dict:
    from wgpu_illum.conform.raytrace import hits_case
    from wgpu_illum.reference.raytrace import trace
    s = tir_scene(size)
    h = hits_case(renderer, s)
    g = renderer.render_frame(s, visibility=True, method="raytrace")
    ref, _ = trace(g.plan)
    diff = np.abs(g.color[..., :3].astype(np.float64) - ref).max(-1)
    theta = np.degrees(np.arcsin(incidence_on_top(g.plan)))
    crit = math.degrees(math.asin(1.0 / IOR))
    below = (theta < crit) & (theta > crit - window_deg)
    above = (theta > crit) & (theta < crit + window_deg)
    out = {"hits": h["hits"], "ambiguous": h["ambiguous"], "worst": h["worst"],
           "below": int(below.sum()), "above": int(above.sum()),
           "max_below": float(diff[below].max()) if below.any() else None,
           "max_above": float(diff[above].max()) if above.any() else None,
           "closest_deg": float(np.nanmin(np.abs(theta - crit))),
           "colour_below": ref[below].mean(0).tolist() if below.any() else None,
           "colour_above": ref[above].mean(0).tolist() if above.any() else None}
    out["ok"] = bool(h["ok"] and out["below"] > 0 and out["above"] > 0)
    return out


def run(renderer, progress=None) -> tuple[list[str], bool]:
    """The hard cases' lines for conform --suite raytrace, and whether all hold."""
    lines = ["hard cases (docs/raytrace-hardcases.md): pixels beyond the bound / of them outside the band "
             "(must be 0), worst err/bound outside the band"]
    ok = True
    for shading in SHADINGS:
        c = light_on_surface_case(renderer, shading)
        ok &= c["ok"]
        lines.append(f"  light on the plane, {shading:7}: {c['beyond']:4d} / {c['outside_band']}  {c['worst']:.4f}; "
                     f"sphere pixels darkened {c['sphere_darkened']}, by the facets' own terminator "
                     f"{c['sphere_terminator']}, otherwise {c['sphere_darkened_otherwise']} (must be 0); ground "
                     f"pixels lit by N.L's rounding {c['ground_lit']}")
        if progress:
            progress(f"raytrace hard: light on the plane, {shading}")
    for shading in SHADINGS:
        c = terminator_case(renderer, shading)
        ok &= c["ok"]
        lines.append(f"  terminator 8x5 sphere, {shading:7}: {c['beyond']:4d} / {c['outside_band']}  {c['worst']:.4f}; "
                     f"sphere pixels self-shadowed {c['sphere_darkened']}, predicted (n_F.L < 0 < N.L) "
                     f"{c['predicted']}, mismatches {c['mismatch']}")
        if progress:
            progress(f"raytrace hard: terminator, {shading}")
    t = tir_case(renderer)
    ok &= t["ok"]
    w = t["worst"]
    lines.append(f"  critical angle (ior {IOR}, camera in glass): {t['hits']} hits, {t['ambiguous']} at the onset; worst "
                 f"err/bound {w['shading']:.4f} {w['dir_r']:.4f} {w['dir_t']:.4f} {w['weights']:.4f}; within 2 deg "
                 f"below: {t['below']} px (max |GPU - twin| {t['max_below']:.1e}), above: {t['above']} px "
                 f"({t['max_above']:.1e}); nearest pixel {t['closest_deg']:.3f} deg from it")
    return lines, bool(ok)


def picture(renderer, path, size=(160, 120)) -> str:
    """The hard cases side by side for docs/raytrace-hardcases.md: the terminator in the three modes
    (shadows, and the self-shadowed pixels against the prediction), the light on the plane, the
    critical angle (with the sin(theta) = 1/ior curve)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from wgpu_illum.images.color import linear_to_srgb
    show = lambda x: linear_to_srgb(np.clip(np.asarray(x)[..., :3], 0, 1))
    fig, axes = plt.subplots(2, 4, figsize=(16, 7.4), dpi=100)
    for j, shading in enumerate(SHADINGS):
        c = terminator_case(renderer, shading, size)
        axes[0, j].imshow(show(c["res"].color))
        axes[0, j].set_title(f"terminator, {shading}: self-shadowed {c['sphere_darkened']} px", fontsize=9)
    c = terminator_case(renderer, "phong", size)
    pred, unsure = predicted_terminator(c["res"])
    lit = c["unshadowed"].max(-1) > 0.05 * 0.2 + 1e-3
    m = np.full(pred.shape + (3,), 0.15)
    on = c["res"].visibility[..., 0] == 2
    m[on] = 0.5
    m[on & pred & lit] = (0.2, 0.4, 1.0)
    m[c["darkened"] & on] = (1.0, 0.8, 0.0)
    m[c["darkened"] & on & pred & lit] = (0.1, 0.8, 0.2)
    axes[0, 3].imshow(m)
    axes[0, 3].set_title("phong: predicted n_F.L < 0 < N.L and darkened (green),\n"
                         "darkened only (yellow), predicted only (blue)", fontsize=9)
    for j, shading in enumerate(("phong", "gouraud")):
        c = light_on_surface_case(renderer, shading, size)
        axes[1, j].imshow(show(c["res"].color))
        axes[1, j].set_title(f"light on the plane, {shading}: sphere darkened {c['sphere_darkened']} px\n"
                             f"({c['sphere_terminator']} its terminator), ground lit by rounding {c['ground_lit']} px",
                             fontsize=9)
    s = tir_scene(size)
    g = renderer.render_frame(s, method="raytrace")
    axes[1, 2].imshow(show(g.color))
    theta = np.degrees(np.arcsin(incidence_on_top(g.plan)))
    axes[1, 2].contour(theta, levels=[math.degrees(math.asin(1 / IOR))], colors="white", linewidths=0.8)
    axes[1, 2].set_title("camera in glass (ior 1.5): refracted to the ceiling below\nthe critical angle "
                         "(white), totally reflected above", fontsize=9)
    axes[1, 3].axis("off")
    for ax in axes.ravel():
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    return save_figure(fig, path)


if __name__ == "__main__":      # python -m wgpu_illum.conform.rt_hard OUT.png: the picture
    import sys
    from wgpu_illum.gpu.renderer import Renderer
    print(picture(Renderer(), sys.argv[1] if len(sys.argv) > 1 else "out/raytrace-hardcases.png"))
