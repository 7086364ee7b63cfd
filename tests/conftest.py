"""Shared fixtures: one GPU device per test session (adapter + device cost ~1 s on lavapipe)."""

import os

os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")

import pytest  # noqa: E402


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
