"""Mesh files: :func:`load_mesh` reads OBJ, PLY, STL, OFF and glTF/GLB with trimesh, in steps -
the file checks, the trimesh scene flattened into parts, and the parts joined, checked and
repaired into one :class:`~wgpu_illum.mesh.data.MeshData`.

Malformed meshes
----------------
Every mesh is checked on the CPU, before anything reaches the GPU.  What :func:`load_mesh` (and,
for counts, :func:`~wgpu_illum.mesh.primitives.make_primitive`) does with each kind of bad input:

=================================  ===============================================================
input                              outcome
=================================  ===============================================================
file missing / a folder / a FIFO,  rejected: ``mesh file not found: P`` / ``mesh path is not a
device or socket / unreadable      file: P`` (``(a FIFO)``...) / ``cannot access mesh file P: REASON``
file larger than 1 GiB             rejected from its size, before reading: ``mesh file P is too
                                   large: N bytes (at most 1073741824)``
unknown / no extension             rejected: ``unsupported mesh format '.x' for P (supported: ...)``
                                   / ``mesh file P has no extension: ... (one of: obj, ...)``
files the mesh names (glTF         read before trimesh parses, resolved against the mesh's folder
``buffers[].uri``, OBJ ``mtllib``) through the scene's PathPolicy (restricted: inside the scene
                                   folder, else ``mesh file P: buffers[1].uri 'U' resolves to R,
                                   outside F: ...``); a folder, FIFO, device or socket is refused
                                   in every mode (``...: not a regular file (a FIFO)``); the mesh
                                   and its files share the 1 GiB cap; at most 64 named; a missing
                                   buffer is an error, a missing .mtl is skipped (as trimesh did);
                                   trimesh sees only these bytes (mesh/sidefiles.py)
images (glTF ``images[].uri``,     never read (the renderer's textures come from the scene)
.mtl ``map_*``)
GLB with more than 16 chunks, a    rejected before trimesh walks the chunks: ``cannot read mesh
chunk past the end, a lying length file P: GLB has more than 16 chunks ...``
binary STL whose triangle count    rejected: ``mesh file P is neither a binary STL (its header
does not match its size            declares N triangles, which take 84 + 50 x N = B bytes, and the
                                   file has S) nor ASCII STL text (byte 0x.. at offset K)``
unparsable (truncated, garbage,    rejected: ``cannot read mesh file P: ERROR`` (trimesh's error on
lying header counts)               one line); a file that parses to nothing is "no triangles"; a
                                   header declaring more faces than the file holds reads those
                                   that are there (nothing is allocated from the declared counts)
no faces (empty file, only         rejected: ``mesh file contains no triangles: P``
points or lines)
NaN / Inf vertex, or one beyond    rejected: ``mesh file P has N vertices with non-finite positions
float32 (> 3.4e38)                 (NaN, Inf or beyond float32), first: vertex K`` (PLY, OFF:
                                   also when no face uses it; trimesh's OBJ reader drops vertices
                                   that no face uses)
face index out of range or         rejected: ``... has a face index out of range: indices must be
negative                           in [0, n-1] (got K)`` (PLY, OFF); OBJ, before trimesh (which
                                   wraps 0 to the last vertex): ``mesh file P: line L: face index 0
                                   (vertex): OBJ indices count from 1`` / ``line L: face vertex
                                   index K is out of range: the file has n vertices ...``
more vertices than a 32-bit index  rejected from the counts, before the arrays are concatenated:
can address (> 4294967295)         ``... has N vertices; a 32-bit index addresses at most
                                   4294967295``
more than MAX_VERTICES vertices    rejected from the counts: ``... has N vertices/triangles; at most
or MAX_TRIANGLES triangles         4194240 are allowed``.  4194240 = 65535 x 64: one compute
(4194240 each)                     workgroup of 64 per vertex or face within WebGPU's guaranteed
                                   65535 workgroups per dispatch, and every per-vertex or per-face
                                   buffer (16 bytes per item at most) within its guaranteed
                                   128 MiB storage binding
zero-area (degenerate, collinear   kept; zero face normal, contributes nothing to vertex normals;
or repeated-index) faces           a vertex with only such faces gets the zero normal (ambient +
                                   emission only); the rasteriser draws nothing for them
duplicate vertices                 kept as they are (``process=False``); recomputed normals weld
                                   bit-identical positions first, so they shade smoothly
duplicate faces                    kept (drawn twice, to the same depth and colour)
non-manifold edges, inconsistent   kept; faces are drawn two-sided (no culling); face normals
winding                            follow each face's own winding, and vertex normals that cancel
                                   become zero (ambient + emission only)
polygons (quads, n-gons)           triangulated by trimesh (fans)
no normals in the file             vertex normals recomputed (``"uniform"`` weighting over the
                                   position-welded mesh), ``normals_from_file`` False
zero / NaN / Inf file normals      recomputed for those vertices only; the others are normalised
unreferenced vertices              kept (and must be finite); zero normal if no face uses them
no UVs (or non-finite UVs)         ``uvs`` is None (no shading model here needs them)
=================================  ===============================================================

Primitives never produce any of these; their parameters are range-checked (``[lo, 4096]``
segments, at most MAX_TRIANGLES triangles) before any array is built.
"""

