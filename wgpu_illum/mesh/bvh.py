"""Bounding volume hierarchies on the CPU, NumPy only: a linear BVH from Morton codes (Karras
2012, "Maximizing parallelism in the construction of BVHs, octrees and k-d trees"), its
subtrees of up to LEAF_MAX primitives collapsed into leaves, flattened into the node records
that wgsl/raycast.wgsl traverses (gpu/raycast.py uploads them).

Every step is a vectorised pass over all nodes at once (Karras's searches run for every internal
node together, the collapse and the bounds one tree level at a time), so the cost is a few NumPy
passes per level rather than Python work per node.

A node record is four vec4f, the two children side by side (the parent holds their boxes, so a
child is rejected without being read):
    [0] = (left min, left child)   [1] = (left max, left count)
    [2] = (right min, right child) [3] = (right max, right count)
count > 0: a leaf of primitives [child, child + count) of ``order``; count = 0: an inner node,
child its record's index (never 0, the root's); child = count = 0: no child.  Indices are
relative to the tree's first record and first primitive.

The ray caster's bottom levels take the compact 4-wide records instead (compact_wide, below);
build_wide makes them straight from the same radix tree, walked from the root two levels at a
time (each node's split found by a binary search for the first key with its first differing bit
set), without these binary records: the same records bit for bit, in about a third of the time
at 1.3M triangles (docs/raycast-profile.md, "BVH build times").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wgpu_illum.core.constants import RAY_STACK_MAX

LEAF_MAX = 4          # primitives per leaf of a bottom level (a top level's leaves hold one instance)


@dataclass
class BVH:
    nodes: np.ndarray     # (k, 4, 4) float32 records, children and counts as uint32 bits in [:, :, 3]
    order: np.ndarray     # (m,) int64: the primitives in leaf order
    depth: int            # inner nodes on the longest root-to-leaf path: the traversal stack's need
    lo: np.ndarray        # (3,) float32: the root's box
    hi: np.ndarray
    level_starts: np.ndarray = None   # the first record of each level (records are in level order), then len(nodes)


def _clz64(x: np.ndarray) -> np.ndarray:
    """Leading zero bits of uint64 values (64 for 0): 64 minus the float64 exponent, after the
    bits below the top 53 are cleared (so the conversion cannot round up to the next power of 2)."""
    big = x >= np.uint64(1 << 53)
    y = np.where(big, x & np.uint64(~((1 << 11) - 1) & (2 ** 64 - 1)), x)
    return 64 - np.frexp(y.astype(np.float64))[1]


def _spread3(v: np.ndarray) -> np.ndarray:
    """Bits of v (up to 21) spread to every third bit."""
    v = v.astype(np.uint64) & np.uint64(0x1FFFFF)
    for shift, mask in ((32, 0x1F00000000FFFF), (16, 0x1F0000FF0000FF), (8, 0x100F00F00F00F00F),
                        (4, 0x10C30C30C30C30C3), (2, 0x1249249249249249)):
        v = (v | (v << np.uint64(shift))) & np.uint64(mask)
    return v


def _colmin(a: np.ndarray) -> np.ndarray:
    """Per-column minimum of an (m, 3) array (column by column: NumPy's axis-0 reduction of a
    narrow array is some forty times slower)."""
    return np.array([a[:, k].min() for k in range(a.shape[1])], a.dtype)


def _colmax(a: np.ndarray) -> np.ndarray:
    return np.array([a[:, k].max() for k in range(a.shape[1])], a.dtype)


def morton_keys(centres: np.ndarray) -> tuple[np.ndarray, int]:
    """Unique 64-bit keys: the Morton code of each centre in the centres' bounding box, on as many
    bits per axis as the index leaves free, then the primitive's index (Karras's tie-break; the
    sorted keys' low bits are then the sort's permutation).  Returns (keys, index bits)."""
    m = len(centres)
    index_bits = max(1, int(m - 1).bit_length())
    axis_bits = min(21, (64 - index_bits) // 3)
    lo, hi = _colmin(centres).astype(np.float64), _colmax(centres).astype(np.float64)
    scale = np.where(hi > lo, ((1 << axis_bits) - 1) / np.where(hi > lo, hi - lo, 1.0), 0.0)
    code = np.zeros(m, np.uint64)
    for k in range(3):
        q = ((centres[:, k] - lo[k]) * scale[k]).astype(np.int64)
        code |= _spread3(q) << np.uint64(2 - k)
    return (code << np.uint64(index_bits)) | np.arange(m, dtype=np.uint64), index_bits


def _karras(keys: np.ndarray):
    """Karras's binary radix tree over sorted unique keys: for each inner node i (0 .. m-2) its
    split gamma, its range [first, last], whether its children are leaves."""
    m = len(keys)
    i = np.arange(m - 1)

    def delta(a, b):
        ok = (b >= 0) & (b < m)
        d = _clz64(np.take(keys, a) ^ np.take(keys, np.clip(b, 0, m - 1)))
        return np.where(ok, d, -1)

    d = np.where(delta(i, i + 1) > delta(i, i - 1), 1, -1)
    dmin = delta(i, i - d)
    lmax = np.full(m - 1, 2)
    act = np.arange(m - 1)
    while len(act):                                     # exponential search for the far end
        grow = delta(act, act + lmax[act] * d[act]) > dmin[act]
        act = act[grow]
        lmax[act] *= 2
    length = np.zeros(m - 1, np.int64)
    t = lmax // 2
    act = np.arange(m - 1)
    while len(act):                                     # binary search for it
        step = t[act]
        ok = delta(act, act + (length[act] + step) * d[act]) > dmin[act]
        length[act] += step * ok
        t[act] //= 2
        act = act[t[act] > 0]
    j = i + length * d
    dnode = delta(i, j)
    s = np.zeros(m - 1, np.int64)
    div = 2
    act = np.arange(m - 1)
    while len(act):                                     # binary search for the split
        step = (length[act] + div - 1) // div
        ok = delta(act, act + (s[act] + step) * d[act]) > dnode[act]
        s[act] += step * ok
        act = act[step > 1]
        div *= 2
    gamma = i + s * d + np.minimum(d, 0)
    first, last = np.minimum(i, j), np.maximum(i, j)
    return gamma, first, last


def build_bvh(lo: np.ndarray, hi: np.ndarray, leaf_max: int = LEAF_MAX, max_depth: int = RAY_STACK_MAX) -> BVH:
    """A BVH over primitives with boxes [lo, hi] (m, 3): sorted by the Morton codes of their
    centres, cut into leaves of ``leaf_max`` consecutive primitives, and Karras's radix tree over
    the leaves' first keys.  If that tree is deeper than ``max_depth`` (codes spread over more
    octaves than their bits), the leaves get keys 0, 1, 2, ... instead: Karras's tree over those is
    the balanced one, depth ceil(log2(m / leaf_max)); a ValueError if even that is too deep."""
    lo = np.asarray(lo, np.float32)
    hi = np.asarray(hi, np.float32)
    m = len(lo)
    if m <= leaf_max:
        nodes = np.zeros((1, 4, 4), np.float32)
        box = (lo.min(0), hi.max(0)) if m else (np.zeros(3, np.float32), np.zeros(3, np.float32))
        if m:
            nodes[0, 0, :3], nodes[0, 1, :3] = box
            nodes[0, 1, 3] = np.array([m], np.uint32).view(np.float32)[0]
        return BVH(nodes, np.arange(m, dtype=np.int64), 1, *box, np.array([0, 1]))
    keys, index_bits = morton_keys(lo + hi)                  # twice the centres: the same order
    keys = np.sort(keys)
    order = (keys & np.uint64((1 << index_bits) - 1)).astype(np.int64)
    starts = np.arange(0, m, leaf_max)
    counts = np.diff(np.append(starts, m))
    padded = np.append(order, np.full(len(starts) * leaf_max - m, order[-1]))   # the last leaf's tail: repeats
    leaf_lo = _group_reduce(np.minimum, np.take(lo, padded, axis=0), leaf_max)
    leaf_hi = _group_reduce(np.maximum, np.take(hi, padded, axis=0), leaf_max)
    for leaf_keys in (keys[starts], np.arange(len(starts), dtype=np.uint64)):
        gamma, first, last = _karras(leaf_keys)
        levels = _levels(gamma, first, last)
        depth = int(levels.max()) + 1
        if depth <= max_depth:
            break
    else:
        raise ValueError(f"a balanced BVH over {m} primitives is {depth} deep, over the {max_depth} allowed")
    return BVH(_records(gamma, first, last, levels, starts, counts, leaf_lo, leaf_hi), order, depth,
               _colmin(leaf_lo), _colmax(leaf_hi), np.concatenate([[0], np.cumsum(np.bincount(levels))]))


def _group_reduce(op, a: np.ndarray, size: int) -> np.ndarray:
    """op over each run of ``size`` rows of a (k size, 3)."""
    g = a.reshape(-1, size, a.shape[1])
    out = g[:, 0].copy()
    for j in range(1, size):
        op(out, g[:, j], out=out)
    return out


def _levels(gamma, first, last) -> np.ndarray:
    """Each inner node's number of inner ancestors in Karras's tree (pointer jumping)."""
    n = len(gamma)
    parent = np.zeros(n, np.int64)
    left_inner, right_inner = gamma != first, gamma + 1 != last
    parent[gamma[left_inner]] = np.nonzero(left_inner)[0]
    parent[gamma[right_inner] + 1] = np.nonzero(right_inner)[0]
    dist = np.ones(n, np.int64)             # inner nodes from v up to anc[v], v included
    dist[0] = 0
    anc = parent.copy()
    while (anc != 0).any():
        dist += np.where(anc != 0, np.take(dist, anc), 0)
        anc = np.where(anc != 0, np.take(anc, anc), 0)
    return dist


def _records(gamma, first, last, levels, starts, counts, leaf_lo, leaf_hi) -> np.ndarray:
    """The node records of Karras's tree, renumbered level by level (the root is record 0, each
    level's records contiguous, so the top of the tree shares cache lines); the children's boxes
    filled bottom-up, one level (one slice) at a time."""
    n = len(gamma)
    perm = np.argsort(levels, kind="stable")          # new -> old
    inv = np.empty(n, np.int64)
    inv[perm] = np.arange(n)
    bounds = np.searchsorted(np.take(levels, perm), np.arange(levels.max() + 2))
    g, f, l = np.take(gamma, perm), np.take(first, perm), np.take(last, perm)
    kids = []
    for child, leaf in ((g, g == f), (g + 1, g + 1 == l)):
        inner_new = np.take(inv, np.minimum(child, n - 1))
        kids.append((np.where(leaf, child, inner_new), leaf))
    # every box in one array: the inner nodes' [0, n) (filled bottom-up), then the leaves'
    all_lo = np.concatenate([np.zeros((n, 3), np.float32), leaf_lo])
    all_hi = np.concatenate([np.zeros((n, 3), np.float32), leaf_hi])
    at = [np.where(leaf, n + np.minimum(c, len(leaf_lo) - 1), np.minimum(c, n - 1)) for c, leaf in kids]
    kid_lo = [np.zeros((n, 3), np.float32) for _ in kids]
    kid_hi = [np.zeros((n, 3), np.float32) for _ in kids]
    for lv in range(len(bounds) - 2, -1, -1):
        sl = slice(bounds[lv], bounds[lv + 1])
        for k in range(2):
            np.take(all_lo, at[k][sl], axis=0, out=kid_lo[k][sl])
            np.take(all_hi, at[k][sl], axis=0, out=kid_hi[k][sl])
        np.minimum(kid_lo[0][sl], kid_lo[1][sl], out=all_lo[sl])
        np.maximum(kid_hi[0][sl], kid_hi[1][sl], out=all_hi[sl])
    nodes = np.zeros((n, 4, 4), np.float32)
    for k, (c, leaf) in enumerate(kids):
        nodes[:, 2 * k, :3], nodes[:, 2 * k + 1, :3] = kid_lo[k], kid_hi[k]
        nodes[:, 2 * k, 3] = np.where(leaf, np.take(starts, np.minimum(c, len(starts) - 1)), c).astype(np.uint32).view(np.float32)
        nodes[:, 2 * k + 1, 3] = np.where(leaf, np.take(counts, np.minimum(c, len(counts) - 1)), 0).astype(np.uint32).view(np.float32)
    return nodes


# The top level's boxes are padded by this fraction of their size and distance from the origin:
# the GPU moves the ray into object space with an f32 matrix (entries rounded, products rounded),
# so an object-space hit can lie a few u (|o| + |v|) outside the exactly transformed box.
WORLD_BOX_PAD = 2.0 ** -16


def world_box(model: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The world box (float64) of the object-space box [lo, hi] under ``model``: its eight
    corners transformed, padded by WORLD_BOX_PAD."""
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    w = corners @ model[:3, :3].T + model[:3, 3]
    wlo, whi = w.min(0), w.max(0)
    pad = WORLD_BOX_PAD * (np.abs(w).max() + (whi - wlo).max()) + 1e-30
    return wlo - pad, whi + pad


