"""The GPU bake: radiosity on light-map texels by gathering, with form factors from rays cast
with the scene's BVH (gpu/raycast.py SceneBVH.cast, wgsl/raycast.wgsl's ray_closest and
ray_occluded) and direct light from wgsl/lighting.wgsl's functions (cs_shade_points, the
diffuse part with k_d = 1) times ray-cast shadows.

Per texel i (radiosity/texels.py), with the renderer's units (reference/radiosity.py):

    L_i = D_i + (1/N) sum_r C(hit_r),   C = E + rho L,

(D: the lights' and the emitters' direct light, below, at the texel's interpolated vertex normal
as Phong shading has it; the rays and their offsets use the geometric normal) where the N rays leave ray_offset(x_i, n_i) cosine-distributed (the first N points of
Sobol's 2D sequence, Cranley-Patterson rotated per texel: sobol_directions), so that their mean estimates sum_j F_ij C_j, and C(hit) is the colour of
the texel the hit lands in (0 for a miss or the back of a surface;
a texel whose rays see backs in more than BACKFACE of them is behind geometry and left out of
the map, for dilation to fill).  The hits are cast once; the bounces are then Jacobi
steps on those fixed ray sets (C_0 = E + rho D, C_k = E + rho (D + mean (C_{k-1} - E)(hit))), so the
estimate's noise is the same in every bounce and the residual (reference/radiosity.py's gather)
falls as rho^k.  Emissive surfaces are not found by the gathering rays (a small bright emitter
would make every texel's estimate noisy): their first bounce, sum_j F_ij E_j, is the closed-form
form factor from the texel's point to each emitter sub-triangle (Lambert's contour integral, as
in the twin) times a shadow ray to its centre, and a gathering ray that hits an emitter takes
C - E there.  The rays are cast in passes of PASS_RAYS per texel so that a time limit stops
between passes with every texel holding as many rays.  Twin: reference/radiosity.py, on patches.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from wgpu_illum.radiosity.quality import push_out
from wgpu_illum.radiosity.texels import ObjectTexels, frames, hit_texels, world_geometry
from wgpu_illum.core import enums, layout
from wgpu_illum.gpu.points import shade_points_gpu
from wgpu_illum.gpu.raycast import SceneBVH, ray_offset_gpu
from wgpu_illum.reference.radiosity import point_triangle_form_factor, subdivide

#: rays per texel cast in one pass (a 4 x 4 stratification)
PASS_RAYS = 16
#: gathering directions: "sobol" (sobol_directions: the texel's rays over all passes one
#: low-discrepancy net, Cranley-Patterson rotated per texel) or "jittered" (cosine_directions:
#: each pass its own jittered 4 x 4 grid, rotated per texel; the sampler before)
SAMPLER = "sobol"
#: t_max of a ray to a directional light or of a gathering ray (raycast.wgsl: a large finite f32)
FAR = 3.0e38
#: emitters: each triangle cut into EMITTER_ORDER^2 sub-triangles, one shadow ray to each
EMITTER_ORDER = 3
#: (texel, emitter sub-triangle) pairs evaluated at once
_PAIRS = 1 << 18
#: a texel whose gathering rays hit the back of a surface in more than this share of them lies
#: behind or inside geometry (the ceiling over a light panel, the floor inside a block): it is
#: left out of the map, which dilation fills from the valid texels around it (Unity's "backface
#: tolerance" of 90% front-facing hits; Bakery does the same)
BACKFACE = 0.1


@dataclass
class BakeObject:
    """One object as the bake sees it: object-space mesh, model matrix, material."""
    positions: np.ndarray
    faces: np.ndarray
    uvs2: np.ndarray
    model: np.ndarray
    rho: np.ndarray             # k_d (3,)
    emission: np.ndarray        # (3,)
    normals: np.ndarray | None = None
    walls: list = field(default_factory=list)   # object-space planes (n, c) cut at walls (radiosity/charts.py)


@dataclass
class BakeResult:
    """Per texel (all objects' texels in order): the light map's L (direct and interreflected),
    the direct part D, the colour C = E + rho L, and the standard error of the gathered mean."""
    texels: list[ObjectTexels]
    light: np.ndarray
    direct: np.ndarray
    colour: np.ndarray
    stderr: np.ndarray
    rays: int                   # rays per texel cast
    bounces: int
    residual: float
    stopped: str | None = None  # why it stopped early ("time limit"), else None
    timings: dict = field(default_factory=dict)
    samples: np.ndarray | None = None   # (T, 3) the sample points used (after radiosity/quality.py's push)
    pushed: np.ndarray | None = None    # (T,) whether the sample was pushed out of geometry
    valid: np.ndarray | None = None     # (T,) at most BACKFACE of its rays hit a back face (all, without rays)

    def indirect(self) -> np.ndarray:
        return self.light - self.direct

    def per_object(self, values) -> list[np.ndarray]:
        """Split per-texel values into the objects' parts."""
        offs = np.cumsum([0] + [t.count for t in self.texels])
        return [values[offs[i]:offs[i + 1]] for i in range(len(self.texels))]


def frame_record() -> np.ndarray:
    """A Frame for cs_shade_points in world space: no ambient, a local viewer."""
    fr = layout.zeros("Frame")
    fr["viewer"] = enums.VIEWER_MODES["local"]
    return fr


def direct_gpu(ctx, bvh: SceneBVH, origins, x, n, lights) -> np.ndarray:
    """D (k, 3) at points x with normals n: for each Light record, cs_shade_points' diffuse term
    (a material of k_d = 1, nothing else) where ray_occluded from ``origins`` to the light finds
    nothing (point and spot lights: the segment, t_max = 1; directional: t_max = FAR)."""
    out = np.zeros((len(x), 3))
    if not len(x):
        return out
    mat = layout.zeros("Material", 1)
    mat["k_d"] = 1.0
    for li, light in enumerate(np.atleast_1d(lights)):
        pts = layout.zeros("ShadePoint", len(x))
        pts["position"], pts["normal"], pts["light"] = x, n, li
        lit = shade_points_gpu(pts, mat, np.atleast_1d(lights), frame_record(), ctx)["diffuse"][:, :3].astype(np.float64)
        act = np.flatnonzero(lit.max(1) > 0)
        if len(act):
            if int(light["kind"]) == enums.LIGHT_DIRECTIONAL:
                d = np.broadcast_to(np.asarray(light["direction"], np.float64), (len(act), 3))
                blocked = bvh.cast(origins[act], d, FAR, "occluded")
            else:
                d = np.asarray(light["position"], np.float64) - origins[act]
                blocked = bvh.cast(origins[act], d, 1.0, "occluded")
            lit[act[blocked]] = 0.0
        out += lit
    return out


def emitter_gpu(ctx, bvh: SceneBVH, origins, x, n, objects) -> np.ndarray:
    """sum_j F_ij E_j (k, 3) over the emissive objects' triangles j: per sub-triangle (EMITTER_ORDER^2
    per triangle) the closed-form point-to-triangle form factor times one ray_occluded shadow
    ray from ``origins`` to its centroid (moved off the emitter by ray_offset)."""
    out = np.zeros((len(x), 3))
    for o in objects:
        if not np.asarray(o.emission).max() > 0:
            continue
        tri, nrm, _ = world_geometry(o.positions, o.faces, o.model, o.normals)
        subs = subdivide(tri, EMITTER_ORDER).reshape(-1, 3, 3)
        sub_n = np.repeat(nrm, EMITTER_ORDER ** 2, axis=0)
        targets = ray_offset_gpu(ctx, subs.mean(1), sub_n).astype(np.float64)
        step = max(1, _PAIRS // len(subs))
        for s in range(0, len(x), step):
            sl = slice(s, min(len(x), s + step))
            f = point_triangle_form_factor(x[sl, None], n[sl, None], subs[None], sub_n[None])   # (b, K)
            ti, k = np.nonzero(f > 0)
            if len(ti):
                o_ = origins[sl][ti]
                blocked = bvh.cast(o_, targets[k] - o_, 1.0, "occluded")
                f[ti[blocked], k[blocked]] = 0.0
            out[sl] += f.sum(1)[:, None] * np.asarray(o.emission, np.float64)
    return out


def sobol2(index) -> np.ndarray:
    """The first two dimensions of Sobol's sequence at integer indices (k,) -> (k, 2) in [0, 1):
    van der Corput (the bits reversed) and the second dimension (direction numbers v_0 = 2^31,
    v_j = v_{j-1} xor v_{j-1} >> 1).  A (0, 2)-sequence: every aligned block of 2^m points is a
    (0, m, 2)-net, one point in each elementary interval of area 2^-m."""
    i = np.asarray(index, np.uint64)
    x = np.zeros(len(i), np.uint64)
    y = np.zeros(len(i), np.uint64)
    v = np.uint64(1 << 31)
    for j in range(32):
        bit = ((i >> np.uint64(j)) & np.uint64(1)).astype(bool)
        x[bit] ^= np.uint64(1 << (31 - j))
        y[bit] ^= v
        v ^= v >> np.uint64(1)
    return np.stack([x, y], 1).astype(np.float64) / 2.0 ** 32


def sobol_directions(n, first: int, k: int, shift) -> np.ndarray:
    """k cosine-distributed directions (m, k, 3) about each unit normal n (m, 3): points first ..
    first + k - 1 of sobol2, Cranley-Patterson rotated by the texel's own ``shift`` (m, 2) (so
    neighbouring texels do not share the pattern), mapped by phi = 2 pi u1, sin(theta) = sqrt(u2)
    (pdf cos(theta) / pi).  A texel's N rays over all passes are then one (0, m, 2)-net (N = 2^m)."""
    u = (sobol2(np.arange(first, first + k))[None, :, :] + shift[:, None, :]) % 1.0
    phi = 2 * np.pi * u[..., 0]
    r = np.sqrt(u[..., 1])
    z = np.sqrt(np.maximum(0.0, 1 - u[..., 1]))
    t, b = frames(n)
    return (r * np.cos(phi))[..., None] * t[:, None] + (r * np.sin(phi))[..., None] * b[:, None] + z[..., None] * n[:, None]


def cosine_directions(n, k: int, rng) -> np.ndarray:
    """k cosine-distributed directions (m, k, 3) about each unit normal n (m, 3): a jittered
    sqrt(k) x sqrt(k) grid on the unit square, mapped by phi = 2 pi u1, sin(theta) = sqrt(u2)
    (pdf cos(theta) / pi), the grid's rotation about n random per texel."""
    g = int(math.isqrt(k))
    i, j = np.meshgrid(np.arange(g), np.arange(g), indexing="ij")
    u1 = (i.ravel()[None, :] + rng.random((len(n), g * g))) / g
    u2 = (j.ravel()[None, :] + rng.random((len(n), g * g))) / g
    phi = 2 * np.pi * (u1 + rng.random((len(n), 1)))
    r = np.sqrt(u2)
    z = np.sqrt(np.maximum(0.0, 1 - u2))
    t, u = frames(n)
    return (r * np.cos(phi))[..., None] * t[:, None] + (r * np.sin(phi))[..., None] * u[:, None] + z[..., None] * n[:, None]


def bake_texels(ctx, objects: list[BakeObject], texels: list[ObjectTexels], lights, rays: int = 64,
                bounces: int = 4, residual: float = 0.0, time_limit: float | None = None, seed: int = 0,
                progress=None, push: bool = True) -> BakeResult:
    """Cast, then gather (see the module docstring).  ``rays`` per texel, rounded up to whole
    passes of PASS_RAYS; ``progress(stage, done, total, residual)`` after each pass and bounce;
    ``push``: samples inside other geometry moved out first (radiosity/quality.py)."""
    t0 = time.perf_counter()
    bvh = SceneBVH(ctx, [(o.positions, o.faces, o.model) for o in objects])
    try:
        x = np.concatenate([t.position for t in texels])
        n = np.concatenate([t.normal for t in texels])
        n_s = np.concatenate([t.normal if t.shading is None else t.shading for t in texels])   # shading normals
        rho = np.concatenate([np.broadcast_to(o.rho, (t.count, 3)) for o, t in zip(objects, texels)])
        e = np.concatenate([np.broadcast_to(o.emission, (t.count, 3)) for o, t in zip(objects, texels)])
        area = np.concatenate([t.area for t in texels])
        origins = ray_offset_gpu(ctx, x, n).astype(np.float64)
        moved = np.zeros(len(x), bool)
        if push and len(x):
            x, moved = push_out(bvh, objects, x, n, origins, area)
            if moved.any():
                origins[moved] = ray_offset_gpu(ctx, x[moved], n[moved]).astype(np.float64)
        d = direct_gpu(ctx, bvh, origins, x, n_s, lights) if len(np.atleast_1d(lights)) else np.zeros((len(x), 3))
        d_e = emitter_gpu(ctx, bvh, origins, x, n_s, objects)
        t_direct = time.perf_counter() - t0
        if bounces:
            hits, back, stopped = _cast(ctx, bvh, objects, texels, origins, n, rays, seed, t0, time_limit, progress)
        else:                                                            # direct light only: no rays
            hits, back, stopped = np.zeros((len(x), 0), np.int64), np.zeros((len(x), 0), bool), None
    finally:
        bvh.destroy()
    t_cast = time.perf_counter() - t0 - t_direct
    c, light, k, res, se = _bounce(hits, rho, e, d, d_e, area, bounces, residual, t0, time_limit, progress)
    d = d + d_e
    if stopped is None and time_limit is not None and time.perf_counter() - t0 > time_limit and k < bounces and res > residual:
        stopped = "time limit"
    valid = back.mean(1) <= BACKFACE if back.shape[1] else np.ones(len(x), bool)
    return BakeResult(texels, light, d, c, se, hits.shape[1], k, res, stopped,
                      {"direct_s": t_direct, "cast_s": t_cast, "total_s": time.perf_counter() - t0}, x, moved, valid)


def _cast(ctx, bvh, objects, texels, origins, n, rays, seed, t0, time_limit, progress):
    """The texel each gathering ray lands in (T, N) (-1: a miss, or the back of a surface, which
    holds no texel of that side: C = 0 there, as the twin's form factor is 0 from behind a
    triangle) and whether it hit a back face (T, N)."""
    rng = np.random.default_rng(seed)
    offsets = np.cumsum([0] + [t.count for t in texels])
    passes = max(1, -(-int(rays) // PASS_RAYS))
    normals = [world_geometry(o.positions, o.faces, o.model, o.normals)[1] for o in objects]
    shift = rng.random((len(n), 2))                                      # Cranley-Patterson, per texel
    cols, backs, stopped = [], [], None
    for p in range(passes):
        if p and time_limit is not None and time.perf_counter() - t0 > time_limit:
            stopped = "time limit"
            break
        if SAMPLER == "sobol":
            dirs = sobol_directions(n, p * PASS_RAYS, PASS_RAYS, shift)     # (T, 16, 3)
        else:
            dirs = cosine_directions(n, PASS_RAYS, rng)
        o = np.repeat(origins, PASS_RAYS, axis=0)
        rec = bvh.cast(o, dirs.reshape(-1, 3), FAR, "closest")
        got = hit_texels(texels, [ob.uvs2 for ob in objects], [ob.faces for ob in objects], offsets, rec)
        hit = rec["hit"].astype(bool)
        hn = np.zeros((len(rec), 3))
        for i, nrm in enumerate(normals):
            sel = hit & (rec["object"] == i)
            hn[sel] = nrm[rec["triangle"][sel].astype(np.int64)]
        back = hit & (np.einsum("rc,rc->r", hn, dirs.reshape(-1, 3)) > 0)
        cols.append(np.where(back, -1, got).reshape(len(n), PASS_RAYS))
        backs.append(back.reshape(len(n), PASS_RAYS))
        if progress:
            progress("rays", (p + 1) * PASS_RAYS, passes * PASS_RAYS, None)
    return np.concatenate(cols, 1), np.concatenate(backs, 1), stopped


def _bounce(hits, rho, e, d, d_e, area, bounces, residual, t0, time_limit, progress):
    """Jacobi steps on the fixed hits: L_0 = D + D_E (the emitters' light counts as direct),
    L_k = D + D_E + mean (C_{k-1} - E)(hit), C_k = E + rho L_k."""
    valid = hits >= 0
    idx = np.where(valid, hits, 0)
    d = d + d_e
    c = e + rho * d
    gathered = np.zeros_like(c)
    samples = np.zeros(hits.shape + (3,))
    res, k = (1.0 if bounces else 0.0), 0
    while k < bounces:
        if k and time_limit is not None and time.perf_counter() - t0 > time_limit:
            break
        samples = np.where(valid[..., None], (c - e)[idx], 0.0)          # (T, N, 3)
        gathered = samples.mean(1)
        nxt = e + rho * (d + gathered)
        tot = float((area[:, None] * nxt).sum())
        res = float((area[:, None] * np.abs(nxt - c)).sum()) / tot if tot > 0 else 0.0
        c, k = nxt, k + 1
        if progress:
            progress("bounce", k, bounces, res)
        if res <= residual:
            break
    if k:
        se = samples.std(1) / math.sqrt(max(1, hits.shape[1] - 1))
    else:
        se = np.zeros_like(c)
    return c, d + gathered, k, res, se
