import json

import numpy as np

from kiosk_mocap.cli import main
from kiosk_mocap.formats.kinect_xml import write_take
from kiosk_mocap.formats.msrc12 import read_msrc12
from kiosk_mocap.motion.quality import foot_contacts, jerk_rms, measure, real_velocity_change, seam_metrics
from kiosk_mocap.motion.rest_pose import bone_length_samples
from kiosk_mocap.motion.transition import join_takes
from kiosk_mocap.skeleton import JOINT_INDEX, Take, TrackingState

from synthetic import rigid_take
from realdata import DATA

J = JOINT_INDEX


def test_foot_skate_by_hand():
    # 30 frames at 30 Hz; the left foot on the floor (y = 0) slides 1 cm per frame in x for
    # frames 0-19, then lifts 20 cm; the right foot stands still on the floor throughout.
    n = 30
    p = np.zeros((n, 20, 3))
    p[:, :, 1] = 1.0
    p[:, J["FootLeft"], 1] = np.where(np.arange(n) < 20, 0.0, 0.2)
    p[:, J["FootLeft"], 0] = np.where(np.arange(n) < 20, 0.01 * np.arange(n), 0.19)
    p[:, J["FootRight"]] = [0.3, 0.0, 0.0]
    states = np.full((n, 20), TrackingState.TRACKED, dtype=np.uint8)
    skate = foot_contacts(p, states)
    # Left: 20 frames of 1 cm steps, averaged over 5 frames: 16 averages 1 cm apart = 15 cm.
    assert skate["contacts"] == 2 and abs(skate["skate_cm_max"] - 15.0) < 1e-9
    assert abs(skate["skate_cm_mean"] - 7.5) < 1e-9 and abs(skate["floor_m"]) < 1e-12


def test_jerk_of_a_cubic_and_seam_figures_by_hand():
    t = np.arange(40) / 20.0
    p = np.zeros((40, 20, 3))
    p[:, :, 0] = 2.0 * t[:, None] ** 3          # jerk 12 m/s^3 everywhere
    states = np.full((40, 20), TrackingState.TRACKED, dtype=np.uint8)
    assert abs(jerk_rms(p, states, t) - 12.0) < 1e-6
    # A seam at frame 10 where everything jumps 5 cm and then stands still: v 0.3 m/s -> 0.
    q = np.zeros((20, 20, 3))
    q[:10, :, 0] = 0.01 * np.arange(10)[:, None]     # 0.3 m/s at 30 Hz
    q[10:, :, 0] = 0.09 + 0.05
    seams = seam_metrics(q, np.full((20, 20), 2, np.uint8), np.arange(20) / 30.0,
                         [{"kind": "real", "first": 0, "last": 9}, {"kind": "real", "first": 10, "last": 19}])
    assert abs(seams[0]["pose_step_max_m"] - 0.05) < 1e-12          # frame 9 at 0.09, frame 10 at 0.14
    # Steps of 1 cm, then the 5 cm pop, then none: the velocity changes by 4 cm and then 5 cm
    # a frame (1.2 and 1.5 m/s at 30 Hz); the seam counts the larger.
    assert abs(seams[0]["velocity_change_mean_ms"] - 1.5) < 1e-9
    assert abs(seams[0]["velocity_change_max_ms"] - 1.5) < 1e-9
    ranges = [{"kind": "real", "first": 0, "last": 9}, {"kind": "real", "first": 10, "last": 19}]
    assert real_velocity_change(q, np.full((20, 20), 2, np.uint8), np.arange(20) / 30.0, ranges) < 1e-9


def test_report_of_a_joined_real_take(tmp_path, capsys):
    a = read_msrc12(DATA / "msrc12" / "P1_1_3A_p06.csv")
    b = read_msrc12(DATA / "msrc12" / "P3_1_7A_p10.csv")
    joined = join_takes([a, b], ["a", "b"], method="slerp").take
    figures = measure(joined)
    synthetic = joined.meta["ranges"][1]
    seam_lengths = bone_length_samples(joined.positions[[synthetic["first"] - 1, synthetic["last"] + 1]])
    # bones move between their lengths at the two seams, no further
    assert figures["transition_bone_change_max_m"] <= np.abs(np.diff(seam_lengths, axis=0)).max() + 1e-6
    assert len(figures["seams"]) == 2 and figures["synthetic_frames"] > 0
    assert figures["foot_skate"]["contacts"] > 0
    path = tmp_path / "joined.xml"
    write_take(joined, path)
    assert main(["report", str(path), "--width", "80"]) == 0
    text = capsys.readouterr().out
    assert "joint speed over time" in text and "░" in text and "█" in text
    lines = text.splitlines()
    plot = [l for l in lines if "│" in l]
    assert len(plot) == 8 and all(len(l) <= 80 for l in plot)
    assert main(["report", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["transitions"][0]["max_change_m"] <= np.abs(np.diff(seam_lengths, axis=0)).max() + 1e-4
    assert data["real_velocity_change_p95_ms"] > 0


def test_report_refuses_an_untracked_take(tmp_path):
    take, _ = rigid_take(frames=5)
    write_take(Take(take.times, take.positions, np.zeros_like(take.states)), tmp_path / "t.xml")
    assert main(["report", str(tmp_path / "t.xml")]) == 2
