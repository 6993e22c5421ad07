"""MSRC-12 skeleton CSV import, on all 12 real recordings and on generated files."""

from __future__ import annotations

import numpy as np
import pytest

from kiosk_mocap.errors import InputError
from kiosk_mocap.formats import msrc12
from kiosk_mocap.skeleton import JOINT_INDEX, TrackingState
from realdata import DATA, full_set

MSRC = DATA / "msrc12"
J = JOINT_INDEX

# Rows in each file, and the all-zero rows at its start (counted with awk on the files).
ROWS = {
    "P1_1_3A_p06": (940, 20), "P1_2_10_p16": (1432, 20), "P1_2_2_p04": (1880, 20),
    "P1_2_5A_p08": (884, 20), "P2_1_12_p18": (1519, 20), "P2_1_4_p07": (1365, 25),
    "P2_2_6A_p09": (1463, 20), "P3_1_7A_p10": (998, 20), "P3_1_8A_p14": (1317, 20),
    "P3_2_11A_p17": (1291, 20), "P3_2_1A_p02": (2931, 20), "P3_2_9_p15": (1045, 20),
}


@pytest.fixture(scope="module")
def takes():
    return {path.stem: msrc12.read_msrc12(path) for path in sorted(full_set("msrc12").glob("*.csv"))}


def test_all_twelve_recordings(takes):
    assert sorted(takes) == sorted(ROWS)
    for name, take in takes.items():
        rows, leading = ROWS[name]
        assert len(take) == rows - leading, name
        assert take.meta["leading_empty_frames_dropped"] == leading
        assert take.meta["source"] == name + ".csv" and take.meta["importer"] == "msrc12"
        assert take.times[0] == 0.0 and np.all(np.diff(take.times) > 0)
        assert 29.0 < 1.0 / np.median(np.diff(take.times)) < 31.0, name
        assert 29.0 < take.meta["fps"] < 31.0
        assert (take.states[0] == TrackingState.TRACKED).all(), name     # no leading empty frame


def test_times_are_the_microsecond_column_from_the_first_skeleton(takes):
    raw = np.loadtxt(MSRC / "P1_1_3A_p06.csv")
    take = takes["P1_1_3A_p06"]
    np.testing.assert_allclose(take.times, (raw[20:, 0] - raw[20, 0]) / 1e6, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(take.positions, raw[20:, 1:].reshape(-1, 20, 4)[:, :, :3])


def test_empty_frames_in_the_middle_are_not_tracked(takes):
    take = takes["P2_1_4_p07"]
    empty = (take.states == TrackingState.NOT_TRACKED).all(axis=1)
    assert empty.sum() == take.meta["empty_frames"] == 11
    assert (take.positions[empty] == 0).all()
    assert (take.states[~empty] == TrackingState.TRACKED).all()
    for other in set(takes) - {"P2_1_4_p07"}:
        assert takes[other].meta["empty_frames"] == 0


def test_real_bodies_are_plausible(takes):
    for name, take in takes.items():
        tracked = (take.states == TrackingState.TRACKED).all(axis=1)
        p = take.positions[tracked]
        torso = np.median(np.linalg.norm(p[:, J["Head"]] - p[:, J["HipCenter"]], axis=1))
        assert 0.4 < torso < 0.8, name
        # In front of the sensor, within its range, head above the hips.
        assert 1.0 < np.median(p[:, J["HipCenter"], 2]) < 4.0, name
        assert (np.median(p[:, J["Head"], 1]) > np.median(p[:, J["HipCenter"], 1])), name
        # The people face the sensor: their left hip is at negative camera x.
        assert np.median(p[:, J["HipLeft"], 0] - p[:, J["HipRight"], 0]) < -0.1, name


def _row(time_us: float, joints: np.ndarray, w: float = 1.0) -> str:
    cells = np.concatenate([joints, np.full((20, 1), w)], axis=1).ravel()
    return " ".join([f"{time_us:.0f}"] + [f"{v:g}" for v in cells])


def _joints(seed: int) -> np.ndarray:
    joints = np.random.default_rng(seed).uniform(-1, 1, size=(20, 3)).round(4)
    joints[:, 2] += 2.5
    return joints


def test_generated_file_by_hand(tmp_path):
    zeros = np.zeros((20, 3))
    a, b = _joints(1), _joints(2)
    b_missing_hand = b.copy()
    b_missing_hand[J["HandLeft"]] = 0
    # w is ignored, whatever it holds.
    lines = [_row(1000, zeros), _row(34000, zeros), _row(67000, a, w=7), _row(100000, zeros),
             _row(134500, b_missing_hand, w=0)]
    path = tmp_path / "gesture.csv"
    path.write_text("\n".join(lines) + "\n\n")
    take = msrc12.read_msrc12(path)
    np.testing.assert_allclose(take.times, [0.0, 0.033, 0.0675])
    np.testing.assert_allclose(take.positions[0], a, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(take.positions[1], zeros)
    np.testing.assert_allclose(take.positions[2], b_missing_hand, rtol=0, atol=1e-12)
    assert (take.states[0] == TrackingState.TRACKED).all()
    assert (take.states[1] == TrackingState.NOT_TRACKED).all()
    assert take.states[2, J["HandLeft"]] == TrackingState.NOT_TRACKED
    assert (np.delete(take.states[2], J["HandLeft"]) == TrackingState.TRACKED).all()
    assert take.meta["leading_empty_frames_dropped"] == 2 and take.meta["empty_frames"] == 1


@pytest.mark.parametrize("damage, message", [
    (lambda line: line.rsplit(" ", 1)[0], "80 values, expected 81"),
    (lambda line: line + " 1", "82 values, expected 81"),
    (lambda line: line.replace(" 1 ", " x1 ", 1), "not a number: 'x1'"),
    (lambda line: line.replace(" 1 ", " nan ", 1), "not finite"),
])
def test_malformed_row_names_its_line(tmp_path, damage, message):
    lines = [_row(1000 + 33000 * i, _joints(i)) for i in range(5)]
    lines[3] = damage(lines[3])
    path = tmp_path / "broken.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError) as caught:
        msrc12.read_msrc12(path)
    assert caught.value.line == 4 and caught.value.path == str(path)
    assert message in caught.value.message
    assert caught.value.exit_code == 2


def test_time_going_backwards_names_its_line(tmp_path):
    lines = [_row(t, _joints(i)) for i, t in enumerate([1000, 34000, 33000, 67000])]
    path = tmp_path / "backwards.csv"
    path.write_text("\n\n" + "\n".join(lines) + "\n")
    with pytest.raises(InputError, match="does not come after") as caught:
        msrc12.read_msrc12(path)
    assert caught.value.line == 5


def test_no_skeleton_at_all(tmp_path):
    path = tmp_path / "empty.csv"
    path.write_text("\n".join(_row(1000 * i, np.zeros((20, 3))) for i in range(3)) + "\n")
    with pytest.raises(InputError, match="no skeleton"):
        msrc12.read_msrc12(path)
    path.write_text("")
    with pytest.raises(InputError, match="no skeleton"):
        msrc12.read_msrc12(path)
