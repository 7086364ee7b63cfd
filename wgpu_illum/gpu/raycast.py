"""Ray casting on the GPU: the scene's triangles and instances in two textures (the bind group
of the set "raycast", wgsl/raycast.wgsl), and rays cast in a compute pass (cs_raycast.wgsl).

``SceneBVH(ctx, objects)`` takes each object as (positions in object space, triangles, model
matrix).  The triangles stay in object space; each object is an instance whose world -> object
matrix moves the ray, so :meth:`SceneBVH.update_transforms` rewrites only the instance records.
The twin is reference/raycast.py.
"""

from __future__ import annotations

import time

import numpy as np

from wgpu_illum.core import layout
from wgpu_illum.core.constants import (DISPATCH_GROUPS_MAX, RAY_STACK_MAX, RAY_TOP_DEPTH_MIN, RAY_UNFINISHED, RC_TEX_WIDTH,
                                       WORKGROUP_SIZE, workgroups)
from wgpu_illum.core.errors import GPUError, InputError
from wgpu_illum.core.rays import QUERIES, SOURCE, check_objects, check_rays
from wgpu_illum.gpu import bindings
from wgpu_illum.gpu.context import Context
from wgpu_illum.mesh.bvh import build_bvh, build_wide, world_box
from wgpu_illum.mesh.occlusion import occlusion

FEATURES = frozenset({"RAYCAST"})
F32_MAX = float(np.finfo(np.float32).max)
RC_INSTANCE = 0x80000000          # wgsl/raycast.wgsl: a traversal target that is instance (bits 0-30)
_ENTRY = "cs_raycast.wgsl"


# Triangles per bottom-level leaf.  One a leaf measured fastest on lavapipe (docs/raycast-profile.md:
# 1.53x closest hit, 1.33x occlusion over 4 a leaf, incoherent rays on the 82k icosphere, CPU time,
# interleaved): a leaf's triangle loop runs as many times as the most triangles any of the SIMD
# lanes' leaves holds, so larger leaves make every lane wait.  The compact 4-wide records
# (mesh/bvh.py compact_wide) take one a leaf and cost about 24 bytes a triangle, half of its own
# 48-byte record.
BLAS_LEAF = 1


