"""The Ray executor on a local cluster the test starts (ray.init(num_cpus=2)): the folder bit-identical to the
local executor's, with an actor killed mid-batch and its queued frames retried on a fresh actor."""

import pytest

from test_batch import files, sweep  # the batch tests' sweep and folder comparison
from wgpu_illum.batch.local import LocalExecutor
from wgpu_illum.batch.run import run_batch

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.mark.gpu
@pytest.mark.slow
def test_ray_actor_killed_frames_retried_folder_identical_to_local(tmp_path, cluster):
    from wgpu_illum.batch.ray_exec import RayExecutor
    s = sweep(values=(0.5, 0.75, 1.0, 1.25, 1.5, 1.75), size=(256, 256))
    run_batch(s, tmp_path / "local", executor=LocalExecutor(1), progress=False)
    ex = RayExecutor(actors=2)
    assert ex.gpus == 0 and ex.actors == 2
    killed = []

    def kill_first(outcome):
        if not killed:                   # that actor has its next frames queued already: they must come back
            ray.kill(ex.handles()[outcome.worker])
            killed.append(outcome.worker)
    rep = run_batch(s, tmp_path / "ray", executor=ex, progress=False, on_frame=kill_first)
    assert not rep.failed and rep.rendered == 6
    assert ex.dead == killed and rep.retried, rep
    assert files(tmp_path / "ray") == files(tmp_path / "local")
