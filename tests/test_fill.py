import json

import numpy as np
import pytest

from kiosk_mocap.cli import main
from kiosk_mocap.convert import convert_take
from kiosk_mocap.errors import InputError
from kiosk_mocap.formats.kinect_xml import read_take, write_take
from kiosk_mocap.formats.msrc12 import read_msrc12
from kiosk_mocap.motion.fill import METHODS, blank_and_fill_errors, fill_gaps, find_gaps
from kiosk_mocap.skeleton import JOINT_INDEX, Take, TrackingState

from synthetic import rigid_take
from realdata import DATA, full_set

J = JOINT_INDEX
T, I, N = TrackingState.TRACKED, TrackingState.INFERRED, TrackingState.NOT_TRACKED


def one_joint(values, states, fps=10.0):
    """A take where only HandLeft's x moves; every other joint Tracked at 0."""
    n = len(values)
    positions = np.zeros((n, 20, 3))
    positions[:, J["HandLeft"], 0] = values
    st = np.full((n, 20), T, dtype=np.uint8)
    st[:, J["HandLeft"]] = states
    return np.arange(n) / fps, positions, st


def test_linear_and_nearest_by_hand_and_notracked_values_are_never_read():
    # 10 fps: the gap (frames 2-4) lasts from 0.2 s to 0.5 s, 0.3 s.
    times, p, st = one_joint([0, 1, 1e6, np.nan, -7, 4, 4], [T, T, N, N, N, T, T])
    lin = fill_gaps(times, p, st, "linear", max_gap=0.3)
    np.testing.assert_allclose(lin.positions[:, J["HandLeft"], 0], [0, 1, 1.75, 2.5, 3.25, 4, 4])
    assert list(lin.states[:, J["HandLeft"]]) == [T, T, I, I, I, T, T]
    near = fill_gaps(times, p, st, "nearest", max_gap=0.3)
    # Frame 3 is as far from 1 as from 5: the earlier wins.
    np.testing.assert_allclose(near.positions[:, J["HandLeft"], 0], [0, 1, 1, 1, 4, 4, 4])
    assert lin.filled_samples == 3 and np.isnan(p[3, J["HandLeft"], 0])   # inputs untouched


def test_longer_gaps_and_gaps_at_the_ends_stay_not_tracked():
    times, p, st = one_joint([5, 0, 1, 9, 9, 9, 2, 3, 8], [N, T, T, N, N, N, T, T, N])
    result = fill_gaps(times, p, st, "linear", max_gap=0.25)
    assert list(result.states[:, J["HandLeft"]]) == [N, T, T, N, N, N, T, T, N]
    assert result.too_long == 1 and result.at_ends == 2 and result.filled_samples == 0
    gaps = find_gaps(times, st)
    np.testing.assert_allclose(gaps.duration, [0.1, 0.3, 0.0])
    assert fill_gaps(times, p, st, "linear", max_gap=0.3).filled_samples == 3


def test_include_inferred_treats_inferred_as_gaps_and_only_tracked_as_data():
    times, p, st = one_joint([0, 1, 50, 3, 4], [T, T, I, T, T])
    plain = fill_gaps(times, p, st, "linear")
    assert plain.filled_samples == 0 and plain.positions[2, J["HandLeft"], 0] == 50
    inferred = fill_gaps(times, p, st, "linear", include_inferred=True)
    assert inferred.positions[2, J["HandLeft"], 0] == pytest.approx(2.0)


def test_every_method_but_nearest_reproduces_a_line_and_spline_follows_a_curve():
    times = np.arange(30) / 30.0
    line = 0.3 + 2.0 * times
    states = np.full(30, T, dtype=np.uint8)
    states[10:19] = N
    _, p, st = one_joint(line, states, fps=30.0)
    for method in ("spline", "pchip", "linear"):
        out = fill_gaps(times, p, st, method).positions[10:19, J["HandLeft"], 0]
        np.testing.assert_allclose(out, line[10:19], atol=1e-12)
    # A smooth curve: the spline beats the straight line (ground truth known).
    curve = np.sin(3 * times)
    _, p, st = one_joint(curve, states, fps=30.0)
    err = {m: np.abs(fill_gaps(times, p, st, m).positions[10:19, J["HandLeft"], 0] - curve[10:19]).max()
           for m in METHODS}
    # The sine over a 0.3 s gap: the chord misses its bulge, the Hermite follows it.
    assert err["spline"] < err["linear"] / 3 and err["linear"] < err["nearest"]
    assert err["pchip"] < err["linear"]


