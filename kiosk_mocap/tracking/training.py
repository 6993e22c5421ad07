"""Training the body-part forest on synthetic depth (Shotton et al. 2011, section 3).

Training frames come from the synthetic performer (`body.stage`): motion capture performed by
a random body (height, girth, limb thickness), placed at a random distance, sideways position
and heading, seen by a sensor at a random height and tilt, with Kinect noise on most frames.
Each frame gives the depth and the true body part of every pixel; `pixels_per_frame` of the
performer's pixels are drawn uniformly, and every feature of a random offset pool is computed
on them. Every tree grows on its own frames (as Shotton et al. gave each tree its own
images), drawn from the seed and the tree's number, so a tree is the same whatever the
number of trees or of jobs growing them at once; scikit-learn grows each tree (a random
subset of the pool tried at every node, as a randomized forest does), and the trees are
converted to the numpy `Forest`, which is all the tracker needs at run time.

The depth push-in of each joint is learned from the grown forest's own output, as Shotton
et al. learned theirs on held-out images (`forest_offsets`): on `offset_frames` frames of
their own (drawn from the seed, apart from every tree's frames), the mean-shift mode of the
joint's parts as the tracker finds them (`Tracker.classify`, `proposals.propose`) against
the true joint depth, median over frames; so is the share along the line between their two
parts' modes at which the boundary joints (`proposals.BOUNDARY`) lie. (Learned on the true
parts instead, they left Spine 2-3 cm high: the forest's boundary between the upper and the
lower torso is not the true one.) So is the median pelvis width (`proposals.pelvis_width`)
of those frames' bodies, for which the push-in is right; the tracker scales the torso's to a
person's own (`Tracker.push_m`). The part weights (`part_weights`: the small parts, hands,
wrists, feet, are rarer among the training pixels, and the forest's probabilities carry that
rarity) come from the parts of tree 0's first `offset_frames` frames' pixels.
`relearn_offsets` learns them all again for a model (no tree grown) after a change to the
proposals.

With `cut_trees`, a second, cut-off forest grows the same way on frames of its own kind of
view only: a level sensor and a performer near it, where the image's first row crosses the
performer at least `cut_width_m` wide (a head or more; a raised hand is narrower). The
forest learns where the body goes on from the top of the body it sees, which is wrong when
the view cuts the body off; the tracker adds the cut-off forest's opinion in such frames.

scikit-learn is imported here only, inside `grow_tree`, and is needed for training only.
Everything is drawn from one seed, so a model is reproduced by training again with the same
motions, options and seed.
"""

from __future__ import annotations

import importlib.util
import math
import os
import sys
import time
from dataclasses import asdict, dataclass
from typing import Callable, Iterator, Sequence

import numpy as np

from ..body.motion import Motion
from ..body.parts import PART_COUNT
from ..body.stage import StageOptions, build_sequence
from ..errors import InputError
from ..skeleton import JOINT_COUNT
from ..sensor.depth import DepthIntrinsics
from .features import feature_matrix, person_depth, random_pool, top_cut_width
from .forest import Forest, concatenate, forest_from_sklearn
from .model import TrackerModel, as_stored
from .proposals import BOUNDARY, DEFAULT_BANDWIDTH, no_blend, propose
from .tracker import Tracker


@dataclass
class TrainOptions:
    frames: int = 1200
    pixels_per_frame: int = 300
    pool: int = 600                 # random offset pairs to choose from
    tried: int = 40                 # of them tried at each node
    trees: int = 3
    depth: int = 20
    min_samples_leaf: int = 5
    frames_per_scene: int = 30
    width: int = 320
    seed: int = 0
    distance: tuple[float, float] = (1.3, 4.0)
    heading_deg: float = 80.0       # headings drawn from +-heading_deg
    noise_share: float = 0.85
    offset_frames: int = 2000       # frames the proposals' push-in and blend shares are
                                    # learned on (medians: a few thousand do)
    # a second forest for the frames where the top of the image cuts a head or more off
    # (`top_cut_width` at least cut_width_m), grown on frames of such views only
    cut_trees: int = 0
    cut_frames: int = 1200
    cut_width_m: float = 0.10


@dataclass
class TrainingFrame:
    depth_mm: np.ndarray            # (H, W) uint16
    mask: np.ndarray                # (H, W) bool: the performer's pixels with a reading
    part: np.ndarray                # (H, W) uint8 labels
    joints: np.ndarray              # (20, 3) camera space
    intrinsics: DepthIntrinsics

    @property
    def focal(self) -> float:
        return self.intrinsics.fx


