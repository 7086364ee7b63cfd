"""The CPU BVH build (mesh/bvh.py): every primitive in exactly one leaf, every box holding what is
below it, the depth it reports (the traversal stack's bound), the balanced fallback when a tree
would be too deep, and the padded world boxes of the top level."""

import numpy as np
import pytest

from wgpu_illum.mesh.bvh import LEAF_MAX, build_bvh, build_wide, compact_wide, morton_keys, world_box
from wgpu_illum.mesh.primitives import icosphere


def _walk(tree, lo, hi, leaf_max=LEAF_MAX):
    """Check the records from the root; the longest root-to-leaf path in inner nodes."""
    bits = tree.nodes.view(np.uint32)
    seen = np.zeros(len(lo), int)
    deepest = 0
    todo = [(0, 1)]
    while todo:
        k, depth = todo.pop()
        deepest = max(deepest, depth)
        for side in (0, 1):
            child, count = bits[k, 2 * side, 3], bits[k, 2 * side + 1, 3]
            blo, bhi = tree.nodes[k, 2 * side, :3], tree.nodes[k, 2 * side + 1, :3]
            if count:
                assert count <= leaf_max
                idx = tree.order[child:child + count]
                seen[idx] += 1
                assert (lo[idx] >= blo).all() and (hi[idx] <= bhi).all()
            elif child:
                assert child > k                                   # level order: children later
                assert (tree.nodes[child, [0, 2], :3] >= blo).all() and (tree.nodes[child, [1, 3], :3] <= bhi).all()
                todo.append((child, depth + 1))
    assert (seen == 1).all()
    return deepest


def _boxes(kind, m, rng):
    if kind == "icosphere":
        p, f = icosphere(m)
        t = p[f.astype(np.int64)].astype(np.float32)
        return t.min(1), t.max(1)
    if kind == "random":
        c = rng.normal(size=(m, 3))
        return (c - 0.01).astype(np.float32), (c + 0.01).astype(np.float32)
    if kind == "same":
        z = np.zeros((m, 3), np.float32)
        return z, z + 1
    if kind == "far":                                              # 1e5 from the origin, tiny and flat boxes
        c = 1e5 + rng.uniform(0, 1e-2, (m, 3))
        c[:, 2] = 1e5
        return c.astype(np.float32), (c + [1e-3, 0, 0]).astype(np.float32)
    if kind == "ulps":                                             # corners 1e-17 beside -1 (cos(pi / 2))
        c = rng.choice([-1.0, 6.123234e-17, -1e-30, 1e-20, 0.5], (m, 3))
        return c.astype(np.float32), np.maximum(c, rng.choice([6.123234e-17, 1e-38, 1.0], (m, 3))).astype(np.float32)
    c = np.zeros((m, 3))                                           # spread over many octaves
    c[:, 0] = 1e3 * 2.0 ** -np.arange(m)
    return c.astype(np.float32), c.astype(np.float32)


@pytest.mark.parametrize("kind, m", [("icosphere", 0), ("icosphere", 3), ("random", 1), ("random", 4),
                                     ("random", 5), ("random", 9), ("random", 1000), ("same", 333), ("octaves", 200)])
def test_every_primitive_once_and_every_box_holds_its_subtree(kind, m):
    lo, hi = _boxes(kind, m, np.random.default_rng(m))
    tree = build_bvh(lo, hi)
    assert _walk(tree, lo, hi) == tree.depth
    assert (tree.lo <= lo.min(0)).all() and (tree.hi >= hi.max(0)).all()


def test_leaves_of_one_for_the_top_level():
    lo, hi = _boxes("random", 37, np.random.default_rng(1))
    tree = build_bvh(lo, hi, leaf_max=1)
    assert _walk(tree, lo, hi, leaf_max=1) == tree.depth and len(tree.nodes) == 36


def test_a_tree_too_deep_falls_back_to_the_balanced_one_or_is_refused():
    lo, hi = _boxes("octaves", 200, None)
    deep = build_bvh(lo, hi)
    assert deep.depth > 6
    flat = build_bvh(lo, hi, max_depth=6)
    assert _walk(flat, lo, hi) == flat.depth == 6                  # 50 leaves: ceil(log2 50)
    with pytest.raises(ValueError, match="over the 5 allowed"):
        build_bvh(lo, hi, max_depth=5)


