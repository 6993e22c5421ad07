"""The tracker's frame budget: the controller on its own, and the tracker under a real CPU
hog on its core (it keeps to the budget at a modest cost in accuracy, and recovers once the
hog is gone), and `track --budget-ms`."""

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from kiosk_mocap.body.motion import Motion
from kiosk_mocap.body.stage import StageOptions, build_sequence
from kiosk_mocap.cli import main
from kiosk_mocap.tracking.budget import FULL_SEEDS, MIN_POINTS, MIN_SEEDS, FrameBudget
from kiosk_mocap.tracking.model import TrackerModel
from kiosk_mocap.tracking.tracker import Tracker
from realdata import DATA

WALK = DATA / "cmu" / "cmu_08_02.bvh"


def test_the_budget_gives_up_pixels_then_seeds_and_takes_them_back():
    b = FrameBudget(20, 1200)
    assert b.work() == (1200, FULL_SEEDS)
    b.after(0.030)                                # one frame 1.5 times over: a third less
    points, seeds = b.work()
    assert 700 < points < 900 and seeds == FULL_SEEDS
    steps = [b.work() for _ in range(40) if b.after(0.045) is None]
    assert steps[-1] == (MIN_POINTS, MIN_SEEDS)          # the least work it leaves
    assert all(p1 >= p2 and s1 >= s2 for (p1, s1), (p2, s2) in zip(steps, steps[1:]))
    b.after(0.019)                                # just under: held where it is
    assert b.work() == (MIN_POINTS, MIN_SEEDS)
    for _ in range(60):
        b.after(0.010)                            # well under: back up, slowly
    assert b.work() == (1200, FULL_SEEDS)
    assert b.over == 41
    for bad in (0, -5, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            FrameBudget(bad, 1200)


def within_10cm(frames, truth) -> float:
    pos = np.array([f.positions for f in frames])
    err = np.linalg.norm(pos - truth, axis=2)
    return float(np.mean(np.nan_to_num(err, nan=1.0) < 0.10))


def track(tracker, frames):
    times, out = [], []
    for f in frames:
        t = time.perf_counter()
        out.append(tracker.update(f.mm))
        times.append(time.perf_counter() - t)
    return np.array(times), out


def test_under_a_cpu_hog_the_budget_keeps_up_and_recovers():
    model = TrackerModel.load()
    seq = build_sequence(Motion.load(WALK), StageOptions(distance=2.5, body=3, seed=1))
    frames = [seq.frame(k) for k in range(50)]
    truth = np.array([f.joints[0] for f in frames[10:]])
    saved = os.sched_getaffinity(0)
    cpu = min(saved)
    os.sched_setaffinity(0, {cpu})
    hogs = []
    try:
        # the full tracker on a quiet core: its time and its accuracy
        full = Tracker(seq.camera.intrinsics, model)
        track(full, frames[:10])
        quiet_s, quiet = track(full, frames[10:])
        # (its lower quartile: the machine's other work makes some frames slower, none faster)
        budget_ms = 2.0 * float(np.percentile(quiet_s, 25)) * 1e3
        tracker = Tracker(seq.camera.intrinsics, model, budget_ms=budget_ms)
        # (a new tracker's first frames, the room being learned, may cost it some work)
        track(tracker, frames)
        # three processes spinning on the same core: the tracker gets about a quarter of it,
        # its frames take twice the budget or more even if the quiet ones were slowed down
        hogs = [subprocess.Popen([sys.executable, "-c", "import os\nos.sched_setaffinity(0, "
                                  f"{{{cpu}}})\nwhile True: pass"]) for _ in range(3)]
        time.sleep(0.2)
        _, loaded = track(tracker, frames[10:])
        points = tracker.max_points
        stop(hogs)
        # it gave up work (how fast that keeps it is bench/tracker.py --hog's to measure: times
        # asserted here failed on quiet CI runs now and then)
        assert points < tracker.budget.full_points and tracker.budget.over > 0
        # accuracy: lower, not lost (0.86 -> 0.68-0.71 of joints within 10 cm, seen so far)
        a_full, a_loaded = within_10cm(quiet, truth), within_10cm(loaded, truth)
        assert a_full - 0.25 <= a_loaded
        # and back to the full work once the core is free again: frames well under the budget
        # give work back a little at a time, and the machine's other work may still cost it a
        # frame's worth now and then, so it is given up to 300 frames (10 s of sensor time)
        back_and_forth = frames[10:] + frames[:10:-1]
        for k in range(300):
            tracker.update(back_and_forth[k % len(back_and_forth)].mm)
            if tracker.max_points >= 0.9 * tracker.budget.full_points:
                break
        assert tracker.max_points >= 0.9 * tracker.budget.full_points
    finally:
        stop(hogs)
        os.sched_setaffinity(0, saved)


def stop(processes):
    for p in processes:
        p.kill()
        p.wait()
    processes.clear()


def test_track_with_a_budget_reports_what_it_gave_up(recording, tmp_path, capsys):
    out = tmp_path / "take.xml"
    assert main(["track", str(recording), "-o", str(out), "--budget-ms", "0.5"]) == 0
    said = capsys.readouterr().out
    assert out.exists() and "budget 0.5 ms: 45 of 45 frames ran over it" in said
    assert "frames tracked with fewer pixels or seeds" in said


@pytest.mark.parametrize("value", ["-1", "nan", "5000"])
def test_track_refuses_a_budget_it_cannot_keep(recording, tmp_path, capsys, value):
    out = tmp_path / "take.xml"
    assert main(["track", str(recording), "-o", str(out), "--budget-ms", value]) == 2
    assert "--budget-ms" in capsys.readouterr().err and not out.exists()
