"""The raster path's variants against each other and the peers, interleaved in one process
(docs/raster-profile.md): every frame of the bench scene (bench/configs.py) at 1024x1024 delivered
as uint8, as `wgpu-illum bench` times them, with the renderer's switches of gpu/pipelines.py
(VERTEX_BUFFERS, VERTEX_LIGHTING) set per frame, beside Mesa GL with GL_CULL_FACE (the same
triangles), pygfx and the fill-rate floor.  Shuffled rounds, one untimed frame of the same
contestant before each timed one; medians of wall clock and of process CPU time (lavapipe's
threads included), and the ratios.

    python benchmarks/raster_ab.py [--density 80k 1.3M] [--rounds 11] [--groups gouraud phong floor] [--base main]

``--base``: also that commit's frame (its wgsl/ read with ``git show``, both switches off, on the
same device with pipeline caches of its own), so that a change to the shared WGSL
(wgsl/lighting.wgsl) is timed too.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import subprocess
from pathlib import Path

import numpy as np

import wgpu_illum.gpu.pipelines as gp
import wgpu_illum.gpu.shaders as shaders
from wgpu_illum.bench.configs import bench_scene
from wgpu_illum.bench.timing import wall_and_cpu
from wgpu_illum.gpu.renderer import Renderer

# name -> the switches of gpu/pipelines.py
VARIANTS = {
    "storage pulls + compute": {"VERTEX_BUFFERS": False, "VERTEX_LIGHTING": False},
    "vertex buffers + compute": {"VERTEX_BUFFERS": True, "VERTEX_LIGHTING": False},
    "vertex buffers + vertex lighting": {"VERTEX_BUFFERS": True, "VERTEX_LIGHTING": True},
}


@contextlib.contextmanager
def switches(values: dict):
    old = {k: getattr(gp, k) for k in values}
    for k, v in values.items():
        setattr(gp, k, v)
    try:
        yield
    finally:
        for k, v in old.items():
            setattr(gp, k, v)


def ours(r: Renderer, scene, variant: dict, fmt: str = "rgba8unorm"):
    """Our frame of ``scene`` with the ``variant`` switches, delivered as uint8 (rgba8unorm) or,
    with ``fmt="rgba32float"``, float32 (the bench's 1-light-Phong-vs-floor group)."""
    dtype = "uint8" if fmt == "rgba8unorm" else "float32"

    def frame():
        with switches(variant):
            return r.render_frame(scene, color_format=fmt, dtype=dtype).color
    return frame


OFF = {"VERTEX_BUFFERS": False, "VERTEX_LIGHTING": False}


def base_frame(base: str, scene, ctx, fmt: str = "rgba8unorm"):
    """A frame function of commit ``base``'s shaders, both switches off: a Renderer on the same
    Context, whose modules are assembled from ``git show base:wgsl/...`` into caches of their own,
    swapped in for its frames (as benchmarks/raycast_ab.py does).  The same device: a variant on a
    second Context timed 1.3-1.5x slower or faster depending on which device was made first."""
    root = Path(__file__).resolve().parents[1]

    def git(*args):
        return subprocess.run(["git", *args], check=True, capture_output=True, text=True, cwd=root).stdout
    src = {n: git("show", f"{base}:wgsl/{n}") for n in git("ls-tree", "--name-only", f"{base}:wgsl").split()
           if n.endswith(".wgsl")}
    stock = shaders.read_source
    r = Renderer(ctx)
    caches = ({}, {})
    frame = ours(r, scene, OFF, fmt)

    def swapped():
        saved = ctx._modules, ctx._pipelines
        ctx._modules, ctx._pipelines = caches
        try:
            return frame()
        finally:
            ctx._modules, ctx._pipelines = saved
    shaders.read_source = lambda n: src[n] if n in src else stock(n)
    try:
        swapped()
    finally:
        shaders.read_source = stock
    return swapped


def contestants(group: str, density: str, r: Renderer, base: str | None = None) -> dict:
    """name -> a no-argument frame function (draw + readback into a uint8 NumPy array)."""
    out = {}
    if group == "gouraud":
        scene = bench_scene("gouraud", density)
        if base:
            out[f"ours gouraud, {base}"] = base_frame(base, scene, r.ctx)
        for name, v in VARIANTS.items():
            out[f"ours gouraud, {name}"] = ours(r, scene, v)
        try:
            from wgpu_illum.bench.peers import MesaGLPeer
            out["Mesa GL (cull)"] = MesaGLPeer(scene, cull_faces=True).frame
        except Exception as e:   # noqa: BLE001 - a missing peer must not stop the comparison
            print(f"Mesa GL unavailable: {e}")
    elif group == "phong":
        scene = bench_scene("phong", density)
        if base:
            out[f"ours phong, {base}"] = base_frame(base, scene, r.ctx)
        for name in ("storage pulls + compute", "vertex buffers + compute"):
            out[f"ours phong, {name.split(' +')[0]}"] = ours(r, scene, VARIANTS[name])
        try:
            from wgpu_illum.bench.peers import PygfxPeer
            out["pygfx"] = PygfxPeer(scene).frame
        except Exception as e:   # noqa: BLE001
            print(f"pygfx unavailable: {e}")
    elif group == "floor":
        from wgpu_illum.bench.floor import FillFloor
        # as the bench's group: rgba32float delivered as float32, the floor on the bench scene's geometry
        scene = bench_scene("phong", density, lights=1)
        if base:
            out[f"ours phong 1 light, {base}"] = base_frame(base, scene, r.ctx, "rgba32float")
        for name in ("storage pulls + compute", "vertex buffers + compute"):
            out[f"ours phong 1 light, {name.split(' +')[0]}"] = ours(r, scene, VARIANTS[name], "rgba32float")
        floor = FillFloor(r.ctx, scene, "rgba32float")
        out["fill floor"] = lambda: floor.frame()[0]
    return out


def run(fns: dict, rounds: int, seed: int = 1) -> dict:
    """name -> (wall ms list, cpu ms list), interleaved in shuffled rounds (two warm-up frames each)."""
    return wall_and_cpu(fns, rounds, seed, warmup=2)


def report(group: str, density: str, res: dict) -> None:
    med = {k: (statistics.median(w), statistics.median(c)) for k, (w, c) in res.items()}
    first = next(iter(med))
    print(f"\n{group} {density} (load {os.getloadavg()[0]:.2f}); ratio = {first!r} / row, wall and CPU")
    for k, (w, c) in med.items():
        q1, q3 = np.percentile(res[k][0], [25, 75])
        print(f"  {k:44s} wall {w:7.1f} ms (IQR {q1:.1f}-{q3:.1f})  cpu {c:7.1f} ms   "
              f"ratio {med[first][0] / w:5.2f} / {med[first][1] / c:5.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--density", nargs="+", default=["80k", "1.3M"])
    ap.add_argument("--groups", nargs="+", default=["gouraud", "phong", "floor"])
    ap.add_argument("--rounds", type=int, default=11)
    ap.add_argument("--base", default=None, help="also time this commit's shaders (git show)")
    a = ap.parse_args()
    os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")
    r = Renderer()
    for density in a.density:
        for group in a.groups:
            fns = contestants(group, density, r, a.base)
            # every variant of ours draws the same image (bit for bit)
            imgs = {k: f() for k, f in fns.items() if k.startswith("ours")}
            ref = next(iter(imgs.values()))
            same = all(np.array_equal(ref, v) for v in imgs.values())
            print(f"{group} {density}: our variants' images identical: {same}")
            report(group, density, run(fns, a.rounds))


if __name__ == "__main__":
    main()