def test_morton_keys_are_unique_and_carry_the_index():
    c = np.zeros((50, 3), np.float32)
    c[25:] = 1.0
    keys, bits = morton_keys(c)
    assert len(np.unique(keys)) == 50
    assert ((np.sort(keys) & np.uint64((1 << bits) - 1)).astype(int) == np.arange(50)).all()


def test_world_box_holds_the_transformed_box():
    m = np.eye(4)
    m[:3, :3] = [[0.0, -2.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.3, 0.5]]
    m[:3, 3] = [1e5, 0.0, -3.0]
    lo, hi = np.array([-1.0, -1.0, 0.0]), np.array([1.0, 2.0, 0.5])
    wlo, whi = world_box(m, lo, hi)
    pts = np.random.default_rng(0).uniform(lo, hi, (1000, 3)) @ m[:3, :3].T + m[:3, 3]
    assert (pts >= wlo).all() and (pts <= whi).all()
    exact = np.array([6.0, 2.0, 1.15])                            # the transformed box's extents
    assert ((whi - wlo) - exact).max() <= 2 * 2.0 ** -16 * (1e5 + 10)   # padded by 2^-16 of 1e5, not more


def _decoded(rec, k):
    """Compact record k's four child boxes as the GPU decodes them (wgsl/raycast.wgsl rc_node4):
    p + q s in f32, q s exact (s a power of 2), one rounding; each child's kind (0 none, 1 inner,
    2 leaf) and index (inner: child base + its rank among the inner children; leaf: leaf base +
    its rank among the leaves)."""
    bits = rec.view(np.uint32)[k]
    e = (bits[0, 3] >> np.array([0, 8, 16], np.uint32)) & 0xFF
    kind = ((bits[0, 3] >> 24) >> np.array([0, 2, 4, 6], np.uint32)) & 3
    s = np.exp2(e.astype(np.float64) - 127)
    q = lambda w: ((w >> np.array([0, 8, 16, 24], np.uint32)) & 0xFF).astype(np.float64)
    qs = [(q(bits[1, 0]), q(bits[1, 1])), (q(bits[1, 2]), q(bits[1, 3])), (q(bits[2, 0]), q(bits[2, 1]))]
    p = rec[k, 0, :3]
    lo = np.stack([(p[a] + np.float32(qs[a][0] * s[a]).astype(np.float32)).astype(np.float32) for a in range(3)], 1)
    hi = np.stack([(p[a] + np.float32(qs[a][1] * s[a]).astype(np.float32)).astype(np.float32) for a in range(3)], 1)
    inner, leaf = kind == 1, kind == 2
    index = np.where(inner, bits[2, 2] + np.cumsum(inner) - inner, bits[2, 3] + np.cumsum(leaf) - leaf)
    return lo, hi, kind, index


def _walk_compact(rec, prims, lo, hi):
    """Every primitive once (leaf j is primitive prims[j]), each inside every decoded box above
    it; the stack's most entries (each node pushes all but one of its inner children)."""
    seen = np.zeros(len(lo), int)
    most = 0
    todo = [(0, [], 0)]
    while todo:
        k, boxes, stack = todo.pop()
        blo, bhi, kind, index = _decoded(rec, k)
        below = stack + max(int((kind == 1).sum()) - 1, 0)
        most = max(most, below)
        for c in range(4):
            here = boxes + [(blo[c], bhi[c])]
            if kind[c] == 2:
                idx = prims[index[c]]
                seen[idx] += 1
                for b0, b1 in here:
                    assert (lo[idx] >= b0).all() and (hi[idx] <= b1).all()
            elif kind[c] == 1:
                assert k < index[c] < len(rec)                     # breadth first: children later
                todo.append((int(index[c]), here, below))
    assert (seen == 1).all()
    return most


@pytest.mark.parametrize("kind, m, leaf", [("icosphere", 3, 1), ("random", 1, 1), ("random", 2, 1), ("random", 5, 1),
                                           ("random", 1000, 1), ("same", 333, 1),
                                           ("octaves", 200, 1), ("far", 500, 1), ("ulps", 300, 1)])
