"""Lavapipe's loop limit, the platform fact behind RAY_UNFINISHED (docs/raycast-profile.md):
benchmarks/raycast_ab.py's probe, checked to cut loops off at 65535 passes shared by a group."""

import importlib.util
import pathlib

import pytest

pytestmark = pytest.mark.gpu

_PATH = pathlib.Path(__file__).parents[2] / "benchmarks" / "raycast_ab.py"


def _module():
    spec = importlib.util.spec_from_file_location("raycast_ab", _PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_lavapipe_ends_loops_after_65535_passes_shared_by_8_lanes(ctx):
    if not ctx.is_lavapipe:
        pytest.skip("the limit is lavapipe's")
    rows = {(what, tuple(asked)): tuple(ran) for what, asked, ran in _module().loop_limit(ctx)}
    assert rows[("alone", (10, 10**5))] == (1, 65535)            # an inner loop cut at 65535
    assert rows[("alone", (10**6, 0))][0] < 65536                   # an outer loop too
    # one lane's long inner loop ends its 7 neighbours' outer loops after their first pass
    assert rows[("mixed", (10**5, 0))] == (1, 0)
