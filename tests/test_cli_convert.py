"""`kiosk-mocap convert` and `kiosk-mocap info` as a user runs them."""

import json
import subprocess
import sys

import numpy as np
import pytest

from kiosk_mocap import cli
from kiosk_mocap.formats import kinect_xml, msrc12
from kiosk_mocap.formats.bvh import read_bvh
from kiosk_mocap.motion.rotations import axis_rotation
from kiosk_mocap.skeleton import JOINT_INDEX, JOINT_NAMES, Take

from bvh_check import kinect_joints_from_bvh
from synthetic import rigid_take
from realdata import DATA

J = JOINT_INDEX


def run(*args):
    return subprocess.run([sys.executable, "-m", "kiosk_mocap.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def test_convert_writes_bvh_and_prints_the_accuracy_table(tmp_path):
    take_path = tmp_path / "gesture.xml"
    kinect_xml.write_take(msrc12.read_msrc12(DATA / "msrc12" / "P1_2_5A_p08.csv"), take_path)
    done = run("convert", take_path)
    assert done.returncode == 0, done.stderr
    bvh = read_bvh(tmp_path / "gesture.bvh")
    assert bvh.skeleton.names[0] == "Hips" and abs(bvh.fps - 30) < 1e-3
    for name in JOINT_NAMES:
        assert name in done.stdout                  # a row per joint
    assert "p95" in done.stdout and "largest error" in done.stdout
    again = run("convert", take_path)               # refuses to overwrite by default
    assert again.returncode == 2 and "--force" in again.stderr
    report = json.loads(run("convert", take_path, "--force", "--json", "--profile", "thesis").stdout)
    assert report["profile"] == "thesis" and set(report["error_mm"]) == set(JOINT_NAMES)
    assert read_bvh(tmp_path / "gesture.bvh").skeleton.names[1] == "Chest"


def test_convert_of_the_thesis_example(tmp_path):
    done = run("convert", DATA / "thesis_appendix_a.xml", "-o", tmp_path / "one.bvh")
    assert done.returncode == 0, done.stderr
    assert read_bvh(tmp_path / "one.bvh").frame_count == 1


def test_bad_takes_exit_2_and_leave_no_bvh(tmp_path):
    bad = tmp_path / "bad.xml"
    text = (DATA / "thesis_appendix_a.xml").read_text().replace("<X>-0.000794850464</X>", "<X>NaN</X>")
    bad.write_text(text)
    done = run("convert", bad)
    assert done.returncode == 2
    assert "bad.xml:" in done.stderr and "HipCenter" in done.stderr
    assert not (tmp_path / "bad.bvh").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.xml"]
    done = run("convert", bad, "--units", "furlongs")
    assert done.returncode == 2 and "invalid choice" in done.stderr


def test_an_internal_failure_exits_1_and_says_so(tmp_path, monkeypatch, capsys):
    take_path = tmp_path / "t.xml"
    take, _ = rigid_take(frames=10)
    kinect_xml.write_take(take, take_path)

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr("kiosk_mocap.convert.convert_take", broken)   # what every format runs
    assert cli.main(["convert", str(take_path)]) == 1
    assert "internal error" in capsys.readouterr().err
    assert not (tmp_path / "t.bvh").exists()


def test_a_tilted_sensor_is_levelled_by_the_takes_gravity(tmp_path):
    take, _ = rigid_take(frames=60, seed=30, hinges=True)
    level = tmp_path / "level.bvh"
    kinect_xml.write_take(take, tmp_path / "level.xml")
    assert run("convert", tmp_path / "level.xml", "-o", level).returncode == 0
    # The same performance seen by a sensor tilted 20 degrees down: everything in camera
    # space turns about X, and the accelerometer sees gravity turned the same way.
    tilt = axis_rotation("X", np.array(20.0))
    tilted = Take(take.times, take.positions @ tilt.T, take.states,
                  {"gravity": (tilt @ np.array([0.0, -9.81, 0.0])).tolist()})
    kinect_xml.write_take(tilted, tmp_path / "tilted.xml")
    assert run("convert", tmp_path / "tilted.xml", "-o", tmp_path / "tilted.bvh").returncode == 0
    a, _ = kinect_joints_from_bvh(level)
    b, _ = kinect_joints_from_bvh(tmp_path / "tilted.bvh")
    np.testing.assert_allclose(b, a, atol=0.01)       # cm
    # Without the gravity vector the tilt stays in the motion: every bone is turned by 20
    # degrees about the sensor's left-right axis (X in both spaces).
    tilted.meta = {}
    kinect_xml.write_take(tilted, tmp_path / "unlevelled.xml")
    run("convert", tmp_path / "unlevelled.xml", "-o", tmp_path / "unlevelled.bvh")
    c, _ = kinect_joints_from_bvh(tmp_path / "unlevelled.bvh")
    spine_a = a[:, J["ShoulderCenter"]] - a[:, J["HipCenter"]]
    spine_c = c[:, J["ShoulderCenter"]] - c[:, J["HipCenter"]]
    turned = spine_a @ axis_rotation("X", np.array(-20.0)).T
    np.testing.assert_allclose(spine_c, turned, atol=0.01)
    assert np.abs(spine_c - spine_a).max() > 5.0


def test_info_reports_timing_tracking_and_bone_lengths(tmp_path):
    source = msrc12.read_msrc12(DATA / "msrc12" / "P2_1_4_p07.csv")
    take_path = tmp_path / "p07.xml"
    kinect_xml.write_take(source, take_path)
    done = run("info", take_path, "--json")
    assert done.returncode == 0, done.stderr
    info = json.loads(done.stdout)
    assert info["frames"] == len(source) and 29.5 < info["measured_fps"] < 30.5
    for share in info["tracking"].values():
        assert share["tracked"] + share["inferred"] + share["not_tracked"] == pytest.approx(1.0)
    # This take has 11 frames with no skeleton in the middle: NotTracked, 11 / frames.
    assert info["tracking"]["Head"]["not_tracked"] == pytest.approx(11 / len(source))
    seen = (source.states[:, J["ElbowLeft"]] == 2) & (source.states[:, J["WristLeft"]] == 2)
    forearm = np.linalg.norm(source.positions[seen, J["WristLeft"]] - source.positions[seen, J["ElbowLeft"]], axis=1)
    assert info["bones"]["ElbowLeft-WristLeft"]["median_m"] == pytest.approx(np.median(forearm), abs=1e-6)
    text = run("info", take_path).stdout
    assert "NotTracked" in text and "ElbowLeft-WristLeft" in text


def test_a_full_disk_is_said_plainly_and_leaves_nothing(tmp_path, monkeypatch, capsys):
    import errno
    import os

    take_path = tmp_path / "t.xml"
    take, _ = rigid_take(frames=10)
    kinect_xml.write_take(take, take_path)
    before = sorted(p.name for p in tmp_path.iterdir())

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    # The disk fills up as the finished BVH is flushed to it.
    monkeypatch.setattr(os, "fsync", full)
    assert cli.main(["convert", str(take_path)]) == 1
    assert "disk is full" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == before     # no BVH, no temporary file