def scene_options(rng: np.random.Generator, options: TrainOptions) -> StageOptions:
    distance = float(rng.uniform(*options.distance))
    height = float(rng.uniform(0.5, 1.5))
    aim = math.degrees(math.atan2(0.9 - height, distance))     # towards the middle of a body
    return StageOptions(
        distance=distance, yaw_deg=float(rng.uniform(-options.heading_deg, options.heading_deg)),
        x=float(rng.uniform(-0.25, 0.25) * distance), sensor_height=height,
        tilt_deg=float(np.clip(aim + rng.uniform(-6, 6), -25, 25)),
        body=int(rng.integers(0, 2 ** 31 - 1)), people=1, boxes=0, wall="auto",
        noise=bool(rng.uniform() < options.noise_share), seed=int(rng.integers(0, 2 ** 31 - 1)),
        width=options.width)


def cut_scene_options(rng: np.random.Generator, options: TrainOptions) -> StageOptions:
    """A scene for the cut-off forest: a level sensor (within 5 degrees) at 0.5-1.3 m, the
    performer 1.3-3 m away, where the top of the image cuts off the taller bodies and raised
    arms (a sensor aimed at the body, as in `scene_options`, cuts both ends of the body)."""
    distance = float(rng.uniform(1.3, 3.0))
    return StageOptions(
        distance=distance, yaw_deg=float(rng.uniform(-options.heading_deg, options.heading_deg)),
        x=float(rng.uniform(-0.25, 0.25) * distance), sensor_height=float(rng.uniform(0.5, 1.3)),
        tilt_deg=float(rng.uniform(-5, 5)),
        body=int(rng.integers(0, 2 ** 31 - 1)), people=1, boxes=0, wall="auto",
        noise=bool(rng.uniform() < options.noise_share), seed=int(rng.integers(0, 2 ** 31 - 1)),
        width=options.width)


def load_motions(paths: Sequence[str | os.PathLike]) -> list[Motion]:
    if not paths:
        raise InputError("no motions to train on", hint="give --motions FILES...")
    return [Motion.load(p) for p in paths]


def training_frames(motions: Sequence[Motion], options: TrainOptions,
                    rng: np.random.Generator, min_pixels: int = 150,
                    cut: bool = False) -> Iterator[TrainingFrame]:
    """Frames of random scenes, forever (the caller stops); frames showing fewer than
    `min_pixels` of the performer are skipped. With cut, frames of `cut_scene_options`
    where the top of the image cuts the performer off at least `cut_width_m` wide."""
    while True:
        motion = motions[int(rng.integers(len(motions)))]
        scene = cut_scene_options(rng, options) if cut else scene_options(rng, options)
        seq = build_sequence(motion, scene)
        intrinsics = seq.camera.intrinsics
        picks = np.sort(rng.choice(len(motion), size=min(options.frames_per_scene, len(motion)),
                                   replace=False))
        for k in picks:
            f = seq.frame(int(k))
            mask = (f.person == 1) & (f.mm > 0) & (f.part > 0)
            if mask.sum() < min_pixels:
                continue
            if cut and top_cut_width(mask, f.mm, intrinsics.fx) < options.cut_width_m:
                continue
            yield TrainingFrame(f.mm, mask, f.part, f.joints[0], intrinsics)


