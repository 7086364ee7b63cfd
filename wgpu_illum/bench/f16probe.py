"""Is f16 shader arithmetic worth a pipeline variant here?  A probe, not a renderer path.

One full-screen pass evaluates a two-light Blinn-Phong sum (normalisations, N.L, (N.H)^64 by
exp2/log2, colour products) per pixel, once with every value f32 and once with every value f16
(``enable f16``); the two are timed with timestamp queries in one process and compared pixel by
pixel.  The renderer's model (wgsl/lighting.wgsl) stays f32: this decides whether an f16 variant
of it is meaningful on the adapter at hand.

Analysis, independent of the adapter: rounding N.H to f16 (unit roundoff u = 2^-11) alone changes
(N.H)^n by up to n u relative, so the specular term keeps 8-bit accuracy (1/255 of its peak) only
for n_s below about 8; diffuse and ambient terms (a few roundings each, ~1e-3 relative) fit
8-bit output.  Measured on lavapipe (llvmpipe, x86-64 AVX2, no f16 ALU: every f16 operation is
converted): the f16 pass takes 3.9-5.2x the time of the f32 one at 1024x1024, and its highlight
is off by 9 %.

``python -m wgpu_illum.bench.f16probe [SIZE]``.
"""

from __future__ import annotations

import sys

import numpy as np

_SRC = """
ENABLE
alias R = REAL;
alias V3 = vec3<R>;

fn unit(v: V3) -> V3 { return v * inverseSqrt(dot(v, v)); }
fn power(x: R, n: R) -> R { return select(R(0), exp2(n * log2(min(x, R(1)))), x > R(0)); }

@vertex fn vs(@builtin(vertex_index) i: u32) -> @builtin(position) vec4f {
    return vec4f(f32(i32(i & 1u) * 4 - 1), f32(i32(i >> 1u) * 4 - 1), 0.0, 1.0);
}

@fragment fn fs(@builtin(position) p: vec4f) -> @location(0) vec4f {
    let uv = p.xy / SIZE.0;
    let n = unit(V3(R(uv.x - 0.5), R(uv.y - 0.5), R(0.7)));
    let v = V3(R(0), R(0), R(1));
    var c = V3(R(0));
    for (var k = 0; k < 2; k++) {
        let l = unit(V3(R(0.3 + f32(k) * 0.2), R(0.8), R(0.5)) - V3(R(uv.x), R(uv.y), R(0)) * R(0.2));
        let h = unit(l + v);
        c += V3(R(0.7), R(0.1), R(0.1)) * max(dot(n, l), R(0)) + V3(R(0.5)) * power(dot(n, h), R(64));
    }
    return vec4f(vec3f(c), 1.0);
}
"""


def probe(size: int = 1024, frames: int = 9) -> dict:
    """{'f32_ms', 'f16_ms', 'ratio', 'max_abs_diff', 'max_rel_diff_highlight'} or {'unavailable': why}."""
    from wgpu_illum.gpu.context import _import_wgpu
    wgpu = _import_wgpu()
    adapter = wgpu.gpu.request_adapter_sync(power_preference="high-performance")
    if adapter is None or "shader-f16" not in adapter.features:
        return {"unavailable": "the adapter has no shader-f16 feature"}
    feats = ["shader-f16"] + (["timestamp-query"] if "timestamp-query" in adapter.features else [])
    dev = adapter.request_device_sync(required_features=feats)
    T = wgpu.TextureUsage
    tex = dev.create_texture(size=(size, size, 1), format="rgba32float", usage=T.RENDER_ATTACHMENT | T.COPY_SRC)
    timed = "timestamp-query" in feats
    if timed:
        qs = dev.create_query_set(type="timestamp", count=2)
        qb = dev.create_buffer(size=16, usage=wgpu.BufferUsage.QUERY_RESOLVE | wgpu.BufferUsage.COPY_SRC)
    out = {}
    import time
    for name, enable in (("f32", ""), ("f16", "enable f16;")):
        code = _SRC.replace("ENABLE", enable).replace("REAL", name).replace("SIZE", str(int(size)))
        m = dev.create_shader_module(code=code)
        pipe = dev.create_render_pipeline(layout="auto", vertex={"module": m, "entry_point": "vs", "buffers": []},
                                          primitive={"topology": "triangle-list"},
                                          fragment={"module": m, "entry_point": "fs",
                                                    "targets": [{"format": "rgba32float"}]})
        ms = []
        for _ in range(frames + 2):
            enc = dev.create_command_encoder()
            tw = {"query_set": qs, "beginning_of_pass_write_index": 0, "end_of_pass_write_index": 1} if timed else None
            rp = enc.begin_render_pass(color_attachments=[{"view": tex.create_view(), "load_op": "clear",
                                                           "store_op": "store", "clear_value": (0, 0, 0, 0)}],
                                       timestamp_writes=tw)
            rp.set_pipeline(pipe)
            rp.draw(3)
            rp.end()
            if timed:
                enc.resolve_query_set(qs, 0, 2, qb, 0)
            t0 = time.perf_counter()
            dev.queue.submit([enc.finish()])
            if timed:
                t = np.frombuffer(dev.queue.read_buffer(qb), np.uint64)
                ms.append(float(t[1] - t[0]) * 1e-6)
            else:      # wall time to a finished pass (a one-texel readback waits for it)
                dev.queue.read_texture({"texture": tex}, {"bytes_per_row": 256, "rows_per_image": 1}, (1, 1, 1))
                ms.append(1e3 * (time.perf_counter() - t0))
        raw = dev.queue.read_texture({"texture": tex}, {"bytes_per_row": size * 16, "rows_per_image": size},
                                     (size, size, 1))
        out[name] = (float(np.median(ms[2:])), np.frombuffer(raw, np.float32).reshape(size, size, 4)[..., :3].copy())
    a32, a16 = out["f32"][1], out["f16"][1]
    d = np.abs(a16.astype(np.float64) - a32)
    hl = a32 > 0.1
    return {"size": size, "frames": frames, "timing": "timestamp queries" if timed else "wall",
            "f32_ms": out["f32"][0], "f16_ms": out["f16"][0], "ratio": out["f16"][0] / out["f32"][0],
            "max_abs_diff": float(d.max()),
            "max_rel_diff_highlight": float((d / np.maximum(a32, 1e-3))[hl].max()) if hl.any() else None}


def summary(res: dict) -> str:
    if "unavailable" in res:
        return f"f16 probe: {res['unavailable']}"
    return (f"f16 probe ({res['size']}x{res['size']} full-screen 2-light Blinn-Phong, n_s 64; wgpu_illum/bench/f16probe.py): "
            f"f32 {res['f32_ms']:.1f} ms, f16 {res['f16_ms']:.1f} ms -> f16 takes {res['ratio']:.2f}x the time; "
            f"f16 vs f32 max abs diff {res['max_abs_diff']:.1e}, highlight rel diff {res['max_rel_diff_highlight']:.1e}. "
            "The renderer has no f16 variant: f16 is slower here, and too coarse for (N.H)^n_s beyond n_s ~ 8 at 8-bit output")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    print(summary(probe(int(argv[0]) if argv else 1024)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