from __future__ import annotations

import errno
import io
import logging
import os
import stat
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wgpu_illum.core.camera import normal_matrix3
from wgpu_illum.core.errors import InputError
from wgpu_illum.core.paths import FileRefused, PathPolicy, read_regular_file
from wgpu_illum.core.text import file_kind, fmt_value, one_line, show_path
from wgpu_illum.mesh.data import MeshData, check_mesh_size
from wgpu_illum.mesh.gltf import (Accessors, decode_data_uri, document, external_uris, glb_container, gltf_texcoords, parse_json,
                                  primitive_arrays)
from wgpu_illum.mesh.normals import welded_vertex_normals
from wgpu_illum.mesh.prescan import obj_index_problem, stl_problem
from wgpu_illum.mesh.sidefiles import SideFiles, obj_mtllib

#: Mesh files larger than this are refused from their size, before reading.
MAX_MESH_FILE_BYTES = 2**30

_COMMON_FORMATS = "obj, ply, stl, off, gltf, glb"


@dataclass
class _MeshFile:
    """The file being loaded, as named in its errors."""

    path: Path
    shown: str
    source: str | None
    field: str | None

    def fail(self, message):
        raise InputError(self.source, self.field, message)


def load_mesh(path, *, source=None, field=None, policy: PathPolicy | None = None,
              part: tuple[int, int] | None = None) -> MeshData:
    """Load a triangle mesh file with trimesh (OBJ, PLY, STL, OFF, glTF/GLB, ...).

    A file holding a scene (glTF/GLB, a multi-object OBJ) is flattened: every mesh instance is
    transformed by its node's world matrix (normals by the inverse transpose, winding reversed for
    mirroring transforms) and all are concatenated.  Points and lines are ignored.

    Normals stored in the file (OBJ ``vn``, PLY ``nx ny nz``, glTF ``NORMAL``) are kept and
    normalised; ``normals_from_file`` is True when any part of the file had them.  Vertices whose
    file normal is zero, NaN or infinite, and the vertices of parts without normals, get
    recomputed normals (``"uniform"`` weighting over the position-welded mesh).  Without file
    normals the ``normals`` array holds ``"uniform"`` normals and ``normals_from_file`` is False.
    UVs are kept when every part has finite ones (else ``uvs`` is None).  Vertices are not
    merged (trimesh ``process=False``): an STL file gives three vertices per triangle.

    Parameters
    ----------
    path : str or os.PathLike
    source, field : str or None
      The scene file and the field (e.g. ``"objects[2].mesh"``) named in errors.
    policy : PathPolicy or None
      Where the files the mesh names (glTF buffers, an OBJ's ``mtllib``) may be: the scene's rule
      (restricted mode: inside the scene folder); None allows any path.  The mesh path itself is
      the caller's to check (``Scene.resolve_path``).
    part : (mesh, primitive) or None
      glTF/GLB only: just that primitive of that mesh, in its own frame (no node matrix: a scene's
      glTF import gives each primitive its own object), read by mesh/gltf.py instead of trimesh;
      its TEXCOORD_0 and TEXCOORD_1 become ``uvs`` and ``uvs2``.

    Returns
    -------
    mesh : MeshData
      positions (n, 3) float32, normals (n, 3) float32, faces (m, 3) uint32, uvs (n, 2) float32
      or None.

    Raises
    ------
    InputError
      File not found, not a file, unsupported format, unreadable (the reason on one line), no
      triangles, non-finite vertex positions, or face indices out of range.
    """
    path = Path(os.fspath(path))
    file = _MeshFile(path, show_path(path), source, field)
    ext = _check_file(file)
    data, side, gltf = _read_sources(file, ext, policy)
    if part is not None:
        return _gltf_part(file, ext, gltf, side, part)
    parts = _read_parts(file, ext, data, side)
    if not parts:
        file.fail(f"mesh file contains no triangles: {file.shown}")
    return _join_parts(file, parts, gltf, side)


