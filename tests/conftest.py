"""Shared fixtures: one GPU device per test session (adapter + device cost ~1 s on lavapipe)."""

import os

os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def ctx():
    from wgpu_illum.gpu import Context
    return Context.default()


@pytest.fixture(scope="session")
def renderer(ctx):
    from wgpu_illum.renderer import Renderer
    return Renderer(ctx)