def test_compact_wide_nodes_hold_every_primitive_in_outward_rounded_boxes(kind, m, leaf):
    # the 4-wide compact records the GPU traverses (gpu/raycast.py): a decoded box never cuts off
    # what is below it, and the stack need compact_wide reports is the walk's (at most 3 a wide
    # level, two binary levels)
    lo, hi = _boxes(kind, m, np.random.default_rng(m))
    tree = build_bvh(lo, hi, leaf_max=leaf)
    rec, need, leaf_order = compact_wide(tree)
    assert len(rec) <= len(tree.nodes) and rec.shape[1:] == (3, 4)
    assert sorted(leaf_order) == list(range(len(lo)))
    assert _walk_compact(rec, tree.order[leaf_order], lo, hi) == need <= 3 * -(-tree.depth // 2)


def test_compact_wide_nodes_take_one_primitive_a_leaf():
    lo, hi = _boxes("random", 100, np.random.default_rng(3))
    with pytest.raises(ValueError, match="one primitive a leaf"):
        compact_wide(build_bvh(lo, hi, leaf_max=4))


@pytest.mark.parametrize("kind, m, max_depth", [("random", 0, 64), ("random", 1, 64), ("random", 2, 64), ("random", 3, 64),
                                                ("random", 5, 64), ("random", 1000, 64), ("same", 333, 64),
                                                ("octaves", 200, 64), ("octaves", 200, 8), ("far", 500, 64),
                                                ("ulps", 300, 64), ("icosphere", 3, 64), ("icosphere", 5, 58),
                                                ("icosphere", 5, 16), ("signed zeros", 777, 64)])
def test_the_wide_build_is_compact_wide_of_the_binary_build_bit_for_bit(kind, m, max_depth):
    # build_wide walks the radix tree two binary levels at a time instead of storing the binary
    # records (gpu/raycast.py's bottom levels): the records, stack need, triangle order, depth
    # and root box must be those of compact_wide(build_bvh(...)), bit for bit (the boxes' signed
    # zeros included: the refit takes each binary node's min/max in the binary build's order)
    if kind == "signed zeros":
        rng = np.random.default_rng(5)                                  # zeros of both signs at every level, the root's too
        axes = ([-0.0, 0.0, 0.5], [-0.0, 0.0, -0.5], [-0.0, 0.0])
        lo = np.stack([rng.choice(a, m) for a in axes], 1).astype(np.float32)
        hi = np.maximum(lo, np.stack([rng.choice(a, m) for a in axes], 1).astype(np.float32))
    elif kind == "icosphere":
        p, f = icosphere(m)
        t = p[f.astype(np.int64)].astype(np.float32)
        lo, hi = t.min(1), t.max(1)
    else:
        lo, hi = _boxes(kind, m, np.random.default_rng(m))
    tree = build_bvh(lo, hi, 1, max_depth)
    rec, need, leaf_order = compact_wide(tree)
    wide = build_wide(lo, hi, max_depth)
    assert wide.nodes.tobytes() == rec.tobytes() and wide.nodes.shape == rec.shape
    assert wide.need == need and wide.depth == tree.depth <= max_depth
    assert (wide.order == tree.order[leaf_order]).all()
    # the root's box: the root's refit (binary order) where build_bvh reduces the leaves' boxes
    # column by column, so a zero's sign may differ; equal values, and the same world boxes
    assert (wide.lo == tree.lo).all() and (wide.hi == tree.hi).all()
    for model in (np.eye(4), np.array([[0.0, -2.0, 0.0, 1e5], [1.0, 0.0, 0.0, 0.0], [0.0, 0.3, 0.5, -3.0], [0, 0, 0, 1]])):
        assert all(a.tobytes() == b.tobytes() for a, b in zip(world_box(model, wide.lo, wide.hi), world_box(model, tree.lo, tree.hi)))
    if kind == "octaves" and max_depth == 8:
        assert build_bvh(lo, hi, 1).depth > 8                           # the balanced fallback taken


def test_the_wide_build_refuses_a_tree_too_deep_as_the_binary_one_does():
    lo, hi = _boxes("octaves", 200, None)
    with pytest.raises(ValueError, match="over 200 primitives is 8 deep, over the 7 allowed"):
        build_bvh(lo, hi, 1, 7)
    with pytest.raises(ValueError, match="over 200 primitives is 8 deep, over the 7 allowed"):
        build_wide(lo, hi, 7)