def test_fill_error_on_real_kinect_takes(capsys):
    """The issue's figure: blank 0.3 s of a Tracked joint, fill, compare with what was there."""
    errors = {m: [] for m in METHODS}
    files = sorted(full_set("msrc12").glob("*.csv"))
    assert len(files) >= 4
    for path in files:
        take = read_msrc12(path)
        for m, e in blank_and_fill_errors(take.times, take.positions, take.states, blanks=12,
                                          seed=3).items():
            errors[m].extend(e)
    mean_cm = {m: 100 * float(np.mean(v)) for m, v in errors.items()}
    with capsys.disabled():
        print(f"\nfill error, 0.3 s blanks of Tracked joints, {len(errors['spline'])} blanks over "
              f"{len(files)} MSRC-12 takes (mean cm): "
              + ", ".join(f"{m} {v:.2f}" for m, v in mean_cm.items()))
    assert mean_cm["spline"] < 3.0
    assert mean_cm["spline"] < mean_cm["nearest"] and mean_cm["linear"] < mean_cm["nearest"]


def test_fill_command_writes_inferred_samples_and_records_them(tmp_path):
    take = read_msrc12(DATA / "msrc12" / "P2_1_4_p07.csv")   # has NotTracked frames
    take.states[100:106, J["HandRight"]] = N
    take.positions[100:106, J["HandRight"]] = 0.0
    src = tmp_path / "take.xml"
    write_take(take, src)
    out = tmp_path / "filled.xml"
    assert main(["fill", str(src), "-o", str(out), "--method", "linear"]) == 0
    filled = read_take(out)
    assert (filled.states[100:106, J["HandRight"]] == I).all()
    hand = filled.positions[99:107, J["HandRight"]]
    np.testing.assert_allclose(hand[1:-1], hand[0] + (np.arange(1, 7) / 7)[:, None] * (hand[-1] - hand[0]),
                               atol=2e-3)   # times jitter around 30 Hz; float32 in the XML
    record = json.loads(out.with_suffix(".json").read_text())["meta"]["filled"]
    assert record["method"] == "linear" and record["samples_filled"] >= 6
    assert main(["fill", str(src), "-o", str(out)]) == 2        # exists, no --force


@pytest.mark.parametrize("states", ["empty", "all-not-tracked"])
def test_bad_takes_are_refused_with_no_output(tmp_path, states, capsys):
    take, _ = rigid_take(frames=5)
    if states == "all-not-tracked":
        take.states[:] = N
        src = tmp_path / "bad.xml"
        write_take(take, src)
    else:
        src = tmp_path / "bad.xml"
        src.write_text('<?xml version="1.0"?>\n<ArrayOfSkeletonFrameHistory xmlns:xsi="http://www.w3.org/2001/'
                       'XMLSchema-instance" xmlns:xsd="http://www.w3.org/2001/XMLSchema">\n'
                       '</ArrayOfSkeletonFrameHistory>\n')
    out = tmp_path / "out.xml"
    assert main(["fill", str(src), "-o", str(out)]) == 2
    assert not out.exists()
    assert "kiosk-mocap fill:" in capsys.readouterr().err


def test_convert_can_fill_gaps_first(tmp_path):
    take, _ = rigid_take(frames=90, seed=4, hinges=True)
    truth = take.positions.copy()
    take.states[30:36, J["WristLeft"]] = N
    take.positions[30:36, J["WristLeft"]] = 0.0
    report = convert_take(Take(take.times, take.positions.copy(), take.states.copy()), tmp_path / "a.bvh",
                          fill="spline", max_gap=0.5)
    assert report.gap_fill["samples_filled"] == 6 and report.filled_joint_frames == 0
    plain = convert_take(Take(take.times, take.positions.copy(), take.states.copy()), tmp_path / "b.bvh")
    assert plain.gap_fill is None and plain.filled_joint_frames == 6
    with pytest.raises(InputError):
        convert_take(take, tmp_path / "c.bvh", fill="cubic")
    assert not (tmp_path / "c.bvh").exists()
    # The command line: --fill and --max-gap reach the converter.
    src = tmp_path / "gappy.xml"
    write_take(Take(take.times, take.positions, take.states), src)
    assert main(["convert", str(src), "-o", str(tmp_path / "d.bvh"), "--fill", "pchip", "--json"]) == 0
    assert truth.shape == take.positions.shape
