"""A randomized decision forest over depth-comparison features, evaluated in numpy.

The model is plain arrays (no scikit-learn at run time): all trees' nodes in one table,
`feature[n]` (an index into the offset pool, -1 at a leaf), `threshold[n]`, `left[n]`,
`right[n]`, `leaf[n]` (a row of `leaf_probs` at a leaf, leaves numbered in node order),
and one root per tree. A pixel goes left when its feature is <= the threshold, as
scikit-learn's trees do.

A pixel only ever sees the features on its path: no (pixels x pool) matrix is made.
`Forest.predict` walks each pixel down each tree in compiled code (`compiled.py`);
`Forest.predict_reference` is the same walk in numpy, every pixel down every tree at once,
one level per step, evaluating at each step for each pixel the one feature of the node it
is at. The two give identical probabilities (the same float32 arithmetic); the reference is
kept as a second implementation to test the compiled one against, and for
`bench/tracker.py` to measure it against.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence
from functools import cached_property

import numpy as np

from ..errors import InputError
from .features import BACKGROUND_M, flat_image, pixel_scale, probe_features

FORMAT = "kiosk-mocap tracker model 1"


def walk_thresholds(threshold: np.ndarray) -> np.ndarray:
    """float32 thresholds that decide every float32 feature as the float64 ones do (as
    scikit-learn's do): the largest float32 not above each."""
    thr = np.asarray(threshold, np.float64).astype(np.float32)
    over = thr.astype(np.float64) > threshold
    thr[over] = np.nextafter(thr[over], np.float32(-np.inf))
    return thr


@dataclass(frozen=True)
class WalkTable:
    table: np.ndarray           # (nodes, 2) int32, `compiled.preorder_table`
    roots: np.ndarray           # (trees,) int32 rows of the table
    feature_bits: int           # the feature's bits in a row's second word


@dataclass
class Forest:
    pool: np.ndarray            # (F, 4) float32 offsets (u_x, u_y, v_x, v_y)
    feature: np.ndarray         # (nodes,) int32, -1 at leaves
    threshold: np.ndarray       # (nodes,) float64
    left: np.ndarray            # (nodes,) int32
    right: np.ndarray           # (nodes,) int32
    leaf: np.ndarray            # (nodes,) int32 row of leaf_probs, -1 at split nodes
    leaf_probs: np.ndarray      # (leaves, classes) float32, each row sums to 1
    roots: np.ndarray           # (trees,) int32
    depth: int                  # the deepest path (levels to walk)
    meta: dict = field(default_factory=dict)

    @property
    def classes(self) -> int:
        return self.leaf_probs.shape[1]

    @property
    def trees(self) -> int:
        return len(self.roots)

    @cached_property
    def node_table(self) -> np.ndarray:
        """(nodes, 8) float32, everything a walker needs at a node in one 32-byte row (one
        memory fetch per node visited, where separate arrays cost one each): the offset pair
        u_x, u_y, v_x, v_y; the threshold; and, as int32 bits, left, right and the feature
        (-1 at a leaf); the threshold as `walk_thresholds` gives it."""
        t = np.zeros((len(self.feature), 8), np.float32)
        t[:, :4] = self.pool[np.maximum(self.feature, 0)]
        t[:, 4] = walk_thresholds(self.threshold)
        bits = t.view(np.int32)
        bits[:, 5], bits[:, 6], bits[:, 7] = self.left, self.right, self.feature
        return t

    def leaves(self, depth_m: np.ndarray, rows: np.ndarray, cols: np.ndarray,
               focal: float) -> np.ndarray:
        """(trees, N) the leaf node each pixel reaches in each tree, evaluating only the
        features on its path."""
        rows = np.asarray(rows, dtype=np.int64)
        cols = np.asarray(cols, dtype=np.int64)
        n = len(rows)
        flat = flat_image(depth_m)
        table = self.node_table
        node = np.repeat(self.roots.astype(np.int64), n)       # (trees * n,)
        # the walkers still inside a tree, with what they carry down, compacted level by level
        at = np.arange(len(node))
        nd = node.copy()
        r = np.tile(rows, self.trees)
        c = np.tile(cols, self.trees)
        s = np.tile(pixel_scale(depth_m, rows, cols, focal), self.trees)
        # np.take gathers whole rows a few times faster than fancy indexing
        while True:
            row = np.take(table, nd, axis=0)
            split = row[:, 7].view(np.int32) >= 0
            if not split.all():
                keep = np.flatnonzero(split)
                at, nd, r, c, s = at[keep], nd[keep], r[keep], c[keep], s[keep]
                row = np.take(row, keep, axis=0)
            if not at.size:
                return node.reshape(self.trees, n)
            f = probe_features(flat, depth_m.shape, r, c, s, row[:, :4])
            child = row[:, 5:7].view(np.int32)
            nd = np.where(f <= row[:, 4], child[:, 0], child[:, 1])
            node[at] = nd

    def predict(self, depth_m: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                focal: float, framed: np.ndarray | None = None) -> np.ndarray:
        """(N, classes) float32 class probabilities: the mean of the trees' leaf
        distributions. framed: `compiled.framed_image` of depth_m where the caller has it
        (two forests on one image frame it once)."""
        from .compiled import forest_probabilities, framed_image
        # contiguous arrays of fixed types: one compiled specialisation serves every call
        rows = np.ascontiguousarray(rows, dtype=np.int64)
        cols = np.ascontiguousarray(cols, dtype=np.int64)
        if framed is None:
            framed = framed_image(np.ascontiguousarray(depth_m, dtype=np.float32),
                                  BACKGROUND_M)
        walk = self.walk_table
        return forest_probabilities(framed, depth_m.shape[0], rows, cols, float(focal),
                                    walk.table, walk.table.view(np.float32), self.pool,
                                    walk.roots, self.leaf_probs, walk.feature_bits)

    @cached_property
    def walk_table(self) -> "WalkTable":
        """The nodes as `predict` walks them (`compiled.preorder_table`): one 8-byte row a
        node, a left child right after its parent (often in the same cache line, as the
        walk fetches the nodes of the shipped forest, 3 million, from main memory), the
        offsets looked up in the pool (which stays in cache), the thresholds as
        `walk_thresholds` gives them. Derived from the model's arrays when first needed
        (`TrackerModel.warm_up`), never stored."""
        from .compiled import preorder_table
        bits = max(1, int(np.ceil(np.log2(len(self.pool) + 1))))   # all set: a leaf
        table, roots, too_far = preorder_table(
            self.feature, walk_thresholds(self.threshold).view(np.int32), self.left,
            self.right, self.leaf, self.roots, bits)
        if too_far >= 0:
            raise InputError(f"the tracker model has a tree too large for the compiled walk: "
                             f"a node {too_far} nodes after its tree's root, at most "
                             f"{2 ** (32 - bits) - 1} with a pool of {len(self.pool)}",
                             hint="train it with a smaller --depth or --pool "
                                  "(kiosk-mocap train-tracker)")
        return WalkTable(table, roots, bits)

    def predict_reference(self, depth_m: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                          focal: float) -> np.ndarray:
        """`predict` in numpy (`leaves`)."""
        leaves = self.leaves(depth_m, rows, cols, focal)
        probs = self.leaf_probs[self.leaf[leaves]]              # (trees, N, classes)
        return probs.mean(axis=0, dtype=np.float32)

    # --- storage ---------------------------------------------------------------------------

    def arrays(self) -> dict[str, np.ndarray]:
        return {"pool": self.pool, "feature": self.feature, "threshold": self.threshold,
                "left": self.left, "right": self.right, "leaf_probs": self.leaf_probs,
                "roots": self.roots}


def leaf_numbers(feature: np.ndarray) -> np.ndarray:
    """(nodes,) each leaf's row in `leaf_probs`, -1 at a split: leaves are numbered in node
    order, tree after tree, so a model file need not hold them (older files do, the same
    numbers, and they are not read)."""
    is_leaf = feature < 0
    return np.where(is_leaf, np.cumsum(is_leaf) - 1, -1).astype(np.int32)


def forest_from_arrays(arrays: dict, meta: dict) -> Forest:
    f = Forest(pool=np.asarray(arrays["pool"], np.float32),
               feature=np.asarray(arrays["feature"], np.int32),
               threshold=np.asarray(arrays["threshold"], np.float64),
               left=np.asarray(arrays["left"], np.int32),
               right=np.asarray(arrays["right"], np.int32),
               leaf=leaf_numbers(np.asarray(arrays["feature"])),
               leaf_probs=np.asarray(arrays["leaf_probs"], np.float32),
               roots=np.asarray(arrays["roots"], np.int32),
               depth=int(meta.get("depth", 0)), meta=meta)
    _check(f)
    return f


def _check(f: Forest) -> None:
    n = len(f.feature)
    if not (len(f.threshold) == len(f.left) == len(f.right) == len(f.leaf) == n) or n == 0:
        raise ValueError("node arrays of different lengths")
    split = f.feature >= 0
    if np.any(f.feature[split] >= len(f.pool)):
        raise ValueError("a node uses a feature outside the pool")
    for a in (f.left, f.right):
        if np.any((a[split] < 0) | (a[split] >= n)):
            raise ValueError("a node points outside the tree")
    if np.count_nonzero(~split) != len(f.leaf_probs):
        raise ValueError("not as many leaf distributions as leaves")
    if np.any((f.roots < 0) | (f.roots >= n)):
        raise ValueError("a root outside the tree")


def forest_from_sklearn(estimators, classes, n_classes: int, pool: np.ndarray,
                        meta: dict | None = None) -> Forest:
    """Convert fitted sklearn DecisionTreeClassifiers (classes: for each, the labels of its
    columns, as a tree grown alone knows only the labels it saw) into a Forest with
    `n_classes` columns (label k in column k)."""
    return concatenate([_tree_from_sklearn(est, labels, n_classes, pool)
                        for est, labels in zip(estimators, classes)], meta)


def _tree_from_sklearn(est, labels, n_classes: int, pool: np.ndarray) -> Forest:
    t = est.tree_
    is_leaf = t.children_left < 0
    k = np.flatnonzero(is_leaf)
    v = t.value[k, 0, :].astype(np.float64)
    v = v / np.maximum(v.sum(axis=1, keepdims=True), 1e-12)
    probs = np.zeros((len(k), n_classes), np.float32)
    probs[:, np.asarray(labels, dtype=np.int64)] = v
    return forest_from_arrays({
        "pool": pool, "feature": np.where(is_leaf, -1, t.feature).astype(np.int32),
        "threshold": np.where(is_leaf, 0.0, t.threshold),
        "left": np.where(is_leaf, -1, t.children_left).astype(np.int32),
        "right": np.where(is_leaf, -1, t.children_right).astype(np.int32),
        "leaf_probs": probs, "roots": np.zeros(1, np.int32)},
        {"depth": int(t.max_depth)})


def concatenate(forests: Sequence[Forest], meta: dict | None = None) -> Forest:
    """One forest of all the trees of `forests` in order (they share the offset pool and the
    classes)."""
    feature, threshold, left, right, probs, roots = [], [], [], [], [], []
    base = 0
    for f in forests:
        if not np.array_equal(f.pool, forests[0].pool) or f.classes != forests[0].classes:
            raise ValueError("forests with different offset pools or classes")
        split = f.feature >= 0
        feature.append(f.feature)
        threshold.append(f.threshold)
        left.append(np.where(split, f.left + base, -1).astype(np.int32))
        right.append(np.where(split, f.right + base, -1).astype(np.int32))
        probs.append(f.leaf_probs)
        roots.append(f.roots + base)
        base += len(f.feature)
    meta = dict(meta or {})
    meta["depth"] = max(f.depth for f in forests)
    return forest_from_arrays({"pool": forests[0].pool, "feature": np.concatenate(feature),
                               "threshold": np.concatenate(threshold),
                               "left": np.concatenate(left), "right": np.concatenate(right),
                               "leaf_probs": np.concatenate(probs),
                               "roots": np.concatenate(roots).astype(np.int32)}, meta)
