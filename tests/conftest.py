"""Shared fixtures: one GPU device per test session (adapter + device cost ~1 s on lavapipe).

Markers (pyproject.toml): ``gpu`` - the test needs a Vulkan adapter.  A test that asks for one of the
GPU fixtures below is marked by itself; a test that reaches the GPU another way (``wi.render``, a
``Renderer()`` of its own, a subprocess that renders) carries the marker explicitly.  The marker is
enforced: in a test without it, creating a GPU context fails, so ``pytest -m "not gpu"`` (the suite
on a machine with no Vulkan driver) never touches the GPU.  ``slow`` - over about 2 s here, fixture
included (2 cores, lavapipe): ``make test-quick`` (``pytest -m "not slow"``) is the quick loop,
``make test`` runs everything.
"""

import os

os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")
# the light-map uv disk cache of this test session: a fresh folder, never the user's ~/.cache
os.environ["WGPU_ILLUM_CACHE_DIR"] = __import__("tempfile").mkdtemp(prefix="wgpu-illum-test-cache-")

import pytest  # noqa: E402

GPU_FIXTURES = {"ctx", "renderer", "pipelines_asked"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if GPU_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.gpu)


@pytest.fixture(autouse=True)
def _gpu_only_where_marked(request, monkeypatch):
    """A test not marked ``gpu`` may not create a GPU context (the marker stays true)."""
    if request.node.get_closest_marker("gpu") is not None:
        yield
        return
    from wgpu_illum.gpu.context import Context

    def refuse(*a, **k):
        raise AssertionError(f"{request.node.nodeid} uses the GPU: mark it @pytest.mark.gpu or use the ctx fixture")
    monkeypatch.setattr(Context, "__init__", refuse)
    monkeypatch.setattr(Context, "default", classmethod(refuse))
    yield


@pytest.fixture(scope="session")
def ctx():
    from wgpu_illum.gpu.context import Context
    return Context.default()


class _Asked(list):
    def take(self, entry=None) -> list:
        """The pipeline keys asked for since the last take (those of ``entry`` only, if given)."""
        out = [k for k in self if entry is None or k[0] == entry]
        self.clear()
        return out


@pytest.fixture
def pipelines_asked(ctx, monkeypatch):
    """Every pipeline key the session's context is asked for during the test, cached or not (the
    context holds other tests' pipelines too, so its cache says nothing about this test's frames)."""
    asked = _Asked()
    original = ctx.pipeline

    def pipeline(key, create):
        asked.append(key)
        return original(key, create)
    monkeypatch.setattr(ctx, "pipeline", pipeline)
    return asked


@pytest.fixture(scope="session")
def renderer(ctx):
    from wgpu_illum.gpu.renderer import Renderer
    return Renderer(ctx)


@pytest.fixture(scope="session")
def within_reference():
    """The image-level check most map tests share: every covered pixel of ``res`` (rendered with
    visibility=True) within the derived bound of the float64 re-shading of its own visibility
    buffer (reference.image.reshade).  Returns (ref, bound, covered) for further checks."""
    import numpy as np

    from wgpu_illum.reference.image import reshade

    def check(res):
        ref, bound, covered = reshade(res.plan, res.visibility)
        assert (np.abs(res.color[..., :3] - ref)[covered] <= bound[covered]).all()
        return ref, bound, covered
    return check
