"""wgpu-illum: the classic illumination models on WGSL passes, with a float64 NumPy twin.

    import wgpu_illum as wi
    scene = wi.load_scene("assets/scenes/default.toml")
    img = wi.render(scene)                 # (H, W, 4) float32 linear RGBA
    r = wi.Renderer()                      # holds the device and pipelines; reuse across frames
    for res in wi.render_many("assets/sweeps/lights.toml"):   # a sweep's frames, in frame order
        res.frame, res.values, res.color
    wi.bake(scene, "out/baked")            # radiosity light maps + out/baked/baked.toml
"""

from wgpu_illum.core.errors import GPUError, InputError, NoAdapterError, WgpuIllumError
from wgpu_illum.gpu.context import Context
from wgpu_illum.images.write import write_image
from wgpu_illum.gpu.renderer import Renderer, RenderResult, render
from wgpu_illum.scene.model import (Camera, DirectionalLight, Material, Object, Output, PointLight, Primitive, Scene, SpotLight, Transform)
from wgpu_illum.scene.files import load_scene

__version__ = "0.1.0"

#: names imported on first use (module __getattr__): ``wgpu-illum render`` needs none of them, and
#: batch/ and radiosity/ cost ~45 ms of a cold start's imports (python -X importtime)
_LAZY = ("render_many", "run_batch", "load_sweep", "bake")


def __getattr__(name: str):
    if name in ("render_many", "run_batch"):
        from wgpu_illum.batch import run as module
    elif name == "load_sweep":
        from wgpu_illum.batch import sweep as module
    elif name == "bake":
        from wgpu_illum.radiosity import run as module
    else:
        raise AttributeError(f"module 'wgpu_illum' has no attribute {name!r}")
    value = getattr(module, name)
    globals()[name] = value                              # later look-ups skip __getattr__
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


def _scene_png(scene: Scene) -> bytes:
    """A Scene's ``_repr_png_``: rendered (the process-wide Renderer) at its output size.  Attached
    here, in the app layer, because scene/ may not import the GPU side."""
    from wgpu_illum.images.write import png_bytes
    return png_bytes(render(scene))


Scene._repr_png_ = _scene_png

__all__ = ["Camera", "Context", "DirectionalLight", "GPUError", "InputError", "Material", "NoAdapterError",
           "Object", "Output", "PointLight", "Primitive", "RenderResult", "Renderer", "Scene", "SpotLight",
           "Transform", "WgpuIllumError", "bake", "load_scene", "load_sweep", "render", "render_many", "run_batch", "write_image"]
