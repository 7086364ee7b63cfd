"""Long runs and GPU errors at run time.

1. One Renderer draws 1000 frames (64 x 48) while the lights and the camera move and the lights'
   parameters change: process memory (RSS) and GPU objects (``renderer.stats()`` and the live
   wgpu-native objects) must not grow after warm-up, and the compiled pipelines are reused.
2. GPU errors surface as :class:`wgpu_illum.core.errors.GPUError` saying what was being done.  (A WGSL
   compile error through ``Context.checked`` is tested in test_shaders.py; here it goes through
   ``Context.shader``.)  Cases where wgpu-py 0.32 does *not* give a GPUError today are kept as
   strict xfails, so they turn into failures - and get their marker removed - once the renderer /
   the context handle them.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from wgpu_illum.core.errors import GPUError
from wgpu_illum.testing.fuzz.longrun import animate, longrun, longrun_scene, native_counts, rss_bytes

FRAMES = 1000
WARMUP = 100
# The RSS allowance: the test fails if the process grows by more than this between frame 100 and
# frame 1000.  Measured growth is ~0.05 MiB (page granularity noise).  A leak of one colour
# readback per frame (64 x 48 x 16 B = 48 KiB) would add 42 MiB over the 900 frames, a leaked
# uniform/light upload or a wgpu-py object per frame (a few hundred bytes to ~2 KiB) 0.3-2 MiB;
# 4 MiB (4.6 KiB a frame) catches the first kind outright and the second at its upper end, while
# leaving room for allocator noise (glibc arenas, lavapipe's JIT caches) that does not grow with
# the frame count.
RSS_ALLOWANCE = 4 * 2**20
COUNTED = ("shader_modules", "pipelines", "buffers", "textures", "bind_groups", "mesh_buffers",
           "targets", "meshes")


@pytest.fixture(scope="module")
def long_run(ctx):
    from wgpu_illum.gpu.renderer import Renderer
    r = Renderer(ctx)
    samples = longrun(FRAMES, every=100, warmup=WARMUP, renderer=r, out=None)
    return r, samples


@pytest.mark.slow
def test_1000_frames_without_memory_growth(long_run):
    r, samples = long_run
    by_frame = {s["frame"]: s for s in samples}
    start, end = by_frame[WARMUP], by_frame[FRAMES]
    growth = end["rss"] - start["rss"]
    trace = ", ".join(f"{s['frame']}: {s['rss'] / 2**20:.1f}" for s in samples)
    assert growth <= RSS_ALLOWANCE, f"RSS grew {growth / 2**20:.2f} MiB over {FRAMES - WARMUP} frames ({trace} MiB)"
    assert r.frames >= FRAMES


@pytest.mark.slow
def test_1000_frames_without_gpu_object_growth(long_run):
    r, samples = long_run
    after_warmup = [s for s in samples if s["frame"] >= WARMUP]
    first = after_warmup[0]
    for s in after_warmup[1:]:
        assert {k: s["stats"][k] for k in COUNTED} == {k: first["stats"][k] for k in COUNTED}, s["frame"]
        assert s["native"] == first["native"], (s["frame"], first["native"], s["native"])
    st = first["stats"]
    # 4 objects (phong, gouraud, flat, phong): one mesh buffer set each and one render target
    # (shader modules, pipelines, buffers and textures are counted per device, which the whole
    # test session shares: only their constancy is asserted)
    assert st["mesh_buffers"] == 4 and st["targets"] == 1


@pytest.mark.parametrize("viewer", ["local", "infinite"])
def test_vertex_lit_gouraud_frames_without_memory_growth(ctx, viewer):
    """A Gouraud object lit in the vertex stage (gpu/pipelines.py VERTEX_LIGHTING) with every
    light kind, a range and a spot exponent of 0: the same frame 60 times adds no memory.  A
    branch on uniform values alone in that vertex shader (wgsl/lighting.wgsl view_vector) made
    lavapipe compile it again every frame, keeping each copy: 160 KiB a frame, 9 MiB here."""
    from wgpu_illum.gpu.renderer import Renderer
    from wgpu_illum.scene.model import (Camera, DirectionalLight, Material, Object, Output, PointLight,
                                        Primitive, Scene, SpotLight)
    scene = Scene(camera=Camera(eye=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0)), viewer=viewer,
                  lights=[PointLight(position=(2.0, 3.0, 2.0), range=6.0), DirectionalLight(direction=(0.0, -1.0, 0.0)),
                          SpotLight(position=(2.0, 3.0, 2.0), direction=(-1.0, -1.0, -1.0), cutoff=30.0, exponent=0.0)],
                  materials={"m": Material()}, output=Output(width=64, height=48),
                  objects=[Object(primitive=Primitive("sphere", {"segments": 24, "rings": 12}), shading="gouraud",
                                  material="m")])
    r = Renderer(ctx)
    plan = r.render_frame(scene).plan
    assert r.pipelines.lit_in_vertex_stage(plan.objects[0], plan)
    for _ in range(20):
        r.render(scene)
    import gc
    gc.collect()
    start = rss_bytes()
    for _ in range(60):
        r.render(scene)
    gc.collect()
    growth = rss_bytes() - start
    assert growth <= RSS_ALLOWANCE, f"RSS grew {growth / 2**20:.2f} MiB over 60 frames"


def test_light_parameter_changes_reuse_pipelines(ctx):
    """Every parameter of every light and of the materials changes; the set of light kinds and
    specular models stays: not one shader module or pipeline is added."""
    from wgpu_illum.gpu.renderer import Renderer
    r = Renderer(ctx)
    scene = longrun_scene()
    r.render(scene)
    before = r.stats()
    p, s, d = scene.lights
    edits = [
        lambda: setattr(p, "color", (0.2, 0.9, 0.4)), lambda: setattr(p, "intensity", 3.0),
        lambda: setattr(p, "attenuation", (0.5, 0.2, 0.1)), lambda: setattr(p, "ambient", (0.1, 0.0, 0.0)),
        lambda: setattr(p, "diffuse", (0.3, 0.3, 0.3)), lambda: setattr(p, "specular", (2.0, 2.0, 2.0)),
        lambda: setattr(s, "cutoff", 90.0), lambda: setattr(s, "cutoff", 0.0), lambda: setattr(s, "exponent", 1000.0),
        lambda: setattr(s, "direction", (0.0, -1.0, 0.0)), lambda: setattr(d, "direction", (1.0, 0.0, 0.0)),
        lambda: setattr(d, "intensity", 0.0), lambda: setattr(scene.materials["shiny"], "n_s", 5.0),
        lambda: setattr(scene.materials["default"], "k_d", (0.1, 0.2, 0.3)),
        lambda: setattr(scene, "ambient", (0.3, 0.3, 0.3)), lambda: setattr(scene, "viewer", "infinite"),
    ]
    images = [r.render(scene)]
    for edit in edits:
        edit()
        images.append(r.render(scene))
        assert np.isfinite(images[-1]).all()
    after = r.stats()
    for k in ("shader_modules", "pipelines", "buffers", "textures", "bind_groups", "mesh_buffers"):
        assert after[k] == before[k], (k, before[k], after[k])
    # and the edits took effect (not a cached image)
    assert sum(not np.array_equal(a, b) for a, b in zip(images, images[1:])) >= len(edits) - 2


def test_light_kind_changes_compile_once(ctx):
    """A spot with cutoff 180 is a point light (no HAS_SPOT code): that is a new pipeline variant -
    once; flipping back and forth adds nothing more."""
    from wgpu_illum.gpu.renderer import Renderer
    r = Renderer(ctx)
    scene = longrun_scene()
    spot = scene.lights[1]
    for cutoff in (30.0, 180.0):
        spot.cutoff = cutoff
        r.render(scene)
    settled = r.stats()
    for cutoff in (30.0, 180.0) * 3:
        spot.cutoff = cutoff
        r.render(scene)
    assert {k: r.stats()[k] for k in ("shader_modules", "pipelines")} == \
        {k: settled[k] for k in ("shader_modules", "pipelines")}


@pytest.mark.gpu
def test_rss_reader():
    assert 10 * 2**20 < rss_bytes() < 64 * 2**30
    assert set(native_counts()) >= {"Buffer", "Texture", "BindGroup"}


def test_animation_keeps_scene_valid():
    scene = longrun_scene()
    for i in range(0, 1000, 7):
        animate(scene, i)
        scene.validate()


# --------------------------------------------------------------------------------------------
# GPU errors
# --------------------------------------------------------------------------------------------

def test_wgsl_compile_error_through_context_shader_names_file_and_line(ctx, monkeypatch):
    """Context.shader (the path every pass takes) wraps a naga error into a GPUError naming the
    entry file and the WGSL source file and line of the error; nothing broken is cached."""
    from wgpu_illum.gpu import context as gpu
    from wgpu_illum.gpu.shaders import ShaderSource
    code = "fn f() -> f32 {\n    return 1.0;\n}\n@compute @workgroup_size(1)\nfn main() {\n    let x: f32 = nope;\n}\n"
    line_map = [("light_loop.wgsl", 40 + i) for i in range(code.count("\n") + 1)]
    monkeypatch.setattr(gpu, "assemble", lambda entry, features: ShaderSource(code, line_map, frozenset(features)))
    before = dict(ctx.counters)
    for _ in range(2):
        with pytest.raises(GPUError) as e:
            ctx.shader("broken_for_test.wgsl", {"TEST_ONLY_FEATURE"})
        msg = str(e.value)
        assert msg.startswith("GPU error while compiling wgsl/broken_for_test.wgsl with ['TEST_ONLY_FEATURE']: ")
        assert "wgsl/light_loop.wgsl:45" in msg, msg           # line 6 of the assembled code
    assert ctx.counters == before


def test_pipeline_validation_error_is_a_gpu_error(ctx):
    module = ctx.device.create_shader_module(code="@compute @workgroup_size(1)\nfn main() {}\n")
    with pytest.raises(GPUError) as e:
        ctx.pipeline(("test_missing_entry_point",), lambda: ctx.device.create_compute_pipeline(
            layout="auto", compute={"module": module, "entry_point": "no_such_entry"}))
    assert str(e.value).startswith("GPU error while creating pipeline test_missing_entry_point: ")
    assert "no_such_entry" in str(e.value) or "entry" in str(e.value).lower()


def _sphere_scene():
    from wgpu_illum.scene.model import (Object, Output, PointLight, Primitive, Scene)
    return Scene(lights=[PointLight(position=(2.0, 2.0, 3.0))], ambient=(0.1, 0.1, 0.1),
                 objects=[Object(primitive=Primitive("sphere", {"segments": 8, "rings": 4}), shading="phong")],
                 output=Output(width=16, height=12))


def test_validation_error_in_a_frame_is_a_gpu_error_and_the_device_survives(ctx):
    """A draw that reads past its index buffer is caught when the command encoder finishes, inside
    Context.checked("submitting the frame"): a GPUError, not a black image; the next frame works."""
    from wgpu_illum.gpu.renderer import Renderer
    r = Renderer(ctx)
    scene = _sphere_scene()
    good = r.render(scene)
    mesh = next(iter(r.resources.mesh_buffers.values()))
    mesh["n_indices"] += 300
    with pytest.raises(GPUError) as e:
        r.render(scene)
    assert str(e.value).startswith("GPU error while submitting the frame: ")
    assert "extends beyond limit" in str(e.value)
    mesh["n_indices"] -= 300
    assert np.array_equal(r.render(scene), good)


def test_destroyed_render_target_is_a_gpu_error(ctx):
    from wgpu_illum.gpu.renderer import Renderer
    r = Renderer(ctx)
    scene = _sphere_scene()
    r.render(scene)
    for t in r.targets.cache.values():
        t["color"].destroy()
    with pytest.raises(GPUError, match="GPU error while"):
        r.render(scene)


def _in_subprocess(body: str) -> subprocess.CompletedProcess:
    script = textwrap.dedent("""
        import os, sys
        os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")
        from wgpu_illum.core.errors import GPUError
        from wgpu_illum.gpu.renderer import Renderer
        from wgpu_illum.scene.model import (Object, Output, PointLight, Primitive, Scene)
        scene = Scene(lights=[PointLight(position=(2.0, 2.0, 3.0))],
                      objects=[Object(primitive=Primitive("sphere", {"segments": 8, "rings": 4}))],
                      output=Output(width=16, height=12))
        r = Renderer()
        r.render(scene)
    """) + textwrap.dedent(body) + textwrap.dedent("""
        try:
            r.render(scene)
            print("RESULT returned an image")
        except GPUError as e:
            print("RESULT GPUError", str(e).splitlines()[0])
        except Exception as e:
            print("RESULT", type(e).__module__ + "." + type(e).__name__, str(e).replace(chr(10), " ")[:200])
    """)
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "XDG_RUNTIME_DIR": "/tmp", "RUST_BACKTRACE": "0"})


@pytest.mark.gpu
def test_device_loss_is_a_gpu_error():
    proc = _in_subprocess("r.ctx.device.destroy()\n")
    assert "RESULT GPUError" in proc.stdout and "lost" in proc.stdout.lower(), (proc.returncode, proc.stdout, proc.stderr[-500:])


@pytest.mark.xfail(strict=True, reason="a destroyed buffer used by a cached bind group: wgpu-native "
                   "panics in wgpuQueueSubmit (handle_error_fatal) and aborts the process")
@pytest.mark.gpu
def test_destroyed_buffer_before_submit_is_a_gpu_error():
    proc = _in_subprocess("""
        for m in r.resources.mesh_buffers.values():
            m["positions"].destroy()
    """)
    assert proc.returncode == 0 and "RESULT GPUError" in proc.stdout, (proc.returncode, proc.stdout, proc.stderr[-300:])
