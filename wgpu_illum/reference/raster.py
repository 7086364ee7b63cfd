"""A NumPy rasteriser that checks the GPU's coverage, independently of its shading.

Stages mirror the GPU's (tinyrenderer style):

    vertex_stage   eye-space positions (float64, from the float32 matrices the GPU used)
    project        clip -> window coordinates, WebGPU conventions (y down, pixel centres at +0.5)
    rasterize      edge functions at pixel centres, every (triangle, pixel) pair of each bounding
                   box at once, then a z-buffer

Each pixel is classified as dEQP's rasterisation verifier does (``tcuRasterizationVerifier``):

- ``FULL``: one triangle definitely covers the pixel centre and is definitely in front: every edge
  is farther than the coverage uncertainty ``delta`` from the centre, and no other candidate is
  within ``DEPTH_EPS`` in depth.  The GPU must report exactly this object and face.
- ``EMPTY``: every triangle's edge function is definitely negative: the GPU must show background.
- ``PARTIAL``: anything in between (an edge within ``delta`` of the centre, a depth near-tie);
  not constrained, only counted.

``delta``, in pixels, is the window-position uncertainty of the triangle's vertices: snapping to
the implementation's sub-pixel grid (Vulkan subPixelPrecisionBits = 8 on lavapipe: 2^-9 pixel per
coordinate) plus the float32 vertex transform (the ``dP`` of ``image.vertex_stage`` projected to
pixels), doubled for the edge function's two endpoints.  The fill rule at exact ties does not
matter here: a centre exactly on an edge is PARTIAL.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wgpu_illum.reference.image import EPS, vertex_stage

EMPTY, FULL, PARTIAL = 0, 1, 2
SUBPIXEL_BITS = 8
DEPTH_EPS = 32 * EPS        # z_ndc: vertex transform 4, divide 2.5, interpolation 19 eps (image.py)


@dataclass
class Coverage:
    object_id: np.ndarray     # (H, W) uint32: object index + 1 of FULL pixels, 0 elsewhere
    face: np.ndarray          # (H, W) int64: face of FULL pixels, -1 elsewhere
    depth: np.ndarray         # (H, W) float64: z_ndc of the front candidate (inf if none)
    kind: np.ndarray          # (H, W) uint8: EMPTY, FULL or PARTIAL

    def counts(self) -> dict:
        return {"full": int((self.kind == FULL).sum()), "partial": int((self.kind == PARTIAL).sum()),
                "empty": int((self.kind == EMPTY).sum())}


def project(plan, P, dP):
    """Window coordinates (n, 2), z_ndc (n,), w (n,) and window-position error (n,) of eye points."""
    clip = P @ plan.projection[:3, :3].T + plan.projection[:3, 3]
    w = P @ plan.projection[3, :3] + plan.projection[3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc = clip / w[:, None]
        x = (ndc[:, 0] + 1.0) * 0.5 * plan.width
        y = (1.0 - ndc[:, 1]) * 0.5 * plan.height
        # d(window)/d(eye) . dP: d ndc_x = P00/|w| (dx + |x/w| dw) = P00/|w| dP (1 + |ndc_x|/P00)
        p00, p11 = abs(plan.projection[0, 0]), abs(plan.projection[1, 1])
        ex = 0.5 * plan.width * p00 / np.abs(w) * dP * (1 + np.abs(ndc[:, 0]) / p00)
        ey = 0.5 * plan.height * p11 / np.abs(w) * dP * (1 + np.abs(ndc[:, 1]) / p11)
        # plus the float32 rounding of the clip -> window arithmetic itself (divide, scale, offset)
        err = np.hypot(ex, ey) + 4 * EPS * np.hypot(np.abs(x), np.abs(y))
    return np.stack([x, y], -1), ndc[:, 2], w, err


def clip_near(P, dP, faces, near_z):
    """Clip triangles against the near plane z_eye = near_z (keep z <= near_z), as the GPU clips
    against z_ndc = 0.  Returns (P', dP', faces', face_ids'): crossing triangles become one or
    two pieces carrying their original face id; triangles wholly in front of the plane go."""
    z = P[:, 2]
    inside = z <= near_z
    tri_in = inside[faces]
    keep = tri_in.all(1)
    cross = tri_in.any(1) & ~keep
    out_faces = [faces[keep]]
    out_ids = [np.nonzero(keep)[0]]
    newP, newdP = [P], [dP]
    n = len(P)
    for f in np.nonzero(cross)[0]:
        poly = []
        idx = faces[f]
        for k in range(3):
            a, b = idx[k], idx[(k + 1) % 3]
            if inside[a]:
                poly.append(a)
            if inside[a] != inside[b]:
                t = (near_z - z[a]) / (z[b] - z[a])
                newP.append((P[a] + t * (P[b] - P[a]))[None])
                newdP.append(np.array([max(dP[a], dP[b])]))
                poly.append(n)
                n += 1
        for k in range(1, len(poly) - 1):
            out_faces.append(np.array([[poly[0], poly[k], poly[k + 1]]]))
            out_ids.append(np.array([f]))
    return (np.concatenate(newP), np.concatenate(newdP), np.concatenate(out_faces).astype(np.int64),
            np.concatenate(out_ids).astype(np.int64))


@dataclass
class _Triangles:
    """One object's triangles in window space, as the scan takes them."""
    v: np.ndarray             # (m, 3, 2) window coordinates of the corners
    z: np.ndarray             # (m, 3) their z_ndc
    delta: np.ndarray         # (m,) coverage uncertainty, pixels
    lo: np.ndarray            # (m, 2) the pixel bounding box (clamped to the frame), first ...
    nx: np.ndarray            # (m,) ... and its width
    area: np.ndarray          # (m,) pixels in the box, 0 for the triangles not scanned
    tri_ids: np.ndarray       # the triangles scanned: in front of the eye, finite, not culled, on screen
    face_ids: np.ndarray      # (m,) the object's face of each (near-clipped) triangle


