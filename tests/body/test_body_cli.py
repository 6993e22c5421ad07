"""kiosk-mocap render: a fakenect recording plus ground truth, or a clear error and nothing."""

import numpy as np
import pytest

from kiosk_mocap.cli import main
from kiosk_mocap.formats.fakenect import FakenectReader
from kiosk_mocap.formats.kinect_xml import read_take
from kiosk_mocap.sensor.depth import intrinsics_from_calibration, raw_to_mm_table
from realdata import DATA

WALK = DATA / "cmu" / "cmu_08_01.bvh"


def _pgm(path):
    data = path.read_bytes()
    header, body = data.split(b"\n", 1)
    _, w, h, _ = header.split()
    return np.frombuffer(body, np.uint8).reshape(int(h), int(w))


def test_render_writes_recording_truth_and_parts(tmp_path):
    out = tmp_path / "rec"
    assert main(["render", str(WALK), "-o", str(out), "--frames", "12", "--people", "2",
                 "--boxes", "1", "--parts", "--seed", "3", "--tilt", "-5",
                 "--sensor-height", "1.0"]) == 0
    reader = FakenectReader(out)
    frames = list(reader.depth_frames())
    assert len(frames) == 12
    take = read_take(out / "truth.xml")
    assert len(take) == 12 and (take.states == 2).all()
    assert np.allclose(take.times, np.arange(12) / 30, atol=1e-6)
    assert np.allclose([e.walltime for e, _ in frames], take.times, atol=1e-5)
    table = raw_to_mm_table(reader.calibration)
    intr = intrinsics_from_calibration(reader.calibration)
    index = (out / "parts" / "INDEX.txt").read_text().split("\n")
    for k in (0, 11):
        entry, raw = frames[k]
        mm = table[raw]
        names = index[k].split()
        assert names[0] == entry.name
        parts, players = _pgm(out / "parts" / names[1]), _pgm(out / "parts" / names[2])
        # labels only where there is a reading; the performer is there
        assert not parts[mm == 0].any() and not players[mm == 0].any()
        assert (players == 1).sum() > 3000 and (parts > 0).sum() == (players > 0).sum()
        # the surface in front of the Spine joint lies a few cm in front of it
        spine = take.positions[k, 1]
        u = int(round(intr.cx - intr.fx * spine[0] / spine[2]))
        v = int(round(intr.cy - intr.fy * spine[1] / spine[2]))
        patch = mm[v - 3:v + 4, u - 3:u + 4]
        assert players[v, u] == 1
        surface = np.median(patch[patch > 0]) / 1000
        assert 0.02 < spine[2] - surface < 0.2


def test_empty_scene_is_a_valid_recording(tmp_path):
    out = tmp_path / "empty"
    assert main(["render", str(WALK), "-o", str(out), "--frames", "5", "--people", "0",
                 "--parts"]) == 0
    take = read_take(out / "truth.xml")
    assert len(take) == 5 and (take.states == 0).all()
    for line in (out / "parts" / "INDEX.txt").read_text().split("\n")[:5]:
        assert not _pgm(out / "parts" / line.split()[2]).any()


def test_unmappable_motion_exit_2_nothing_written(tmp_path, capsys):
    bad = tmp_path / "robot.bvh"
    bad.write_text("HIERARCHY\nROOT Base\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition "
                   "Zposition Zrotation Xrotation Yrotation\n JOINT Arm\n {\n  OFFSET 0 10 0\n"
                   "  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 5 0\n"
                   "  }\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.033333\n0 0 0 0 0 0 0 0 0\n")
    out = tmp_path / "rec"
    assert main(["render", str(bad), "-o", str(out)]) == 2
    assert "cannot map" in capsys.readouterr().err
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]


def test_pose_outside_the_view_exit_2(tmp_path, capsys):
    out = tmp_path / "far"
    assert main(["render", str(WALK), "-o", str(out), "--distance", "9"]) == 2
    err = capsys.readouterr().err
    assert "outside the sensor's view" in err and "--distance" in err
    assert not out.exists() and not list(tmp_path.iterdir())


def test_existing_output_refused(tmp_path):
    out = tmp_path / "taken"
    out.mkdir()
    (out / "x").write_text("keep")
    assert main(["render", str(WALK), "-o", str(out), "--frames", "2"]) == 2
    assert (out / "x").read_text() == "keep"


def test_bad_arguments_exit_2(tmp_path):
    with pytest.raises(SystemExit) as e:
        main(["render", str(WALK), "-o", str(tmp_path / "r"), "--people", "9"])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        main(["render", str(WALK), "-o", str(tmp_path / "r"), "--body", "tall"])
    assert e.value.code == 2