# A compact 4-wide node record (compact_wide; Ylitie, Karras and Laine 2017, "Efficient
# incoherent ray traversal on GPUs through compressed wide BVHs", reduced to 4 children): three
# vec4 words, 48 bytes,
#     [0] = (p.x, p.y, p.z, e)   p the node's box corner; e: the biased exponents of the scales
#                                s_a = 2^(e_a - 127) in bytes 0, 1, 2, each child's kind in
#                                byte 3 (2 bits a child: 0 none, 1 inner node, 2 leaf)
#     [1] = (qlo.x, qhi.x, qlo.y, qhi.y)   [2] = (qlo.z, qhi.z, child base, leaf base)
# q* one byte a child (child c in byte c); a child's box is [p + qlo s, p + qhi s]: each decoded
# f32 (one rounding of p + q s, the product q s being exact) contains the child's box.  The
# r-th inner child (in slot order) is record child base + r, the r-th leaf primitive leaf base + r
# (compact_wide numbers both so).
def compact_wide(tree: BVH) -> tuple[np.ndarray, int, np.ndarray]:
    """The binary tree collapsed into 4-wide nodes, stored compactly: the nodes of even levels
    are kept, each taking its children, an inner child's place taken by that child's two
    children (so a wide node covers two binary levels and has 2 to 4 children, their boxes
    the binary records' own, then rounded outward to bytes), numbered breadth first (children
    after parents, each node's inner children consecutive).  The tree must have one primitive a
    leaf; they are renumbered so that each node's leaves are consecutive.  Returns the (k, 3, 4)
    float32 records, the traversal stack's need (the most entries a path pushes when each node
    pushes all but one of its inner children, the nearest being descended into) and the new
    primitive order: slot j holds the leaf at tree.order[leaf_order[j]]."""
    nodes, starts = tree.nodes, tree.level_starts
    n = len(nodes)
    bits = nodes.view(np.uint32)
    ref = bits[:, :, 3].astype(np.int64)                                # (n, 4): child, count, child, count
    level = np.repeat(np.arange(len(starts) - 1), np.diff(starts))
    kept = np.nonzero(level % 2 == 0)[0]
    new = np.cumsum(level % 2 == 0) - 1                                 # binary record -> kept rank
    k = len(kept)
    # each kept node's four slots: (binary record, side) whose box and (child, count) it takes
    src_rec = np.empty((k, 4), np.int64)
    src_side = np.empty((k, 4), np.int64)
    empty = np.zeros((k, 4), bool)
    for side in (0, 1):
        c, cnt = ref[kept, 2 * side], ref[kept, 2 * side + 1]
        own = (cnt == 0) & (c > 0)
        none = (cnt == 0) & (c == 0)                                    # (a tree of one primitive's right)
        for t in (0, 1):
            src_rec[:, 2 * side + t] = np.where(own, c, kept)
            src_side[:, 2 * side + t] = np.where(own, t, np.where(none, 0, side))   # _quantised: a box before it
        empty[:, 2 * side], empty[:, 2 * side + 1] = none, ~own
    child = ref[src_rec, 2 * src_side]
    count = ref[src_rec, 2 * src_side + 1]
    child[empty] = 0
    count[empty] = 0
    used = (child > 0) | (count > 0)
    kid = (count == 0) & (child > 0)
    child = np.where(kid, np.take(new, np.where(kid, child, 0)), child)
    if (count > 1).any():
        raise ValueError("compact BVH nodes take one primitive a leaf")
    # the stack's need, bottom-up one kept level at a time
    need = np.zeros(k, np.int64)
    bounds = np.append(np.take(new, starts[:-1:2]), k)                  # kept levels 0, 2, 4, ...
    for lv in range(len(bounds) - 2, -1, -1):
        sl = slice(bounds[lv], bounds[lv + 1])
        kk = kid[sl]
        b = np.where(kk, np.take(need, np.where(kk, child[sl], 0)), 0)
        below = np.maximum(np.maximum(b[:, 0], b[:, 1]), np.maximum(b[:, 2], b[:, 3]))
        need[sl] = np.maximum(kk.sum(1) - 1, 0) + below
    # breadth first: each node's inner children consecutive (one base index for them), and the
    # primitives renumbered so that each node's leaves are consecutive too (one base for them)
    orders, f = [], np.zeros(1, np.int64)
    while len(f):
        orders.append(f)
        f = child[f][kid[f]]                                            # node by node, slot by slot
    order = np.concatenate(orders)
    pos = np.empty(k, np.int64)
    pos[order] = np.arange(k)
    child, count, used, kid = child[order], count[order], used[order], kid[order]
    src_rec, src_side, empty = src_rec[order], src_side[order], empty[order]
    leaf = count > 0
    has = kid.any(1)
    first = np.argmax(kid, axis=1)
    child_base = np.where(has, np.take(pos, np.where(has, child[np.arange(k), first], 0)), 0)
    tri_base = np.concatenate([[0], np.cumsum(leaf.sum(1))[:-1]])
    leaf_order = child[leaf]                                            # new primitive slot -> leaf start
    kind = np.where(kid, 1, np.where(leaf, 2, 0))
    # the children's boxes, gathered in that order, nodes last (NumPy's inner loops over them)
    rows = nodes.reshape(-1, 4)
    at = (4 * src_rec + 2 * src_side).T.ravel()                         # slot-major: (4 k,) row of each lo
    lo = np.ascontiguousarray(np.take(rows, at, axis=0)[:, :3].reshape(4, k, 3).transpose(0, 2, 1))
    hi = np.ascontiguousarray(np.take(rows, at + 1, axis=0)[:, :3].reshape(4, k, 3).transpose(0, 2, 1))
    rec = _quantised(lo, hi, used, kind, child_base, tri_base)
    return rec, int(need[0]), leaf_order


