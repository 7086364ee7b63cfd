"""Whether the BVH should be built on the GPU (issue 14 asks for a build in compute "or on the CPU
where you measure that faster"): the two stages of an LBVH build that are a GPU's natural work, in
WGSL compute on this adapter, against mesh/bvh.py's NumPy build of the same bottom level.

    python benchmarks/bvh_gpu_stages.py [--sizes 20k,82k,328k,1.3M] [--rounds 5]

The GPU stages, each one dispatch (Karras 2012):
  1. Morton codes: 10 bits an axis of the triangle's centre in the centres' box (30-bit codes in
     a u32; the CPU's keys are wider), the box computed on the CPU;
  2. Karras's radix tree over the sorted codes, one invocation an inner node: its direction, the
     exponential and binary searches for its range's far end, the binary search for its split,
     with the index as the tie-break (delta = 32 + clz(i ^ j) where the codes are equal).
The codes live in textures (a texel fetch, not a storage load: core/constants.py RC_TEX_WIDTH says
why) and the results go out through textureStore.  The sort between them is NumPy's (a GPU radix
sort would add its own passes), and the rest of a GPU build (bottom-up boxes with atomics, the
collapse into compact 4-wide nodes) is not written: the GPU column is a lower bound on a whole GPU
build.  Stage 2's (gamma, first, last) is checked equal to mesh/bvh.py _karras on the same keys.
The CPU column is the work the CPU build does for the same result: morton_keys, the sort and the
radix tree's splits as mesh/bvh.py build_wide finds them (_wide_levels: one clz and one
searchsorted a split, two binary levels at a time), not Karras's per-node searches, which the CPU
build no longer runs.
Printed: each GPU stage's wall time (dispatch, upload and readback included) with NumPy's argsort
between them, the CPU's morton_keys + sort + _wide_levels (the same tree), and gpu/raycast.py
object_bvh's whole bottom-level build.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from wgpu_illum.core.constants import RAY_STACK_MAX, RC_TEX_SHIFT, RC_TEX_WIDTH, WORKGROUP_SIZE, workgroups
from wgpu_illum.gpu.context import Context
from wgpu_illum.gpu.raycast import object_bvh
from wgpu_illum.mesh.bvh import _karras, _wide_levels, morton_keys
from wgpu_illum.mesh.primitives import icosphere

_HEAD = f"""
const W: u32 = {RC_TEX_WIDTH}u;
const SHIFT: u32 = {RC_TEX_SHIFT}u;
fn texel(a: u32) -> vec2u {{ return vec2u(a & (W - 1u), a >> SHIFT); }}
"""

_MORTON = _HEAD + f"""
@group(0) @binding(0) var centres: texture_2d<f32>;          // (x, y, z, -) a triangle
@group(0) @binding(1) var codes: texture_storage_2d<r32uint, write>;
@group(0) @binding(2) var<uniform> box: array<vec4f, 3>;      // lo, scale, (count, -, -, -)
fn spread(v: u32) -> u32 {{                                   // 10 bits to every third bit
    var x = v & 0x3FFu;
    x = (x | (x << 16u)) & 0x030000FFu;
    x = (x | (x << 8u)) & 0x0300F00Fu;
    x = (x | (x << 4u)) & 0x030C30C3u;
    x = (x | (x << 2u)) & 0x09249249u;
    return x;
}}
@compute @workgroup_size({WORKGROUP_SIZE})
fn main(@builtin(global_invocation_id) g: vec3u) {{
    let i = g.x;
    let q = vec3u(clamp((textureLoad(centres, texel(i), 0).xyz - box[0].xyz) * box[1].xyz, vec3f(0.0), vec3f(1023.0)));
    textureStore(codes, texel(i), vec4u((spread(q.x) << 2u) | (spread(q.y) << 1u) | spread(q.z), 0u, 0u, 0u));
}}
"""

_KARRAS = _HEAD + f"""
@group(0) @binding(0) var codes: texture_2d<u32>;            // sorted
@group(0) @binding(1) var nodes: texture_storage_2d<rgba32uint, write>;   // (gamma, first, last, -)
@group(0) @binding(2) var<uniform> count: vec4u;
fn delta(i: i32, j: i32) -> i32 {{
    let m = i32(count.x);
    if j < 0 || j >= m {{
        return -1;
    }}
    let a = textureLoad(codes, texel(u32(i)), 0).x;
    let b = textureLoad(codes, texel(u32(j)), 0).x;
    return select(i32(countLeadingZeros(a ^ b)), 32 + i32(countLeadingZeros(u32(i) ^ u32(j))), a == b);
}}
@compute @workgroup_size({WORKGROUP_SIZE})
fn main(@builtin(global_invocation_id) g: vec3u) {{
    let i = i32(g.x);
    if i >= i32(count.x) - 1 {{
        return;
    }}
    let d = select(-1, 1, delta(i, i + 1) > delta(i, i - 1));
    let dmin = delta(i, i - d);
    var lmax = 2;
    while delta(i, i + lmax * d) > dmin {{
        lmax *= 2;
    }}
    var l = 0;
    var t = lmax / 2;
    while t > 0 {{
        if delta(i, i + (l + t) * d) > dmin {{
            l += t;
        }}
        t /= 2;
    }}
    let j = i + l * d;
    let dnode = delta(i, j);
    var s = 0;
    var div = 2;
    loop {{
        let step = (l + div - 1) / div;
        if delta(i, i + (s + step) * d) > dnode {{
            s += step;
        }}
        if step <= 1 {{
            break;
        }}
        div *= 2;
    }}
    let gamma = i + s * d + min(d, 0);
    textureStore(nodes, texel(u32(i)), vec4u(u32(gamma), u32(min(i, j)), u32(max(i, j)), 0u));
}}
"""


def _pipeline(ctx, src):
    module = ctx.device.create_shader_module(code=src)
    return ctx.device.create_compute_pipeline(layout="auto", compute={"module": module, "entry_point": "main"})


def _texture(ctx, data: np.ndarray, fmt: str, usage, n: int | None = None):
    rows = max(1, -(-(len(data) if n is None else n) // RC_TEX_WIDTH))
    tex = ctx.device.create_texture(size=(RC_TEX_WIDTH, rows, 1), format=fmt, usage=usage)
    if data is not None and len(data):
        full = np.zeros((rows * RC_TEX_WIDTH,) + data.shape[1:], data.dtype)
        full[:len(data)] = data
        ctx.queue.write_texture({"texture": tex}, full.tobytes(), {"bytes_per_row": RC_TEX_WIDTH * full[0].nbytes,
                                                                     "rows_per_image": rows}, (RC_TEX_WIDTH, rows, 1))
    return tex


def _read(ctx, tex, texel_bytes: int, dtype, n: int) -> np.ndarray:
    rows = tex.size[1]
    raw = ctx.queue.read_texture({"texture": tex, "mip_level": 0, "origin": (0, 0, 0)},
                                 {"offset": 0, "bytes_per_row": RC_TEX_WIDTH * texel_bytes, "rows_per_image": rows},
                                 (RC_TEX_WIDTH, rows, 1))
    return np.frombuffer(raw, dtype).reshape(rows * RC_TEX_WIDTH, -1)[:n].copy()


def gpu_morton(ctx, pipe, centres: np.ndarray) -> np.ndarray:
    T = ctx.wgpu.TextureUsage
    n = len(centres)
    lo, hi = centres.min(0), centres.max(0)
    scale = np.where(hi > lo, 1023.0 / np.where(hi > lo, hi - lo, 1.0), 0.0)
    src = _texture(ctx, np.concatenate([centres, np.zeros((n, 1), np.float32)], 1).astype(np.float32), "rgba32float",
                   T.TEXTURE_BINDING | T.COPY_DST)
    out = _texture(ctx, np.zeros((0, 1), np.uint32), "r32uint", T.STORAGE_BINDING | T.COPY_SRC, n)
    box = ctx.buffer(np.array([[*lo, 0], [*scale, 0], [n, 0, 0, 0]], np.float32), ctx.wgpu.BufferUsage.UNIFORM)
    bg = ctx.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=[
        {"binding": 0, "resource": src.create_view()}, {"binding": 1, "resource": out.create_view()},
        {"binding": 2, "resource": {"buffer": box}}])
    ctx.run_compute(pipe, [bg], workgroups(n), "Morton codes")
    return _read(ctx, out, 4, np.uint32, n)[:, 0]


def gpu_karras(ctx, pipe, codes: np.ndarray):
    T = ctx.wgpu.TextureUsage
    m = len(codes)
    src = _texture(ctx, codes.reshape(-1, 1).astype(np.uint32), "r32uint", T.TEXTURE_BINDING | T.COPY_DST)
    out = _texture(ctx, np.zeros((0, 4), np.uint32), "rgba32uint", T.STORAGE_BINDING | T.COPY_SRC, m)
    cnt = ctx.buffer(np.array([m, 0, 0, 0], np.uint32), ctx.wgpu.BufferUsage.UNIFORM)
    bg = ctx.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=[
        {"binding": 0, "resource": src.create_view()}, {"binding": 1, "resource": out.create_view()},
        {"binding": 2, "resource": {"buffer": cnt}}])
    ctx.run_compute(pipe, [bg], workgroups(m - 1), "Karras's radix tree")
    r = _read(ctx, out, 16, np.uint32, m - 1).astype(np.int64)
    return r[:, 0], r[:, 1], r[:, 2]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="20k,82k,328k,1.3M")
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args(argv)
    ctx = Context()
    pm, pk = _pipeline(ctx, _MORTON), _pipeline(ctx, _KARRAS)
    print(f"{ctx.info()['adapter']}; load average {os.getloadavg()[0]:.1f}; medians of {a.rounds} interleaved rounds, wall s")
    print(f"{'triangles':>10} | {'GPU Morton':>10} {'NumPy sort':>10} {'GPU Karras':>10} {'sum':>7} | "
          f"{'CPU Morton+sort+splits':>22} | {'CPU object_bvh (whole)':>22} | Karras equal")
    for label in a.sizes.split(","):
        unit = {"k": 1e3, "M": 1e6}.get(label[-1], 1.0)
        target = float(label.rstrip("kM")) * unit
        sub = min(range(12), key=lambda s: abs(20 * 4 ** s - target))
        p, f = icosphere(sub)
        p = p.astype(np.float32)
        v = p[f]
        centres = (v.min(1) + v.max(1)).astype(np.float32)         # twice the centres, as build_bvh
        t = {"gm": [], "sort": [], "gk": [], "cpu": [], "whole": []}
        for _ in range(a.rounds):
            t0 = time.perf_counter()
            codes = gpu_morton(ctx, pm, centres)
            t1 = time.perf_counter()
            order = np.argsort(codes, kind="stable")
            sorted_codes = codes[order]
            t2 = time.perf_counter()
            g = gpu_karras(ctx, pk, sorted_codes)
            t3 = time.perf_counter()
            keys, _ = morton_keys(centres)
            cpu_tree = _wide_levels(np.sort(keys), RAY_STACK_MAX)
            t4 = time.perf_counter()
            object_bvh(p, f)
            t5 = time.perf_counter()
            t["gm"].append(t1 - t0)
            t["sort"].append(t2 - t1)
            t["gk"].append(t3 - t2)
            t["cpu"].append(t4 - t3)
            t["whole"].append(t5 - t4)
        keys32 = (sorted_codes.astype(np.uint64) << np.uint64(32)) | np.arange(len(order), dtype=np.uint64)   # Karras: ties by position
        ref = _karras(keys32)
        equal = all(np.array_equal(x, y) for x, y in zip(g, ref))
        med = {k: float(np.median(v)) for k, v in t.items()}
        print(f"{len(f):>10} | {med['gm']:10.3f} {med['sort']:10.3f} {med['gk']:10.3f} {med['gm'] + med['sort'] + med['gk']:7.3f} | "
              f"{med['cpu']:22.3f} | {med['whole']:22.3f} | {equal}", flush=True)
        if not equal:
            raise SystemExit("the GPU's Karras tree differs from mesh/bvh.py _karras on the same keys")
        del cpu_tree
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