def learn_offsets(truth: np.ndarray, modes: np.ndarray, ends: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """From frames of truth (F, 20, 3), pooled modes before the push (F, 20, 3; nan where
    the parts are hardly seen) and boundary-part modes (F, B, 2, 3): the blend share of each
    boundary joint (median over frames of the projection of the truth on the line between
    its parts' modes) and the depth push-in of every joint (median of true depth minus
    proposed depth)."""
    blend = no_blend()
    surface = modes.copy()
    for b, j in enumerate(BOUNDARY):
        a, c = ends[:, b, 0], ends[:, b, 1]
        d = c - a
        share = ((truth[:, j] - a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-9)
        ok = np.isfinite(share) & np.isfinite(modes[:, j]).all(-1)
        if ok.sum() < 5:
            continue
        alpha = float(np.median(share[ok]))
        line = a + alpha * d
        # keep the line only if it is nearer the truth than the pooled mode (after each
        # one's own depth push)
        def err(p):
            off = np.median(truth[ok, j, 2] - p[ok, 2])
            q = p[ok] + [0.0, 0.0, off]
            return float(np.median(np.linalg.norm(q - truth[ok, j], axis=1)))
        if err(line) < err(modes[:, j]):
            blend[j] = alpha
            surface[:, j] = np.where(np.isfinite(line).all(-1, keepdims=True), line,
                                     surface[:, j])
    diff = truth[..., 2] - surface[..., 2]
    push = np.array([np.median(col[np.isfinite(col)]) if np.isfinite(col).sum() else 0.0
                     for col in diff.T])
    return blend, push


# how far the part weights undo the parts' shares of the training pixels: a part's
# probability is divided by its share to this power (0: the forest's own probabilities, 1:
# every part equally likely beforehand); 0.75 did best on the development set
PART_BALANCE = 0.75


def part_weights(counts: np.ndarray, balance: float = PART_BALANCE) -> np.ndarray:
    """(classes,) the weight of each part's probability, from the training pixels'
    counts per part: share^-balance, 1 for parts never seen, mean 1 over the parts seen."""
    counts = np.asarray(counts, np.float64)
    seen = counts > 0
    w = np.ones(len(counts))
    w[seen] = (counts[seen] / counts.sum()) ** -balance
    w[seen] /= w[seen].mean()
    return w


def sample_pixels(frame: TrainingFrame, count: int, rng: np.random.Generator
                  ) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = np.nonzero(frame.mask)
    pick = rng.choice(len(rows), size=min(count, len(rows)), replace=False)
    return rows[pick], cols[pick]


def offset_pool(options: TrainOptions) -> np.ndarray:
    """The random offset pairs every tree chooses its features from."""
    return random_pool(options.pool, np.random.default_rng([options.seed, 1]))


def _tree_rng(options: TrainOptions, tree: int, cut: bool = False) -> np.random.Generator:
    """The random stream of tree `tree`'s frames: a tree depends on the seed and its own
    number only, so it is the same whatever the number of trees or jobs."""
    return np.random.default_rng([options.seed, 4 if cut else 2, tree])


def forest_offsets(model: TrackerModel, motions: Sequence[Motion], options: TrainOptions
                   ) -> tuple[np.ndarray, np.ndarray, float]:
    """(blend, push, pelvis width) learned from `model`'s forests on `options.offset_frames`
    frames of their own (at most `options.frames`, as many as a tree has): each classified
    as the tracker does (`Tracker.classify`: its subsample of the pixels, the cut-off forest
    where the top cuts the person off `cut_width_m` wide), its modes found without push or
    blend (`proposals.propose`), then `learn_offsets`; the pelvis width is the median of
    `proposals.pelvis_width` over the frames whose head the top of the view does not cut
    off (the tracker measures a person's on those)."""
    rng = np.random.default_rng([options.seed, 6])
    frames = training_frames(motions, options, rng)
    tracker = None
    truth, modes, ends, widths = [], [], [], []
    for _ in range(min(options.frames, options.offset_frames)):
        fr = next(frames)
        if tracker is None or tracker.intrinsics != fr.intrinsics:
            tracker = Tracker(fr.intrinsics, model, smoothing=None)
        top_cut = top_cut_width(fr.mask, fr.depth_mm, tracker.intrinsics.fx)
        points, probs, step = tracker.classify(fr.depth_mm, fr.mask, top_cut)
        props = propose(points, probs, fr.focal, step, np.zeros(JOINT_COUNT), model.bandwidth)
        m = props.surface.copy()
        m[props.confidence < 0.002] = np.nan
        truth.append(fr.joints)
        modes.append(m)
        ends.append(props.boundary_ends)
        if top_cut < tracker.fit.config.head_cut_m:
            widths.append(props.pelvis_width)
    widths = np.array(widths)
    widths = widths[np.isfinite(widths)]
    width = float(np.median(widths)) if len(widths) else float("nan")
    return learn_offsets(np.array(truth), np.array(modes), np.array(ends)) + (width,)


def relearn_offsets(model: TrackerModel, motion_paths: Sequence[str | os.PathLike],
                    options: TrainOptions) -> TrackerModel:
    """`model` with the offsets (blend, push, pelvis width) and part weights `train` learns
    for its forests with these motions, options and seed, without growing a tree: the first
    tree's first frames are rendered again and the same pixels drawn (so the random stream
    is the same) for the part weights, but no features are computed. For a change to the
    proposals that leaves the forests as they are; a model whose offsets were relearned
    this way is the model `train` gives with the same arguments."""
    motions = load_motions(motion_paths)
    rng = _tree_rng(options, 0)
    frames = training_frames(motions, options, rng)
    counts = np.zeros(PART_COUNT + 1, np.int64)
    for _ in range(min(options.frames, options.offset_frames)):
        fr = next(frames)
        rows, cols = sample_pixels(fr, options.pixels_per_frame, rng)
        counts += np.bincount(fr.part[rows, cols], minlength=PART_COUNT + 1)
    out = TrackerModel(model.forest, np.zeros(JOINT_COUNT), model.bandwidth, no_blend(),
                       part_weights(counts), model.meta, model.cut_forest)
    out.blend, out.push_m, out.pelvis_width_m = forest_offsets(out, motions, options)
    return out


@dataclass
class GrownTree:
    estimator: object               # the fitted scikit-learn DecisionTreeClassifier
    pixels: int
    render_s: float
    part_counts: np.ndarray | None  # tree 0's: its first frames' pixels per part


def grow_tree(motion_paths: Sequence[str | os.PathLike], options: TrainOptions, tree: int,
              progress: Callable[[str], None] | None = None, cut: bool = False) -> GrownTree:
    """Tree `tree` of the forest, grown on its own `options.frames` frames (as Shotton et
    al. gave every tree its own images); with cut, of the cut-off forest, on its own
    `options.cut_frames` frames of views cut off at the top. Tree 0's first frames' pixels
    also count the parts for `part_weights`."""
    from sklearn.tree import DecisionTreeClassifier

    say = progress or (lambda text: None)
    name = f"cut-off tree {tree}" if cut else f"tree {tree}"
    count = options.cut_frames if cut else options.frames
    started = time.perf_counter()
    motions = load_motions(motion_paths)
    rng = _tree_rng(options, tree, cut)
    pool = offset_pool(options)
    # one preallocated (pixels x pool) float32 table, filled frame by frame: concatenating
    # per-frame blocks would hold the whole table twice (millions of pixels x the pool)
    x = np.empty((count * options.pixels_per_frame, options.pool), np.float32)
    y = np.empty(len(x), np.int64)
    filled = 0
    counts = np.zeros(PART_COUNT + 1, np.int64) if tree == 0 and not cut else None
    frames = training_frames(motions, options, rng, cut=cut)
    for i in range(count):
        fr = next(frames)
        rows, cols = sample_pixels(fr, options.pixels_per_frame, rng)
        depth_m = person_depth(fr.depth_mm, fr.mask)
        x[filled:filled + len(rows)] = feature_matrix(depth_m, rows, cols, pool, fr.focal)
        y[filled:filled + len(rows)] = fr.part[rows, cols]
        filled += len(rows)
        if counts is not None and i < options.offset_frames:
            counts += np.bincount(fr.part[rows, cols], minlength=PART_COUNT + 1)
        if (i + 1) % 500 == 0:
            say(f"{name}: {i + 1}/{count} frames rendered "
                f"({time.perf_counter() - started:.0f} s)")
    x, y = x[:filled], y[:filled]
    render_s = time.perf_counter() - started
    say(f"{name}: growing on {len(y)} pixels x {options.pool} features")
    est = DecisionTreeClassifier(max_depth=options.depth, max_features=options.tried,
                                 min_samples_leaf=options.min_samples_leaf,
                                 random_state=int(np.random.default_rng(
                                     [options.seed, 5 if cut else 3, tree]).integers(2 ** 31)))
    est.fit(x, y)
    say(f"{name}: {est.tree_.node_count} nodes ({time.perf_counter() - started:.0f} s)")
    return GrownTree(est, int(len(y)), render_s, counts)


def _say_on_stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _trees_to_add(model: TrackerModel, motion_paths: Sequence[str | os.PathLike],
                  options: TrainOptions) -> tuple[int, int]:
    """The numbers of trees and of cut-off trees `model` has, after checking that it was
    trained on the same motions with the same options but fewer trees (so that its trees
    are the first of the forests these options grow)."""
    theirs = model.meta.get("options")
    if not isinstance(theirs, dict) or "trained_on" not in model.meta:
        raise InputError("the model to extend does not say how it was trained",
                         hint="extend only a model train-tracker wrote")
    names = [os.path.basename(os.fspath(p)) for p in motion_paths]
    if model.meta.get("trained_on") != names:
        raise InputError("the model to extend was trained on other motions ("
                         + ", ".join(model.meta.get("trained_on") or ["none recorded"]) + ")",
                         hint="give the motions it was trained on, in the same order")
    mine = _meta_options(options)
    cut_trees = model.cut_forest.trees if model.cut_forest is not None else 0
    # a model without cut-off trees (older ones do not record their options) takes any
    free = {"trees", "cut_trees"} | ({"cut_frames", "cut_width_m"} if cut_trees == 0 else set())
    differ = sorted(k for k in mine if k not in free and theirs.get(k) != mine[k])
    if differ:
        raise InputError("the model to extend was trained with other options ("
                         + ", ".join(f"{k} {theirs.get(k)}" for k in differ) + ")",
                         hint="give the options it was trained with to add trees to it")
    if model.forest.trees > options.trees or cut_trees > options.cut_trees or \
            (model.forest.trees, cut_trees) == (options.trees, options.cut_trees):
        raise InputError(f"the model to extend has {model.forest.trees} trees and "
                         f"{cut_trees} cut-off trees already",
                         hint="give --trees or --cut-trees more than that to add trees to it")
    return model.forest.trees, cut_trees


def _meta_options(options: TrainOptions) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(options).items()}


def train(motion_paths: Sequence[str | os.PathLike], options: TrainOptions = TrainOptions(),
          progress: Callable[[str], None] | None = None, jobs: int = 1,
          extend: TrackerModel | None = None) -> TrackerModel:
    """Grow `options.trees` trees and `options.cut_trees` cut-off trees, each on its own
    frames, `jobs` at a time (each job holds its tree's (pixels x pool) table in memory),
    and learn the proposals' offsets. With `extend`, a model these motions and options made
    with fewer trees, only the trees it lacks are grown and added to it: a tree depends only
    on the seed and its own number, so the result is the model growing them all in one run
    gives."""
    if importlib.util.find_spec("sklearn") is None:
        raise InputError("training needs scikit-learn, which is not installed",
                         hint="pip install scikit-learn (needed for training only)")
    started = time.perf_counter()
    motions = load_motions(motion_paths)        # bad motion files fail before any work
    first, first_cut = (0, 0) if extend is None else _trees_to_add(extend, motion_paths,
                                                                   options)
    work = [(k, False) for k in range(first, options.trees)] + \
        [(k, True) for k in range(first_cut, options.cut_trees)]
    if jobs <= 1:
        grown = [grow_tree(motion_paths, options, k, progress, cut) for k, cut in work]
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(min(jobs, len(work)),
                                 mp_context=multiprocessing.get_context("spawn")) as ex:
            # a worker cannot be handed the caller's function: it says its progress on stderr
            say = _say_on_stderr if progress else None
            futures = [ex.submit(grow_tree, motion_paths, options, k, say, cut)
                       for k, cut in work]
            grown = [f.result() for f in futures]
    took = time.perf_counter() - started
    meta = {
        "trained_on": [os.path.basename(os.fspath(p)) for p in motion_paths],
        "options": _meta_options(options),
        "pixels": sum(g.pixels for g in grown),
        "render_s": round(sum(g.render_s for g in grown), 1), "train_s": round(took, 1),
    }
    grown_main = [g for g, (_, is_cut) in zip(grown, work) if not is_cut]
    forest = _forest(grown_main, options)
    cut_forest = _forest([g for g, (_, is_cut) in zip(grown, work) if is_cut], options)
    if extend is None:
        weight = part_weights(grown_main[0].part_counts)
    else:
        weight = extend.part_weight
        forest = _joined(extend.forest, forest)
        cut_forest = _joined(extend.cut_forest, cut_forest)
        for key in ("pixels", "render_s", "train_s"):     # over both runs
            meta[key] = round(meta[key] + extend.meta.get(key, 0), 1)
    forest.meta = dict(meta, depth=forest.depth)
    # the offsets are learned on the forests as the model file will hold them
    model = TrackerModel(as_stored(forest), np.zeros(JOINT_COUNT), DEFAULT_BANDWIDTH.copy(),
                         no_blend(), weight, meta, as_stored(cut_forest))
    model.blend, model.push_m, model.pelvis_width_m = forest_offsets(model, motions, options)
    if progress:
        progress(f"done in {time.perf_counter() - started:.0f} s: {len(forest.feature)} nodes"
                 + (f" and {len(cut_forest.feature)} cut-off" if cut_forest else ""))
    return model


def _forest(grown: list[GrownTree], options: TrainOptions) -> Forest | None:
    if not grown:
        return None
    estimators = [g.estimator for g in grown]
    return forest_from_sklearn(estimators, [e.classes_ for e in estimators], PART_COUNT + 1,
                               offset_pool(options))


def _joined(first: Forest | None, then: Forest | None) -> Forest | None:
    if first is None or then is None:
        return first or then
    return concatenate([first, then])
