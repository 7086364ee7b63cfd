"""Readback: GPU textures and buffers -> NumPy arrays.

The colour goes through a persistent staging buffer whose copy is recorded in the frame's own
command encoder (the renderer and bench.FillFloor use it); depth and visibility use
queue.read_texture; the Gouraud/flat compute passes' intensities are read from their buffers.
Texture rows are padded to 256 bytes (WebGPU's bytes_per_row alignment) on the way.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.gpu.context import Context

# the element type of each colour format's four channels (its bytes per pixel: 4 x the itemsize)
CHANNEL_DTYPE = {"rgba32float": np.dtype(np.float32), "rgba16float": np.dtype(np.float16),
                 "rgba8unorm": np.dtype(np.uint8)}


def bytes_per_pixel(fmt: str) -> int:
    return 4 * CHANNEL_DTYPE[fmt].itemsize


def pad256(n: int) -> int:
    """``n`` bytes rounded up to WebGPU's 256-byte row alignment."""
    return (n + 255) // 256 * 256


# -- colour readback through a persistent staging buffer -------------------------------------------
def stage_buffer(ctx: Context, fmt: str, w: int, h: int):
    """A MAP_READ buffer that holds one (w, h) image of ``fmt`` with 256-byte-aligned rows."""
    S = ctx.wgpu.BufferUsage
    return ctx.buffer(size=pad256(w * bytes_per_pixel(fmt)) * h, usage=S.MAP_READ | S.COPY_DST,
                      label="colour readback")


def copy_to_stage(encoder, texture, stage, fmt: str, w: int, h: int):
    """Record the copy of ``texture`` into ``stage`` in the frame's own command encoder, so the
    frame costs one submission and one wait (queue.read_texture adds a second of each, a fresh
    buffer and a copy of the bytes)."""
    encoder.copy_texture_to_buffer({"texture": texture, "mip_level": 0, "origin": (0, 0, 0)},
                                   {"buffer": stage, "offset": 0, "bytes_per_row": pad256(w * bytes_per_pixel(fmt)),
                                    "rows_per_image": h}, (w, h, 1))


def read_stage(ctx: Context, stage, fmt: str, w: int, h: int, dtype: str = "float32") -> np.ndarray:
    """Map ``stage`` (after the submission that filled it), convert or copy straight out of the
    mapped memory into a new (h, w, 4) array, unmap.  dtype as Renderer.render_frame."""
    bpp = bytes_per_pixel(fmt)
    row = pad256(w * bpp)
    stage.map_sync(ctx.wgpu.MapMode.READ, 0, row * h)
    try:
        m = np.frombuffer(stage.read_mapped(0, row * h, copy=False), np.uint8).reshape(h, row)[:, : w * bpp]
        m = m.view(CHANNEL_DTYPE[fmt]).reshape(h, w, 4)
        if fmt == "rgba8unorm" and dtype != "uint8":
            return np.divide(m, np.float32(255.0), dtype=np.float32)   # one pass; correctly rounded k/255
        if fmt == "rgba16float" and dtype != "float16":
            return m.astype(np.float32)
        return m.copy()          # a new array: the mapping goes away below
    finally:
        stage.unmap()


# -- the frame's other outputs -----------------------------------------------------------------------
def read_texture(ctx: Context, tex, w: int, h: int, bpp: int, dtype, aspect: str = "all") -> np.ndarray:
    """(h, w, bpp / itemsize) array of mip level 0 of ``tex`` (queue.read_texture: its own
    submission and wait)."""
    raw = ctx.checked("reading back a texture", lambda: ctx.queue.read_texture(
        {"texture": tex, "mip_level": 0, "origin": (0, 0, 0), "aspect": aspect},
        {"offset": 0, "bytes_per_row": pad256(w * bpp), "rows_per_image": h}, (w, h, 1)))
    a = np.frombuffer(raw, dtype=np.uint8).reshape(h, pad256(w * bpp))[:, : w * bpp]
    return np.ascontiguousarray(a).view(dtype).reshape(h, w, -1)


def read_vertex_colors(ctx: Context, objs) -> list:
    """Per (object, slot, mesh) of the frame, the compute pass's intensities: (n_vertices, 4) for
    Gouraud, (n_faces, 4) for flat, (n, 3, 4) with a texture (SPLIT_TERMS: ambient, diffuse,
    specular apart), None for Phong (evaluated per fragment)."""
    out = []
    for obj, slot, _ in objs:
        if obj.shading == "phong":
            out.append(None)
            continue
        n = obj.mesh.positions.shape[0] if obj.shading == "gouraud" else obj.mesh.faces.shape[0]
        raw = ctx.read_buffer(slot["colors"], 16 * n * (3 if obj.texture is not None else 1))
        shape = (n, 3, 4) if obj.texture is not None else (n, 4)
        out.append(np.frombuffer(raw, np.float32, count=int(np.prod(shape))).reshape(shape).copy())
    return out
