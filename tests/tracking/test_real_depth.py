"""The tracker on real Kinect v1 depth against the skeleton the Kinect SDK tracked (UTD-MHAD):
people the tracker was never developed on, the background removed by the dataset's authors.

A subset (two sequences of each of the four people, their first 40 frames) keeps it fast; the
figures on every sequence are in docs/tracking.md (`kiosk-mocap eval-real`). The calibration
(a constant offset per joint, camera frame) is learned on two people and measured on the
other two, both ways round: never on the people it is measured on."""

import numpy as np
import pytest

from kiosk_mocap.skeleton import JOINT_INDEX, TrackingState
from kiosk_mocap.tracking import real_depth as rd
from kiosk_mocap.tracking.model import TrackerModel
from realdata import full_set

SUBSET = ("a1_s1_t1", "a9_s1_t2", "a16_s2_t1", "a24_s2_t2", "a5_s3_t1", "a13_s3_t2",
          "a21_s4_t1", "a27_s4_t2")
FRAMES = 40


@pytest.fixture(scope="module")
def recordings():
    folder = full_set("utdmhad")
    return [rd.Recording.load(folder / f"{name}.npz") for name in SUBSET]


@pytest.fixture(scope="module")
def model():
    return TrackerModel.load()


def _score(runs, frame="camera"):
    folds = rd.two_folds({r.subject for r in runs})
    assert folds == [({1, 2}, {3, 4}), ({3, 4}, {1, 2})]
    return rd.cross_subject(runs, folds, frame).report()


@pytest.mark.parametrize("lead_in", [0, 15])
def test_real_depth_against_the_sdk_with_and_without_an_empty_room_first(recordings, model,
                                                                        lead_in):
    runs = [rd.track(r, model, lead_in=lead_in, frames=FRAMES) for r in recordings]
    r = _score(runs)
    assert r["frames_with_skeleton"] == 1.0
    assert r["all_within_10cm"] >= FLOOR_ALL, r
    assert r["torso_within_10cm"] >= FLOOR_TORSO, r
    assert r["tracked_precision"] >= FLOOR_TRACKED, r
    # without the calibration (the definitions differ: the SDK's Spine lies behind the
    # surface) it is worse, and learned on the people measured it would be flattering
    raw = _score(runs, "none")
    assert raw["torso_within_10cm"] < r["torso_within_10cm"]


def test_real_depth_cut_at_the_hips(recordings, model):
    """Every row below the SDK's hips blanked (a desk, the bottom of the image): the upper
    body's joints are given in every frame, the legs' (out of view) are NotTracked."""
    runs = [rd.track(r, model, cut_at_hips=True, frames=FRAMES) for r in recordings]
    r = _score(runs)
    for name in rd.UPPER_BODY:
        assert r["joints"][name]["given"] >= FLOOR_UPPER_GIVEN, (name, r["joints"][name])
    assert r["upper_body_within_10cm"] >= FLOOR_UPPER, r
    legs = [JOINT_INDEX[n] for n in ("KneeLeft", "KneeRight", "AnkleLeft", "AnkleRight",
                                     "FootLeft", "FootRight")]
    states = np.concatenate([run.states[:, legs] for run in runs])
    assert (states == TrackingState.NOT_TRACKED).mean() >= FLOOR_LEGS_NOT_TRACKED


def test_the_calibration_learns_an_offset_in_the_bodys_frame():
    # a skeleton turned 90 degrees about the vertical: an offset learned in the body's frame
    # (1 cm towards the person's front) lands in front of them, not along the camera's z
    from kiosk_mocap.skeleton import JOINT_COUNT
    rng = np.random.default_rng(0)
    ours = rng.normal(0, 0.3, (50, JOINT_COUNT, 3)) + [0, 0, 2.5]
    for frames, side in ((slice(0, 25), [1.0, 0, 0]), (slice(25, 50), [0, 0, 1.0])):
        ours[frames, JOINT_INDEX["HipCenter"]] = [0, 0, 2.5]
        ours[frames, JOINT_INDEX["ShoulderCenter"]] = [0, 0.5, 2.5]
        ours[frames, JOINT_INDEX["HipLeft"]] = np.add([0, 0, 2.5], np.multiply(side, 0.1))
        ours[frames, JOINT_INDEX["HipRight"]] = np.subtract([0, 0, 2.5], np.multiply(side, 0.1))
    front = np.cross(rd.body_frames(ours)[:, 0], rd.body_frames(ours)[:, 1])
    truth = ours + 0.01 * front[:, None, :]
    run = rd.Tracked("x", 1, ours, np.full((50, JOINT_COUNT), 2, np.uint8), truth,
                     np.ones((50, JOINT_COUNT), bool))
    calibration = rd.Calibration.learn([run], "body")
    np.testing.assert_allclose(calibration.offsets, np.tile([0, 0, 0.01], (JOINT_COUNT, 1)),
                               atol=1e-9)
    np.testing.assert_allclose(calibration.apply(ours), truth, atol=1e-9)
    camera = rd.Calibration.learn([run], "camera")
    assert np.abs(camera.apply(ours) - truth).max() > 0.004


