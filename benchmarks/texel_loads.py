"""What one dependent random vec4 load costs on this adapter, by where the data lives (issue 14,
docs/raycast-profile.md "Third round"): a storage buffer, a texel fetch (textureLoad of an rgba32uint
texture), a uniform buffer; 65536 invocations each chase K loads through a hash chain, so every
address depends on the last load, as a BVH traversal's do.  Checks that each pair of layouts
reads the same values, then times interleaved rounds (wall and process CPU, lavapipe's threads
included) and prints ns a load.

    python benchmarks/texel_loads.py [--loads 64] [--rounds 5]

On lavapipe (Mesa 22.3) a storage load with per-lane addresses is a scalar loop over the 8 lanes
with a bounds test each (gallivm lp_bld_nir_soa.c emit_load_mem); a texel fetch and a uniform load
with per-lane offsets are one vector gather.  Measured here (load 1.6, CPU ns a load): storage 58
(16 MiB) and 28 (64 KiB), texture 23 (16 MiB) and 3.5 (64 KiB), uniform 2.8 (64 KiB, the binding's
limit): why wgsl/raycast.wgsl reads its records from textures.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from wgpu_illum.gpu.context import Context

N_BIG = 1 << 20          # vec4 records: 16 MiB
N_SMALL = 1 << 12        # 64 KiB, a uniform binding's limit
WIDTH = 4096             # texels a row
INVOCATIONS = 1 << 16

_COMMON = """
@group(0) @binding(1) var<storage, read_write> outv: array<u32>;
fn h(x: u32) -> u32 { var v = x * 747796405u + 2891336453u; v = ((v >> ((v >> 28u) + 4u)) ^ v) * 277803737u; return (v >> 22u) ^ v; }
"""


def _source(kind: str, n: int, loads: int) -> str:
    decl = {"storage": "@group(0) @binding(0) var<storage, read> buf: array<vec4<u32>>;",
            "texture": "@group(0) @binding(0) var tex: texture_2d<u32>;",
            "uniform": f"struct U {{ d: array<vec4<u32>, {n}> }}\n@group(0) @binding(0) var<uniform> ub: U;"}[kind]
    load = {"storage": "buf[i]", "texture": f"textureLoad(tex, vec2<u32>(i & {WIDTH - 1}u, i / {WIDTH}u), 0)",
            "uniform": "ub.d[i]"}[kind]
    return _COMMON + decl + f"""
@compute @workgroup_size(64) fn main(@builtin(global_invocation_id) g: vec3<u32>) {{
  var i = h(g.x) & {n - 1}u; var acc = 0u;
  for (var k = 0u; k < {loads}u; k++) {{ let r = {load}; acc += r.x ^ r.w; i = (r.y ^ r.z ^ acc) & {n - 1}u; }}
  outv[g.x] = acc;
}}"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loads", type=int, default=64)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args(argv)
    ctx = Context()
    dev, wgpu = ctx.device, ctx.wgpu
    S = wgpu.BufferUsage
    data = np.random.default_rng(0).integers(0, 2**31, size=(N_BIG, 4), dtype=np.uint32)
    out = dev.create_buffer(size=INVOCATIONS * 4, usage=S.STORAGE | S.COPY_SRC)
    storage = ctx.buffer(data, S.STORAGE)
    uniform = ctx.buffer(data[:N_SMALL], S.UNIFORM)
    tex = dev.create_texture(size=(WIDTH, N_BIG // WIDTH, 1), format=wgpu.TextureFormat.rgba32uint,
                             usage=wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_DST)
    ctx.queue.write_texture({"texture": tex}, data.tobytes(), {"bytes_per_row": WIDTH * 16, "rows_per_image": N_BIG // WIDTH},
                            (WIDTH, N_BIG // WIDTH, 1))
    view = tex.create_view()

    def make(kind, n):
        module = dev.create_shader_module(code=_source(kind, n, a.loads))
        pipe = dev.create_compute_pipeline(layout="auto", compute={"module": module, "entry_point": "main"})
        res = {"storage": {"buffer": storage}, "texture": view, "uniform": {"buffer": uniform}}[kind]
        bg = dev.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=[
            {"binding": 0, "resource": res}, {"binding": 1, "resource": {"buffer": out}}])
        return pipe, bg

    cases = {"storage 16 MiB": make("storage", N_BIG), "texture 16 MiB": make("texture", N_BIG),
             "storage 64 KiB": make("storage", N_SMALL), "texture 64 KiB": make("texture", N_SMALL),
             "uniform 64 KiB": make("uniform", N_SMALL)}

    def run(case):
        pipe, bg = case
        ctx.run_compute(pipe, [bg], INVOCATIONS // 64, "chasing loads")
        return np.frombuffer(ctx.read_buffer(out), np.uint32).copy()

    got = {k: run(c) for k, c in cases.items()}
    for x, y in (("storage 16 MiB", "texture 16 MiB"), ("storage 64 KiB", "texture 64 KiB"), ("storage 64 KiB", "uniform 64 KiB")):
        if not np.array_equal(got[x], got[y]):
            raise SystemExit(f"{x} and {y} read different values: the probe is wrong")
    times = {k: [] for k in cases}
    for _ in range(a.rounds):
        for k, c in cases.items():
            t, p = time.perf_counter(), time.process_time()
            run(c)
            times[k].append((time.perf_counter() - t, time.process_time() - p))
    print(f"{ctx.info()['adapter']}: {INVOCATIONS} invocations x {a.loads} dependent vec4 loads, "
          f"medians of {a.rounds} interleaved rounds")
    for k, v in times.items():
        w, c = np.median(np.array(v), axis=0)
        print(f"  {k:15s} wall {w * 1e3:7.1f} ms  CPU {c * 1e3:7.1f} ms  CPU ns a load {c / (INVOCATIONS * a.loads) * 1e9:6.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