#: Image types an embedded glTF image may have, and the file suffix OpenImageIO reads it by.
_IMAGE_TYPES = {"image/png": ".png", "image/jpeg": ".jpg"}


def gltf_image_bytes(path, index: int, *, source=None, field=None,
                     policy: PathPolicy | None = None) -> tuple[bytes, str]:
    """(bytes, suffix) of image ``index`` embedded in a glTF/GLB file (a bufferView, or a data:
    URI), read with the same checks as its meshes (the file cap, the GLB chunk count, buffers
    through ``policy``).  InputError for an image given by a file name (that is an ordinary
    texture path), a missing index or a type other than PNG and JPEG."""
    path = Path(os.fspath(path))
    file = _MeshFile(path, show_path(path), source, field)
    ext = _check_file(file)
    _, side, gltf = _read_sources(file, ext, policy)
    where = f"glTF file {file.shown}: images[{index}]"
    if gltf is None:
        file.fail(f"{where}: not a .gltf or .glb file")
    doc = document(gltf[0])
    if not 0 <= index < len(doc.images):
        file.fail(f"{where}: no such image (the file has {len(doc.images)})")
    img = doc.images[index]
    try:
        if img.bufferView is not None:
            view = doc.bufferViews[img.bufferView]
            raw = Accessors(doc, gltf[1], side.files).buffer(view.buffer)
            start = view.byteOffset or 0
            if start + view.byteLength > len(raw):
                raise ValueError(f"bufferView {img.bufferView} runs past its buffer ({len(raw)} bytes)")
            data, mime = raw[start:start + view.byteLength], img.mimeType
        elif img.uri and img.uri.startswith("data:"):
            data, mime = decode_data_uri(img.uri), img.uri[5:].split(";", 1)[0]
        else:
            raise ValueError("not embedded (give its file as the texture path)")
    except (ValueError, IndexError, TypeError) as e:
        file.fail(f"{where}: {one_line(e)}")
    if mime not in _IMAGE_TYPES:
        file.fail(f"{where}: mimeType {fmt_value(mime)} is not read (image/png or image/jpeg)")
    return bytes(data), _IMAGE_TYPES[mime]


