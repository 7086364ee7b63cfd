"""The path policy of a scene: how the paths a scene refers to resolve, and restricted mode.

Restricted mode (``load_scene(path, restrict_paths=True)``, for services that render scenes they
did not write): every file the scene refers to must resolve - after ``~``, ``..`` and symbolic
links - to a path inside the scene file's folder (``base_dir``; the current folder for a scene built
in code); anything else, absolute paths included, is refused with ``objects[i].mesh: path outside
the scene folder not allowed in restricted mode: ...``.  The flag is not a field of the file (a
file cannot switch it off); it is kept on the Scene as ``restrict_paths`` and applied by
:meth:`Scene.resolve_path` and by validation.  The check runs when the scene is validated and again
when a path is resolved; a file swapped for a link between that check and the read is not caught.
"""

from __future__ import annotations

import os
from pathlib import Path

from wgpu_illum.core.errors import InputError
from wgpu_illum.core.text import fmt_value


def resolve_path(p: str | os.PathLike, base_dir: Path | None, restrict: bool, source: str | None,
                 field: str | None = None) -> Path:
    """``p`` as a path: absolute paths (and ``~``) as given, relative ones against ``base_dir``
    (the current directory when None).  With ``restrict``, a path that resolves outside that folder
    raises :class:`InputError` ``(source, field, ...)`` and the resolved path is returned."""
    path = Path(p)
    try:
        path = path.expanduser()
    except RuntimeError:              # "~nosuchuser/...": no home directory to expand to
        pass
    folder = base_dir if base_dir is not None else Path.cwd()
    if not path.is_absolute():
        path = folder / path
    if not restrict:
        return path
    real, root = Path(os.path.realpath(path)), Path(os.path.realpath(folder))
    if not real.is_relative_to(root):
        raise InputError(source or "<scene>", field,
                         f"path outside the scene folder not allowed in restricted mode: "
                         f"{fmt_value(os.fspath(p), 200)} resolves to {fmt_value(str(real), 200)}, outside "
                         f"{fmt_value(str(root), 200)}")
    return real


def file_path_problem(value) -> str | None:
    """Why ``value`` is not a usable file path (a non-empty str / PathLike without NUL that the file
    system can encode), as a message; None when it is."""
    if not isinstance(value, (str, os.PathLike)):
        return f"expected a non-empty file path (got {fmt_value(value)})"
    text = os.fspath(value)
    if not isinstance(text, str) or not text:
        return f"expected a non-empty file path (got {fmt_value(value)})"
    if "\0" in text:
        return f"a file path must not contain a NUL character (got {fmt_value(text)})"
    try:
        os.fsencode(text)
    except UnicodeEncodeError:
        return f"not a valid file name: it cannot be encoded for the file system (got {fmt_value(text)})"
    return None
