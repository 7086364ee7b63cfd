"""The inputs of ray casting, checked once for the GPU (gpu/raycast.py) and the twin
(reference/raycast.py): objects as (positions, triangles, model matrix), rays as origins,
directions and t_max.  Each bad value is one line naming the argument and what is allowed.
"""

from __future__ import annotations

import numpy as np

from wgpu_illum.core.errors import InputError

SOURCE = "<raycast>"
QUERIES = ("closest", "occluded")


def check_objects(objects) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``objects``: (positions (n, 3), triangles (m, 3) indices < n, model (4, 4)), finite, with an
    invertible model matrix.  Returned as (float64, uint32, float64) arrays."""
    out = []
    for i, obj in enumerate(objects):
        if len(obj) != 3:
            raise InputError(SOURCE, f"objects[{i}]", "must be (positions, triangles, model matrix)")
        p = np.asarray(obj[0], np.float64)
        t = np.asarray(obj[1])
        m = np.asarray(obj[2], np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or not np.isfinite(p).all():
            raise InputError(SOURCE, f"objects[{i}].positions", f"must be finite, shape (n, 3); got {p.shape}")
        if t.ndim != 2 or t.shape[1] != 3 or (t.size and (t.min() < 0 or t.max() >= len(p))):
            raise InputError(SOURCE, f"objects[{i}].triangles", f"must be (m, 3) indices in [0, {len(p) - 1}]")
        if m.shape != (4, 4) or not np.isfinite(m).all() or abs(np.linalg.det(m[:3, :3])) < 1e-30:
            raise InputError(SOURCE, f"objects[{i}].model", "must be a finite, invertible (4, 4) matrix")
        out.append((p, t.astype(np.uint32), m))
    return out


def check_rays(origins, dirs, t_max, query: str = "closest"):
    """Origins and directions (n, 3), finite, directions nonzero; t_max a scalar or (n,), > 0.
    Returned as float64 arrays, t_max broadcast to (n,)."""
    o = np.asarray(origins, np.float64)
    d = np.asarray(dirs, np.float64)
    if o.ndim != 2 or o.shape[1] != 3 or not np.isfinite(o).all():
        raise InputError(SOURCE, "origins", f"must be finite, shape (n, 3); got {o.shape}")
    if d.shape != o.shape or not np.isfinite(d).all() or (len(d) and not np.abs(d).max(1).min() > 0):
        raise InputError(SOURCE, "dirs", f"must be finite and nonzero, shape {o.shape}")
    t = np.broadcast_to(np.asarray(t_max, np.float64), (len(o),)) if np.ndim(t_max) == 0 else np.asarray(t_max, np.float64)
    if t.shape != (len(o),) or not (t > 0).all() or np.isnan(t).any():
        raise InputError(SOURCE, "t_max", f"must be > 0, a scalar or shape ({len(o)},)")
    if query not in QUERIES:
        raise InputError(SOURCE, "query", f"must be one of {', '.join(QUERIES)}; got {query!r}")
    return o, d, t