def _gltf_part(file: _MeshFile, ext: str, gltf, side: SideFiles, part) -> MeshData:
    """One primitive of a glTF/GLB file (see :func:`load_mesh`'s ``part``), checked as a mesh part."""
    if gltf is None:
        file.fail(f"mesh file {file.shown}: a mesh part [mesh, primitive] needs a .gltf or .glb file "
                  f"(got {fmt_value('.' + ext)})")
    try:
        v, f, vn, uv0, uv1 = primitive_arrays(document(gltf[0]), gltf[1], side.files, int(part[0]), int(part[1]))
    except ValueError as e:
        file.fail(f"cannot read mesh file {file.shown}: {one_line(e)}")
    except (TypeError, KeyError, IndexError, AttributeError) as e:       # an index or a part not of the spec's shape
        file.fail(f"cannot read mesh file {file.shown}: meshes[{part[0]}].primitives[{part[1]}]: malformed "
                  f"({type(e).__name__}: {one_line(e)})")
    check_mesh_size(len(v), len(f), source=file.source, field=file.field, what=f"mesh file {file.shown}")
    if not len(f):
        file.fail(f"mesh file contains no triangles: {file.shown} (meshes[{part[0]}].primitives[{part[1]}])")
    mesh = _join_parts(file, [(v, f, vn, uv0)], None, side)      # glTF's v runs down the image, as ours
    if uv1 is not None and np.all(np.isfinite(uv1.astype(np.float32))):
        mesh.uvs2 = uv1.astype(np.float32)
    return mesh


def _check_file(file: _MeshFile) -> str:
    """The file's extension (lower case); refuse a path that is not a readable regular file, a file
    over MAX_MESH_FILE_BYTES, or an extension trimesh does not read - from the file system's
    answers, before reading it."""
    shown, fail = file.shown, file.fail
    try:
        st = os.stat(file.path)
    except FileNotFoundError:
        fail(f"mesh file not found: {shown}")
    except (OSError, ValueError) as e:        # too long, a loop of links, no permission, a NUL
        reason = getattr(e, "strerror", None) or str(e)
        if getattr(e, "errno", None) in (errno.ENOTDIR, errno.ELOOP):
            fail(f"mesh file not found: {shown} ({one_line(reason)})")
        fail(f"cannot access mesh file {shown}: {one_line(reason)}")
    if not stat.S_ISREG(st.st_mode):
        kind = "" if stat.S_ISDIR(st.st_mode) or file_kind(st.st_mode) == "special" else f" ({file_kind(st.st_mode)})"
        fail(f"mesh path is not a file{kind}: {shown}")
    if st.st_size > MAX_MESH_FILE_BYTES:
        fail(f"mesh file {shown} is too large: {st.st_size} bytes (at most {MAX_MESH_FILE_BYTES})")

    from trimesh.exchange.load import mesh_formats

    name = file.path.name
    ext = name.lower().rsplit(".", 1)[-1] if "." in name else ""
    if not ext:
        fail(f"mesh file {shown} has no extension: the format is named by it (one of: {_COMMON_FORMATS})")
    if ext not in mesh_formats():
        fail(f"unsupported mesh format {fmt_value('.' + ext)} for {shown} (supported: {_COMMON_FORMATS})")
    return ext


def _read_sources(file: _MeshFile, ext: str, policy: PathPolicy | None):
    """(the bytes trimesh parses, the checked side files, (glTF JSON, BIN chunk) or None): the
    file read once (bounded, non-blocking), the files it names read through the policy, and the
    format checks trimesh lacks (GLB chunk count, binary STL size, OBJ face indices)."""
    try:
        data = read_regular_file(file.path, MAX_MESH_FILE_BYTES)
    except FileRefused as e:            # changed since the stat in _check_file
        file.fail(f"cannot read mesh file {file.shown}: {e}")
    side = SideFiles(file.path, policy, MAX_MESH_FILE_BYTES, len(data), file.fail)
    gltf = None
    try:
        if ext == "glb":
            data, js, bin_chunk = glb_container(data)
            gltf = (js, bin_chunk)
        elif ext == "gltf":
            gltf = (parse_json(data), None)
    except ValueError as e:
        file.fail(f"cannot read mesh file {file.shown}: {one_line(e)}")
    if gltf is not None:
        for i, uri in external_uris(gltf[0], "buffers"):
            side.read(uri, f"buffers[{i}].uri", required=True)
    elif ext == "stl":
        problem = stl_problem(data)
        if problem:
            file.fail(f"mesh file {file.shown} {problem}")
    elif ext in ("obj", "off"):         # text formats: UTF-8 (trimesh would guess with a module we do not ship)
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as e:
            line = data.count(b"\n", 0, e.start) + 1
            file.fail(f"mesh file {file.shown} is not valid UTF-8: byte 0x{data[e.start]:02x} at line {line} "
                      f"({ext.upper()} files are read as UTF-8 text)")
        if ext == "obj":
            mtl = obj_mtllib(text)
            if mtl:
                side.read(mtl, "mtllib", required=False)
            problem = obj_index_problem(text)
            if problem:
                file.fail(f"mesh file {file.shown}: {problem}")
    return data, side, gltf