@dataclass
class WideBVH:
    nodes: np.ndarray     # (k, 3, 4) float32: compact 4-wide records (compact_wide's layout)
    need: int             # the traversal stack's need (compact_wide's)
    order: np.ndarray     # (m,) int64: leaf slot j holds primitive order[j]
    depth: int            # the binary tree's depth (BVH.depth), at most the max_depth asked for
    lo: np.ndarray        # (3,) float32: the root's box
    hi: np.ndarray


def build_wide(lo: np.ndarray, hi: np.ndarray, max_depth: int = RAY_STACK_MAX) -> WideBVH:
    """compact_wide(build_bvh(lo, hi, 1, max_depth)) without the binary records: the same tree
    (Morton-sorted primitives, one a leaf, the radix tree over their keys, or over 0, 1, 2, ...
    where that is deeper than ``max_depth``), walked from the root two binary levels at a time,
    so that each wide level is produced in its breadth-first order (the binary nodes of the odd
    levels are never stored); the same records, bit for bit (tests/raycast/test_bvh.py), and
    the triangle order composed (tree.order[leaf_order])."""
    lo = np.asarray(lo, np.float32)
    hi = np.asarray(hi, np.float32)
    m = len(lo)
    if m < 2:
        tree = build_bvh(lo, hi, 1, max_depth)
        rec, need, leaf_order = compact_wide(tree)
        return WideBVH(rec, need, np.take(tree.order, leaf_order), tree.depth, tree.lo, tree.hi)
    keys, index_bits = morton_keys(lo + hi)                  # twice the centres: the same order
    keys = np.sort(keys)
    order = (keys & np.uint64((1 << index_bits) - 1)).astype(np.int64)
    for last, leaf_keys in ((False, keys), (True, np.arange(m, dtype=np.uint64))):
        levels, depth = _wide_levels(leaf_keys, None if last else max_depth)
        if depth <= max_depth:
            break
    else:
        raise ValueError(f"a balanced BVH over {m} primitives is {depth} deep, over the {max_depth} allowed")
    rec, need, leaf_order, root_lo, root_hi = _wide_records(levels, lo, hi, order)
    return WideBVH(rec, need, np.take(order, leaf_order), depth, root_lo, root_hi)


