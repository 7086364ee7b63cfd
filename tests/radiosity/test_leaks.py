"""Light leaking through a thin wall (radiosity/charts.py, run.py bake_layout), on
assets/scenes/leaks.toml: a floor spanning two rooms, a wall a third of a texel thick between
them, a point light in the left room below the wall's top.  No light reaches the right room's
floor directly, and nothing it sees is lit (the wall's right face and the floor are in the dark,
the rest is open sky), so its exact light is 0: whatever the baked map gives there is leak.

The measurement is the renderer's lookup: the floor's uv2 as the baked scene draws it (the mesh
it names, through plan/assets.py), the written EXR read bilinearly as textures.wgsl's
sample_bilinear does (texel centres at (i + 0.5) / size, clamped), at points of the right-hand
floor within one texel of the wall, against the same lookup within four texels of the wall on
the lit side.  With the floor's charts cut at the wall and packed with gutters at the bake's
resolution the right side's lookups read only its own texels and dilation, all exactly 0, so
the bound is 0 (float32 zeros stay zeros).  With the renderer's own uvs (bake_layout off: one
chart across the wall, charts packed for a 1024 atlas) the same lookups show the lit side
(measured 1-21% of it by the wall's phase against the texels; here well above 0)."""

from pathlib import Path

import numpy as np
import pytest

import wgpu_illum as wi
from wgpu_illum.images.write import read_image
from wgpu_illum.radiosity import run
from wgpu_illum.radiosity.lookup import baked_mesh, bilinear

ROOT = Path(__file__).resolve().parents[2]
WALL = (0.0155, 0.0255)                   # the wall's faces, x (assets/scenes/leaks.toml)
TEXEL = 1 / 32


def floor_lookup(out: Path, xz) -> np.ndarray:
    """The baked floor's light-map value (R) at floor points (x, z), through the uv2 the renderer uses."""
    mesh, _ = baked_mesh(out, 0)                                          # the floor: identity transform
    p = mesh.positions.astype(np.float64)[mesh.faces.astype(np.int64)][:, :, [0, 2]]   # the floor: y = 0
    uv = mesh.uvs2.astype(np.float64)[mesh.faces.astype(np.int64)]
    out_uv = np.full((len(xz), 2), np.nan)
    for t in range(len(p)):
        a, b, c = p[t]
        m = np.array([b - a, c - a]).T
        if abs(np.linalg.det(m)) < 1e-14:
            continue
        l12 = np.linalg.solve(m, (xz - a).T).T
        bc = np.column_stack([1 - l12.sum(1), l12])
        inside = (bc >= -1e-9).all(1) & np.isnan(out_uv[:, 0])
        out_uv[inside] = bc[inside] @ uv[t]
    assert not np.isnan(out_uv).any()
    img = read_image(out / "lightmap_000.exr")[..., 0].astype(np.float64)
    return bilinear(img[..., None], out_uv)[:, 0]


def leak(out: Path) -> tuple[float, float]:
    z = np.linspace(-0.9, 0.9, 73)
    dark = np.stack(np.meshgrid(WALL[1] + TEXEL * np.linspace(0.02, 1, 12), z), -1).reshape(-1, 2)
    lit = np.stack(np.meshgrid(WALL[0] - TEXEL * np.linspace(0.02, 4, 12), z), -1).reshape(-1, 2)
    return float(floor_lookup(out, dark).max()), float(floor_lookup(out, lit).mean())


@pytest.mark.gpu
def test_no_light_leaks_through_a_thin_wall(tmp_path, monkeypatch):
    scene = wi.load_scene(ROOT / "assets" / "scenes" / "leaks.toml")
    rep = wi.bake(scene, tmp_path / "cut", bounces=0)
    assert (tmp_path / "cut" / "mesh_000.glb").exists()
    dark, lit = leak(tmp_path / "cut")
    assert lit > 0.05 and dark == 0.0, (dark, lit)
    assert rep.result.bounces == 0
    monkeypatch.setattr(run, "bake_layout", lambda *a, **k: None)        # the renderer's uvs: one chart
    wi.bake(scene, tmp_path / "one", bounces=0)
    dark1, lit1 = leak(tmp_path / "one")
    assert dark1 > 0.01 * lit1, (dark1, lit1)                            # the scene does expose the leak


def test_only_walls_that_cross_a_surface_cut_it():
    """radiosity/charts.py: a wall standing across the whole floor cuts it (two planes, its two
    faces); a block standing on part of it, or a wall ending short of its edge, cuts nothing (a
    partial contact: the floor's chart stays whole, its rim is quality.py's push)."""
    from wgpu_illum.mesh.data import MeshData
    from wgpu_illum.radiosity.charts import split_mesh
    from wgpu_illum.reference import radiosity as R
    pos = np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]], np.float32)
    floor = MeshData(pos, np.tile(np.float32([0, 1, 0]), (4, 1)), np.array([[0, 2, 1], [0, 3, 2]], np.uint32))
    wall = R.box_outside([0.02, 0, -1], [0.03, 1, 1], 1)[0]
    short = R.box_outside([0.02, 0, -1], [0.03, 1, 0.5], 1)[0]
    block = R.box_outside([-0.5, 0, -0.5], [-0.2, 1, -0.2], 1)[0]
    cut = split_mesh(floor, np.eye(4), [wall, block])
    assert cut is not None and len(cut[1]) == 2
    mesh = cut[0]
    x = mesh.positions[mesh.faces].mean(1)[:, 0]
    assert (x < 0.02).any() and (x > 0.03).any() and ((x > 0.02) & (x < 0.03)).any()   # three strips
    assert split_mesh(floor, np.eye(4), [block]) is None
    assert split_mesh(floor, np.eye(4), [short]) is None
