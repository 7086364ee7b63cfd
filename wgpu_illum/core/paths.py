"""The path policy every layer applies to the files a scene pulls in, and the bounded read of one.

:class:`PathPolicy` is the scene's restricted-mode rule (scene/paths.py builds Scene paths with it)
as a small value the lower layers take as an argument: the mesh loader checks the files a mesh
refers to (glTF buffers, OBJ material libraries) with the same rule as the scene's own paths.
:func:`read_regular_file` reads a file without blocking on a FIFO, refusing folders, devices and
sockets from ``fstat`` of the opened file, and never more than ``limit`` bytes.
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass
from pathlib import Path

from wgpu_illum.core.text import file_kind, fmt_value


@dataclass(frozen=True)
class PathPolicy:
    """Where files may be: anywhere (``restrict`` False) or, in restricted mode, inside ``folder``
    (the scene file's folder; the current folder when None) after ``~``, ``..`` and links."""

    folder: Path | None = None
    restrict: bool = False

    def root(self) -> Path:
        return Path(self.folder) if self.folder is not None else Path.cwd()

    def outside(self, path: Path) -> str | None:
        """Why ``path`` is refused (restricted mode, resolving outside the folder), or None.  The
        message names what it resolves to and the folder."""
        if not self.restrict:
            return None
        real, root = Path(os.path.realpath(path)), Path(os.path.realpath(self.root()))
        if real.is_relative_to(root):
            return None
        return (f"resolves to {fmt_value(str(real), 200)}, outside {fmt_value(str(root), 200)}: "
                f"restricted mode reads only files inside the scene folder")


class FileRefused(Exception):
    """A file that :func:`read_regular_file` does not read; ``str()`` is the one-line reason.
    ``kind`` says which: "missing", "folder", "special" (FIFO, device, socket), "size" (with
    ``size``, or None when it grew while read) or "os" (the system's reason)."""

    def __init__(self, reason: str, kind: str = "os", size: int | None = None):
        super().__init__(reason)
        self.kind, self.size = kind, size


def read_regular_file(path: Path, limit: int) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.  Opened non-blocking (a FIFO is
    refused, not waited on); a folder, FIFO, device or socket is refused from ``fstat`` before
    reading; raises :class:`FileRefused` with the reason ("not found", "not a regular file (a
    FIFO)", "too large: N bytes (at most L)", or the system's reason)."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise FileRefused("not found", "missing") from None
    except IsADirectoryError:
        raise FileRefused("not a regular file (a folder)", "folder") from None
    except (OSError, ValueError) as e:          # ValueError: a NUL in the name
        raise FileRefused(" ".join(str(getattr(e, "strerror", None) or e).split())) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = "folder" if stat.S_ISDIR(st.st_mode) else "special"
            raise FileRefused(f"not a regular file ({file_kind(st.st_mode)})", kind)
        if st.st_size > limit:
            raise FileRefused(f"too large: {st.st_size} bytes (at most {limit})", "size", st.st_size)
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, min(1 << 24, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > limit:
            raise FileRefused(f"too large: more than {limit} bytes (it grew while read)", "size")
        return b"".join(chunks)
    except OSError as e:
        raise FileRefused(" ".join(str(e.strerror or e).split())) from None
    finally:
        os.close(fd)


def save_figure(fig, path) -> str:
    """Write a matplotlib figure to ``path`` atomically (a temporary file beside it, then
    ``os.replace``: a reader never sees half a picture, an old one stays until the new one is whole)
    and close it; the path as a string.  The one copy of what the bench's and the conformance
    suites' plots did each for themselves."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")
    try:
        fig.savefig(tmp)
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)
    os.replace(tmp, path)
    return str(path)
