"""The issue's measured figures: joining pairs of real Kinect takes (MSRC-12)."""

import numpy as np
import pytest

from bvh_check import kinect_joints_from_bvh
from kiosk_mocap.convert import convert_take
from kiosk_mocap.formats.msrc12 import read_msrc12
from kiosk_mocap.motion.quality import measure
from kiosk_mocap.motion.rest_pose import bone_length_samples
from kiosk_mocap.motion.transition import METHODS, join_takes
from realdata import full_set

MARGIN = 1.1          # "a small margin" over the real frames' 95th percentile


def takes():
    return [read_msrc12(p) for p in sorted(full_set("msrc12").glob("*.csv"))]


def pair_figures():
    """Per method and pair: (how far a bone leaves the range of its two seam lengths (m), the
    velocity change entering and leaving the transition (m/s, frame to frame across the seam,
    mean over joints), the real frames' 95th percentile of it)."""
    real = takes()
    pairs = [(i, (i + 1) % len(real)) for i in range(len(real))]
    figures = {m: [] for m in METHODS}
    for a, b in pairs:
        for method in METHODS:
            joined = join_takes([real[a], real[b]], method=method).take
            q = measure(joined)
            made_up = next(r for r in joined.meta["ranges"] if r["kind"] == "synthetic")
            lengths = bone_length_samples(joined.positions)
            seams = lengths[[made_up["first"] - 1, made_up["last"] + 1]]
            inside = lengths[made_up["first"]:made_up["last"] + 1]
            outside = np.maximum(seams.min(axis=0) - inside, inside - seams.max(axis=0)).max()
            changes = [s["velocity_change_mean_ms"] for s in q["seams"]]
            figures[method].append((outside, *changes, q["real_velocity_change_p95_ms"]))
    return pairs, {m: np.array(v, dtype=float) for m, v in figures.items()}


@pytest.fixture(scope="module")
def figures():
    return pair_figures()


def test_measured_figures_on_real_pairs(figures, capsys):
    pairs, fig = figures
    with capsys.disabled():
        print(f"\njoining {len(pairs)} pairs of MSRC-12 takes (each take with the next), default "
              f"transition length (auto); velocity change frame to frame across the seam, m/s, "
              f"mean over joints:")
        print(f"{'method':<8} {'entering (mean / max)':>22} {'leaving (mean / max)':>22} "
              f"{'seams over real p95':>20}")
        for method, v in fig.items():
            over = int((v[:, 1:3].max(axis=1) > v[:, 3]).sum())
            print(f"{method:<8} {v[:, 1].mean():>12.2f} / {v[:, 1].max():<7.2f} "
                  f"{v[:, 2].mean():>12.2f} / {v[:, 2].max():<7.2f} {over:>12} of {len(pairs)}")
        print(f"real frames' 95th percentile: {fig['linear'][:, 3].min():.2f}-{fig['linear'][:, 3].max():.2f}")
    for method in ("slerp", "spline"):
        v = fig[method]
        # each bone's length stays between its lengths at the two seams (float32 in takes)
        assert v[:, 0].max() < 1e-3
        # no pop: no seam changes velocity more than the real frames around it do
        assert (v[:, 1:3].max(axis=1) <= MARGIN * v[:, 3]).all(), v
    # the spline's worse seam is never worse than linear's
    assert (fig["spline"][:, 1:3].max(axis=1) <= fig["linear"][:, 1:3].max(axis=1)).all()
    assert fig["linear"][:, 0].max() > 1e-3       # positions blended: bones do leave the range


@pytest.mark.parametrize("method", ["slerp", "spline"])
def test_a_joined_take_converts_to_bvh_without_a_pop(method, tmp_path):
    real = takes()
    joined = join_takes([real[0], real[1]], method=method).take
    report = convert_take(joined, tmp_path / "joined.bvh", units="m")
    joints, bvh = kinect_joints_from_bvh(tmp_path / "joined.bvh")
    dt = bvh.frame_time
    change = np.linalg.norm(joints[2:] - 2 * joints[1:-1] + joints[:-2], axis=-1).mean(axis=1) / dt
    # the BVH frames whose velocity change spans a seam (the converter resamples to its own
    # frame rate): change[i] is at BVH frame i + 1 and uses frames i to i + 2
    times = np.arange(len(joints)) * dt + joined.times[0]
    near = np.zeros(len(change), dtype=bool)
    for r in joined.meta["ranges"][1:]:
        before, after = joined.times[r["first"] - 1], joined.times[r["first"]]
        near |= (times[:-2] <= after) & (times[2:] >= before)
    assert report.frames_out == len(joints) and near.any()
    assert change[near].max() <= MARGIN * np.percentile(change[~near], 95)
