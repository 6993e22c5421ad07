"""UTKinect-Action3D style skeleton text import, on generated files checked by hand."""

from __future__ import annotations

import numpy as np
import pytest

from kiosk_mocap.errors import InputError
from kiosk_mocap.formats import utkinect
from kiosk_mocap.skeleton import JOINT_INDEX, TrackingState

J = JOINT_INDEX


def _joints(frame: int) -> np.ndarray:
    """Joint j of frame f at (0.01 j, 0.1 f, 2 + 0.001 j): easy to check by eye."""
    j = np.arange(20)
    return np.stack([0.01 * j, np.full(20, 0.1 * frame), 2 + 0.001 * j], axis=1)


def _line(index: int, joints: np.ndarray) -> str:
    return " ".join([str(index)] + [f"{v:.6f}" for v in joints.ravel()])


def _write(tmp_path, lines: list[str], name: str = "joints_s01_e01.txt"):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def test_generated_file_by_hand(tmp_path):
    zeros = np.zeros((20, 3))
    lines = [_line(190, zeros), _line(192, _joints(1)), _line(193, _joints(2)),
             _line(193, _joints(9)), _line(196, zeros), _line(197, _joints(4))]
    take = utkinect.read_utkinect(_write(tmp_path, lines))
    # Frame 190 had no skeleton and is dropped; 193 repeats and its second skeleton is dropped;
    # 194 and 195 are missing, so a gap in time; 196 is a frame without a skeleton.
    np.testing.assert_allclose(take.times, [0.0, 1 / 30, 4 / 30, 5 / 30])
    np.testing.assert_allclose(take.positions[0], _joints(1))
    np.testing.assert_allclose(take.positions[1], _joints(2))
    np.testing.assert_array_equal(take.positions[2], zeros)
    np.testing.assert_allclose(take.positions[3, J["Head"]], [0.03, 0.4, 2.003])
    assert (take.states[[0, 1, 3]] == TrackingState.TRACKED).all()
    assert (take.states[2] == TrackingState.NOT_TRACKED).all()
    assert take.meta == {"source": "joints_s01_e01.txt", "importer": "utkinect", "fps": 30.0,
                         "first_frame_index": 192, "repeated_frames_dropped": 1,
                         "leading_empty_frames_dropped": 1, "empty_frames": 1}


def test_fps_option(tmp_path):
    take = utkinect.read_utkinect(_write(tmp_path, [_line(i, _joints(i)) for i in (5, 6, 8)]), fps=15)
    np.testing.assert_allclose(take.times, [0.0, 1 / 15, 3 / 15])
    assert take.meta["fps"] == 15.0
    with pytest.raises(InputError, match="frame rate"):
        utkinect.read_utkinect(_write(tmp_path, [_line(1, _joints(1))]), fps=0)


def test_a_joint_at_the_origin_is_not_tracked(tmp_path):
    joints = _joints(3)
    joints[J["FootRight"]] = 0
    take = utkinect.read_utkinect(_write(tmp_path, [_line(1, joints)]))
    assert take.states[0, J["FootRight"]] == TrackingState.NOT_TRACKED
    assert (take.states[0] == TrackingState.TRACKED).sum() == 19


@pytest.mark.parametrize("bad_line, message", [
    (lambda: _line(3, _joints(3)).rsplit(" ", 3)[0], "58 values, expected 61"),
    (lambda: _line(3, _joints(3)).replace("0.300000", "0.3e", 1), "not a number: '0.3e'"),
    (lambda: _line(3, _joints(3)).replace("0.300000", "inf", 1), "not finite"),
    (lambda: _line(1, _joints(3)), "frame 1 comes after frame 2"),
    (lambda: "2.5" + _line(3, _joints(3))[1:], "2.5 is not a whole number"),
    (lambda: "-3" + _line(3, _joints(3))[1:], "-3 is not a whole number"),
])
def test_bad_lines_are_named(tmp_path, bad_line, message):
    lines = [_line(1, _joints(1)), _line(2, _joints(2)), bad_line(), _line(4, _joints(4))]
    with pytest.raises(InputError) as caught:
        utkinect.read_utkinect(_write(tmp_path, lines))
    assert message in caught.value.message
    assert caught.value.line == 3 and caught.value.exit_code == 2


def test_empty_and_skeletonless_files(tmp_path):
    with pytest.raises(InputError, match="no frames"):
        utkinect.read_utkinect(_write(tmp_path, [""]))
    with pytest.raises(InputError, match="no skeleton"):
        utkinect.read_utkinect(_write(tmp_path, [_line(1, np.zeros((20, 3)))]))
