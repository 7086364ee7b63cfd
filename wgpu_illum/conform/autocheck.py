"""How well ``shading = "auto"`` predicts: the measured Gouraud error against plan.auto's estimate.

It renders (Gouraud and Phong on the same spheres), so it lives with the conformance tools, above
the GPU side, and not in the plan, which only predicts.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.plan.auto import DEFAULT_BUDGET, predicted_gouraud_error


def validate(renderer=None, budgets=(DEFAULT_BUDGET, 0.02), progress=None, segments=(12, 24, 48, 96, 192),
             shininess=(5.0, 30.0, 200.0)) -> list[dict]:
    """Measured max |Gouraud - Phong| (over pixels both cover) against the prediction, on spheres
    of several tessellations and shininesses; returns rows with the choice and whether it met the
    budget."""
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.plan.frame import make_plan
    from wgpu_illum.gpu.renderer import Renderer
    from wgpu_illum.scene.model import (Camera, Material, Object, Output, PointLight, Primitive, Scene)
    renderer = renderer or Renderer()
    rows = []
    for seg in segments:
        for n_s in shininess:
            s = Scene(camera=Camera(eye=(0, 0.4, 3.2)), lights=[PointLight(position=(2, 2.5, 3))],
                      materials={"default": Material(k_d=(0.7, 0.5, 0.4), k_s=(0.5, 0.5, 0.5), n_s=n_s)},
                      objects=[Object(primitive=Primitive("sphere", {"segments": seg, "rings": seg // 2}))],
                      output=Output(width=160, height=120))
            g = renderer.render_frame(s, shading="gouraud", visibility=True)
            p = renderer.render_frame(s, shading="phong", visibility=True)
            both = (g.visibility[..., 0] > 0) & (p.visibility[..., 0] > 0)
            measured = float(np.abs(g.color[..., :3] - p.color[..., :3])[both].max())
            plan = make_plan(s, AssetCache())
            pred = predicted_gouraud_error(plan.objects[0], plan.lights, plan.frame)
            for budget in budgets:
                choice = "gouraud" if pred <= budget else "phong"
                rows.append({"segments": seg, "n_s": n_s, "budget": budget, "predicted": pred, "measured": measured,
                             "choice": choice, "met": choice == "phong" or measured <= budget,
                             "gouraud_would_meet": measured <= budget})
            if progress:
                progress(f"sphere {seg} segments, n_s {n_s:g}: predicted {pred:.3g}, measured {measured:.3g}")
    return rows


def format_table(rows) -> str:
    lines = ["| sphere segments | n_s | budget | predicted Gouraud error | measured | auto picks | budget met | Gouraud would have met |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['segments']} | {r['n_s']:g} | {r['budget']:.3g} | {r['predicted']:.3g} | {r['measured']:.3g} | "
                     f"{r['choice']} | {'yes' if r['met'] else 'NO'} | {'yes' if r['gouraud_would_meet'] else 'no'} |")
    return "\n".join(lines)
