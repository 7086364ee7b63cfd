"""The context's GPU memory counter (Context.memory): the bytes of the buffers and textures made
through it, counted when made and released when collected (issue 18, scaling with memory)."""

import gc

import numpy as np
import pytest

from wgpu_illum.gpu.context import GpuMemory, texel_bytes, texture_bytes
from wgpu_illum.gpu.readback import pad256
from wgpu_illum.gpu.targets import RenderTargets


def test_texel_and_texture_bytes():
    assert [texel_bytes(f) for f in ("rgba32float", "rgba16float", "rgba8unorm", "depth32float", "rgba32uint",
                                     "r32float", "rg16float", "r16unorm", "bgra8unorm")] == [16, 8, 4, 4, 16, 4, 4, 2, 4]
    with pytest.raises(ValueError, match="unknown texture format"):
        texel_bytes("astc-4x4-unorm")

    class Tex:    # what texture_bytes reads of a GPUTexture
        size, format, sample_count, mip_level_count = (8, 4, 6), "rgba16float", 1, 3
    # levels 8x4, 4x2, 2x1, six layers, 8 bytes a texel
    assert texture_bytes(Tex) == (32 + 8 + 2) * 6 * 8
    Tex.mip_level_count, Tex.sample_count, Tex.size = 1, 4, (5, 3, 1)
    assert texture_bytes(Tex) == 5 * 3 * 8 * 4


def test_counter_counts_until_collected():
    m = GpuMemory()

    class Obj:
        pass
    a, b = Obj(), Obj()
    m.add(a, 100)
    m.add(b, 50)
    assert (m.live, m.peak, m.made, m.objects) == (150, 150, 150, 2)
    del a
    gc.collect()
    assert (m.live, m.peak, m.objects) == (50, 150, 1)
    assert m.reset_peak() == 50 and m.peak == 50


def test_render_targets_and_stage_are_counted(ctx):
    m = ctx.memory
    gc.collect()
    t = RenderTargets(ctx)
    before = m.live
    w, h = 48, 20
    tg = t.get(w, h, 1, True, "rgba32float")
    # colour (16 B), depth32float (4 B), visibility rgba32uint (16 B) per pixel
    assert m.live - before == w * h * (16 + 4 + 16)
    t.color_stage(tg, w, h)
    assert m.live - before == w * h * 36 + pad256(w * 16) * h
    del tg
    t.get(32, 32, 4, False, "rgba8unorm")      # another size: the old set is dropped and collected
    gc.collect()
    # resolve target 4 B, multisampled colour 4 x 4 B and depth 4 x 4 B, single-sample depth 4 B
    assert m.live - before == 32 * 32 * (4 + 16 + 16 + 4)


def test_buffers_are_counted_as_made(ctx):
    m = ctx.memory
    gc.collect()
    before, made = m.live, m.made
    buf = ctx.buffer(np.zeros(10, np.float32), ctx.wgpu.BufferUsage.STORAGE)   # 40 bytes, rounded to 48
    assert m.live - before == buf.size == 48 and m.made - made == 48
    del buf
    gc.collect()
    assert m.live == before