def _read_parts(file: _MeshFile, ext: str, data: bytes, side: SideFiles) -> list[tuple]:
    """The file's triangle meshes as (vertices, faces, normals or None, uvs or None) parts in
    float64 / int64, each moved by its node's world matrix; the counts are checked before each
    part's arrays are taken."""
    import trimesh

    logger = logging.getLogger("trimesh")
    old_level = logger.level
    logger.setLevel(logging.ERROR)   # trimesh logs tracebacks (e.g. without scipy) as warnings
    n_vertices = n_faces = 0
    try:
        try:
            # trimesh's parsers cast and divide freely (e.g. float64 -> float32 overflow): their
            # warnings would break the one-line error contract; what matters is checked below
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                scene = trimesh.load_scene(io.BytesIO(data), file_type=ext, process=False,
                                           resolver=side.resolver())
        except Exception as e:  # trimesh raises many kinds of errors for bad files
            file.fail(f"cannot read mesh file {file.shown}: {one_line(f'{type(e).__name__}: {e}')}")

        parts = []
        for node in scene.graph.nodes_geometry:
            matrix, name = scene.graph[node]
            geom = scene.geometry.get(name)
            if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
                continue
            n_vertices += len(geom.vertices)
            n_faces += len(geom.faces)
            check_mesh_size(n_vertices, n_faces, source=file.source, field=file.field,
                            what=f"mesh file {file.shown}")
            parts.append(_part(file, geom, matrix, gltf_uvs=ext in ("gltf", "glb")))
    finally:
        logger.setLevel(old_level)
    return parts


def _part(file: _MeshFile, geom, matrix, gltf_uvs: bool = False) -> tuple:
    """One trimesh geometry as (v, f, vn, uv), checked and moved by its node's matrix.  trimesh's
    glTF reader turns TEXCOORD_0's v (down the image, as glTF and textures.wgsl have it) into its
    own v-up convention (1 - v); ``gltf_uvs`` undoes that, in float64 (off by at most 2^-25 of the
    stored float32 where v < 0.5, where trimesh's float32 1 - v rounded), so a whole-file glTF
    mesh's uvs are the file's, as the ``part`` path reads them."""
    shown = file.shown
    v = np.asarray(geom.vertices, dtype=np.float64)
    f = np.asarray(geom.faces, dtype=np.int64)
    if f.ndim != 2 or f.shape[1] != 3:
        file.fail(f"mesh file {shown} has faces of shape {f.shape}, expected (m, 3)")
    if f.min() < 0 or f.max() >= len(v):
        file.fail(f"mesh file {shown} has a face index out of range: indices must be in "
                  f"[0, {len(v) - 1}] (got {int(f.min()) if f.min() < 0 else int(f.max())})")
    # 'vertex_normals' is in trimesh's cache only when the loader passed normals read
    # from the file (trimesh computes them lazily otherwise)
    vn = None
    if "vertex_normals" in geom._cache:
        vn = np.asarray(geom._cache["vertex_normals"], dtype=np.float64)
        if vn.shape != v.shape:
            vn = None
    uv = None
    visual_uv = getattr(getattr(geom, "visual", None), "uv", None)
    if visual_uv is not None:
        uv = np.asarray(visual_uv, dtype=np.float64)
        if uv.shape != (len(v), 2):
            uv = None
        elif gltf_uvs:
            uv[:, 1] = 1.0 - uv[:, 1]
    matrix = np.asarray(matrix, dtype=np.float64)
    if not np.all(np.isfinite(matrix)):
        file.fail(f"mesh file {shown} has a node transform that is not finite")
    if not np.allclose(matrix, np.eye(4), rtol=0, atol=0):
        with np.errstate(all="ignore"):
            v = v @ matrix[:3, :3].T + matrix[:3, 3]
            if vn is not None:
                vn = vn @ normal_matrix3(matrix[:3, :3]).T
        if np.linalg.det(matrix[:3, :3]) < 0:
            f = f[:, ::-1]
    return v, f, vn, uv


