"""The sensor commands end to end through kiosk_mocap.cli.main."""

import json

import numpy as np
import pytest

from kiosk_mocap import cli
from kiosk_mocap.formats.fakenect import FakenectReader

MINE = ("devices", "tilt", "led", "record-depth")


@pytest.fixture
def run(monkeypatch):
    # only this commands: the others are built by other people at the same time
    monkeypatch.setattr(cli, "COMMANDS", {k: v for k, v in cli.COMMANDS.items() if k in MINE})
    return cli.main


def test_devices_with_no_usb_bus_says_so_and_exits_0(run, capsys):
    assert run(["devices"]) == 0
    out = capsys.readouterr().out
    assert "no Kinect" in out or "no USB bus" in out
    assert run(["devices", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["kinects"] == []


def test_devices_virtual_lists_one(run, capsys):
    assert run(["devices", "--sensor", "virtual", "--json"]) == 0
    (k,) = json.loads(capsys.readouterr().out)["kinects"]
    assert k["model"] == "1414" and k["devices"]["motor"]["product_id"] == "02b0"


def test_tilt_and_led_fall_back_to_the_virtual_kinect_saying_so(run, capsys):
    assert run(["tilt", "40", "--wait", "0"]) == 0
    cap = capsys.readouterr()
    assert "using the virtual Kinect" in cap.err
    assert "clamped" in cap.out
    assert run(["led", "blink-green", "--sensor", "virtual"]) == 0


def test_bad_arguments_exit_2(run, capsys):
    assert_exit = []
    for argv in (["tilt", "nan"], ["led", "purple"], ["record-depth", "--frames", "0", "-o", "x"],
                 ["tilt", "3", "--sensor", "usb"]):
        with pytest.raises(SystemExit) as e:
            run(argv)
        assert e.value.code == 2, argv
    capsys.readouterr()


def test_kinect_sensor_without_a_kinect_is_a_clear_error(run, capsys):
    assert run(["tilt", "5", "--sensor", "kinect"]) == 1
    err = capsys.readouterr().err
    assert "--sensor kinect" in err and "kiosk-mocap devices" in err


def test_record_depth_then_replay_it(run, tmp_path, capsys):
    out = tmp_path / "rec"
    assert run(["record-depth", "--frames", "4", "-o", str(out), "--sensor", "virtual:pattern"]) == 0
    rec = FakenectReader(out)
    assert len(rec) == 4 and rec.calibration.source == "recording"
    frames = [raw for _, raw in rec.depth_frames()]
    ts = [e.timestamp for e in rec.depth_entries]
    assert all(abs(((b - a) & 0xFFFFFFFF) - 2_000_000) < 7500 for a, b in zip(ts, ts[1:]))
    assert list(rec.tilt_states())
    again = tmp_path / "again"
    assert run(["record-depth", "--frames", "4", "-o", str(again),
                "--sensor", f"replay:{out}"]) == 0
    replayed = [raw for _, raw in FakenectReader(again).depth_frames()]
    assert all(np.array_equal(a, b) for a, b in zip(frames, replayed))
    # the recording's own calibration travels with the replay
    assert FakenectReader(again).calibration == rec.calibration
    assert run(["record-depth", "--frames", "1", "-o", str(out), "--sensor", "virtual"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert run(["record-depth", "--frames", "1", "-o", str(tmp_path / "n" / "x"),
                "--sensor", "virtual"]) == 2
