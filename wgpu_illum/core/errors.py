"""Error types of wgpu-illum.

Every problem with user input is raised as :class:`InputError` *before* any GPU work.  Its message
is one line that names the file, the field and the allowed range, for example::

    scene.toml: lights[1].attenuation: a0 + a1 + a2 must be > 0 (got [0, 0, 0])

The CLI prints ``str(err)`` and exits with status 2; it never shows a traceback for an InputError.
"""

from __future__ import annotations

import difflib


class WgpuIllumError(Exception):
    """Base class of every error this package raises on purpose."""


class InputError(WgpuIllumError, ValueError):
    """Bad input: a scene file, a mesh, an image or an API argument.

    ``source`` is the file (or ``"<scene>"`` for a scene built in code), ``field`` the dotted
    path of the offending field (``"lights[1].attenuation"``), ``message`` what is allowed.
    """

    def __init__(self, source: str | None, field: str | None, message: str):
        self.source = source
        self.field = field
        self.message = message
        parts = [p for p in (source, field) if p]
        super().__init__(": ".join(parts + [message]))


class NoAdapterError(WgpuIllumError, RuntimeError):
    """No Vulkan (or other wgpu) adapter could be found."""


class GPUError(WgpuIllumError, RuntimeError):
    """A wgpu validation error or device loss, with what was being done when it happened."""


def did_you_mean(name: str, choices) -> str:
    """Return ``" (did you mean 'x'?)"`` for a near-miss, else ``""``."""
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""
