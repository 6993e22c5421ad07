"""Skeleton tracker speed: the compiled forest walk, mean shift, segmentation passes and the
glue between the stages (`tracking/fused.py`) against the numpy implementation they
replace, on the same frames in the same run, one core.

    python bench/tracker.py [--frames 90] [--width 640] [--model M] [--body S] [--distance M]
                            [--budget-ms N] [--hog]

A validation walk (cmu_08_02, never trained on) rendered with Kinect noise, 2.5 m away (body
seed 3, 1.49 m tall), the empty room first so the segmentation learns its background. Two
trackers see every frame, one after the other: the tracker as it runs (`Tracker`) and the
reference (`Tracker(reference=True)`: the numpy forest walk, mean shift and segmentation
passes, the implementation before the compiled ones). Both are timed per frame (the whole
update: segmentation, forest, prior, proposals, fit, filter), with the stages inside and
the rest; the joints they give are compared. The process is pinned to one core, with one
thread for numpy's BLAS and numba. The issue's target: a median of at most 8 ms per frame.
A pure-Python loop is timed before and after: this machine's speed moves 2.5x within
minutes, and the milliseconds are to be read with it (the ratio holds).

--budget-ms N: then a third run, the tracker with that budget (`Tracker(budget_ms=N)`);
with --hog, while another process spins on the same core (the tracker gets about half of
it): the budget's frame times, the work it left, and its joints against the full tracker's.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(var, "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from kiosk_mocap.body.motion import Motion  # noqa: E402
from kiosk_mocap.body.noise import sense  # noqa: E402
from kiosk_mocap.body.scene import render_people  # noqa: E402
from kiosk_mocap.body.stage import StageOptions, build_sequence  # noqa: E402
from kiosk_mocap.tracking import proposals as proposals_mod  # noqa: E402
from kiosk_mocap.tracking import tracker as tracker_mod  # noqa: E402
from kiosk_mocap.tracking.model import TrackerModel  # noqa: E402

CLIP = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "cmu" / "cmu_08_02.bvh"
TARGET_MS = 8.0


class Stages:
    """Per-stage times of one tracker: its classify (pixels + forest), proposals (mean shift
    and what comes with it) and fit, wrapped on the instance."""

    def __init__(self, tracker):
        self.times: dict[str, list[float]] = {"segmentation": [], "forest": [],
                                              "proposals": [], "fit": []}
        self._wrap(tracker.segmenter, "update", "segmentation")
        self._wrap(tracker, "classify", "forest")
        self._wrap(tracker.fit, "update", "fit")
        tracker.stages = self

    def _wrap(self, obj, name, stage):
        fn = getattr(obj, name)

        def timed(*a, **k):
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.times[stage].append(time.perf_counter() - t)
        setattr(obj, name, timed)


def time_proposals():
    """`propose` timed into the calling tracker's Stages (both trackers share the module)."""
    real = proposals_mod.propose
    current: list = [None]

    def timed(*a, **k):
        t = time.perf_counter()
        try:
            return real(*a, **k)
        finally:
            current[0].times["proposals"].append(time.perf_counter() - t)
    tracker_mod.propose = timed
    return current


def ms(values) -> str:
    v = np.asarray(values) * 1e3
    return (f"median {np.median(v):.2f} ms, p90 {np.percentile(v, 90):.2f}, "
            f"p99 {np.percentile(v, 99):.2f}")


def run(tracker, frames, current, stages, cpu=None) -> tuple[list[float], list]:
    """Each frame's update: wall-clock times and the results; with `cpu` (a list), the
    update's CPU time appended to it too."""
    times, out = [], []
    for f in frames:
        current[0] = stages
        t, c = time.perf_counter(), time.thread_time()
        out.append(tracker.update(f))
        times.append(time.perf_counter() - t)
        if cpu is not None:
            cpu.append(time.thread_time() - c)
    return times, out


def joints(frames) -> tuple[np.ndarray, np.ndarray]:
    return np.array([f.positions for f in frames]), np.array([f.states for f in frames])


def python_loop_s() -> float:
    """Seconds for 10 million additions in pure Python: how fast the machine is right now
    (on these machines it moves 2.5x within minutes with nothing else running), to read a
    run's milliseconds by."""
    t, total = time.perf_counter(), 0
    for i in range(10_000_000):
        total += i
    return time.perf_counter() - t


