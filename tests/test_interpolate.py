import json

import numpy as np
import pytest

from kiosk_mocap.cli import main
from kiosk_mocap.errors import InputError
from kiosk_mocap.formats.kinect_xml import read_take, write_take
from kiosk_mocap.motion import transition as tr
from kiosk_mocap.motion.rest_pose import bone_length_samples
from kiosk_mocap.skeleton import JOINT_INDEX, Take, TrackingState

from synthetic import rigid_take

J = JOINT_INDEX
I, N = TrackingState.INFERRED, TrackingState.NOT_TRACKED


def part(take, a, b):
    return Take(take.times[a:b] - take.times[a], take.positions[a:b], take.states[a:b], dict(take.meta))


def test_thesis_path_is_repeated_lerp_by_hand():
    start, target = np.zeros((2, 3)), np.array([[1.0, 0, 0], [0, 0, 0.5]])
    path = tr.thesis_path(start, target, step=0.5, tolerance=0.1)
    # Joint 0 covers half the remaining metre each frame: 0.5, 0.75, 0.875, 0.9375 (< 0.1 left).
    np.testing.assert_allclose(path[:, 0, 0], [0.5, 0.75, 0.875, 0.9375])
    np.testing.assert_allclose(path[:, 1, 2], 0.5 * np.array([0.5, 0.75, 0.875, 0.9375]))
    # Frames until every joint is within the tolerance: ceil(log(tol / d) / log(1 - step)).
    far = tr.thesis_path(np.zeros((1, 3)), np.array([[2.0, 0, 0]]), step=0.1, tolerance=0.01)
    assert len(far) == int(np.ceil(np.log(0.01 / 2.0) / np.log(0.9)))
    capped = tr.thesis_path(np.zeros((1, 3)), np.array([[2.0, 0, 0]]), step=1e-4, tolerance=0.01)
    assert len(capped) == tr.THESIS_MAX_FRAMES
    assert len(tr.thesis_path(start, start + 0.001)) == 0
    with pytest.raises(InputError):
        tr.thesis_path(start, target, step=0.0)


def test_alignment_undoes_a_known_turn_and_shift():
    take, _ = rigid_take(frames=60, seed=2, hinges=True)
    a, b = part(take, 0, 30), part(take, 29, 60)       # b starts where a ends
    yaw = np.radians(40.0)
    # Turn b about the vertical through the sensor, move it 1 m along the floor and 30 cm up (as
    # if the sensor stood lower; camera space is level here: gravity unknown), so the alignment
    # must find the inverse: the turn and floor shift from the poses, the height from the floors.
    turn = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    b.positions = b.positions @ turn.T + [1.0, 0.3, -0.5]
    joined = tr.join_takes([a, b], method="linear", transition=0.0)
    out = joined.take
    np.testing.assert_allclose(out.positions[30:, :, [0, 2]], take.positions[29:60, :, [0, 2]], atol=1e-9)
    # Floors come from the feet of each take (the two halves' feet reach a little differently).
    height = out.positions[30:, :, 1] - take.positions[29:60, :, 1]
    assert np.ptp(height) < 1e-9 and abs(height[0, 0]) < 0.01
    assert joined.transitions[0].pose_distance_max < 0.01
    assert abs(abs(joined.transitions[0].alignment.yaw_deg) - 40.0) < 1e-6
    unaligned = tr.join_takes([a, b], method="linear", transition=0.0, align=False).take
    np.testing.assert_array_equal(unaligned.positions[30:], b.positions)


