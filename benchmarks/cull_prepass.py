"""Experiment 2 of docs/raster-profile.md with its cost: a compute pre-pass, in the frame's own
command encoder, that tests every triangle of every culled-back object (in front of the near
plane, back-facing by a margin, or a window bounding box grown by a margin with no pixel centre:
the rule of benchmarks/cull_upper_bound.py's keep_mask, in f32 with a fixed margin) and writes the
index buffer the draw uses:

- "degenerate": the same triangle count, in the same order, a dropped one as (i0, i0, i0);
- "compacted": only the kept triangles (workgroup-aggregated atomics, so NOT in order) and an
  indirect draw of their count;
- "two-stage": each vertex's window position once, then the compacted triangles from those;
- "copy": the input indices copied, no test (the floor of any such pass);
- "degenerate, unused": the degenerate pass run, the original indices drawn (its cost alone).

Interleaved in one process with the renderer's own frame (all triangles) and the CPU-culled index
buffer (the pre-pass for free); the images are compared byte for byte.

    python benchmarks/cull_prepass.py [--density 1.3M 80k] [--rounds 7]
    python benchmarks/cull_prepass.py --tiny 200000      # random tiny triangles: the rule's check
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from cull_upper_bound import keep_mask  # noqa: E402

import wgpu_illum.gpu.passes as passes  # noqa: E402
from wgpu_illum.bench.configs import bench_scene  # noqa: E402
from wgpu_illum.bench.timing import wall_and_cpu  # noqa: E402
from wgpu_illum.gpu.renderer import Renderer  # noqa: E402

WG = int(os.environ.get("CULL_WG", "64"))
WGSL = """
struct U { mv: mat4x4<f32>, proj: mat4x4<f32>, size: vec2<f32>, margin: f32, ntri: u32, nvert: u32, cull_back: u32 };
@group(0) @binding(0) var<uniform> u: U;
@group(0) @binding(1) var<storage, read> pos: array<f32>;
@group(0) @binding(2) var<storage, read> idx_in: array<u32>;
@group(0) @binding(3) var<storage, read_write> idx_out: array<u32>;
@group(0) @binding(4) var<storage, read_write> draw: array<atomic<u32>, 5>;
@group(0) @binding(5) var<storage, read_write> wv: array<vec4<f32>>;
var<workgroup> wg_count: atomic<u32>;
var<workgroup> wg_base: u32;

