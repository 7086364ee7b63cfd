"""The child process that runs xatlas for :mod:`wgpu_illum.mesh.lightmap_uv`, so that a crash
inside xatlas (it segfaults on some inputs, e.g. a sphere of 8 segments and 256 rings) ends this
process, not the renderer.

Run as ``python -I unwrap_worker.py IN.npz OUT.npz`` (by path: it imports only NumPy and xatlas,
not the package). ``IN.npz`` holds ``n`` (the chunk count), ``mode`` (0: ``xatlas.parametrize``
with its default options, one chunk; 1: one ``xatlas.Atlas`` with every chunk a mesh of it and
``max_chart_area``; 2: one mesh packed at ``texels_per_unit`` with ``padding``, see _packed), and per chunk ``j`` the float32 positions ``p{j}`` and uint32 faces
``f{j}``. ``OUT.npz`` gets per chunk ``v{j}`` (vertex map), ``f{j}`` (faces), ``uv{j}`` (float32
uvs in [0, 1]) and, in mode 1, ``folded`` (the chunks with a folded chart).
"""

import os
import sys

import numpy as np


def _parametrize(z) -> dict:
    import xatlas
    v, faces, uv = xatlas.parametrize(z["p0"], z["f0"])
    return {"v0": v, "f0": faces, "uv0": uv}


def _atlas(z, n: int) -> dict:
    """Every chunk a mesh of one atlas (charted separately, packed together); ``folded`` lists
    the chunks with a chart whose uv triangles are not all of one orientation (xatlas's planar
    charts grow without bound over finely tessellated smooth surfaces and fold)."""
    import xatlas
    atlas = xatlas.Atlas()
    for j in range(n):
        atlas.add_mesh(z[f"p{j}"], z[f"f{j}"])
    co = xatlas.ChartOptions()
    co.max_chart_area = float(z["max_chart_area"])
    atlas.generate(co, xatlas.PackOptions())
    if atlas.atlas_count != 1:
        raise RuntimeError(f"xatlas made {atlas.atlas_count} atlases")
    out, folded = {}, []
    for j in range(n):
        v, faces, uv = atlas[j]
        out.update({f"v{j}": v, f"f{j}": faces, f"uv{j}": uv})
        t = uv.astype(np.float64)[faces.astype(np.int64)]
        a, b = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
        signed = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        for k in range(atlas.get_mesh_chart_count(j)):
            s = signed[np.asarray(atlas.get_mesh_chart(j, k).faces, np.int64)]
            if (s > 0).any() and (s < 0).any():
                folded.append(j)
                break
    out["folded"] = np.array(folded, np.int64)
    return out


def _packed(z) -> dict:
    """Mode 2: every chunk a mesh of one atlas (charts never span two: xatlas welds colocal
    vertices within a mesh), charted with the default options and packed at ``texels_per_unit`` with
    ``padding`` texels and bilinear gutters (the baker's own light-map layout); ``size`` gets the
    atlas's width and height in texels."""
    import xatlas
    atlas = xatlas.Atlas()
    n = int(z["n"])
    for j in range(n):
        atlas.add_mesh(z[f"p{j}"], z[f"f{j}"])
    po = xatlas.PackOptions()
    po.texels_per_unit = float(z["texels_per_unit"])
    po.padding = int(z["padding"])
    po.bilinear = True
    atlas.generate(xatlas.ChartOptions(), po)
    if atlas.atlas_count != 1:
        raise RuntimeError(f"xatlas made {atlas.atlas_count} atlases")
    out = {"size": np.array([atlas.width, atlas.height], np.int64)}
    for j in range(n):
        v, faces, uv = atlas[j]
        out.update({f"v{j}": v, f"f{j}": faces, f"uv{j}": uv})
    return out


def main(argv) -> int:
    src, dst = argv[1], argv[2]
    with np.load(src, allow_pickle=False) as z:
        mode = int(z["mode"])
        out = _parametrize(z) if mode == 0 else _packed(z) if mode == 2 else _atlas(z, int(z["n"]))
    tmp = dst + ".part.npz"
    np.savez(tmp, **out)
    os.replace(tmp, dst)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
