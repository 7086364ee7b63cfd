"""The ray tracer's and the shadows' hard cases (conform/rt_hard.py, issue 14 part 5; the right
answers in docs/raytrace-hardcases.md): a light on a surface, the shadow terminator of a coarse
mesh per shading mode, total internal reflection at the critical angle."""

from __future__ import annotations

import pytest

from wgpu_illum.conform import rt_hard

SIZE = (48, 36)


@pytest.mark.parametrize("shading", rt_hard.SHADINGS)
def test_terminator_only_per_fragment_and_where_predicted(renderer, shading):
    """Phong: the self-shadowed sphere pixels are exactly those whose facet faces away from the
    light while the interpolated normal faces it; Gouraud and flat: none.  GPU = twin within the
    bound outside the ambiguity band."""
    c = rt_hard.terminator_case(renderer, shading, SIZE)
    assert c["outside_band"] == 0 and c["worst"] <= 1.0, c["worst"]
    assert c["mismatch"] == 0
    if shading == "phong":
        assert c["sphere_darkened"] == c["predicted"] > 0
    else:
        assert c["sphere_darkened"] == 0


@pytest.mark.parametrize("shading", ("phong", "gouraud"))
def test_light_on_the_plane_gpu_and_twin_agree(renderer, shading):
    c = rt_hard.light_on_surface_case(renderer, shading, SIZE)
    assert c["outside_band"] == 0 and c["worst"] <= 1.0, (c["outside_band"], c["worst"])
    assert c["ok"]


def test_critical_angle_both_sides_match_the_twin(renderer):
    t = rt_hard.tir_case(renderer, SIZE)
    assert t["ok"] and t["below"] > 20 and t["above"] > 20, t
    assert t["max_below"] < 1e-4 and t["max_above"] < 1e-4, t
    # below the critical angle the ceiling is seen through the top face; above it is not
    assert sum(t["colour_below"]) > 2 * sum(t["colour_above"]) + 0.05, t
