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
