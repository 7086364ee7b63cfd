"""The GPU context: one adapter and device per process, with caches for shader modules and pipelines.

Creating an adapter and device costs about a second on lavapipe, so a process shares one
:class:`Context` (``Context.default()``); tests use a session-scoped one.  Every GPU object this
package creates goes through a context so that it can be cached and counted.
"""

from __future__ import annotations

import os
import re
import threading
import weakref

import numpy as np

from wgpu_illum.core.errors import GPUError, NoAdapterError, WgpuIllumError
from wgpu_illum.gpu.shaders import ShaderSource, assemble

INSTALL_HINT = ("no GPU adapter found: install a Vulkan driver, e.g. on Debian/Ubuntu "
                "`apt-get install mesa-vulkan-drivers libvulkan1` (Mesa lavapipe, software Vulkan on the CPU)")


# bytes per texel (per sample) of the texture formats this package makes; others by their name below
_TEXEL_BYTES = {"depth32float": 4, "depth24plus": 4, "depth24plus-stencil8": 4, "depth16unorm": 2,
                "depth32float-stencil8": 5, "stencil8": 1, "rgb10a2unorm": 4, "rg11b10ufloat": 4,
                "rgb9e5ufloat": 4, "bgra8unorm": 4, "bgra8unorm-srgb": 4}


def texel_bytes(fmt: str) -> int:
    """Bytes of one texel of an uncompressed colour or depth format ('rgba32float' -> 16)."""
    if fmt in _TEXEL_BYTES:
        return _TEXEL_BYTES[fmt]
    m = re.fullmatch(r"(rgba|rg|r)(8|16|32)(unorm|snorm|uint|sint|float)(-srgb)?", fmt)
    if not m:
        raise ValueError(f"texel_bytes: unknown texture format {fmt!r}")
    return len(m.group(1)) * int(m.group(2)) // 8


def texture_bytes(tex) -> int:
    """What a texture holds: every mip level's texels times its layers and samples (no driver
    padding or tiling counted)."""
    w, h, layers = tex.size
    per = texel_bytes(tex.format) * tex.sample_count
    total = 0
    for k in range(tex.mip_level_count):
        total += max(w >> k, 1) * max(h >> k, 1) * layers * per
    return total


class GpuMemory:
    """The bytes of the buffers and textures made through one :class:`Context`: ``live`` (made and
    not yet collected), ``peak`` (the most live since :meth:`reset_peak`) and ``made`` (every byte
    ever made).  An object counts until Python collects it (a ``destroy()``-ed object still referenced
    still counts).  Sizes as asked of the device (buffers rounded as Context.buffer rounds them,
    textures by :func:`texture_bytes`); the driver's own overhead is not in it.  On lavapipe this
    memory is host memory, inside the process's RSS."""

    def __init__(self):
        self.live = 0
        self.peak = 0
        self.made = 0
        self.objects = 0

    def add(self, obj, nbytes: int):
        """Count ``obj`` (a buffer or texture) of ``nbytes`` until it is collected; returns ``obj``."""
        nbytes = int(nbytes)
        self.live += nbytes
        self.made += nbytes
        self.objects += 1
        self.peak = max(self.peak, self.live)
        weakref.finalize(obj, self._release, nbytes)
        return obj

    def _release(self, nbytes: int):
        self.live -= nbytes
        self.objects -= 1

    def reset_peak(self) -> int:
        """Start a new peak at the live bytes now; returns them."""
        self.peak = self.live
        return self.live

    def snapshot(self) -> dict:
        return {"live_bytes": self.live, "peak_bytes": self.peak, "made_bytes": self.made, "live_objects": self.objects}


def _import_wgpu():
    os.environ.setdefault("XDG_RUNTIME_DIR", "/tmp")   # silences "XDG_RUNTIME_DIR is invalid"
    from wgpu_illum.gpu.startup import speed_up_cffi
    speed_up_cffi()                                    # 1.9 s of a 2.9 s cold start (startup.py)
    import wgpu
    return wgpu