@pytest.mark.parametrize("method", ["slerp", "spline"])
def test_rotation_transitions_keep_bones_and_mark_made_up_frames(method):
    take, _ = rigid_take(frames=200, seed=6, hinges=True, amplitude=25)
    a, b = part(take, 0, 80), part(take, 110, 200)
    result = tr.join_takes([a, b], ["a.xml", "b.xml"], method=method, transition=1.0, align=False)
    out = result.take
    ranges = out.meta["ranges"]
    assert [r["kind"] for r in ranges] == ["real", "synthetic", "real"]
    first, last = ranges[1]["first"], ranges[1]["last"]
    assert (first, last) == (80, 80 + 29 - 1)     # 1 s at 30 Hz: 29 frames between the takes
    assert ranges[0]["source"] == "a.xml" and ranges[2]["source"] == "b.xml"
    assert (out.states[first:last + 1] == I).all()
    np.testing.assert_array_equal(out.positions[:80], a.positions)      # real frames untouched
    np.testing.assert_allclose(out.times[last + 1] - out.times[79], 30 / 30.0)
    lengths = bone_length_samples(out.positions[first - 1:last + 2])
    # A rigid skeleton made both takes: the transition keeps exactly its bones.
    assert (lengths.max(axis=0) - lengths.min(axis=0)).max() < 1e-9


def test_spline_fills_a_cut_closer_to_the_true_motion_than_slerp_and_linear():
    """B continues A's motion after 15 cut frames (16 intervals); the truth of the cut is known."""
    take, _ = rigid_take(frames=120, seed=8, hinges=True, amplitude=20)
    a, b = part(take, 0, 50), part(take, 65, 120)
    truth = take.positions[50:65]
    error, jump = {}, {}
    for method in ("linear", "slerp", "spline"):
        out = tr.join_takes([a, b], method=method, transition=16 / 30, align=False).take
        assert len(out) == 120
        error[method] = np.linalg.norm(out.positions[50:65] - truth, axis=-1).mean()
        # Velocity change where the made-up frames begin: last real step against first made-up one.
        v_real = out.positions[49] - out.positions[48]
        v_made = out.positions[51] - out.positions[50]
        jump[method] = np.linalg.norm(v_made - v_real, axis=-1).mean()
    assert error["spline"] < 0.5 * error["linear"] and error["slerp"] < 0.5 * error["linear"]
    # Linear's ease-in starts from rest; the rotation transitions keep moving as the take did
    # (the spline by its curves, slerp by the seams' velocity carried into its first frames).
    assert jump["spline"] < 0.5 * jump["linear"] and jump["slerp"] < 0.5 * jump["linear"]


def test_layouts_empty_and_untracked_takes_are_refused(tmp_path, capsys):
    take, _ = rigid_take(frames=30, seed=1)
    seated = Take(take.times, take.positions, take.states.copy())
    seated.states[:, 12:] = N                    # seated mode: no hips or legs
    with pytest.raises(InputError, match="different skeleton layouts"):
        tr.join_takes([take, seated], method="linear")
    with pytest.raises(InputError, match="needs all 20 joints"):
        tr.join_takes([seated, seated], method="slerp")
    assert len(tr.join_takes([seated, seated], method="linear").take) > 60
    empty = Take(np.zeros(0), np.zeros((0, 20, 3)), np.zeros((0, 20)))
    with pytest.raises(InputError, match="no frames"):
        tr.join_takes([take, empty])
    blind = Take(take.times, take.positions, np.zeros_like(take.states))
    with pytest.raises(InputError, match="no joint is tracked"):
        tr.join_takes([blind, take])
    # On the command line: exit 2, a message, and no output file.
    write_take(take, tmp_path / "a.xml")
    write_take(seated, tmp_path / "b.xml")
    write_take(blind, tmp_path / "c.xml")
    out = tmp_path / "joined.xml"
    for other in ("b.xml", "c.xml"):
        assert main(["interpolate", str(tmp_path / "a.xml"), str(tmp_path / other), "-o", str(out)]) == 2
        assert not out.exists() and not out.with_suffix(".json").exists()
    err = capsys.readouterr().err
    assert "different skeleton layouts" in err and "no joint is tracked" in err