def hog(cpu: int) -> subprocess.Popen:
    """A process spinning on `cpu`, at the tracker's priority."""
    return subprocess.Popen([sys.executable, "-c", "import os\nos.sched_setaffinity(0, {%d})\n"
                             "while True: pass" % cpu])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--width", type=int, choices=(320, 640), default=640)
    ap.add_argument("--model", default=None)
    ap.add_argument("--body", type=int, default=3, help="body seed (3)")
    ap.add_argument("--distance", type=float, default=2.5, help="metres (2.5)")
    ap.add_argument("--budget-ms", type=float, default=0.0,
                    help="also run the tracker with this budget per frame")
    ap.add_argument("--hog", action="store_true",
                    help="run the budget with another process busy on the same core")
    args = ap.parse_args()
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    model = TrackerModel.load(args.model)
    seq = build_sequence(Motion.load(CLIP), StageOptions(distance=args.distance, body=args.body,
                                                         seed=1, width=args.width))
    empty = render_people(seq.background, [])
    lead = [sense(empty.depth, empty.cos, seq.camera, seq.model, seq.noise, seq.rng).mm
            for _ in range(15)]
    n = min(args.frames, seq.frame_count)
    frames = [seq.frame(k).mm for k in range(n)]
    t = time.perf_counter()
    fast = tracker_mod.Tracker(seq.camera.intrinsics, model)
    ready = time.perf_counter() - t
    ref = tracker_mod.Tracker(seq.camera.intrinsics, model, reference=True)
    current = time_proposals()
    fs, rs = Stages(fast), Stages(ref)
    for f in lead:
        run(fast, [f], current, fs)
        run(ref, [f], current, rs)
    for s in (fs, rs):
        for v in s.times.values():
            v.clear()
    loop_before = python_loop_s()
    ft, rt, fo, ro, fc, rc = [], [], [], [], [], []
    for f in frames:                 # frame by frame, so that the machine's moments hit both
        a, b = run(fast, [f], current, fs, fc)
        ft += a
        fo += b
        a, b = run(ref, [f], current, rs, rc)
        rt += a
        ro += b
    loop_after = python_loop_s()
    med = statistics.median
    fm, rm = med(ft), med(rt)
    print(f"tracker {args.width}x{args.width * 3 // 4} (tracked at 320x240), {n} frames, one core "
          f"(cpu {cpu}), load {os.getloadavg()[0]:.2f}, the machine's speed: 10 million "
          f"Python additions in {loop_before:.2f} s before, {loop_after:.2f} s after:")
    print(f"  compiled (Tracker)        {ms(ft)}")
    print(f"  reference (numpy, before) {ms(rt)}")
    print(f"  ratio {rm / fm:.2f}x faster (medians); target <= {TARGET_MS:g} ms: "
          f"{'met' if fm * 1e3 <= TARGET_MS else 'NOT met'}")
    # on a busy machine the wall clock also counts the time other processes had the core
    print(f"  CPU time per frame (the process's own, which a busy machine does not add to): "
          f"compiled median {med(fc) * 1e3:.2f} ms, reference {med(rc) * 1e3:.2f} ms, "
          f"ratio {med(rc) / med(fc):.2f}x")
    for name, s, total in (("compiled", fs, fm), ("reference", rs, rm)):
        stages = {k: med(v) for k, v in s.times.items() if v}
        rest = total - sum(stages.values())
        print(f"  inside, {name:9s} (median per frame): " + ", ".join(
            f"{k} {v * 1e3:.2f} ms" for k, v in stages.items())
            + f"; the rest (prior, sides, filter, glue) {rest * 1e3:.2f} ms")
    pa, sa = joints(fo)
    pb, sb = joints(ro)
    same = np.isnan(pa) == np.isnan(pb)
    print(f"  joints: states identical {np.array_equal(sa, sb)}, positions within "
          f"{np.nanmax(np.abs(pa - pb)) if np.isfinite(pa).any() else 0:.1e} m "
          f"(nan in the same places: {same.all()}); pixels classified {fo[-1].pixels} in the "
          f"last frame; made ready (walk tables, compiled code) in {ready:.2f} s")
    if args.budget_ms > 0:
        budget_run(args, seq, model, lead, frames, pa, cpu)


def budget_run(args, seq, model, lead, frames, full, cpu) -> None:
    tracker = tracker_mod.Tracker(seq.camera.intrinsics, model, budget_ms=args.budget_ms)
    for f in lead:
        tracker.update(f)
    spinner = hog(cpu) if args.hog else None
    try:
        times, points, seeds, out = [], [], [], []
        for f in frames:
            points.append(tracker.max_points)
            seeds.append(tracker.seeds)
            t = time.perf_counter()
            out.append(tracker.update(f))
            times.append(time.perf_counter() - t)
    finally:
        if spinner is not None:
            spinner.kill()
            spinner.wait()
    pos, _ = joints(out)
    both = np.isfinite(pos).all(-1) & np.isfinite(full).all(-1)
    err = np.linalg.norm(pos - full, axis=-1)[both]
    print(f"  budget {args.budget_ms:g} ms{' with a process spinning on the same core' if spinner else ''}: "
          f"{ms(times)}; over the budget in {sum(t * 1e3 > args.budget_ms for t in times)} of "
          f"{len(times)} frames; pixels {min(points)}-{max(points)} (median "
          f"{int(np.median(points))}), seeds {min(seeds)}-{max(seeds)}; joints within 2 cm of "
          f"the full tracker's {np.mean(err < 0.02):.2f}, median {np.median(err) * 100:.1f} cm")


if __name__ == "__main__":
    main()
