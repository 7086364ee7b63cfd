"""The render path imports only what ``wgpu-illum render`` needs: the package's batch and
radiosity names are imported on first use (wgpu_illum/__init__.py's module __getattr__)."""

import subprocess
import sys

#: modules `wgpu-illum render` must not import (batch/ and radiosity/: ~45 ms of a cold start)
NOT_ON_RENDER_PATH = ("wgpu_illum.batch", "wgpu_illum.radiosity", "wgpu_illum.bench", "wgpu_illum.conform")

_RENDER_IMPORTS = """
import sys
import wgpu_illum.cli
from wgpu_illum.images.write import check_output_path, write_image
from wgpu_illum.plan.assets import AssetCache
from wgpu_illum.plan.frame import make_plan
from wgpu_illum.gpu.renderer import Renderer
from wgpu_illum.scene.files import load_scene
print(" ".join(sorted(sys.modules)))
"""


def test_render_path_imports_neither_batch_nor_radiosity():
    """What cmd_render imports (the same list as cli.cmd_render), in a fresh interpreter."""
    out = subprocess.run([sys.executable, "-c", _RENDER_IMPORTS], capture_output=True, text=True, check=True).stdout
    loaded = [m for m in out.split() if m.startswith(NOT_ON_RENDER_PATH)]
    assert loaded == []


def test_lazy_names_resolve_on_first_use():
    """The package's public names still work: imported on first access, listed by dir(), and a
    name that does not exist is an AttributeError."""
    out = subprocess.run([sys.executable, "-c", """
import sys, wgpu_illum as wi
before = "wgpu_illum.batch.run" in sys.modules
from wgpu_illum.batch.run import render_many
from wgpu_illum.radiosity.run import bake
assert wi.render_many is render_many and wi.bake is bake and callable(wi.load_sweep) and callable(wi.run_batch)
assert set(wi.__all__) <= set(dir(wi))
try:
    wi.no_such_name
except AttributeError as e:
    print(before, "no_such_name" in str(e))
"""], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "True"]