def test_the_bone_calibration_learns_an_offset_along_and_off_the_bone():
    # the SDK's joint a tenth of the bone further from the parent and 2 cm lower, by hand:
    # learned back exactly, and applied to other frames
    from kiosk_mocap.skeleton import JOINT_COUNT, PARENTS
    rng = np.random.default_rng(1)
    ours = rng.normal(0, 0.3, (60, JOINT_COUNT, 3)) + [0, 0, 2.5]
    bones = np.zeros_like(ours)
    bones[:, 1:] = ours[:, 1:] - ours[:, PARENTS[1:]]
    truth = ours + 0.1 * bones + [0.0, -0.02, 0.0]
    truth[:, 0] = ours[:, 0] + [0.0, -0.02, 0.0]          # the root has no bone
    scored = np.ones((60, JOINT_COUNT), bool)
    run = rd.Tracked("x", 1, ours[:40], np.full((40, JOINT_COUNT), 2, np.uint8), truth[:40],
                     scored[:40])
    calibration = rd.Calibration.learn([run], "bone")
    expect = np.zeros((4, 3))
    expect[0] = [0.0, -0.02, 0.0]
    expect[1:] = 0.1 * np.eye(3)
    np.testing.assert_allclose(calibration.offsets[1:], np.broadcast_to(expect, (19, 4, 3)),
                               atol=1e-9)
    np.testing.assert_allclose(calibration.apply(ours[40:]), truth[40:], atol=1e-9)
    # a joint given whose parent is not gets the constant part only
    lost = ours[40:].copy()
    lost[:, PARENTS[5]] = np.nan
    np.testing.assert_allclose(calibration.apply(lost)[:, 5], ours[40:, 5] + [0.0, -0.02, 0.0],
                               atol=1e-9)


# Floors a little under what the subset gives (docs/tracking.md, "Real depth"), with the
# constant offsets (the bone calibration's 12 numbers a joint want more than the subset's 160
# frames a fold: 0.780 / 0.778 here, torso 0.95): all joints 0.794 from the first frame,
# 0.793 after an empty room (0.735 / 0.748 before the hips were placed in the pelvis and the
# legs' bones made symmetric); torso 0.97; Tracked right 0.92 (0.87-0.88 before). Cut at the
# hips: upper-body joints given in every frame, 0.80 of them within 10 cm; the legs all
# NotTracked.
FLOOR_ALL, FLOOR_TORSO, FLOOR_TRACKED = 0.78, 0.95, 0.90
FLOOR_UPPER_GIVEN, FLOOR_UPPER, FLOOR_LEGS_NOT_TRACKED = 0.9, 0.77, 0.99


def test_eval_real_runs_every_option_its_help_offers(tmp_path, capsys):
    import argparse
    import json
    import shutil
    from kiosk_mocap.cli import main
    from kiosk_mocap.commands import eval_real
    folder = full_set("utdmhad")
    for name in ("a1_s1_t1", "a1_s3_t1"):                  # two people: one calibrates the other
        shutil.copy(folder / f"{name}.npz", tmp_path)
    parser = eval_real.add_parser(argparse.ArgumentParser().add_subparsers(), "eval-real")
    offered = {s for a in parser._actions for s in a.option_strings if s.startswith("--")}
    options = ["--lead-in", "none", "--cut-at-hips", "--calibration", "body", "--every", "1",
               "--frames", "3", "--model", str(rd.TrackerModel.default_path())
               if hasattr(rd.TrackerModel, "default_path") else "", "--json"]
    if not options[options.index("--model") + 1]:
        del options[options.index("--model"):options.index("--model") + 2]
        offered.discard("--model")
    assert offered - {"--help"} == {o for o in options if o.startswith("--")}
    assert main(["eval-real", str(tmp_path)] + options) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["settings"]["cut_at_hips"] and r["folds"] == [[[1], [3]], [[3], [1]]]
    assert r["by_lead_in"]["none"]["frames"] == 6
    assert main(["eval-real", str(tmp_path), "--frames", "2"]) == 0      # the printed tables
    out = capsys.readouterr().out
    assert "in view from the first frame" in out and "empty depth" in out
    # several calibrations score the same tracked frames, each apart
    assert main(["eval-real", str(tmp_path), "--frames", "2", "--lead-in", "none",
                 "--calibration", "camera,bone", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert set(r["by_calibration"]) == {"camera", "bone"}
    assert r["by_calibration"]["bone"]["by_lead_in"]["none"]["frames"] == 4
    with pytest.raises(SystemExit) as e:
        main(["eval-real", str(tmp_path), "--calibration", "camera,sideways"])
    assert e.value.code == 2 and "no calibration sideways" in capsys.readouterr().err
    # bad input: a missing path, one person only (nothing to calibrate on), not a recording
    assert main(["eval-real", str(tmp_path / "missing")]) == 2
    assert main(["eval-real", str(tmp_path / "a1_s1_t1.npz")]) == 2
    (tmp_path / "bad.npz").write_bytes(b"not a recording")
    assert main(["eval-real", str(tmp_path / "bad.npz"), str(tmp_path / "a1_s3_t1.npz")]) == 2
    err = capsys.readouterr().err
    assert "at least two people" in err and "not a recording" in err and "Traceback" not in err