def _split(keys: np.ndarray, f: np.ndarray, l: np.ndarray) -> np.ndarray:
    """The radix tree's split of each node [f, l] (f < l) of sorted unique keys: the last index
    whose key has the first bit where keys[f] and keys[l] differ clear (Karras's gamma)."""
    kf = np.take(keys, f)
    b = (63 - _clz64(kf ^ np.take(keys, l))).astype(np.uint64)     # that bit, from the lowest
    one = np.uint64(1)
    return np.searchsorted(keys, ((kf >> b) | one) << b) - 1


def _wide_levels(keys: np.ndarray, max_depth):
    """The radix tree over sorted unique keys, from the root, two binary levels a wide level:
    for each wide level (its nodes in breadth-first order), each node's four slots' first and
    last leaf index (n, 4) and kind (0 none, 1 inner, 2 leaf), an empty slot taking its
    sibling's leaf (the binary child that is a leaf).  Returns (levels, binary depth); the walk
    stops once the depth exceeds ``max_depth`` (None: never)."""
    m = len(keys)
    f, l = np.zeros(1, np.int64), np.full(1, m - 1, np.int64)
    levels, depth = [], 0
    while len(f):
        g = _split(keys, f, l)
        sf = np.empty((len(f), 4), np.int64)
        sl = np.empty((len(f), 4), np.int64)
        kind = np.empty((len(f), 4), np.int64)
        odd = False                                                     # inner nodes on the odd level below
        for side, (a, b) in enumerate(((f, g), (g + 1, l))):
            inner = a < b
            sf[:, 2 * side] = sl[:, 2 * side] = sf[:, 2 * side + 1] = sl[:, 2 * side + 1] = a
            kind[:, 2 * side], kind[:, 2 * side + 1] = 2, 0
            if inner.any():
                odd = True
                ai, bi = a[inner], b[inner]
                gi = _split(keys, ai, bi)
                sl[inner, 2 * side] = gi
                sf[inner, 2 * side + 1], sl[inner, 2 * side + 1] = gi + 1, bi
                kind[inner, 2 * side] = np.where(ai < gi, 1, 2)
                kind[inner, 2 * side + 1] = np.where(gi + 1 < bi, 1, 2)
        depth += 1 + odd
        levels.append((sf, kind))
        if max_depth is not None and depth > max_depth:
            break
        nxt = kind == 1
        f, l = sf[nxt], sl[nxt]
    return levels, depth