def _join_parts(file: _MeshFile, parts: list[tuple], gltf, side: SideFiles) -> MeshData:
    """The parts as one MeshData: positions refused when not finite in float32, missing or bad
    file normals recomputed, uvs kept when every part has finite ones, glTF uv sets added."""
    counts = np.cumsum([0] + [len(v) for v, _, _, _ in parts])
    positions = np.concatenate([v for v, _, _, _ in parts])
    faces = np.concatenate([f + counts[k] for k, (_, f, _, _) in enumerate(parts)])
    with np.errstate(over="ignore"):
        pos32 = positions.astype(np.float32)
    bad = ~np.all(np.isfinite(pos32), axis=1)
    if bad.any():
        count = int(bad.sum())
        file.fail(f"mesh file {file.shown} has {count} {'vertex' if count == 1 else 'vertices'} with "
                  f"non-finite positions (NaN, Inf or beyond float32), first: vertex "
                  f"{int(np.flatnonzero(bad)[0])}")

    have_normals = any(vn is not None for _, _, vn, _ in parts)
    with np.errstate(all="ignore"):
        normals = np.concatenate([vn if vn is not None else np.full_like(v, np.nan)
                                  for v, _, vn, _ in parts])
        normals, ok = _unitize(normals)
    if not ok.all():
        recomputed = welded_vertex_normals(pos32, faces, "uniform")
        normals[~ok] = recomputed[~ok]

    uvs = None
    if all(uv is not None for _, _, _, uv in parts):
        uvs = np.concatenate([uv for _, _, _, uv in parts])
        with np.errstate(all="ignore"):
            finite_uvs = np.all(np.isfinite(uvs.astype(np.float32)))
        if not finite_uvs:
            uvs = None

    if gltf is not None:
        uvs, uvs2 = _gltf_uv_sets(gltf, side.files, len(pos32), uvs)
    else:
        uvs2 = None
    return MeshData(pos32, normals.astype(np.float32), faces.astype(np.uint32), uvs,
                    have_normals, uvs2)


def _unitize(v):
    """Unit rows of v (n, 3) float64 and a mask of the rows that were finite and non-zero."""
    with np.errstate(invalid="ignore", over="ignore"):
        mag = np.linalg.norm(v, axis=1)
        ok = np.isfinite(mag) & (mag > 0) & np.all(np.isfinite(v), axis=1)
    out = np.zeros_like(v)
    out[ok] = v[ok] / mag[ok, None]
    return out, ok


def _gltf_uv_sets(gltf: tuple, files: dict, n: int, uvs):
    """(uvs, uvs2) of a glTF/GLB file of n vertices (``gltf``: its JSON and BIN chunk, ``files``:
    the checked buffers): TEXCOORD_1 as uvs2, and TEXCOORD_0 as stored where the file has one
    primitive (else trimesh's, v turned back by :func:`_part`); uvs2 None where the accessors cannot be read here."""
    uvs2 = None
    try:
        sets = gltf_texcoords(gltf[0], gltf[1], files)
    except (ValueError, KeyError, IndexError, TypeError, AttributeError):
        sets = None                       # the uv sets are optional: trimesh read the geometry
    if sets is not None and 1 in sets and len(sets[1]) == n:
        uvs2 = sets[1]
    if sets is not None and 0 in sets and len(sets[0]) == n:
        uvs = sets[0]     # exactly as stored (trimesh drops TEXCOORD_0 from primitives without a material)
    return uvs, uvs2
