"""Start-up time: cffi's C-type parsing, made proportional to the type string.

wgpu-py's wgpu-native backend creates every struct with ``ffi.new("WGPUSomething *")``.  In cffi's
ABI mode the first use of each type string parses it with pycparser, and cffi's ``Parser._parse``
prepends ``typedef int NAME;`` for *every* typedef declared so far (about 440 for webgpu.h) so that
pycparser knows which identifiers are type names.  A first frame meets some 60 distinct type
strings, so a fresh process spent about 1.9 s of its 2.9 s cold start (lavapipe, 2 cores) lexing
those preambles: 28,000 declarations.

Only the typedef names that occur in the string being parsed can change how pycparser reads it
(everything else in the preamble is an unused declaration), so :func:`speed_up_cffi` makes cffi
declare just those.  The parse result is the same C type (a test compares ``ffi.typeof`` of the
webgpu.h types with and without it, in separate processes).  It changes nothing when cffi is not
the version whose ``Parser._parse`` this was written against (checked by its shape), and
``WGPU_ILLUM_NO_CFFI_SPEEDUP=1`` turns it off.

The parser's typedef table is narrowed only for the duration of one ``_parse`` call and restored
after it.  cffi runs type parsing under its FFI lock (``FFI._typeof`` -> ``_typeof_locked``), and
the wrapper holds a lock of its own as well, so no other parse sees the narrowed table.
"""

from __future__ import annotations

import os
import re
import threading

_WORD = re.compile(r"[A-Za-z_]\w*")
_lock = threading.Lock()
_applied: bool | None = None


def speed_up_cffi() -> bool:
    """Install the filtered-typedef ``Parser._parse``; True when it is (or already was) installed."""
    global _applied
    if _applied is not None:
        return _applied
    _applied = False
    if os.environ.get("WGPU_ILLUM_NO_CFFI_SPEEDUP"):
        return False
    try:
        import cffi.cparser as cparser
    except ImportError:        # pragma: no cover - wgpu needs cffi
        return False
    parser = getattr(cparser, "Parser", None)
    orig = getattr(parser, "_parse", None)
    code = getattr(orig, "__code__", None)
    # the shape we rely on: _parse(self, csource) reading self._declarations for the typedef names
    if code is None or code.co_argcount != 2 or "_declarations" not in code.co_names:
        return False

    def _parse(self, csource):
        decls = getattr(self, "_declarations", None)
        if not isinstance(decls, dict) or len(csource) > 4096:
            return orig(self, csource)          # real cdef() sources: unchanged
        words = set(_WORD.findall(csource))
        with _lock:
            self._declarations = {k: v for k, v in decls.items()
                                  if not k.startswith("typedef ") or k[8:] in words}
            try:
                return orig(self, csource)
            finally:
                self._declarations = decls

    _parse.__wrapped__ = orig
    parser._parse = _parse
    _applied = True
    return True
