"""What every OpenImageIO call of the package shares: C-level stderr kept off the terminal, and
the regular-file check before any file is opened."""

from __future__ import annotations

import contextlib
import os
import stat
import sys
import tempfile
from pathlib import Path

from wgpu_illum.core.errors import InputError
from wgpu_illum.core.text import file_kind


@contextlib.contextmanager
def c_stderr_captured():
    """Send what C libraries print on file descriptor 2 (libpng's "libpng error: ..." lines, which
    OpenImageIO lets through) to a buffer while OpenImageIO decodes or encodes, so that the only line
    a user sees is ours.  Yields a function that returns the captured text (for a message).  The
    redirection is process-wide for its duration, which is one decode."""
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:                          # no file descriptor 2 (a daemon): nothing to keep quiet
        yield lambda: ""
        return
    buf = tempfile.TemporaryFile()
    os.dup2(buf.fileno(), 2)

    kept: list[str] = []

    def said() -> str:
        if kept:
            return kept[0]
        buf.seek(0)
        return " ".join(buf.read().decode("utf-8", "replace").split())
    try:
        yield said
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        kept.append(said())                 # still readable after the block
        buf.close()


def check_regular_file(p: Path, src, field, what: str = "image file") -> None:
    """InputError unless ``p`` is a regular file (FIFOs, devices and sockets are refused before any
    read: a FIFO would block, a device would never end)."""
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise InputError(src, field, f"{what} not found: {p}") from None
    except OSError as e:
        raise InputError(src, field, f"cannot read {what} {p}: {e.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(src, field, f"{what} {p} is not a regular file ({file_kind(st.st_mode)})")
