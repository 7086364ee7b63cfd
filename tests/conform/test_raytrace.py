"""The ray-casting conformance suite (conform/raytrace.py): its classification of disagreements
with Embree (edge, tie and start bands, failures), and the suite itself on the GPU."""

import numpy as np
import pytest

from wgpu_illum.conform import raytrace as RT

TRIS = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                 [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],      # a coplanar twin: ties
                 [[0.0, 0.0, -1.0], [1.0, 0.0, -1.0], [0.0, 1.0, -1.0]]])  # the same, 1 further


def _classify(o, d, g_idx, g_t, e_idx, e_t):
    case = RT.RayCase("synthetic", len(o), "")
    return RT.classify(case, np.asarray(o, float), np.asarray(d, float), np.asarray(g_idx), np.asarray(g_t, float),
                       np.asarray(e_idx), np.asarray(e_t, float), TRIS, np.zeros(3, bool))


def test_agreement_and_each_band():
    down = [0.0, 0.0, -1.0]
    c = _classify([[0.2, 0.2, 1.0], [0.0, 0.5, 1.0], [0.2, 0.2, 1.0], [0.2, 0.2, 1e-9]], [down] * 4,
                  [0, -1, 0, 0], [1.0, 0.0, 1.0, 1e-9], [0, 0, 1, -1], [1.0, 1.0, 1.0, 0.0])
    assert c.agree == 1 and c.failures == 0
    assert c.in_band == {"edge": 1, "tie": 1, "start": 1}   # on the edge x = 0; coplanar twins; t ~ 0


def test_real_disagreements_fail():
    down = [0.0, 0.0, -1.0]
    # a clear hit missed; the far triangle reported instead of the near one; a t off its bound
    c = _classify([[0.2, 0.2, 1.0]] * 3, [down] * 3, [-1, 2, 0], [0.0, 2.0, 1.01], [0, 0, 0], [1.0, 1.0, 1.0])
    assert c.failures == 3 and c.agree == 0 and len(c.examples) == 3
    assert c.worst_t_ratio > 1


@pytest.mark.gpu
def test_the_suite_conforms_on_few_rays(ctx):
    pytest.importorskip("embreex")
    cases = RT.run(ctx, rays=5000, adversarial=2000)
    assert [c.name for c in cases] == ["random", "watertight", "on surface", "grazing", "degenerate and sliver",
                                       "1e5 from the origin"]
    assert all(c.ok for c in cases), RT.format_table(cases)
    assert cases[1].agree == cases[1].rays > 40000                 # no ray escapes a closed mesh
    assert cases[0].agree > 0.99 * cases[0].rays


@pytest.mark.gpu
@pytest.mark.slow
def test_the_suite_conforms_on_a_million_rays(ctx):
    pytest.importorskip("embreex")
    cases = RT.run(ctx)
    assert cases[0].rays == 1_000_000 and all(c.ok for c in cases), RT.format_table(cases)


def test_the_command_refuses_a_bad_ray_count(capsys):
    from wgpu_illum.cli import main
    assert main(["conform", "--suite", "raytrace", "--rays", "0"]) != 0
    err = capsys.readouterr().err.strip()
    assert "--rays" in err and ">= 1" in err and "\n" not in err


@pytest.mark.gpu
def test_the_command_writes_the_report(ctx, tmp_path, capsys):
    pytest.importorskip("embreex")
    from wgpu_illum.cli import main
    from unittest import mock
    real = RT.run
    with mock.patch.object(RT, "run", lambda c, rays, progress: real(c, rays=rays, progress=progress, adversarial=500)):
        assert main(["conform", "--suite", "raytrace", "--rays", "2000", "--out", str(tmp_path)]) == 0
    assert "result: conforms" in (tmp_path / "raytrace.md").read_text()
    assert "watertight" in capsys.readouterr().out
