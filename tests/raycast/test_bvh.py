"""The CPU BVH build (mesh/bvh.py): every primitive in exactly one leaf, every box holding what is
below it, the depth it reports (the traversal stack's bound), the balanced fallback when a tree
would be too deep, and the padded world boxes of the top level."""

import numpy as np
import pytest

from wgpu_illum.mesh.bvh import LEAF_MAX, build_bvh, morton_keys, world_box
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