def _wide_records(levels, lo: np.ndarray, hi: np.ndarray, order: np.ndarray):
    """The compact records of _wide_levels' tree over the primitives' boxes lo, hi (m, 3) in
    ``order`` (the leaves'), their stack need and leaf order (compact_wide's three results),
    and the root's box."""
    k = sum(len(sf) for sf, _ in levels)
    m = len(order)
    bounds = np.concatenate([[0], np.cumsum([len(sf) for sf, _ in levels])])
    sf = np.concatenate([s for s, _ in levels])
    kind = np.concatenate([kd for _, kd in levels])
    kid, leaf = kind == 1, kind == 2
    # breadth first, the inner slots in (node, slot) order are the nodes 1, 2, ..., k - 1
    target = np.cumsum(kid.reshape(-1)).reshape(k, 4)
    inner = kid.sum(1)
    child_base = np.where(inner > 0, np.concatenate([[1], 1 + np.cumsum(inner)[:-1]]), 0)
    tri_base = np.concatenate([[0], np.cumsum(leaf.sum(1))[:-1]])
    leaf_order = sf[leaf]
    at = np.ascontiguousarray(np.where(kid, target, k + sf).T)        # (4, k): into [wide nodes' boxes, leaves' boxes]
    need = np.zeros(k, np.int64)
    # the boxes with the nodes on the last axis (NumPy's gathers and inner loops run over them)
    boxes, slots = [], []
    for b, op in ((lo, np.minimum), (hi, np.maximum)):
        box = np.empty((3, k + m), np.float32)
        box[:, k:] = np.take(np.ascontiguousarray(b.T), order, axis=1)
        boxes.append((box, op))
        slots.append(np.empty((4, 3, k), np.float32))
    for w in range(len(levels) - 1, -1, -1):                           # bottom-up, a wide level a slice
        sl = slice(bounds[w], bounds[w + 1])
        kk = kid[sl]
        b = np.where(kk, np.take(need, np.where(kk, target[sl], 0)), 0)
        need[sl] = np.maximum(inner[sl] - 1, 0) + b.max(1)
        # the binary refit's order: each binary child's box from its two, then the node's
        for (box, op), s4 in zip(boxes, slots):
            c = np.take(box, at[:, sl], axis=1)                         # (3, 4, n)
            s4[:, :, sl] = c.transpose(1, 0, 2)
            op(op(c[:, 0], c[:, 1]), op(c[:, 2], c[:, 3]), out=box[:, sl])
    (box_lo, _), (box_hi, _) = boxes
    rec = _quantised(slots[0], slots[1], kind > 0, kind, child_base, tri_base)
    return rec, int(need[0]), leaf_order, box_lo[:, 0].copy(), box_hi[:, 0].copy()