def _definitely_back_facing(v, delta):
    """cull_mode "back" with front_face "ccw" (the GPU pipeline of a culled object): window y points
    down, so a front face winds clockwise here (doubled area < 0).  Only faces definitely
    back-facing: moving each corner by delta changes the doubled area by at most delta times the
    perimeter, twice."""
    with np.errstate(all="ignore"):
        e1, e2 = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
        a2 = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        perim = (np.hypot(*e1.T) + np.hypot(*e2.T) + np.hypot(*(v[:, 2] - v[:, 1]).T))
    return a2 > 2 * delta * perim


def _window_triangles(plan, obj) -> _Triangles:
    """The vertex stage, near clipping and projection of ``obj``: its triangles in window space,
    their coverage uncertainty and pixel bounding boxes."""
    h, w = plan.height, plan.width
    P, _, dP, _ = vertex_stage(obj)
    # the near plane, z_ndc = 0: P22 z + P23 = 0 for perspective and orthographic alike
    near_z = -plan.projection[2, 3] / plan.projection[2, 2]
    P, dP, faces, face_ids = clip_near(P, dP, obj.mesh.faces.astype(np.int64), near_z)
    win, z, wclip, err = project(plan, P, dP)
    v = win[faces]                                            # (m, 3, 2)
    zt = z[faces]
    wt = wclip[faces]
    delta = 2 * (2.0 ** -(SUBPIXEL_BITS + 1) * np.sqrt(2) + err[faces].max(1))
    ok = (wt > 0).all(1) & np.isfinite(v).all((1, 2))         # after near clipping w > 0
    if obj.cull_back:
        ok &= ~_definitely_back_facing(v, delta)
    lo = np.floor(v.min(1) - 0.5 - delta[:, None]).astype(np.int64)
    hi = np.ceil(v.max(1) - 0.5 + delta[:, None]).astype(np.int64)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [w - 1, h - 1])
    ok &= (hi >= lo).all(1)
    nx = hi[:, 0] - lo[:, 0] + 1
    ny = hi[:, 1] - lo[:, 1] + 1
    area = np.where(ok, nx * ny, 0)
    return _Triangles(v, zt, delta, lo, nx, area, np.nonzero(ok)[0], face_ids)


def _edge_distance(p, q, cx, cy, sgn):
    """Signed distance (pixels) of the centres (cx, cy) to the edges p -> q, inside positive."""
    e = (q[:, 0] - p[:, 0]) * (cy - p[:, 1]) - (q[:, 1] - p[:, 1]) * (cx - p[:, 0])
    return sgn * e / np.maximum(np.hypot(q[:, 0] - p[:, 0], q[:, 1] - p[:, 1]), 1e-300)


def _scan(tri: _Triangles, t, width: int):
    """Edge functions at the pixel centres of every (triangle, pixel) pair of the bounding boxes of
    the triangles ``t``: the candidates (depth, pixel, definitely inside, face), or None."""
    counts = tri.area[t]
    rep = np.repeat(t, counts)
    offs = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    px = tri.lo[rep, 0] + offs % tri.nx[rep]
    py = tri.lo[rep, 1] + offs // tri.nx[rep]
    cx, cy = px + 0.5, py + 0.5
    v = tri.v
    a, b, c = v[rep, 0], v[rep, 1], v[rep, 2]
    area2 = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    sgn = np.where(area2 < 0, -1.0, 1.0)                   # either winding (culled ones are gone)
    d0 = _edge_distance(b, c, cx, cy, sgn)                 # signed distances to the edges, px
    d1 = _edge_distance(c, a, cx, cy, sgn)
    d2 = _edge_distance(a, b, cx, cy, sgn)
    dl = tri.delta[rep]
    dmin = np.minimum(np.minimum(d0, d1), d2)
    inside = (dmin > dl) & (np.abs(area2) > 0)
    cand = (dmin >= -dl) & ~((np.abs(area2) == 0) & (dmin < 0))
    if not cand.any():
        return None
    # perspective-correct depth at the centre from screen-space barycentrics
    zt = tri.z
    with np.errstate(all="ignore"):
        l0 = ((b[:, 0] - cx) * (c[:, 1] - cy) - (b[:, 1] - cy) * (c[:, 0] - cx)) / area2
        l1 = ((c[:, 0] - cx) * (a[:, 1] - cy) - (c[:, 1] - cy) * (a[:, 0] - cx)) / area2
        l2 = 1.0 - l0 - l1
        zc = l0 * zt[rep, 0] + l1 * zt[rep, 1] + l2 * zt[rep, 2]  # z_ndc is affine in screen space
    zc = np.where(np.isfinite(zc), zc, 0.0)
    # the far plane (and the near plane, up to the clip's rounding) per pixel: beyond 1 is
    # clipped, within DEPTH_EPS of a plane either way
    cand &= (zc >= -DEPTH_EPS) & (zc < 1 + DEPTH_EPS)
    inside &= (zc >= DEPTH_EPS) & (zc < 1 - DEPTH_EPS)
    pix = py * width + px
    return zc[cand], pix[cand], inside[cand], tri.face_ids[rep[cand]]