fn clip(i: u32) -> vec4<f32> {
    let p = vec4<f32>(pos[3u * i], pos[3u * i + 1u], pos[3u * i + 2u], 1.0);
    return u.proj * (u.mv * p);
}
fn win(c: vec4<f32>) -> vec2<f32> {
    return vec2<f32>((c.x / c.w + 1.0) * 0.5 * u.size.x, (1.0 - c.y / c.w) * 0.5 * u.size.y);
}
fn keep(t: u32) -> bool {
    let c0 = clip(idx_in[3u * t]); let c1 = clip(idx_in[3u * t + 1u]); let c2 = clip(idx_in[3u * t + 2u]);
    return test(c0, c1, c2, win(c0), win(c1), win(c2));
}
// the rule: keep a triangle with a corner behind the near plane (z_clip < 0) or at w <= 0
// (clipping makes new corners), drop one back-facing by the margin or whose window box grown by
// the margin holds no pixel centre; a NaN/Inf corner fails the comparisons only in the keeping direction
fn test(c0: vec4<f32>, c1: vec4<f32>, c2: vec4<f32>, v0: vec2<f32>, v1: vec2<f32>, v2: vec2<f32>) -> bool {
    if (min(min(c0.z, c1.z), c2.z) < 0.0 || min(min(c0.w, c1.w), c2.w) <= 0.0) { return true; }
    let e1 = v1 - v0; let e2 = v2 - v0;
    let a2 = e1.x * e2.y - e1.y * e2.x;
    let perim = length(e1) + length(e2) + length(v2 - v1);
    if (u.cull_back != 0u && a2 > 2.0 * u.margin * perim) { return false; }
    let lo = max(ceil(min(min(v0, v1), v2) - 0.5 - u.margin), vec2<f32>(0.0));
    let hi = min(floor(max(max(v0, v1), v2) - 0.5 + u.margin), u.size - 1.0);
    if (!(all(hi >= lo))) { return false; }
    return true;
}
// a kept triangle's first index in idx_out, appended with one atomic on draw[0] a workgroup (k
// false: the value is unused); called by every invocation of the workgroup (its barriers)
fn wg_append(k: bool, li: u32) -> u32 {
    if (li == 0u) { atomicStore(&wg_count, 0u); }
    workgroupBarrier();
    var slot = 0u;
    if (k) { slot = atomicAdd(&wg_count, 1u); }
    workgroupBarrier();
    if (li == 0u) { wg_base = atomicAdd(&draw[0], 3u * atomicLoad(&wg_count)); }
    workgroupBarrier();
    return workgroupUniformLoad(&wg_base) + 3u * slot;
}
// two stages: each vertex once (window x, y, clip z, w), then each triangle from those
@compute @workgroup_size(%WG%)
fn cs_vertices(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= u.nvert) { return; }
    let c = clip(i);
    wv[i] = vec4<f32>(win(c), c.z, c.w);
}
@compute @workgroup_size(%WG%)
fn cs_compact2(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let t = gid.x;
    var k = false;
    var i0 = 0u; var i1 = 0u; var i2 = 0u;
    if (t < u.ntri) {
        i0 = idx_in[3u * t]; i1 = idx_in[3u * t + 1u]; i2 = idx_in[3u * t + 2u];
        let a = wv[i0]; let b = wv[i1]; let c = wv[i2];
        k = test(vec4<f32>(0.0, 0.0, a.z, a.w), vec4<f32>(0.0, 0.0, b.z, b.w), vec4<f32>(0.0, 0.0, c.z, c.w), a.xy, b.xy, c.xy);
    }
    let o = wg_append(k, li);
    if (k) {
        idx_out[o] = i0; idx_out[o + 1u] = i1; idx_out[o + 2u] = i2;
    }
}
@compute @workgroup_size(%WG%)
fn cs_copy(@builtin(global_invocation_id) gid: vec3<u32>) {
    let t = gid.x;
    if (t >= u.ntri) { return; }
    idx_out[3u * t] = idx_in[3u * t]; idx_out[3u * t + 1u] = idx_in[3u * t + 1u]; idx_out[3u * t + 2u] = idx_in[3u * t + 2u];
}
@compute @workgroup_size(%WG%)
fn cs_degenerate(@builtin(global_invocation_id) gid: vec3<u32>) {
    let t = gid.x;
    if (t >= u.ntri) { return; }
    let i0 = idx_in[3u * t];
    if (keep(t)) {
        idx_out[3u * t] = i0; idx_out[3u * t + 1u] = idx_in[3u * t + 1u]; idx_out[3u * t + 2u] = idx_in[3u * t + 2u];
    } else {
        idx_out[3u * t] = i0; idx_out[3u * t + 1u] = i0; idx_out[3u * t + 2u] = i0;
    }
}
@compute @workgroup_size(%WG%)
fn cs_compact(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let t = gid.x;
    var k = false;
    if (t < u.ntri) { k = keep(t); }
    let o = wg_append(k, li);
    if (k) {
        idx_out[o] = idx_in[3u * t]; idx_out[o + 1u] = idx_in[3u * t + 1u]; idx_out[o + 2u] = idx_in[3u * t + 2u];
    }
}
""".replace("%WG%", str(WG))


class PrePass:
    """The pre-pass of one renderer's plan objects; ``encode(encoder, plan)`` before the frame's passes."""

    def __init__(self, r: Renderer, plan, mode: str, margin: float = 1 / 16):
        self.r, self.mode, self.margin = r, mode, margin
        ctx = r.ctx
        S = ctx.wgpu.BufferUsage
        mod = ctx.device.create_shader_module(code=WGSL)
        stages = {"degenerate": [("cs_degenerate", (0, 1, 2, 3), "t")], "compact": [("cs_compact", (0, 1, 2, 3, 4), "t")],
                  "copy": [("cs_copy", (0, 2, 3), "t")],
                  "two-stage": [("cs_vertices", (0, 1, 5), "v"), ("cs_compact2", (0, 2, 3, 4, 5), "t")]}[mode]
        self.stages = [(ctx.device.create_compute_pipeline(layout="auto", compute={"module": mod, "entry_point": e}), b, n)
                       for e, b, n in stages]
        self.items = []
        for obj in plan.objects:
            m = r.resources.mesh_buffers[obj.mesh_key]
            ntri = obj.mesh.faces.shape[0]
            ubuf = ctx.buffer(size=160, usage=S.UNIFORM | S.COPY_DST)
            out = ctx.buffer(size=4 * 3 * ntri, usage=S.STORAGE | S.INDEX | S.COPY_SRC)
            drawb = ctx.buffer(size=32, usage=S.STORAGE | S.INDIRECT | S.COPY_DST | S.COPY_SRC)
            nvert = obj.mesh.positions.shape[0]
            wvb = ctx.buffer(size=16 * nvert, usage=S.STORAGE)
            res = {0: {"buffer": ubuf}, 1: {"buffer": m["positions"]}, 2: {"buffer": m["indices"]}, 3: {"buffer": out},
                   4: {"buffer": drawb, "offset": 0, "size": 20}, 5: {"buffer": wvb}}
            bg = [(p, ctx.device.create_bind_group(layout=p.get_bind_group_layout(0), entries=[
                {"binding": k, "resource": res[k]} for k in b]), nvert if n == "v" else ntri) for p, b, n in self.stages]
            mb = dict(m)
            mb["indices"] = out
            if mode in ("compact", "two-stage"):
                mb["indirect"] = drawb
            self.items.append((obj.mesh_key, ntri, ubuf, drawb, bg, mb, m))

    def encode(self, encoder, plan):
        q = self.r.ctx.queue
        for (key, ntri, ubuf, drawb, bg, mb, m), obj in zip(self.items, plan.objects):
            u = np.zeros(40, np.float32)
            u[:16] = obj.record["model_view"].reshape(-1)
            u[16:32] = plan.frame["projection"].reshape(-1)
            u[32:35] = (plan.width, plan.height, self.margin)
            u.view(np.uint32)[35] = ntri
            u.view(np.uint32)[36] = obj.mesh.positions.shape[0]
            u.view(np.uint32)[37] = int(bool(obj.cull_back))      # the pipeline's own back-face culling
            q.write_buffer(ubuf, 0, u.tobytes())
            if "indirect" in mb:
                q.write_buffer(drawb, 0, np.array([0, 1, 0, 0, 0, 0, 0, 0], np.uint32).tobytes())
        cp = encoder.begin_compute_pass(label="cull pre-pass")
        for key, ntri, ubuf, drawb, bgs, mb, m in self.items:
            for pipe, bg, n in bgs:
                cp.set_pipeline(pipe)
                cp.set_bind_group(0, bg)
                cp.dispatch_workgroups((n + WG - 1) // WG)
        cp.end()


def install(r: Renderer, scene, prepass: PrePass | None, bufs: dict):
    """A frame function: the renderer's frame with ``bufs`` as its mesh buffers and ``prepass``
    encoded before its passes (draw_indexed_indirect where the buffers carry "indirect")."""
    stock_compute, stock_shading = passes.encode_compute, passes.encode_shading

    def frame():
        r.resources.mesh_buffers.update(bufs)
        if prepass is None:
            return r.render_frame(scene, color_format="rgba8unorm", dtype="uint8").color

        def compute(encoder, pipes, res, plan, *a, **k):
            prepass.encode(encoder, plan)
            return stock_compute(encoder, pipes, res, plan, *a, **k)
        passes.encode_compute = compute
        if prepass.mode in ("compact", "two-stage"):
            passes.encode_shading = indirect_shading(stock_shading)
        try:
            return r.render_frame(scene, color_format="rgba8unorm", dtype="uint8").color
        finally:
            passes.encode_compute, passes.encode_shading = stock_compute, stock_shading
    return frame


def indirect_shading(stock):
    """encode_shading with draw_indexed_indirect for meshes that carry an "indirect" buffer."""
    def shading(encoder, pipes, res, plan, objs, target, *a, **k):
        real = encoder.begin_render_pass

        def begin(**kw):
            rp = real(**kw)
            return _IndirectPass(rp, objs)
        encoder_proxy = _EncoderProxy(encoder, begin)
        return stock(encoder_proxy, pipes, res, plan, objs, target, *a, **k)
    return shading


class _EncoderProxy:
    def __init__(self, enc, begin):
        self._enc, self.begin_render_pass = enc, begin

    def __getattr__(self, n):
        return getattr(self._enc, n)


class _IndirectPass:
    def __init__(self, rp, objs):
        self._rp, self._by_index = rp, {id(m["indices"]): m for _, _, m in objs}
        self._current = None

    def set_index_buffer(self, buf, fmt):
        self._current = self._by_index.get(id(buf))
        return self._rp.set_index_buffer(buf, fmt)

    def draw_indexed(self, n):
        if self._current is not None and "indirect" in self._current:
            return self._rp.draw_indexed_indirect(self._current["indirect"], 0)
        return self._rp.draw_indexed(n)

    def __getattr__(self, n):
        return getattr(self._rp, n)


def tiny_triangles_check(n: int, margins=(1 / 16, 1 / 256, -0.3)):
    """Random tiny triangles (0.001 to 1.5 pixels across, centred within 0.6 pixel of a pixel
    centre, random depth and winding; an open mesh, so no back-face culling) in front of an
    orthographic camera, 256x256: the CPU rule and the GPU pre-pass (each margin) against drawing
    them all, byte for byte.  A negative margin breaks the rule: that check must fail."""
    import tempfile

    import wgpu_illum as wi
    rng = np.random.default_rng(7)
    size = 256
    centre = (rng.integers(0, size, (n, 2)) + 0.5 + rng.uniform(-0.6, 0.6, (n, 2)))
    scale = rng.uniform(0.001, 1.5, n)[:, None, None]
    corners = centre[:, None, :] + scale * rng.uniform(-1, 1, (n, 3, 2))
    xy = corners / size * 2 - 1                       # pixel -> world (orthographic, height 2)
    xy[..., 1] *= -1
    z = np.repeat(rng.uniform(-0.9, 0.9, (n, 1)), 3, 1)[..., None] + rng.uniform(-0.01, 0.01, (n, 3, 1))
    v = np.concatenate([xy, z], -1).reshape(-1, 3)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "tiny.obj"
        lines = [f"v {a:.9g} {b:.9g} {c:.9g}" for a, b, c in v]
        lines += [f"f {3 * i + 1} {3 * i + 2} {3 * i + 3}" for i in range(n)]
        path.write_text("\n".join(lines) + "\n")
        scene = wi.Scene(
            camera=wi.Camera(type="orthographic", eye=(0.0, 0.0, 2.0), target=(0.0, 0.0, 0.0), height=2.0,
                             near=0.5, far=4.0),
            lights=[wi.PointLight(position=(0.5, 0.7, 3.0))], ambient=(0.2, 0.2, 0.2),
            materials={"m": wi.Material(k_d=(0.8, 0.5, 0.3), k_a=(0.3, 0.3, 0.3))},
            objects=[wi.Object(mesh=str(path), material="m", shading="gouraud", normals="area")],
            output=wi.Output(width=size, height=size))
        r = Renderer()
        plan = r.render_frame(scene, color_format="rgba8unorm", dtype="uint8").plan
        full = {o.mesh_key: r.resources.mesh_buffers[o.mesh_key] for o in plan.objects}
        ref = install(r, scene, None, full)()
        S = r.ctx.wgpu.BufferUsage
        o = plan.objects[0]
        keep = keep_mask(plan, o)
        c = dict(full[o.mesh_key])
        idx = np.ascontiguousarray(o.mesh.faces[keep], np.uint32)
        c["indices"], c["n_indices"] = r.ctx.buffer(idx, S.STORAGE | S.INDEX), int(idx.size)
        img = install(r, scene, None, {o.mesh_key: c})()
        print(f"tiny triangles: {n}, pixels drawn {int((ref[..., :3].max(-1) > 0).sum())}; CPU rule keeps "
              f"{int(keep.sum())}: identical {np.array_equal(ref, img)}", flush=True)
        for margin in margins:
            p = PrePass(r, plan, "degenerate", margin)
            img = install(r, scene, p, {it[0]: it[5] for it in p.items})()
            out = np.frombuffer(r.ctx.read_buffer(p.items[0][5]["indices"], 12 * n), np.uint32).reshape(n, 3)
            kept = int((out[:, 0] != out[:, 1]).sum())
            print(f"  GPU pre-pass, margin {margin:+.4f} px: keeps {kept}, identical {np.array_equal(ref, img)}",
                  flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--density", nargs="+", default=["1.3M"])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--modes", nargs="+", default=["copy", "degenerate", "compact", "two-stage"])
    ap.add_argument("--margin", type=float, default=1 / 16)
    ap.add_argument("--tiny", type=int, default=0, help="only the random-tiny-triangles check, with this many")
    a = ap.parse_args()
    os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")
    if a.tiny:
        return tiny_triangles_check(a.tiny)
    r = Renderer()
    for density in a.density:
        scene = bench_scene("gouraud", density)
        plan = r.render_frame(scene, color_format="rgba8unorm", dtype="uint8").plan
        full = {o.mesh_key: r.resources.mesh_buffers[o.mesh_key] for o in plan.objects}
        cpu = {}
        S = r.ctx.wgpu.BufferUsage
        for o in plan.objects:
            idx = np.ascontiguousarray(o.mesh.faces[keep_mask(plan, o)], np.uint32)
            c = dict(full[o.mesh_key])
            c["indices"], c["n_indices"] = r.ctx.buffer(idx, S.STORAGE | S.INDEX), int(idx.size)
            cpu[o.mesh_key] = c
        pre = {m: PrePass(r, plan, m, a.margin) for m in a.modes}
        fns = {"all triangles": install(r, scene, None, full),
               "CPU-culled (free pre-pass)": install(r, scene, None, cpu)}
        for m, p in pre.items():
            fns[f"pre-pass, {m}"] = install(r, scene, p, {it[0]: it[5] for it in p.items})
        if "degenerate" in pre:      # the pre-pass's cost alone: run, its output not drawn
            fns["pre-pass degenerate, unused"] = install(r, scene, pre["degenerate"], full)
        imgs = {k: f() for k, f in fns.items()}
        ref = imgs["all triangles"]
        for k, v in imgs.items():
            print(f"{density} {k}: identical to all triangles: {np.array_equal(ref, v)}", flush=True)
        for m, p in pre.items():
            if "indirect" in p.items[0][5]:
                n = [int(np.frombuffer(r.ctx.read_buffer(it[3], 4), np.uint32)[0]) // 3 for it in p.items]
                print(f"  {m}: kept {sum(n)} of {sum(it[1] for it in p.items)} triangles", flush=True)
        timed = wall_and_cpu(fns, a.rounds, seed=1)
        wall, cpu_t = {k: w for k, (w, _) in timed.items()}, {k: c for k, (_, c) in timed.items()}
        print(f"gouraud {density}, load {os.getloadavg()[0]:.2f}")
        base = None
        for k in fns:
            w, c = statistics.median(wall[k]), statistics.median(cpu_t[k])
            base = base or (w, c)
            print(f"  {k:30s} wall {w:7.1f} ms  cpu {c:7.1f} ms  ratio {base[0] / w:5.2f} / {base[1] / c:5.2f}", flush=True)
        r.resources.mesh_buffers.update(full)


if __name__ == "__main__":
    main()
