"""Seams between light-map charts (radiosity/seams.py, run.py bake_layout), on
assets/scenes/seams.toml: a sphere baked direct only under a directional light.  Per mesh edge,
the map looked up as the renderer does (radiosity/lookup.py) a quarter texel into each of its
two faces: the step between the two.  Inside a chart the step is the bilinear reconstruction's
change over half a texel (the light at the interpolated normals, plus the rounding of texel
positions to the map's grid); with the seams
stitched the two sides' lookups agree on the seam itself, so the step across a seam is the same
change over the same distance, and its mean over the seams is bounded by the mean inside the
charts.  Without stitching each side reads its own border and gutter texels and the step is
larger, so the same bound fails (benchmarks/bake_seams.py: 1.41% of the map's mean against 0.97%
inside; stitched 0.87% against 1.05%; with the renderer's uvs 5.6%)."""

from pathlib import Path

import numpy as np
import pytest

import wgpu_illum as wi
from wgpu_illum.images.write import read_image
from wgpu_illum.radiosity import run
from wgpu_illum.radiosity.lookup import baked_mesh, edge_steps

ROOT = Path(__file__).resolve().parents[2]


def steps(out: Path, res: float):
    mesh, model = baked_mesh(out, 0)
    img = read_image(out / "lightmap_000.exr")[..., :3].astype(np.float64)
    s, seam = edge_steps(mesh, model, img, 0.25 / res)
    return s[seam].mean(), s[~seam].mean(), seam.sum()


@pytest.mark.gpu
@pytest.mark.slow
def test_seams_step_no_more_than_edges_inside_charts(tmp_path, monkeypatch):
    scene = wi.load_scene(ROOT / "assets" / "scenes" / "seams.toml")
    res = float(scene.bake.resolution)
    wi.bake(scene, tmp_path / "stitched")
    seam, inner, n = steps(tmp_path / "stitched", res)
    assert n >= 20 and seam <= inner, (seam, inner)
    monkeypatch.setattr(run, "STITCH", False)
    wi.bake(scene, tmp_path / "plain")
    seam0, inner0, _ = steps(tmp_path / "plain", res)
    assert seam0 > inner0, (seam0, inner0)                               # the same bound fails unstitched


def test_hard_edges_are_not_stitched():
    """A box's edges are chart seams, but its faces' light is rightly discontinuous across them
    (different normals): with the vertex normals they are not seams to stitch (the Cornell box's
    blocks showed a bright bevel along their top edges when they were); a sphere's are."""
    from wgpu_illum.mesh.lightmap_uv import with_lightmap_uvs
    from wgpu_illum.mesh.primitives import make_primitive
    from wgpu_illum.radiosity.seams import seam_edges
    box = with_lightmap_uvs(make_primitive("box"))
    assert len(seam_edges(box.positions, box.faces, box.uvs2)) > 0
    assert seam_edges(box.positions, box.faces, box.uvs2, normals=box.normals) == []
    ball = with_lightmap_uvs(make_primitive("sphere", {"segments": 16, "rings": 8}))
    assert len(seam_edges(ball.positions, ball.faces, ball.uvs2, normals=ball.normals)) > 0
