"""Mip-chain sizes, shared by the GPU path (gpu/textures.py) and the float64 twin (reference/texture.py).

Level 0 is the image; level k is max(1, w >> k) by max(1, h >> k); the chain ends at 1x1
(floor(log2(max(w, h))) + 1 levels), as WebGPU's mip chains do.  This is a definition both sides
must agree on, not a computation either checks, so it lives here once.
"""

from __future__ import annotations

import numpy as np


def mip_count(w: int, h: int) -> int:
    return int(np.floor(np.log2(max(w, h)))) + 1


def level_size(w: int, h: int, k: int) -> tuple[int, int]:
    return max(1, w >> k), max(1, h >> k)


def gpu_channels(nc: int) -> int:
    """The channels a texture of nc stored channels has on the GPU (no 3-channel formats: RGB
    becomes RGBA)."""
    return 4 if nc == 3 else nc


# Mip levels 1.. of a base texture are float32 while they take at most this many bytes, f16
# (rounded to nearest, ties to even) beyond.  Float32 keeps every small texture's trilinear
# lookups bit-identical to the float32 chain before (every example scene: 256x256 RGB is 1 MiB of
# levels); f16 halves the largest allocation of a large texture (an 8192^2 grey image: 85 MiB of
# r32float levels, 43 MiB of r16float), at 2^-11 of relative rounding per level.  The twin
# (reference/texture.py mip_chain) makes the same choice from the same sizes.
MIP_F32_MAX_BYTES = 64 << 20


def mip_bytes(w: int, h: int, channels: int, itemsize: int) -> int:
    """Bytes of mip levels 1.. of a w x h texture of ``channels`` channels of ``itemsize`` bytes."""
    return sum(int(np.prod(level_size(w, h, k))) for k in range(1, mip_count(w, h))) * channels * itemsize


def mip_half(w: int, h: int, channels: int) -> bool:
    """Whether mip levels 1.. are f16 (else float32), for ``channels`` GPU channels (1, 2 or 4)."""
    return mip_bytes(w, h, channels, 4) > MIP_F32_MAX_BYTES
