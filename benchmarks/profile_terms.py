"""Where a bench-scene frame's time goes, term by term: the same frame rendered with one part of
the model's WGSL replaced at a time, each variant in its own device (its own shader cache), all
timed in shuffled interleaved rounds (each timed frame after one of its own), GPU time from
timestamp queries.  A diagnostic for the speed targets of ``wgpu-illum bench``; the ablated
images are wrong on purpose and never leave this script.

    python benchmarks/profile_terms.py [--rounds 15]

Prints, for the 2-light (point + spot) Phong frame and the Gouraud compute pass of the bench
scene, each variant's median GPU milliseconds and its share of the unablated frame; and the
Gouraud frame beside the fill floor and Mesa GL's fixed-function frame (8-bit, uint8 delivery).
"""

from __future__ import annotations

import argparse
import statistics
import sys

import wgpu_illum.gpu.shaders as shaders
from wgpu_illum.bench.configs import bench_scene
from wgpu_illum.bench.floor import FillFloor
from wgpu_illum.bench.timing import head_to_head
from wgpu_illum.gpu.context import Context
from wgpu_illum.gpu.renderer import Renderer

_LOOP_BODY = "    let r = re_direct(get_incident_light(light, geometry.position), geometry, material);"
_SPECULAR = ("    let specular = specular_term(material.specular_model, material.k_s, incident.specular,\n"
             "                                 geometry.normal, incident.direction, geometry.view, material.n_s);")
_SPOT = "    if light.kind == LIGHT_SPOT {\n        return get_spot_light(light, p);\n    }"

# (file, text, replacement): what each variant leaves out
VARIANTS = {
    "whole model": [],
    "no lights (the loop body reads one field)": [
        ("light_loop.wgsl", _LOOP_BODY, "    let r = ReflectedLight(light.diffuse, vec3f(0.0), vec3f(0.0));")],
    "no specular term": [("lighting.wgsl", _SPECULAR, "    let specular = vec3f(0.0);")],
    "no f_rad f_ang (att = 1)": [("lighting.wgsl", "let att = incident.f_rad * incident.f_ang;", "let att = 1.0;")],
    "spotlight as a point light": [("lighting.wgsl", _SPOT, "")],
    "x^n as x * n (no exp2/log2)": [("lighting.wgsl", "return exp2(n * log2(min(x, 1.0)));",
                                     "return min(x, 1.0) * n;")],
    # not an ablation: the whole model, with lights and material read from uniform buffers in the
    # fragment stage (Renderer(flat_varyings=False)) instead of flat varyings
    "whole model, uniform loads per fragment": [],
}
RENDERER_OPTIONS = {"whole model, uniform loads per fragment": {"flat_varyings": False}}


def _patched(subs):
    original = shaders.read_source

    def read(name):
        s = original(name)
        for f, a, b in subs:
            if f == name:
                if a not in s:
                    sys.exit(f"profile_terms: wgsl/{f} no longer contains the text this variant replaces: {a[:60]!r}")
                s = s.replace(a, b)
        return s
    return original, read


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=15)
    o = p.parse_args(argv)
    phong = bench_scene("phong")
    gouraud = bench_scene("gouraud")
    renderers = {}
    for name, subs in VARIANTS.items():
        original, read = _patched(subs)
        shaders.read_source = read
        try:
            r = Renderer(context=Context(), **RENDERER_OPTIONS.get(name, {}))
            r.render_frame(phong)            # compiles this variant's pipelines with its sources
            r.render_frame(gouraud)
        finally:
            shaders.read_source = original
        renderers[name] = r
    print(f"compiled {len(renderers)} variants; {o.rounds} rounds", file=sys.stderr)
    fns = {}
    for name, r in renderers.items():
        fns[("phong", name)] = lambda r=r: r.render_frame(phong, gpu_timing=True).timings.get("gpu_ms", {})
        fns[("gouraud", name)] = lambda r=r: r.render_frame(gouraud, color_format="rgba8unorm", dtype="uint8",
                                                            gpu_timing=True).timings.get("gpu_ms", {})
    base = renderers["whole model"]
    floor = FillFloor(base.ctx, gouraud, "rgba8unorm")
    fns[("gouraud", "fill floor")] = lambda: {"render": floor.frame(gpu_timing=True, dtype="uint8")[1] or 0.0}
    try:
        from wgpu_illum.bench.peers import MesaGLPeer
        gl = MesaGLPeer(gouraud)
        fns[("gouraud", "Mesa GL")] = lambda: (gl.frame(), {})[1]
    except Exception as e:   # noqa: BLE001 - the peer is optional
        print(f"Mesa GL unavailable: {e}", file=sys.stderr)
    gpu = {k: [] for k in fns}
    walls = head_to_head(fns, o.rounds, warmup=1, seed=0, on_result=lambda k, g: gpu[k].append(g),
                         progress=lambda line: print(line.split(":")[0], file=sys.stderr, flush=True))
    res = {k: list(zip(walls[k], gpu[k])) for k in fns}
    for mode in ("phong", "gouraud"):
        rows = [(k[1], v) for k, v in res.items() if k[0] == mode]
        whole = statistics.median(sum(g.values()) for _, g in res[(mode, "whole model")])
        print(f"\n{mode} frame of the bench scene (2 lights: point + spot), median of {o.rounds}:")
        print(f"  {'variant':44} {'wall ms':>8} {'GPU ms':>8}  {'GPU / whole':>11}  passes (GPU ms)")
        for name, v in rows:
            wall = statistics.median(w for w, _ in v)
            passes = {}
            for _, g in v:
                for pk, pv in g.items():
                    passes.setdefault(pk, []).append(pv)
            gpu = statistics.median(sum(g.values()) for _, g in v) if passes else None
            share = f"{gpu / whole:11.2f}" if gpu is not None and whole else f"{'':11}"
            per = ", ".join(f"{pk} {statistics.median(pv):.1f}" for pk, pv in passes.items())
            print(f"  {name:44} {wall:8.1f} {gpu if gpu is not None else float('nan'):8.1f}  {share}  {per}")
    print("\nGPU ms come from timestamp queries and are indicative; lavapipe reports about 0.1 ms for any "
          "compute pass, so compare the Gouraud variants (whose ablations act on the compute pass) by wall time.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
