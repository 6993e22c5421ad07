"""kiosk-mocap train-tracker: train the body-part forest of the skeleton tracker.

Renders training frames with the synthetic performer from the given motions (random bodies,
sensor placements, headings within +-80 degrees or --heading, Kinect noise on most frames),
samples pixels of each frame, and grows each tree of a randomized decision forest on its own
frames (scikit-learn, needed for training only); writes it as a numpy model file that
`kiosk-mocap track --model` reads. The same motions, options and seed give the same model,
however many --jobs grow it. A tree depends only on the seed and its number, so a forest may
be grown in stages: --extend MODEL adds to a model trained with the same motions and options
the trees up to --trees (and --cut-trees), which gives the model one run with them would.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..errors import InputError
from .arguments import positive_number, whole_number


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="train the skeleton tracker's body-part forest on synthetic depth",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--motions", nargs="+", required=True, metavar="FILE",
                   help="BVH files or Kinect XML takes to render training frames from")
    p.add_argument("-o", "--output", required=True, metavar="MODEL",
                   help="the model file to write (.npz)")
    p.add_argument("--frames", type=whole_number(1, 10 ** 6), default=1200, metavar="N",
                   help="training frames to render for each tree: every tree grows on its "
                        "own frames (1200)")
    p.add_argument("--pixels", type=whole_number(10, 100000), default=300, metavar="N",
                   help="pixels sampled per frame (300)")
    p.add_argument("--trees", type=whole_number(1, 64), default=3, metavar="N",
                   help="trees in the forest (3)")
    p.add_argument("--depth", type=whole_number(1, 40), default=20, metavar="N",
                   help="maximum tree depth (20)")
    p.add_argument("--pool", type=whole_number(2, 20000), default=600, metavar="N",
                   help="random offset pairs the trees choose their features from (600)")
    p.add_argument("--tried", type=whole_number(1, 20000), default=40, metavar="N",
                   help="features of the pool tried at each node (40)")
    p.add_argument("--heading", type=whole_number(0, 180), default=80, metavar="DEG",
                   help="the performer's heading drawn within +-DEG of facing the sensor (80)")
    p.add_argument("--seed", type=whole_number(0, 2 ** 31 - 1), default=0, metavar="S",
                   help="seed for everything random in training (0)")
    p.add_argument("--jobs", type=whole_number(1, 64), default=1, metavar="N",
                   help="trees grown at once, one process each; each holds its tree's "
                        "frames x pixels x pool float32 table in memory (1)")
    p.add_argument("--cut-trees", type=whole_number(0, 64), default=0, metavar="N",
                   help="trees of a second forest, grown on views the top of the image cuts "
                        "a head or more off (a level sensor, a tall person near it); the "
                        "tracker adds it to the forest in such frames (0)")
    p.add_argument("--cut-frames", type=whole_number(1, 10 ** 6), default=1200, metavar="N",
                   help="training frames to render for each cut-off tree (1200)")
    p.add_argument("--cut-width", type=positive_number, default=0.10, metavar="M",
                   help="a view is cut off where the image's first row crosses the performer "
                        "at least M metres wide (0.10: a head; a raised hand is narrower)")
    p.add_argument("--extend", metavar="MODEL",
                   help="add trees to MODEL, trained with the same motions and options but "
                        "fewer --trees: only the trees it lacks are grown")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def run(args: argparse.Namespace) -> int:
    from ..tracking.training import TrainOptions, train
    out = Path(args.output)
    if out.is_dir():
        raise InputError("is a folder; give the model file name", out)
    if not out.resolve().parent.is_dir():
        raise InputError(f"the folder {out.resolve().parent} does not exist", out)
    for m in args.motions:
        if not Path(m).is_file():
            raise InputError("no such motion file", m)
    options = TrainOptions(frames=args.frames, pixels_per_frame=args.pixels, trees=args.trees,
                           depth=args.depth, pool=args.pool, tried=min(args.tried, args.pool),
                           heading_deg=float(args.heading), seed=args.seed,
                           cut_trees=args.cut_trees, cut_frames=args.cut_frames,
                           cut_width_m=args.cut_width)
    from ..tracking.model import TrackerModel
    extend = TrackerModel.load(args.extend) if args.extend else None
    say = None if args.quiet else (lambda t: print(t, file=sys.stderr, flush=True))
    started = time.perf_counter()
    model = train(args.motions, options, progress=say, jobs=args.jobs, extend=extend)
    model.save(out)
    cut = model.cut_forest
    print(f"wrote {out}: {model.forest.trees} trees, {len(model.forest.feature)} nodes"
          + (f", {cut.trees} cut-off trees, {len(cut.feature)} nodes" if cut else "")
          + f", {out.stat().st_size / 1e6:.1f} MB, trained in "
          f"{time.perf_counter() - started:.0f} s")
    return 0