def test_interpolate_command_writes_ranges_to_the_sidecar(tmp_path):
    take, _ = rigid_take(frames=90, seed=9, hinges=True)
    write_take(part(take, 0, 40), tmp_path / "a.xml")
    write_take(part(take, 50, 90), tmp_path / "b.xml")
    out = tmp_path / "j.xml"
    assert main(["interpolate", str(tmp_path / "a.xml"), str(tmp_path / "b.xml"), "-o", str(out),
                 "--method", "thesis", "--step", "0.2", "--tolerance", "0.005"]) == 0
    joined = read_take(out)
    meta = json.loads(out.with_suffix(".json").read_text())["meta"]
    assert meta["joined"]["method"] == "thesis" and meta["joined"]["step"] == 0.2
    synthetic = meta["ranges"][1]
    assert synthetic["kind"] == "synthetic" and meta["ranges"][2]["source"] == "b.xml"
    assert len(joined) == 80 + synthetic["last"] - synthetic["first"] + 1
    assert (joined.states[synthetic["first"]:synthetic["last"] + 1] == I).all()


def test_quintic_basis_has_the_end_values_slopes_and_no_end_acceleration():
    """Checked against numpy's own polynomial derivatives of the four weights."""
    from kiosk_mocap.motion.hermite import quintic_basis
    s = np.linspace(0, 1, 11)
    # Fit each weight exactly (degree 5 through 11 points), then differentiate the polynomial.
    weights = [np.polynomial.Polynomial.fit(s, w, 5, domain=[0, 1], window=[0, 1])
               for w in quintic_basis(s)]
    expected = {0: ([1, 0], [0, 0]), 1: ([0, 0], [1, 0]), 2: ([0, 1], [0, 0]), 3: ([0, 0], [0, 1])}
    for k, w in enumerate(weights):
        values, slopes = expected[k]
        np.testing.assert_allclose(w([0, 1]), values, atol=1e-9)
        np.testing.assert_allclose(w.deriv()([0, 1]), slopes, atol=1e-9)
        np.testing.assert_allclose(w.deriv(2)([0, 1]), [0, 0], atol=1e-8)


def test_lost_track_ends_are_left_out_at_seams_only_and_recorded(tmp_path):
    take, _ = rigid_take(frames=90, seed=4, hinges=True)
    a, b = part(take, 0, 40), part(take, 50, 90)
    # The sensor loses the person: a's last 3 frames collapse the spine (ShoulderCenter drops
    # onto the hips), the very last sees nobody; b's first 2 stretch the hips to 3x.
    a.positions[-3:, J["ShoulderCenter"]] = a.positions[-3:, J["Spine"]] + [0, 0.02, 0]
    a.states[-1] = N
    b.positions[:2, J["HipLeft"]] = (b.positions[:2, J["HipCenter"]]
                                     + 3 * (b.positions[:2, J["HipLeft"]] - b.positions[:2, J["HipCenter"]]))
    # ... and the same at the outer ends, which are no seam and stay.
    a.positions[0, J["ShoulderCenter"]] = a.positions[0, J["Spine"]]
    b.states[-1] = N
    assert tr.lost_track_ends(a) == (1, 3) and tr.lost_track_ends(b) == (2, 1)
    result = tr.join_takes([a, b], ["a", "b"], method="spline", transition=0.5, align=False)
    real = [r for r in result.take.meta["ranges"] if r["kind"] == "real"]
    assert real[0]["source_frames"] == [0, 36] and real[0]["lost_track_frames_left_out"] == [0, 3]
    assert real[1]["source_frames"] == [2, 39] and real[1]["lost_track_frames_left_out"] == [2, 0]
    np.testing.assert_array_equal(result.take.positions[:37], a.positions[:37])
    assert len(result.take) == 37 + result.transitions[0].frames + 38
    kept = tr.join_takes([a, b], method="spline", transition=0.5, align=False, keep_ends=True)
    assert len(kept.take) == 40 + kept.transitions[0].frames + 40
    assert all("lost_track_frames_left_out" not in r for r in kept.take.meta["ranges"])
    # The command says what it left out.
    write_take(a, tmp_path / "a.xml")
    write_take(b, tmp_path / "b.xml")
    out = tmp_path / "j.xml"
    assert main(["interpolate", str(tmp_path / "a.xml"), str(tmp_path / "b.xml"), "-o", str(out),
                 "--no-align", "--transition", "0.5"]) == 0
    meta = json.loads(out.with_suffix(".json").read_text())["meta"]
    assert meta["ranges"][0]["lost_track_frames_left_out"] == [0, 3]