def _classify(n_pix: int, z, pix, ins, tid, tri_owner):
    """The z-buffer over the candidates: per pixel the front-most definitely-inside depth, the
    kind (FULL: one uncontested winner; PARTIAL: any other candidate), and the FULL pixels'
    object + 1 and face.  Returns (object, face, depth, kind), flat."""
    best_in = np.full(n_pix, np.inf)             # front-most definitely-inside depth
    best_obj = np.zeros(n_pix, np.uint32)
    best_face = np.full(n_pix, -1, np.int64)
    any_cand = np.zeros(n_pix, bool)
    kind = np.full(n_pix, EMPTY, np.uint8)
    if z is None:
        return best_obj, best_face, best_in, kind
    any_cand[pix] = True
    np.minimum.at(best_in, pix[ins], z[ins])
    # the winner: the inside candidate at best_in
    win = ins & (z == best_in[pix])
    wt = np.full(n_pix, -1, np.int64)
    wt[pix[win]] = tid[win]
    nwin = np.zeros(n_pix, np.int64)
    u = np.unique(np.stack([pix[win], tid[win]]), axis=1) if win.any() else np.zeros((2, 0), np.int64)
    np.add.at(nwin, u[0], 1)
    # a PARTIAL pixel: any other candidate (inside or ambiguous) not definitely behind the winner
    other = (tid != wt[pix]) & (z <= best_in[pix] + DEPTH_EPS)
    # (two pieces of one clipped face are the same face: not a contest)
    contested = np.zeros(n_pix, bool)
    contested[pix[other]] = True
    full = np.isfinite(best_in) & ~contested & (nwin == 1)
    kind[any_cand] = PARTIAL
    kind[full] = FULL
    for index, base, m in tri_owner:
        sel = full & (wt >= base) & (wt < base + m)
        best_obj[sel] = index + 1
        best_face[sel] = wt[sel] - base
    return best_obj, best_face, best_in, kind


def rasterize(plan, chunk_pairs: int = 4_000_000) -> Coverage:
    """Coverage of every object of ``plan`` (see the module docstring): each object's triangles
    to window space, their (triangle, pixel) pairs scanned in chunks of about ``chunk_pairs``,
    then the z-buffer classifies each pixel."""
    h, w = plan.height, plan.width
    cand_z, cand_pix, cand_inside, cand_tid = [], [], [], []
    tid_base = 0
    tri_owner = []
    for obj in plan.objects:
        tri = _window_triangles(plan, obj)
        tri_owner.append((obj.index, tid_base, obj.mesh.faces.shape[0]))
        tri_ids = tri.tri_ids
        start = 0
        while start < len(tri_ids):
            csum = np.cumsum(tri.area[tri_ids[start:]])
            stop = start + max(1, int(np.searchsorted(csum, chunk_pairs)))
            found = _scan(tri, tri_ids[start:stop], w)
            start = stop
            if found is None:
                continue
            zc, pix, inside, faces = found
            cand_z.append(zc)
            cand_pix.append(pix)
            cand_inside.append(inside)
            cand_tid.append(tid_base + faces)
        tid_base += obj.mesh.faces.shape[0]
    flat = [np.concatenate(c) for c in (cand_z, cand_pix, cand_inside, cand_tid)] if cand_z else [None] * 4
    best_obj, best_face, best_in, kind = _classify(h * w, *flat, tri_owner)
    return Coverage(best_obj.reshape(h, w), best_face.reshape(h, w), best_in.reshape(h, w), kind.reshape(h, w))


def compare_coverage(cov: Coverage, visibility: np.ndarray) -> dict:
    """GPU visibility vs the NumPy rasteriser: disagreements on FULL and EMPTY pixels (must be 0)."""
    gpu_obj = visibility[..., 0]
    gpu_face = visibility[..., 1].astype(np.int64)
    full = cov.kind == FULL
    empty = cov.kind == EMPTY
    wrong_full = full & ((gpu_obj != cov.object_id) | (gpu_face != cov.face))
    wrong_empty = empty & (gpu_obj != 0)
    out = cov.counts()
    out.update(full_mismatch=int(wrong_full.sum()), empty_mismatch=int(wrong_empty.sum()))
    return out