class Context:
    """Device, queue and caches.  ``power_preference`` and ``WGPU_ILLUM_ADAPTER`` (a substring of
    the adapter name, e.g. ``llvmpipe``) choose the adapter."""

    _default: "Context | None" = None
    _lock = threading.Lock()

    def __init__(self, adapter_name: str | None = None, power_preference: str = "high-performance"):
        wgpu = _import_wgpu()
        self.wgpu = wgpu
        adapter_name = adapter_name or os.environ.get("WGPU_ILLUM_ADAPTER")
        try:
            if adapter_name:
                adapters = wgpu.gpu.enumerate_adapters_sync()
                matches = [a for a in adapters if adapter_name.lower() in a.summary.lower()]
                if not matches:
                    names = ", ".join(a.summary for a in adapters) or "none"
                    raise NoAdapterError(f"no adapter matches WGPU_ILLUM_ADAPTER={adapter_name!r} (found: {names})")
                adapter = matches[0]
            else:
                adapter = wgpu.gpu.request_adapter_sync(power_preference=power_preference)
        except NoAdapterError:
            raise
        except Exception as e:   # wgpu raises RuntimeError when no adapter exists
            raise NoAdapterError(f"{INSTALL_HINT} ({str(e).splitlines()[0] if str(e) else type(e).__name__})") from e
        if adapter is None:
            raise NoAdapterError(INSTALL_HINT)
        self.adapter = adapter
        # texture-format16bit-norm: 16-bit images stay 16-bit codes on the GPU (r16unorm...;
        # gpu/textures.py), else their codes are held as float32; texture-adapter-specific-format-
        # features: r16float and rg16float storage (the f16 mip levels of large grey textures)
        # shader-early-depth-test: the shadowed Phong pass's fragment stage writes a storage buffer
        # (the cut-off counter of wgsl/raycast.wgsl), which makes lavapipe test depth after it runs
        # (every hidden fragment shaded, its shadow rays cast); @early_depth_test(force) keeps it early
        # depth32float-stencil8: the deferred shadows' depth and stencil (gpu/passes.py
        # encode_deferred_shading: the depth as exact as the frame's depth32float); subgroup: their
        # ray lists, one atomic per subgroup (wgsl/cs_shadow_pixels.wgsl)
        features = [f for f in ("timestamp-query", "texture-format16bit-norm", "texture-adapter-specific-format-features",
                                "shader-early-depth-test", "depth32float-stencil8", "subgroup") if f in adapter.features]
        # every inter-stage variable the adapter has (WebGPU's default is 16): the Phong pass hands
        # its lights to the fragment stage as flat varyings where they fit (gpu/pipelines.py: FLAT_LIGHTS)
        limits = {k: v for k, v in adapter.limits.items() if k == "max-inter-stage-shader-variables"}
        self.device = adapter.request_device_sync(required_features=features, required_limits=limits)
        self.queue = self.device.queue
        self.features = set(features)
        self.limits = dict(self.device.limits)
        self._modules: dict = {}
        self._pipelines: dict = {}
        self.counters = {"shader_modules": 0, "pipelines": 0, "buffers": 0, "textures": 0}
        self.memory = GpuMemory()        # bytes of the buffers and textures made through this context
        self.lost: str | None = None     # set once the device is known to be lost

    @classmethod
    def default(cls) -> "Context":
        with cls._lock:
            if cls._default is None or cls._default.lost:
                cls._default = cls()
            return cls._default

    # -- information -------------------------------------------------------------------------
    def info(self) -> dict:
        i = dict(self.adapter.info)
        return {"adapter": i.get("device", ""), "vendor": i.get("vendor", ""),
                "backend": i.get("backend_type", ""), "adapter_type": i.get("adapter_type", ""),
                "description": i.get("description", ""), "features": sorted(self.adapter.features),
                "limits": self.limits}

    @property
    def is_lavapipe(self) -> bool:
        return "llvmpipe" in self.adapter.summary.lower()

    # -- shaders and pipelines ---------------------------------------------------------------
    def shader(self, entry_file: str, features) -> tuple[object, ShaderSource]:
        """Compiled module for ``wgsl/<entry_file>`` with ``features``; cached."""
        key = (entry_file, frozenset(features))
        if key not in self._modules:
            src = assemble(entry_file, features)
            module = self.checked(f"compiling wgsl/{entry_file} with {sorted(features)}",
                                  lambda: self.device.create_shader_module(code=src.code, label=entry_file),
                                  src)
            self.counters["shader_modules"] += 1
            self._modules[key] = (module, src)
        return self._modules[key]

    def pipeline(self, key, create):
        """Pipeline cache: ``create()`` runs once per ``key``."""
        if key not in self._pipelines:
            self._pipelines[key] = self.checked(f"creating pipeline {key[0]}", create)
            self.counters["pipelines"] += 1
        return self._pipelines[key]

    def checked(self, what: str, fn, src: ShaderSource | None = None):
        """Run ``fn``; turn a wgpu error into a GPUError that says what was being done (and, for a
        shader error, which WGSL file and line)."""
        if self.lost:
            raise GPUError(f"GPU device lost (before {what}): {self.lost}")
        try:
            return fn()
        except WgpuIllumError:
            raise
        except Exception as e:   # wgpu.GPUValidationError and friends
            msg = str(e)
            if "device is lost" in msg.lower():
                self.lost = " ".join(msg.split())
                raise GPUError(f"GPU device lost while {what}; restart the process") from e
            if src is not None:
                msg = _relocate(msg, src)
            raise GPUError(f"GPU error while {what}: {msg}") from e

    # -- buffers -------------------------------------------------------------------------------
    def buffer(self, data: np.ndarray | bytes | None = None, usage=0, size: int | None = None, label=""):
        wgpu = self.wgpu
        if data is not None:
            raw = data.tobytes() if isinstance(data, np.ndarray) else bytes(data)
            size = max(len(raw), 16)
            if len(raw) % 4:
                raw += b"\0" * (4 - len(raw) % 4)
            buf = self.device.create_buffer(size=_roundup(max(size, len(raw)), 16), usage=usage | wgpu.BufferUsage.COPY_DST, label=label)
            self.queue.write_buffer(buf, 0, raw)
        else:
            buf = self.device.create_buffer(size=_roundup(max(size or 16, 16), 16), usage=usage, label=label)
        self.counters["buffers"] += 1
        return self.memory.add(buf, buf.size)

    def track_texture(self, tex):
        """Count a texture made on this context's device (``counters`` and ``memory``); returns it."""
        self.counters["textures"] += 1
        return self.memory.add(tex, texture_bytes(tex))

    @staticmethod
    def encode_compute(enc, pipeline, bind_groups, workgroups) -> None:
        """Record one compute pass into ``enc``: ``bind_groups`` at groups 0, 1, ..., one dispatch of
        ``workgroups`` (an int or an (x, y, z) tuple)."""
        cp = enc.begin_compute_pass()
        cp.set_pipeline(pipeline)
        for k, bg in enumerate(bind_groups):
            cp.set_bind_group(k, bg)
        cp.dispatch_workgroups(*((workgroups,) if isinstance(workgroups, int) else workgroups))
        cp.end()

    def run_compute(self, pipeline, bind_groups, workgroups, what: str = "a compute pass"):
        """Encode (:meth:`encode_compute`) and submit one compute pass.  GPU errors are reported as ``what``."""
        enc = self.device.create_command_encoder(label=what)
        self.encode_compute(enc, pipeline, bind_groups, workgroups)
        self.checked(what, lambda: self.queue.submit([enc.finish()]))

    def read_buffer(self, buf, size: int | None = None) -> memoryview:
        return self.queue.read_buffer(buf, 0, size)


def _roundup(x: int, a: int) -> int:
    return (x + a - 1) // a * a


def _relocate(msg: str, src: ShaderSource) -> str:
    """Replace ':LINE:COL' positions of the assembled code in a naga message by wgsl/file:line."""
    def repl(m):
        return f" {src.locate(int(m.group(1)))}:{m.group(2)}"
    return re.sub(r"\s(?:wgsl|\w*\.wgsl|<\w*>)?:(\d+):(\d+)", repl, msg)
