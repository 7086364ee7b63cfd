"""The files a mesh file pulls in - glTF ``buffers[].uri`` and an OBJ's ``mtllib`` - found in the
file's text, checked and read before trimesh parses the mesh, and the resolver that lets trimesh
see only those bytes.

Each side file resolves against the mesh file's folder and must pass the scene's
:class:`~wgpu_illum.core.paths.PathPolicy` (restricted mode: inside the scene folder after ``..``
and links) and :func:`~wgpu_illum.core.paths.read_regular_file` (a regular file - never a FIFO,
device or socket, in any mode - read without blocking); the mesh file and every side file it names
count together against one byte budget (the mesh file cap, 1 GiB).  Images (glTF ``images[].uri``,
an .mtl file's ``map_*``) are never read: the renderer takes its textures from the scene, and the
resolver refuses every name it was not given, so trimesh's base-name fallback cannot reach a
decoy or an outside file.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from wgpu_illum.core.paths import FileRefused, PathPolicy, read_regular_file
from wgpu_illum.core.text import fmt_value, show_path

#: Side files one mesh may name (distinct names).  Real files have one glTF buffer or one .mtl; each
#: costs a stat and a read.
MAX_SIDE_FILES = 64

_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


class SideFiles:
    """The checked bytes of the files a mesh names, by the name written in the mesh file."""

    def __init__(self, mesh: Path, policy: PathPolicy | None, cap: int, used: int, fail):
        self.mesh, self.policy, self.fail = mesh, policy or PathPolicy(), fail
        self.cap, self.used = cap, used       # the byte cap shared with the mesh file, bytes read
        self.files: dict[str, bytes] = {}

    def read(self, name: str, what: str, *, required: bool) -> bytes | None:
        """The bytes of side file ``name`` (``what``: where the mesh file names it, e.g.
        ``buffers[0].uri``); a missing file that is not ``required`` gives None.  Every other
        problem fails with a line naming the mesh file, ``what``, the name and the rule."""
        if name in self.files:
            return self.files[name]
        shown = f"mesh file {show_path(self.mesh)}: {what} {fmt_value(name, 120)}"
        if len(self.files) >= MAX_SIDE_FILES:
            self.fail(f"{shown}: more than {MAX_SIDE_FILES} files named (at most {MAX_SIDE_FILES})")
        if not name.strip() or "\0" in name:
            self.fail(f"{shown}: not a file name")
        if name.startswith("data:") or (_SCHEME.match(name) and not re.match(r"^[A-Za-z]:[\\/]", name)):
            self.fail(f"{shown}: only relative file paths and base64 data: URIs are read")
        path = self.mesh.parent / name.strip()
        why = self.policy.outside(path)
        if why is not None:
            self.fail(f"{shown} {why} (--restrict-paths): move the file into the scene folder and "
                      f"name it in the mesh file by a path relative to the mesh")
        try:
            data = read_regular_file(path, self.cap - self.used)
        except FileRefused as e:
            if str(e) == "not found" and not required:
                return None
            if str(e).startswith("too large"):
                self.fail(f"{shown} is too large: the mesh file and the files it names may hold "
                          f"{self.cap} bytes together ({self.used} before this one)")
            self.fail(f"{shown} ({show_path(path)}): {e}")
        self.used += len(data)
        self.files[name] = data
        return data

    def resolver(self):
        """A trimesh resolver that returns only the files read here, by the exact name."""
        from trimesh.resolvers import Resolver

        files, file_name = self.files, os.path.basename(self.mesh)

        class _Checked(Resolver):
            def __init__(self):
                self.file_name = file_name      # trimesh names an OBJ's geometry after it

            def get(self, name):
                if name in files:
                    return files[name]
                raise FileNotFoundError(f"not read: {name}")

            def write(self, name, data):
                raise PermissionError("read only")

            def namespaced(self, namespace):
                return self

            def keys(self):
                return iter(files)

        return _Checked()


def obj_mtllib(text: str) -> str | None:
    """The material library name trimesh's OBJ reader asks its resolver for (the rest of the
    line after the first ``mtllib``, in trimesh's normalised text), or None."""
    text = "\n{}\n".format(text.strip().replace("\r\n", "\n")).replace("\\\n", "")
    pos = text.find("mtllib")
    if pos < 0:
        return None
    return text[pos + 6: text.find("\n", pos)].strip()