def _quantised(lo: np.ndarray, hi: np.ndarray, used, kind, child_base, tri_base) -> np.ndarray:
    """The compact records of children boxes lo, hi (4 children, 3 axes, k nodes) float32 (see
    compact_wide; the nodes on the last axis, so NumPy's inner loops run over them).  A slot
    without a child must carry the box of one before it in its node (or the node has none):
    then the minimum over all four slots is that over those used, bit for bit (a zero's sign
    included), and no slot needs a mask until the records' q are written."""
    k = lo.shape[2]
    u = used.T[:, None, :]                                              # (4, 1, k)
    p = lo.min(0)                                                       # (3, k): the exact corner
    p[:, ~used.any(1)] = 0
    top = hi.max(0)
    extent = np.maximum(top.astype(np.float64) - p, 0.0)
    e = np.ceil(np.log2(np.maximum(extent, 2.0 ** -140) / 254.0))
    e = np.clip(e + (extent / np.exp2(e) > 254.0), -126, 127)         # 254 s covers the extent, a step spare
    s = np.exp2(e).astype(np.float32)
    inv_s = (1.0 / s.astype(np.float64)).astype(np.float32)             # exact: powers of 2
    qs = []
    for box, rnd in ((lo, np.floor), (hi, np.ceil)):
        q = np.subtract(box, p)
        with np.errstate(over="ignore", invalid="ignore"):
            q *= inv_s
        rnd(q, out=q)
        np.clip(q, 0, 255, out=q)
        qs.append(q)
    q_lo, q_hi = qs
    # the GPU's decode: f32(p + q s), q s exact (8 bits times a power of 2), one rounding; lo - p
    # above rounded in f32 (a corner 1e-17 beside -1 loses it whole), so q steps outward, where
    # the decoded box misses the child's, until it holds it (q_lo = 0 decodes to p, the smallest
    # lo; 254 s covers the extent)
    pf, sf = p.reshape(-1), s.reshape(-1)                               # flat index i of (4, 3, k): p's i % (3 k)
    dec = np.empty_like(lo)
    miss = np.empty(lo.shape, bool)
    for q, box, step in ((q_lo, lo, -1), (q_hi, hi, 1)):
        np.multiply(q, s, out=dec)
        dec += p
        (np.greater if step < 0 else np.less)(dec, box, out=miss)
        bad = np.flatnonzero(miss)
        qf, bf = q.reshape(-1), box.reshape(-1)
        for _ in range(256):
            if not len(bad):
                break
            qf[bad] += step
            j = bad % (3 * k)
            d = pf[j] + qf[bad] * sf[j]
            bad = bad[(d > bf[bad]) if step < 0 else (d < bf[bad])]
        if len(bad) or q.min() < 0 or q.max() > 255:
            raise ValueError("compact BVH node: a decoded box does not contain its child")
    # the record's twelve words, a row each (contiguous), then one transpose into (k, 3, 4)
    words = np.empty((12, k), "<u4")
    words[0:3] = p.view(np.uint32)
    ebits = (e + 127).astype(np.uint32)
    kd = kind.astype(np.uint32)
    meta = kd[:, 0] | (kd[:, 1] << 2) | (kd[:, 2] << 4) | (kd[:, 3] << 6)
    words[3] = ebits[0] | (ebits[1] << 8) | (ebits[2] << 16) | (meta << 24)
    uf = u.astype(np.float32)
    for side, q in enumerate(qs):
        q *= uf                                                         # no child: 0 (q is finite, at least 0)
        q8 = np.ascontiguousarray(q.astype(np.uint8).transpose(1, 2, 0)).view("<u4")[..., 0]   # (3, k): slot c in byte c
        words[4 + side:10:2] = q8
    words[10] = child_base
    words[11] = tri_base
    return np.ascontiguousarray(words.T).reshape(k, 3, 4).view(np.float32)
