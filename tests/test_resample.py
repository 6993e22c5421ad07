import json

import numpy as np
import pytest

from kiosk_mocap.cli import main
from kiosk_mocap.errors import InputError
from kiosk_mocap.formats.kinect_xml import read_take, write_take
from kiosk_mocap.formats.msrc12 import read_msrc12
from kiosk_mocap.motion.hermite import hermite_rotations, relative_rotvec
from kiosk_mocap.motion.rest_pose import bone_length_samples
from kiosk_mocap.motion.resample import resample_take
from kiosk_mocap.skeleton import JOINT_INDEX, TrackingState

from synthetic import rigid_take
from realdata import DATA

J = JOINT_INDEX


def test_a_rigid_take_resampled_to_120_hz_matches_the_motion_that_made_it():
    take, _ = rigid_take(frames=150, seed=3, hinges=True)
    errors = {}
    for method in ("slerp", "spline"):
        out, report = resample_take(take, 120.0, method)
        assert len(out) == 4 * 149 + 1
        np.testing.assert_allclose(np.diff(out.times), 1 / 120, atol=1e-12)
        truth, _ = rigid_take(seed=3, hinges=True, times=out.times)     # the same motion, sampled anew
        errors[method] = np.linalg.norm(out.positions - truth.positions, axis=-1) * 1000
        # One skeleton: bones never change length.
        lengths = bone_length_samples(out.positions)
        assert (lengths.max(axis=0) - lengths.min(axis=0)).max() < 1e-9
        # Every 4th frame is a source frame: Tracked and where it was; the rest Inferred.
        np.testing.assert_allclose(out.positions[::4], take.positions, atol=1e-6)   # 1 um
        assert (out.states[::4] == TrackingState.TRACKED).all()
        assert (np.delete(out.states, np.s_[::4], axis=0) == TrackingState.INFERRED).all()
        assert report.fit_summary()["max_mm"] < 1e-3
    # Spline follows the curve between frames far better than slerp (figures in mm).
    assert errors["spline"].mean() < 0.1 * errors["slerp"].mean()
    assert errors["spline"].mean() < 0.05 and errors["slerp"].max() < 10


def test_hermite_rotations_keep_the_angular_velocity_at_both_ends():
    rng = np.random.default_rng(5)
    q0, q1 = (q / np.linalg.norm(q, axis=-1, keepdims=True) for q in rng.normal(size=(2, 6, 4)))
    w0, w1 = rng.normal(size=(2, 6, 3))
    duration, h = 0.4, 1e-6
    start = hermite_rotations(q0, w0, q1, w1, np.zeros(6), duration)
    np.testing.assert_allclose(np.abs(np.sum(start * q0, axis=-1)), 1, atol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(hermite_rotations(q0, w0, q1, w1, np.ones(6), duration) * q1, -1)),
                               1, atol=1e-12)
    # Numerical derivative at both ends (rotation vector of a tiny step over its time).
    ahead = hermite_rotations(q0, w0, q1, w1, np.full(6, h), duration)
    np.testing.assert_allclose(relative_rotvec(start, ahead) / (h * duration), w0, atol=1e-4)
    end = hermite_rotations(q0, w0, q1, w1, np.ones(6), duration)
    behind = hermite_rotations(q0, w0, q1, w1, np.full(6, 1 - h), duration)
    np.testing.assert_allclose(relative_rotvec(behind, end) / (h * duration), w1, atol=1e-4)


def test_a_real_kinect_take_to_60_hz_has_fixed_bones(tmp_path):
    take = read_msrc12(DATA / "msrc12" / "P3_1_7A_p10.csv")
    src = tmp_path / "take.xml"
    write_take(take, src)
    out = tmp_path / "60.xml"
    assert main(["resample", str(src), "--fps", "60", "-o", str(out), "--json"]) == 0
    resampled = read_take(out)
    assert abs(1 / np.median(np.diff(resampled.times)) - 60) < 0.01
    assert len(resampled) == pytest.approx(2 * take.duration * 30.0, rel=0.02)
    lengths = bone_length_samples(resampled.positions)
    # The XML holds float32: bones agree to a few micrometres.
    assert (lengths.max(axis=0) - lengths.min(axis=0)).max() < 1e-5
    # The source was a little faster than 30 Hz, so made-up instants dominate; each new frame
    # is close to the source take around it (the fixed skeleton moves real joints by some cm).
    index = np.clip(np.searchsorted(take.times, resampled.times), 0, len(take) - 1)
    near = np.linalg.norm(resampled.positions - take.positions[index], axis=-1)
    assert np.median(near) < 0.03
    record = json.loads(out.with_suffix(".json").read_text())["meta"]["resampled"]
    assert record["fps"] == 60 and record["method"] == "spline"


def test_bad_input_is_refused(tmp_path):
    take, _ = rigid_take(frames=20)
    take.states[:, J["FootLeft"]] = TrackingState.NOT_TRACKED
    with pytest.raises(InputError, match="FootLeft"):
        resample_take(take, 60)
    take.states[:] = TrackingState.NOT_TRACKED
    with pytest.raises(InputError, match="no joint is tracked"):
        resample_take(take, 60)
    good, _ = rigid_take(frames=20)
    with pytest.raises(InputError):
        resample_take(good, 0)
    src = tmp_path / "t.xml"
    write_take(take, src)
    assert main(["resample", str(src), "--fps", "60", "-o", str(tmp_path / "o.xml")]) == 2
    assert not (tmp_path / "o.xml").exists()
