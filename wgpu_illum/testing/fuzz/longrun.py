"""Long runs: one Renderer draws many frames while the lights and the camera move, sampling the
process's memory and the live GPU objects (renderer.stats() and wgpu-native's counts)."""

from __future__ import annotations

import math
import os
import time

__all__ = ["longrun"]


def rss_bytes() -> int:
    """Resident set size of this process, from /proc/self/statm."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


NATIVE_KINDS = ("Buffer", "Texture", "TextureView", "BindGroup", "BindGroupLayout", "CommandBuffer",
                "RenderPipeline", "ComputePipeline", "ShaderModule")


def native_counts() -> dict:
    """Live wgpu-native objects per kind (wgpu.diagnostics: what the driver side holds, whatever
    the renderer's own counters say)."""
    import wgpu
    d = wgpu.diagnostics.wgpu_native_counts.get_dict()
    return {k: d[k]["count"] for k in NATIVE_KINDS if k in d}


def longrun_scene():
    """The scene the long run draws: each shading mode, each light kind."""
    from wgpu_illum.scene.model import (Camera, DirectionalLight, Material, Object, Output, PointLight, Primitive, Scene, SpotLight, Transform)
    return Scene(
        camera=Camera(eye=(0.0, 1.5, 5.0)),
        ambient=(0.05, 0.05, 0.05),
        lights=[PointLight(position=(2.0, 3.0, 2.0), attenuation=(1.0, 0.05, 0.01)),
                SpotLight(position=(-2.0, 3.0, 1.0), direction=(0.5, -1.0, -0.3), cutoff=30.0, exponent=4.0),
                DirectionalLight(direction=(0.3, -1.0, -0.5), intensity=0.3)],
        materials={"default": Material(k_s=(0.5, 0.5, 0.5), n_s=32.0),
                   "shiny": Material(k_d=(0.7, 0.2, 0.2), k_s=(0.8, 0.8, 0.8), n_s=80.0, specular_model="phong")},
        objects=[Object(primitive=Primitive("sphere", {"segments": 24, "rings": 12}), shading="phong",
                        transform=Transform(translate=(-1.2, 0.0, 0.0))),
                 Object(primitive=Primitive("torus", {"major_segments": 24, "minor_segments": 12}),
                        shading="gouraud", material="shiny", transform=Transform(rotate=(60.0, 0.0, 0.0))),
                 Object(primitive=Primitive("box"), shading="flat", transform=Transform(translate=(1.4, 0.0, 0.0))),
                 Object(primitive=Primitive("plane", {"size": (8.0, 8.0)}), transform=Transform(translate=(0.0, -1.0, 0.0)))],
        output=Output(width=64, height=48))


def animate(scene, frame: int):
    """Move the lights and the camera and change light parameters (colour, intensity, attenuation,
    cutoff, exponent) for frame number ``frame``; the set of light kinds stays the same."""
    t = 2.0 * math.pi * frame / 100.0
    p, s, d = scene.lights
    p.position = (3.0 * math.cos(t), 2.0 + math.sin(3 * t), 3.0 * math.sin(t))
    p.color = (1.0, 0.5 + 0.5 * math.cos(t), 0.5 + 0.5 * math.sin(t))
    p.intensity = 1.0 + 0.5 * math.sin(2 * t)
    p.attenuation = (1.0, 0.1 * (1 + math.sin(t)), 0.01)
    s.position = (-2.0 + math.sin(t), 3.0, 1.0)
    s.cutoff = 20.0 + 20.0 * (1 + math.sin(t))
    s.exponent = 8.0 * (1 + math.cos(t))
    d.direction = (math.sin(t), -1.0, math.cos(t) - 0.5)
    scene.camera.eye = (5.0 * math.sin(0.5 * t), 1.5 + math.cos(t), 5.0 * math.cos(0.5 * t))
    scene.camera.fov_y = 45.0 + 10.0 * math.sin(t)


def longrun(frames: int = 1000, every: int = 100, warmup: int = 50, renderer=None, out=print) -> list[dict]:
    """Draw ``frames`` frames with one Renderer; every ``every`` frames ``out`` gets a line with the
    RSS and ``renderer.stats()``.  Returns the samples (frame, rss, stats)."""
    import gc

    from wgpu_illum.gpu.renderer import Renderer
    r = renderer if renderer is not None else Renderer()
    scene = longrun_scene()
    samples = []
    t0 = time.perf_counter()
    for i in range(frames):
        animate(scene, i)
        img = r.render(scene)
        if not math.isfinite(float(img.sum())):
            raise AssertionError(f"frame {i}: non-finite pixels")
        if i + 1 == warmup or (i + 1) % every == 0 or i + 1 == frames:
            gc.collect()
            st = r.stats()
            sample = {"frame": i + 1, "rss": rss_bytes(), "stats": st, "native": native_counts(),
                      "seconds": time.perf_counter() - t0}
            samples.append(sample)
            if out is not None:
                counts = " ".join(f"{k}={st[k]}" for k in ("shader_modules", "pipelines", "buffers", "textures",
                                                           "bind_groups", "mesh_buffers", "targets", "meshes"))
                native = " ".join(f"{k}={v}" for k, v in sample["native"].items())
                out(f"frame {i + 1:5d}  rss {sample['rss'] / 2**20:7.1f} MiB  renderer.stats: {counts}  "
                    f"| wgpu-native live: {native}  ({sample['seconds']:.1f} s)")
    return samples
