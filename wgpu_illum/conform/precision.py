"""Precision with distance from the origin: the same local scene translated 1e0 ... 1e6 units.

wgpu-illum composes model-view matrices in float64 on the CPU and shades in eye space, so the GPU
only ever sees camera-relative values and the error should not grow with the offset.  For each
offset this renders the translated scene and measures its shading error against the truth (the
float64 reference from the exact float64 matrices, at the GPU's own coverage), beside what a
world-space float32 pipeline would have had as inputs (the same reference shaded from vertex and
light positions transformed in float32 world coordinates, simulated on the CPU).

``wgpu-illum conform --precision`` prints the table and writes ``precision.png`` (matplotlib).
"""

from __future__ import annotations

import copy

import numpy as np

from wgpu_illum.reference import lighting as ref
from wgpu_illum.reference.image import reshade
from wgpu_illum.scene.model import (Camera, Material, Object, Output, PointLight, Primitive, Scene, SpotLight, Transform)

OFFSETS = tuple(10.0 ** k for k in range(0, 7))
DIRECTION = np.array([1.0, -0.5, 0.7]) / np.linalg.norm([1.0, -0.5, 0.7])


def local_scene(w=128, h=96, shading="phong") -> Scene:
    return Scene(camera=Camera(eye=(0.3, 1.2, 4.0), target=(0, 0, 0)), ambient=(0.05,) * 3,
                 lights=[PointLight(position=(2.0, 3.0, 2.0), attenuation=(1, 0.05, 0.02)),
                         SpotLight(position=(-1.5, 3.0, 1.0), direction=(0.4, -1.0, -0.3), cutoff=30, exponent=10)],
                 materials={"default": Material(k_d=(0.7, 0.6, 0.5), k_s=(0.6, 0.6, 0.6), n_s=80)},
                 objects=[Object(primitive=Primitive("sphere", {"segments": 48, "rings": 24}), shading=shading),
                          Object(primitive=Primitive("plane", {"size": [6, 6], "divisions": [4, 4]}), shading=shading,
                                 transform=Transform(translate=(0, -1, 0)))],
                 output=Output(width=w, height=h))


def translated(scene: Scene, offset) -> Scene:
    s = copy.deepcopy(scene)
    o = np.asarray(offset, dtype=np.float64)
    s.camera.eye = tuple(np.add(s.camera.eye, o))
    s.camera.target = tuple(np.add(s.camera.target, o))
    for light in s.lights:
        if hasattr(light, "position"):
            light.position = tuple(np.add(light.position, o))
    for obj in s.objects:
        obj.transform.translate = tuple(np.add(obj.transform.translate, o))
    return s


def world_f32_error(plan, visibility, truth, covered) -> float:
    """Max abs shading error a world-space float32 pipeline would have at the same pixels: vertex
    and light positions taken to world space and then to eye space in float32 (simulated)."""
    from wgpu_illum.reference.image import interpolate
    out = np.zeros_like(truth)
    view32 = plan.view.astype(np.float32)
    lights = plan.lights.copy()
    inv_view = np.linalg.inv(plan.view)
    for i in range(len(lights)):
        # the light as a world-space float32 position, then to eye space in float32
        wp = (inv_view @ np.append(lights["position"][i].astype(np.float64), 1.0))[:3].astype(np.float32)
        lights["position"][i] = (view32[:3, :3] @ wp + view32[:3, 3]).astype(np.float32)
    bary_all = visibility[..., 2:4].copy().view(np.float32).astype(np.float64)
    for obj in plan.objects:
        sel = visibility[..., 0] == obj.index + 1
        if not sel.any():
            continue
        model = inv_view @ obj.model_view
        m32 = model.astype(np.float32)
        p = obj.mesh.positions.astype(np.float32)
        world = p @ m32[:3, :3].T + m32[:3, 3]                     # float32 world positions
        eye = (world @ view32[:3, :3].T + view32[:3, 3]).astype(np.float64)
        N = obj.mesh.normals.astype(np.float64) @ obj.nm32.T
        fid = visibility[..., 1][sel].astype(np.int64)
        b12 = bary_all[sel]
        bary = np.concatenate([1.0 - b12.sum(-1, keepdims=True), b12], -1)
        faces = obj.mesh.faces.astype(np.int64)
        P, _ = interpolate(eye, faces, fid, bary)
        Nn, _ = interpolate(N, faces, fid, bary)
        g = ref.make_geometry(plan.frame["viewer"], P, Nn)
        out[sel] = ref.reflected_sum(ref.shade(g, obj.record["material"], plan.frame, lights))
    return float(np.abs(out - truth)[covered].max())


def run(renderer=None, offsets=OFFSETS, shading="phong", progress=None) -> list[dict]:
    from wgpu_illum.gpu.renderer import Renderer
    renderer = renderer or Renderer()
    base = local_scene(shading=shading)
    rows = []
    for off in offsets:
        s = translated(base, DIRECTION * off)
        res = renderer.render_frame(s, visibility=True)
        truth, _, covered = reshade(res.plan, res.visibility, exact=True)
        _, bound, _ = reshade(res.plan, res.visibility)
        err = np.abs(res.color[..., :3].astype(np.float64) - truth)[covered]
        rows.append({"offset": off, "pixels": int(covered.sum()), "max_abs": float(err.max()),
                     "rms": float(np.sqrt(np.mean(err ** 2))), "max_bound": float(bound[covered].max()),
                     "world_f32_max_abs": world_f32_error(res.plan, res.visibility, truth, covered)})
        if progress:
            progress(f"offset {off:.0e}: max abs err {rows[-1]['max_abs']:.3g} "
                     f"(world-space float32 would be {rows[-1]['world_f32_max_abs']:.3g})")
    return rows


def format_table(rows) -> str:
    lines = ["| offset (units) | pixels | max abs err (eye space, GPU) | RMS | max abs err with world-space float32 inputs (simulated; shaded in float64) |",
             "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['offset']:.0e} | {r['pixels']} | {r['max_abs']:.3g} | {r['rms']:.3g} | {r['world_f32_max_abs']:.3g} |")
    return "\n".join(lines)


def plot(rows, path) -> str | None:
    """Log-log plot of the table; returns the path, or None without matplotlib."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    off = [r["offset"] for r in rows]
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    ax.loglog(off, [max(r["max_abs"], 1e-12) for r in rows], "o-", label="wgpu-illum (eye space, GPU), max abs")
    ax.loglog(off, [max(r["rms"], 1e-12) for r in rows], "s--", label="wgpu-illum RMS")
    ax.loglog(off, [max(r["world_f32_max_abs"], 1e-12) for r in rows], "^-", label="world-space float32 inputs (simulated)")
    ax.set_xlabel("distance of the scene from the world origin (units)")
    ax.set_ylabel("shading error vs float64 truth")
    ax.set_title("Precision with distance from the origin")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return str(path)
