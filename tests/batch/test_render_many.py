"""render_many: a sweep's frames (or a list of scenes) back in frame order, each the image Renderer.render gives."""

import numpy as np
import pytest

import wgpu_illum as wi
from wgpu_illum.batch.sweep import sweep_from_dict
from wgpu_illum.core.errors import InputError

SCENE = {"output": {"width": 24, "height": 16}, "camera": {"eye": [0, 0, 4]},
         "lights": [{"type": "point", "position": [2, 2, 3]}], "objects": [{"primitive": "sphere"}]}


def _sweep():
    return sweep_from_dict({"scene": SCENE, "vary": [{"field": "lights[0].intensity", "values": [0.5, 1.0, 2.0]},
                                                     {"field": "objects[0].transform.scale", "values": [0.5, 1.0]}]})


def test_render_many_in_frame_order_same_as_render(renderer):
    sweep = _sweep()
    got = list(wi.render_many(sweep, renderer=renderer))
    assert [r.frame for r in got] == list(range(6))
    assert got[3].values == {"lights[0].intensity": 1.0, "objects[0].transform.scale": 1.0}
    for r, f in zip(got, sweep.frames):
        assert np.array_equal(r.color, renderer.render(f.scene))
    assert not np.array_equal(got[0].color, got[2].color)
    scenes = [f.scene for f in sweep.frames[:2]]
    assert [r.frame for r in wi.render_many(scenes, renderer=renderer)] == [0, 1]


@pytest.mark.gpu
@pytest.mark.slow
def test_render_many_local_workers_same_images(renderer):
    sweep = _sweep()
    got = list(wi.render_many(sweep, workers=2))
    assert [r.frame for r in got] == list(range(6))
    assert {r.worker for r in got} <= {"local-0", "local-1"}
    for r, f in zip(got, sweep.frames):
        assert np.array_equal(r.color, renderer.render(f.scene))


def test_render_many_refuses_a_bad_sweep_before_rendering():
    with pytest.raises(InputError, match=r"frame 1 \(lights\[0\].intensity = -1\)"):
        wi.render_many({"scene": SCENE, "vary": [{"field": "lights[0].intensity", "values": [1, -1]}]})
