"""Light-map lookups as the renderer makes them, for measuring a bake's quality in texel space:
the baked scene's mesh with the uv2 the renderer draws it with (plan/assets.py, the mesh the
baked scene names), the written map read bilinearly as textures.wgsl's sample_bilinear does
(texel centres at (i + 0.5) / size, clamped to the border), and the step of the looked-up value
across each mesh edge (``edge_steps``): at a chart seam the two faces read different texels, so
a seam shows as a step larger than the one across an edge inside a chart.  Used by
tests/radiosity (leaks, seams) and benchmarks/bake_seams.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wgpu_illum.core.enums import WRAP_MODES
from wgpu_illum.reference.texture import sample_bilinear


def bilinear(img, uv) -> np.ndarray:
    """sample_bilinear on level 0 with clamping: img (h, w, c), uv (k, 2) -> (k, c), through the
    texture twin (reference/texture.py sample_bilinear), so the measure reads what the renderer does."""
    clamp = WRAP_MODES["clamp"]
    return sample_bilinear([np.asarray(img, np.float64)], 0, 0, np.asarray(uv, np.float64), (clamp, clamp))


def baked_mesh(out: Path, index: int):
    """Object ``index`` of DIR/baked.toml as the renderer draws it (with its uv2) and its model matrix."""
    from wgpu_illum.core import camera as cam
    from wgpu_illum.plan.assets import AssetCache
    from wgpu_illum.scene.files import load_scene
    scene = load_scene(Path(out) / "baked.toml")
    assets = AssetCache()
    obj = scene.objects[index]
    mesh, key = assets.mesh(scene, index, obj, False)
    mesh, _ = assets.lightmap_mesh(key, mesh)
    t = obj.transform
    return mesh, cam.model_matrix(t.translate, t.rotate, t.scale)


def edge_steps(mesh, model, img, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """Per interior edge of the mesh (two faces sharing its end positions): |L_a - L_b| (channel
    mean) between the map looked up in face a and in face b at points ``delta`` (world units)
    from the edge's midpoint into each face, and whether the edge is a chart seam (its ends
    have different uv2 in the two faces)."""
    m = np.asarray(model, np.float64)
    p = np.asarray(mesh.positions, np.float64) @ m[:3, :3].T + m[:3, 3]
    uv = np.asarray(mesh.uvs2, np.float64)
    f = np.asarray(mesh.faces, np.int64)
    key = np.round(p * 1e6).astype(np.int64)            # positions welded across uv seams
    _, pid = np.unique(key, axis=0, return_inverse=True)
    pid = pid.reshape(-1)
    edges: dict = {}
    for t in range(len(f)):
        for a, b in ((0, 1), (1, 2), (2, 0)):
            k = (min(pid[f[t, a]], pid[f[t, b]]), max(pid[f[t, a]], pid[f[t, b]]))
            edges.setdefault(k, []).append((t, a, b))
    steps, seam = [], []
    for (ka, kb), where in edges.items():
        if len(where) != 2:
            continue
        vals, uvs_at = [], []
        for t, a, b in where:
            va, vb = f[t, a], f[t, b]
            c = f[t, 3 - a - b]
            mid = 0.5 * (p[va] + p[vb])
            e = p[vb] - p[va]
            inward = p[c] - mid
            inward -= e * (inward @ e) / (e @ e)
            n = np.linalg.norm(inward)
            if n <= 0:
                break
            q = mid + delta * inward / n
            tri = p[f[t]]
            bc = np.linalg.lstsq(np.column_stack([tri[1] - tri[0], tri[2] - tri[0]]), q - tri[0], rcond=None)[0]
            w = np.array([1 - bc.sum(), bc[0], bc[1]])
            vals.append(bilinear(img, (w @ uv[f[t]])[None])[0].mean())
            ends = {pid[va]: uv[va], pid[vb]: uv[vb]}
            uvs_at.append(np.concatenate([ends[ka], ends[kb]]))
        if len(vals) != 2:
            continue
        steps.append(abs(vals[0] - vals[1]))
        seam.append(bool(np.abs(uvs_at[0] - uvs_at[1]).max() > 1e-6))
    return np.asarray(steps), np.asarray(seam, bool)