# The binary bottom level's depth bound: 3 ceil(depth / 2) stack entries at most in its 4-wide form.
BLAS_BINARY_DEPTH = 2 * ((RAY_STACK_MAX - RAY_TOP_DEPTH_MIN) // 3)


def object_bvh(positions: np.ndarray, triangles: np.ndarray, leaf_max: int = BLAS_LEAF):
    """One object's bottom level: its compact 4-wide BVH over the f32 triangles' boxes, one
    triangle a leaf (mesh/bvh.py build_wide: compact_wide of the binary build_bvh, without the
    binary records), its records and their stack need, and its rc_tris records in their order:
    (tree, rec, compact, need).  The binary tree is at most BLAS_BINARY_DEPTH deep, so that its
    4-wide form (a wide node pushes at most 3 entries and covers two binary levels) needs at
    most RAY_STACK_MAX - RAY_TOP_DEPTH_MIN entries of the traversal stack, leaving the top
    level room."""
    if leaf_max != 1:
        raise ValueError("compact BVH nodes take one primitive a leaf")
    p = np.ascontiguousarray(positions, np.float32)
    f = np.asarray(triangles, np.int64)
    v = [np.take(p, f[:, j], axis=0) for j in range(3)]
    tree = build_wide(np.minimum(np.minimum(v[0], v[1]), v[2]), np.maximum(np.maximum(v[0], v[1]), v[2]),
                      BLAS_BINARY_DEPTH)
    compact, need, order = tree.nodes, tree.need, tree.order           # each node's leaves consecutive
    rec = np.zeros((len(f), 3, 4), np.float32)
    for j in range(3):
        rec[:, j, :3] = np.take(v[j], order, axis=0)
    rec[:, 0, 3] = order.astype(np.uint32).view(np.float32)
    return tree, rec, compact, need


def _rebased(nodes: np.ndarray, node_base: int, tri_base: int) -> np.ndarray:
    """A tree's binary records with inner children moved by node_base and leaves by tri_base."""
    out = nodes.copy()
    bits = out.view(np.uint32)
    for side in (0, 1):
        child, count = bits[:, 2 * side, 3], bits[:, 2 * side + 1, 3]
        child += np.where(count > 0, tri_base, np.where(child > 0, node_base, 0)).astype(np.uint32)
    return out


def _rebased_compact(compact: np.ndarray, node_base: int, tri_base: int) -> np.ndarray:
    """Compact 4-wide records (mesh/bvh.py compact_wide) placed at record node_base (64-byte
    units) of rc_nodes, their triangles at tri_base: the child base becomes the vec4 address of
    the first inner child's record (3 vec4 a record), the leaf base a triangle index."""
    out = compact.copy()
    bits = out.view(np.uint32)
    bits[:, 2, 2] = 4 * node_base + 3 * bits[:, 2, 2].astype(np.int64)
    bits[:, 2, 3] += np.uint32(tri_base)
    return out.reshape(-1, 4)


def _rows(texels: int) -> int:
    """Rows of RC_TEX_WIDTH texels that hold ``texels`` (at least one)."""
    return max(1, -(-texels // RC_TEX_WIDTH))


def _texels(records: np.ndarray, rows: int) -> np.ndarray:
    """(n, 4) float32 texels, their bits as uint32, padded with zeros to ``rows`` whole rows."""
    flat = np.ascontiguousarray(records, np.float32).reshape(-1, 4).view(np.uint32)
    out = np.zeros((rows * RC_TEX_WIDTH, 4), np.uint32)
    out[:len(flat)] = flat
    return out


class SceneBVH:
    """The scene's two-level BVH for ray casting on the GPU (group 2 of a pass with feature
    RAYCAST): each object's bottom level is built once, here; the top level over the objects'
    world boxes is rebuilt by :meth:`update_transforms`.

    ``normals``: each object's vertex normals (or None), as its shading interpolates them; given
    (the shadow scenes of gpu/shadows.py), mesh/occlusion.py certifies what it can of each object
    (flat, convex: a shadow ray leaving it outwards skips its own bottom level; up to CERTIFY_MAX
    triangles); without it (SceneBVH.cast's callers) no certificate, only the balls.
    The records are texels of two rgba32uint textures, RC_TEX_WIDTH a row (wgsl/raycast.wgsl
    rc_node_at, rc_tri_at; core/constants.py says why not storage buffers): rc_nodes holds the
    instance, top-level and ball records in its first ``head_rows`` rows (rewritten by
    :meth:`update_transforms`), then the bottom levels; rc_tris the triangles.
    ``rc_unfinished`` counts, per object the rays left from (and last for :meth:`cast`), the
    traversals lavapipe's loop limit cut off: :meth:`reset_unfinished` before a frame,
    :meth:`unfinished` after it."""

    def __init__(self, ctx: Context, objects, normals=None):
        self.ctx = ctx
        objs = check_objects(objects)
        S = ctx.wgpu.BufferUsage
        self.num_objects = k = len(objs)
        max_rows = ctx.limits.get("max-texture-dimension-2d", 8192)
        self.leaf_max = BLAS_LEAF      # at every size: the triangle texture, not the nodes, meets the size limit first
        t0 = time.perf_counter()
        blas = [object_bvh(p, t, self.leaf_max) for p, t, _ in objs]
        built = [(b, rec) for b, rec, _, _ in blas]
        wide = [(w, need) for _, _, w, need in blas]
        self.build_s = time.perf_counter() - t0          # the bottom levels' build on the CPU
        certify = normals is not None
        normals = list(normals) if normals is not None else [None] * k
        if len(normals) != k:
            raise InputError(SOURCE, "normals", f"must be {k} arrays (or None), one per object")
        t0 = time.perf_counter()
        self.occlusion = [occlusion(p, t, n, certify=certify) for (p, t, _), n in zip(objs, normals)]
        self.occlusion_s = time.perf_counter() - t0      # the self-occlusion certificates (mesh/occlusion.py)
        counts = [len(t) for _, t, _ in objs]
        self.num_triangles = int(sum(counts))
        self.blas_depth = max([need for _, need in wide], default=0)   # the bottom levels' stack need
        self._boxes = [(b.lo.astype(np.float64), b.hi.astype(np.float64)) for b, _ in built]
        self.tlas_records = max(1, k - 1)
        self._balls = k + self.tlas_records               # the instances' ball records (wgsl/raycast.wgsl rc_passed)
        self._head = self._balls + k                      # instance, top-level and ball records
        self.head_rows = _rows(4 * self._head)            # whole rows, so update_transforms writes only them
        tri_offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        node_offsets = [self.head_rows * RC_TEX_WIDTH // 4]
        for w, _ in wide:
            node_offsets.append(node_offsets[-1] + -(-3 * len(w) // 4))   # 3 vec4 a record
        self._blas = [(node_offsets[i], int(tri_offsets[i]), counts[i]) for i in range(k)]
        nodes = np.zeros((node_offsets[-1], 4, 4), np.float32)
        flat = nodes.reshape(-1, 4)
        for i, (w, _) in enumerate(wide):
            flat[4 * node_offsets[i]:4 * node_offsets[i] + 3 * len(w)] = _rebased_compact(w, node_offsets[i], int(tri_offsets[i]))
        tris = (np.zeros((1, 3, 4), np.float32) if not self.num_triangles else built[0][1] if k == 1
                else np.concatenate([r for _, r in built]))
        node_rows, tri_rows = _rows(4 * len(nodes)), _rows(3 * len(tris))
        if max(node_rows, tri_rows) > max_rows:
            raise InputError(SOURCE, "objects", f"{self.num_triangles} triangles need a texture of {max(node_rows, tri_rows)} rows "
                             f"of {RC_TEX_WIDTH} texels; the device allows at most {max_rows}")
        t1 = time.perf_counter()
        self._nodes = self._texture(_texels(nodes, node_rows), "rc_nodes")
        self._tris = self._texture(_texels(tris, tri_rows), "rc_tris")
        self.nbytes = 16 * RC_TEX_WIDTH * (node_rows + tri_rows)
        self.upload_s = time.perf_counter() - t1         # the two large textures' creation and upload
        self._params = ctx.buffer(size=layout.dtype("RcParams").itemsize, usage=S.UNIFORM | S.COPY_DST,
                                  label="rc_params")
        self._unfinished_bytes = 4 * (k + 1)
        self._unfinished = ctx.buffer(np.zeros(k + 1, np.uint32), S.STORAGE | S.COPY_SRC | S.COPY_DST,
                                      label="rc_unfinished")
        # the counters' readback buffer: a frame copies them in its own submission (stage_unfinished)
        self._unfinished_stage = ctx.buffer(size=self._unfinished_bytes, usage=S.MAP_READ | S.COPY_DST,
                                            label="rc_unfinished readback")
        self._staged = False
        self._views = None                # the records' texture views (resources)
        self._io = None                   # cast's rays and hits textures and bind groups (_cast_io)
        self.update_transforms([m for _, _, m in objs])

    def _texture(self, texels: np.ndarray, label: str):
        """An rgba32uint texture of RC_TEX_WIDTH x rows holding ``texels`` (whole rows), uploaded."""
        ctx = self.ctx
        rows = len(texels) // RC_TEX_WIDTH
        tex = ctx.track_texture(ctx.device.create_texture(
            size=(RC_TEX_WIDTH, rows, 1), format=ctx.wgpu.TextureFormat.rgba32uint,
            usage=ctx.wgpu.TextureUsage.TEXTURE_BINDING | ctx.wgpu.TextureUsage.COPY_DST, label=label))
        self._write_rows(tex, texels, 0)
        return tex

    def _write_rows(self, tex, texels: np.ndarray, row: int) -> None:
        """Write whole rows of texels into ``tex`` from row ``row``."""
        rows = len(texels) // RC_TEX_WIDTH
        self.ctx.queue.write_texture({"texture": tex, "mip_level": 0, "origin": (0, row, 0)}, texels.tobytes(),
                                     {"offset": 0, "bytes_per_row": 16 * RC_TEX_WIDTH, "rows_per_image": rows},
                                     (RC_TEX_WIDTH, rows, 1))

    def update_transforms(self, models) -> None:
        """New model matrices, one per object: the top level is rebuilt over the objects' world
        boxes and the instance and top-level records rewritten; the bottom levels stay."""
        models = [np.asarray(m, np.float64) for m in models]
        if len(models) != self.num_objects:
            raise InputError(SOURCE, "models", f"must be {self.num_objects} (4, 4) matrices, one per object")
        for i, m in enumerate(models):
            if m.shape != (4, 4) or not np.isfinite(m).all() or abs(np.linalg.det(m[:3, :3])) < 1e-30:
                raise InputError(SOURCE, f"models[{i}]", "must be a finite, invertible (4, 4) matrix")
        t0 = time.perf_counter()
        self.depth = self.blas_depth
        self.flags = [c.flags(m) for c, m in zip(self.occlusion, models)]
        head = np.zeros((self._head, 4, 4), np.float32)
        k = self.num_objects
        if k:
            lo, hi = zip(*[world_box(m, *b) for m, b in zip(models, self._boxes)])
            try:
                tlas = build_bvh(np.array(lo, np.float32), np.array(hi, np.float32), 1, RAY_STACK_MAX - self.blas_depth)
            except ValueError as e:
                raise InputError(SOURCE, "objects", f"{k} objects over bottom levels {self.blas_depth} deep "
                                 f"exceed the traversal stack ({RAY_STACK_MAX}): {e}") from None
            self.depth = tlas.depth + self.blas_depth      # the stack's need, at most RAY_STACK_MAX
            if len(tlas.nodes) != self.tlas_records or self.depth > RAY_STACK_MAX:
                raise GPUError(f"top level of {len(tlas.nodes)} records, {self.depth} deep: not as built")
            for slot, i in enumerate(tlas.order):
                inv = np.linalg.inv(models[i])
                head[slot, :3] = inv[:3]
                node_base, tri_base, count = self._blas[i]
                head[slot, 3] = np.array([self.flags[i], count, node_base, i], np.uint32).view(np.float32)
            head[k:self._balls] = _rebased(tlas.nodes, k, 0)
            for slot, i in enumerate(tlas.order):
                c, r_in, r_out = self.occlusion[i].world_balls(models[i])
                head[self._balls + slot, 0] = [*c, r_in]
                head[self._balls + slot, 1, 0] = r_out
        params = layout.zeros("RcParams")
        params["num_instances"] = k
        # one object: the traversal starts at its instance (RC_INSTANCE-tagged, wgsl/raycast.wgsl),
        # not at a top-level record whose one child it is (a node record's loads saved a ray)
        params["tlas_root"] = RC_INSTANCE if k == 1 else k
        params["balls"] = self._balls
        self._write_rows(self._nodes, _texels(head, self.head_rows), 0)
        self.ctx.queue.write_buffer(self._params, 0, params.tobytes())
        self.tlas_s = time.perf_counter() - t0

    def resources(self) -> dict:
        """Binding name -> resource, for bindings.entries of a set that includes "raycast"."""
        if self._views is None:          # made once: a view a cast cost a create call each
            self._views = (self._nodes.create_view(), self._tris.create_view())
        return {"rc_params": self._params, "rc_nodes": self._views[0], "rc_tris": self._views[1],
                "rc_unfinished": {"buffer": self._unfinished, "size": self._unfinished_bytes}}

    def entries(self, features=FEATURES) -> list[dict]:
        """The group-2 bind-group entries for a pipeline assembled with ``features``."""
        return bindings.set_entries("raycast", features, self.resources())

    def bind_group(self, pipeline, features=FEATURES):
        """The group-2 bind group for ``pipeline`` (its layout's group 2)."""
        return self.ctx.device.create_bind_group(layout=pipeline.get_bind_group_layout(2),
                                                 entries=self.entries(features))

    def _pipeline(self, query: str):
        ctx = self.ctx
        module, _ = ctx.shader(_ENTRY, FEATURES)
        return ctx.pipeline(("cs_raycast", query), lambda: ctx.device.create_compute_pipeline(
            layout="auto", compute={"module": module, "entry_point": "cs_raycast",
                                    "constants": {"OCCLUDED": query == "occluded"}}))

    def cast(self, origins, dirs, t_max, query: str = "closest") -> np.ndarray:
        """Cast rays (world space) through cs_raycast.  ``query="closest"``: a RayRecord array (t,
        hit, object, triangle, b1, b2); ``"occluded"``: a bool array, any hit with t in (0, t_max)."""
        rays = _packed_rays(origins, dirs, t_max, query)
        n = len(rays)
        if n == 0:
            return layout.zeros("RayRecord", 0) if query == "closest" else np.zeros(0, bool)
        ctx = self.ctx
        pipe = self._pipeline(query)
        rec = layout.dtype("RayRecord")
        chunk = min(DISPATCH_GROUPS_MAX * WORKGROUP_SIZE, ctx.limits.get("max-texture-dimension-2d", 8192) * RC_TEX_WIDTH // 2)
        out = []
        for s in range(0, n, chunk):
            sub = rays[s:s + chunk]
            m = len(sub)
            rows = _rows(2 * m)
            ray_tex, hit_tex, stage, groups = self._cast_io(pipe, rows)
            self._write_rows(ray_tex, _texels(sub, rows), 0)
            # the dispatch and the hits' copy into the readback buffer in one submission (one wait)
            enc = ctx.device.create_command_encoder(label=f"casting rays ({query})")
            ctx.encode_compute(enc, pipe, groups, workgroups(m))
            enc.copy_texture_to_buffer({"texture": hit_tex, "mip_level": 0, "origin": (0, 0, 0)},
                                       {"buffer": stage, "offset": 0, "bytes_per_row": 16 * RC_TEX_WIDTH, "rows_per_image": rows},
                                       (RC_TEX_WIDTH, rows, 1))
            ctx.checked(f"casting rays ({query})", lambda: ctx.queue.submit([enc.finish()]))
            ctx.checked("reading back the hits", lambda: stage.map_sync(ctx.wgpu.MapMode.READ, 0, rec.itemsize * m))
            try:
                out.append(np.frombuffer(stage.read_mapped(0, rec.itemsize * m, copy=False), rec, count=m).copy())
            finally:                                                    # ray i: texels 2i, 2i + 1
                stage.unmap()
        hits = out[0] if len(out) == 1 else np.concatenate(out)
        unfinished = int((hits["steps"] == RAY_UNFINISHED).sum())
        if unfinished:
            raise GPUError(f"{unfinished} of {n} rays ({query}) were cut off before their traversal finished (lavapipe "
                           "ends loops after 65535 iterations of 8 rays together): their answers would be partial")
        return hits if query == "closest" else hits["hit"].astype(bool)

    def _cast_io(self, pipe, rows: int):
        """The rays and hits textures of ``rows`` rows, the hits' readback buffer and ``pipe``'s three bind groups,
        kept from the last cast of the same size (each cast writes its rays and reads its hits
        back before it returns, so the next may reuse them); another size replaces them."""
        ctx = self.ctx
        if self._io is None or self._io[0] != rows:
            self._release_io()
            T = ctx.wgpu.TextureUsage
            ray_tex = ctx.track_texture(ctx.device.create_texture(
                size=(RC_TEX_WIDTH, rows, 1), format=ctx.wgpu.TextureFormat.rgba32uint, usage=T.TEXTURE_BINDING | T.COPY_DST,
                label="rays"))
            hit_tex = ctx.track_texture(ctx.device.create_texture(
                size=(RC_TEX_WIDTH, rows, 1), format=ctx.wgpu.TextureFormat.rgba32uint, usage=T.STORAGE_BINDING | T.COPY_SRC,
                label="hits"))
            stage = ctx.buffer(size=16 * RC_TEX_WIDTH * rows, usage=ctx.wgpu.BufferUsage.MAP_READ | ctx.wgpu.BufferUsage.COPY_DST,
                               label="hits readback")
            self._io = (rows, ray_tex, hit_tex, (ray_tex.create_view(), hit_tex.create_view()), {}, stage)
        _, ray_tex, hit_tex, views, groups, stage = self._io
        if id(pipe) not in groups:       # (the pipeline kept beside its groups: its id stays its own)
            groups[id(pipe)] = (pipe, [
                ctx.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=bindings.entries(
                    _ENTRY, 0, FEATURES, {"rays": views[0], "hits": views[1]})),
                ctx.device.create_bind_group(layout=pipe.get_bind_group_layout(1), entries=[]),
                self.bind_group(pipe)])
        return ray_tex, hit_tex, stage, groups[id(pipe)][1]

    def _release_io(self) -> None:
        if self._io is not None:
            self._io[1].destroy()
            self._io[2].destroy()
            self._io[5].destroy()
            self._io = None

    def reset_unfinished(self) -> None:
        """Zero the cut-off counters (queued: before the next submission's passes)."""
        self.ctx.queue.write_buffer(self._unfinished, 0, np.zeros(self.num_objects + 1, np.uint32).tobytes())
        self._staged = False

    def stage_unfinished(self, encoder) -> None:
        """Record the counters' copy into their readback buffer at the end of ``encoder`` (a
        frame's own submission), for :meth:`unfinished` after it: no second submission and wait
        (queue.read_buffer's: 1.2 ms wall a frame measured, docs/raycast-profile.md)."""
        encoder.copy_buffer_to_buffer(self._unfinished, 0, self._unfinished_stage, 0, self._unfinished_bytes)
        self._staged = True

    def unfinished(self) -> np.ndarray:
        """The cut-off counters since :meth:`reset_unfinished`: (num_objects + 1,) uint32, one per
        object the rays left from (its shading pass's shadow rays), the last :meth:`cast`'s; from
        the readback buffer after a submission that :meth:`stage_unfinished` recorded into."""
        if not self._staged:
            return np.frombuffer(self.ctx.read_buffer(self._unfinished, self._unfinished_bytes), np.uint32).copy()
        self._staged = False
        stage = self._unfinished_stage
        stage.map_sync(self.ctx.wgpu.MapMode.READ, 0, self._unfinished_bytes)
        try:
            return np.frombuffer(stage.read_mapped(0, self._unfinished_bytes, copy=False), np.uint32).copy()
        finally:
            stage.unmap()

    def destroy(self) -> None:
        self._release_io()
        for b in (self._tris, self._nodes, self._params, self._unfinished, self._unfinished_stage):
            b.destroy()


def _packed_rays(origins, dirs, t_max, query: str) -> np.ndarray:
    """The rays as cs_raycast reads them, (n, 2, 4) float32: (origin, t_max), (direction, 0),
    t_max capped at the largest float32.  Checked on the float32 values the GPU gets (finite, a
    nonzero direction, t_max > 0: a float64 value that leaves float32's range fails here), in
    about half the time of check_rays' float64 pass; where they fail, check_rays names the
    field, or else the float32 range."""
    o, d = np.asarray(origins), np.asarray(dirs)
    if o.ndim == 2 and o.shape[1:] == (3,) and d.shape == o.shape and query in QUERIES and o.dtype.kind in "fiu" \
            and d.dtype.kind in "fiu" and (np.ndim(t_max) == 0 or np.shape(t_max) == (len(o),)):
        rays = np.zeros((len(o), 2, 4), np.float32)
        with np.errstate(over="ignore", invalid="ignore"):
            rays[:, 0, :3], rays[:, 1, :3] = o, d
            t = np.asarray(t_max, np.float64)
            rays[:, 0, 3] = np.where(t > F32_MAX, F32_MAX, t)
            if np.isfinite(rays).all() and (rays[:, 0, 3] > 0).all() and ((rays[:, 1, 0] != 0) | (rays[:, 1, 1] != 0)
                                                                             | (rays[:, 1, 2] != 0)).all():
                return rays             # (the | of three columns: 0.2 ms for 65k rays, any(axis=1) 1.6)
    check_rays(origins, dirs, t_max, query)          # the one-line error of each field
    raise InputError(SOURCE, "origins", "origins, dirs and t_max must stay finite and dirs nonzero, t_max > 0, "
                     f"in float32 (|x| <= {F32_MAX:.6g}, smallest {np.finfo(np.float32).smallest_subnormal:.3g})")


def ray_offset_gpu(ctx: Context, p, n) -> np.ndarray:
    """ray_offset (raycast.wgsl) on the GPU for points ``p`` and normals ``n`` (k, 3): (k, 3) float32."""
    p = np.asarray(p, np.float32).reshape(-1, 3)
    n = np.asarray(n, np.float32).reshape(-1, 3)
    k = len(p)
    if k == 0:
        return np.zeros((0, 3), np.float32)
    if k > DISPATCH_GROUPS_MAX * WORKGROUP_SIZE or n.shape != p.shape:
        raise InputError(SOURCE, "p", f"must be at most {DISPATCH_GROUPS_MAX * WORKGROUP_SIZE} points, n of the same shape")
    S = ctx.wgpu.BufferUsage
    pn = np.zeros((k, 2, 4), np.float32)
    pn[:, 0, :3], pn[:, 1, :3] = p, n
    module, _ = ctx.shader("cs_ray_offset.wgsl", FEATURES)
    pipe = ctx.pipeline(("cs_ray_offset",), lambda: ctx.device.create_compute_pipeline(
        layout="auto", compute={"module": module, "entry_point": "cs_ray_offset"}))
    src = ctx.buffer(pn, S.STORAGE)
    dst = ctx.buffer(size=16 * k, usage=S.STORAGE | S.COPY_SRC)
    bg = ctx.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=bindings.entries(
        "cs_ray_offset.wgsl", 0, FEATURES, {"offset_pn": src, "offset_points": {"buffer": dst, "size": 16 * k}}))
    ctx.run_compute(pipe, [bg], workgroups(k), "offsetting ray origins (cs_ray_offset)")
    out = np.frombuffer(ctx.read_buffer(dst, 16 * k), np.float32).reshape(k, 4)[:, :3].copy()
    src.destroy()
    dst.destroy()
    return out
