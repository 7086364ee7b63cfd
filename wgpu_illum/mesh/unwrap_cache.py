"""The disk cache of generated light-map uvs, keyed by the mesh's content: a SHA-256 of a
version, the unwrap options and the positions, faces, normals and uvs (their dtypes, shapes and
bytes). Files live in ``$WGPU_ILLUM_CACHE_DIR/lightmap-uvs/`` (else
``$XDG_CACHE_HOME/wgpu-illum/lightmap-uvs/``, else ``~/.cache/wgpu-illum/lightmap-uvs/``), are
written atomically (a temporary file renamed over the target), and are checked when read: a file
that is corrupt, foreign (another key) or out of range is ignored, and the caller rewrites it."""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np

#: Bump when the unwrap's output changes for the same input (the key includes it).
VERSION = "lightmap-uvs 1"


def cache_dir() -> Path:
    env = os.environ.get("WGPU_ILLUM_CACHE_DIR")
    if env:
        return Path(env) / "lightmap-uvs"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "wgpu-illum" / "lightmap-uvs"


def content_key(arrays, options: str) -> str:
    """The hex key of ``arrays`` (None entries allowed) and an options string."""
    h = hashlib.sha256()
    h.update(f"{VERSION}\0{options}\0".encode())
    for a in arrays:
        if a is None:
            h.update(b"none\0")
            continue
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}\0".encode())
        h.update(memoryview(a).cast("B"))
    return h.hexdigest()


def load(key: str, n_vertices: int, n_faces: int):
    """``(vmap int64, faces uint32, uv2 float32)`` cached under ``key``, or None when absent or
    not a valid result for a mesh of ``n_vertices`` vertices and ``n_faces`` faces."""
    path = cache_dir() / f"{key}.npz"
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                return None
            vmap, faces, uv2 = z["vmap"], z["faces"], z["uv2"]
    except Exception:                                        # absent, truncated, not an npz, ...
        return None
    ok = (vmap.ndim == 1 and vmap.dtype.kind in "iu" and faces.shape == (n_faces, 3)
          and faces.dtype.kind in "iu" and uv2.shape == (len(vmap), 2) and uv2.dtype == np.float32)
    if not ok:
        return None
    if len(vmap) and (vmap.min() < 0 or vmap.max() >= n_vertices):
        return None
    if n_faces and (faces.min() < 0 or faces.max() >= len(vmap)):
        return None
    if not (np.isfinite(uv2).all() and (uv2 >= 0).all() and (uv2 <= 1).all()):
        return None
    return vmap.astype(np.int64), faces.astype(np.uint32), uv2


def save(key: str, vmap, faces, uv2) -> None:
    """Write the result atomically; a cache that cannot be written is skipped (a read-only home
    must not fail a render)."""
    d = cache_dir()
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".npz", dir=d)
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, key=np.array(key), vmap=vmap, faces=faces, uv2=uv2)
            os.replace(tmp, d / f"{key}.npz")
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:
        pass
