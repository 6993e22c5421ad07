"""NTU RGB+D `.skeleton` (Kinect v2) and MSR Action3D-style text to takes: files written here by
hand from each format's description, property tests (write -> import -> the same joints), and
the import command recognising both."""

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from kiosk_mocap.errors import InputError
from kiosk_mocap.formats import detect, kinect_xml, msr_action3d, ntu_skeleton
from kiosk_mocap.skeleton import JOINT_INDEX, Take, TrackingState

J = JOINT_INDEX


def ntu_joint(x, y, z, state=2):
    return f"{x} {y} {z} 250.1 200.2 900.5 500.5 0.9 0.1 0.2 0.3 {state}"


def hand_written_ntu() -> str:
    """Two frames: the performer (id 7) in both, a second person (id 9) only in the second.
    Joint k of the performer sits at (k/100, 1 + k/100, 3 + k/100); ThumbLeft is Inferred."""
    lines = ["2"]
    for frame in range(2):
        bodies = [7] if frame == 0 else [9, 7]
        lines.append(str(len(bodies)))
        for body in bodies:
            lines.append(f"{body} 0 1 1 1 1 0 0.01 -0.02 2")
            lines.append("25")
            for k in range(25):
                base = 0.5 if body == 9 else 0.0
                lines.append(ntu_joint(base + k / 100 + frame, 1 + k / 100, 3 + k / 100, 1 if k == 22 else 2))
    return "\n".join(lines) + "\n"


def test_a_hand_written_ntu_file(tmp_path):
    path = tmp_path / "S001C001P001R001A001.skeleton"
    path.write_text(hand_written_ntu())
    assert detect.detect_format(path) == "ntu"
    take = ntu_skeleton.read_ntu_skeleton(path)
    assert len(take) == 2 and take.meta["body_id"] == 7 and take.meta["bodies"] == 2
    assert take.meta["kinect_v2_joints_dropped"] == ["Neck", "HandTipLeft", "ThumbLeft", "HandTipRight", "ThumbRight"]
    np.testing.assert_allclose(take.times, [0, 1 / 30])
    # v1 joint <- v2 index: HipCenter <- SpineBase (0), ShoulderCenter <- SpineShoulder (20),
    # Head <- Head (3), FootRight <- FootRight (19).
    for v1, v2 in (("HipCenter", 0), ("Spine", 1), ("ShoulderCenter", 20), ("Head", 3), ("FootRight", 19)):
        np.testing.assert_allclose(take.positions[1, J[v1]], [v2 / 100 + 1, 1 + v2 / 100, 3 + v2 / 100])
    assert (take.states == TrackingState.TRACKED).all()


def test_a_bad_ntu_file_names_the_line(tmp_path):
    path = tmp_path / "bad.skeleton"
    lines = hand_written_ntu().splitlines()
    lines[5] = "1 2 3"
    path.write_text("\n".join(lines))
    with pytest.raises(InputError) as caught:
        ntu_skeleton.read_ntu_skeleton(path)
    assert caught.value.line == 6 and "12" in caught.value.message
    path.write_text("\n".join(hand_written_ntu().splitlines()[:40]))
    with pytest.raises(InputError, match="ends where"):
        ntu_skeleton.read_ntu_skeleton(path)


def hand_written_msr(screen: bool) -> str:
    """One frame; joint k: world (k/50 - 0.2, k/40 - 0.3, 2 + k/100) m, or its pixels by
    hand: u = 160 - 285.63 X / Z, v = 120 - 285.63 Y / Z, depth in mm. Joint 5 not seen."""
    lines = ["1 20"]
    for k in range(20):
        x, y, z = k / 50 - 0.2, k / 40 - 0.3, 2 + k / 100
        c = 0 if k == 5 else 1
        if screen:
            lines.append(f"{160 - 285.63 * x / z!r} {120 - 285.63 * y / z!r} {z * 1000!r} {c}")
        else:
            lines.append(f"{x!r} {y!r} {z!r} {c}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("screen", [False, True])
def test_a_hand_written_msr_action3d_file(tmp_path, screen):
    path = tmp_path / "a01_s01_e01_skeleton.txt"
    path.write_text(hand_written_msr(screen))
    assert detect.detect_format(path) == "msr-action3d"
    take = msr_action3d.read_msr_action3d(path)
    assert take.meta["coordinates"] == ("screen" if screen else "world")
    for k in range(20):
        if k == 5:
            assert take.states[0, k] == TrackingState.NOT_TRACKED
            continue
        np.testing.assert_allclose(take.positions[0, k], [k / 50 - 0.2, k / 40 - 0.3, 2 + k / 100], atol=1e-9)


def test_a_truncated_msr_file_is_refused(tmp_path):
    path = tmp_path / "short.txt"
    path.write_text("\n".join(hand_written_msr(False).splitlines()[:15]))
    with pytest.raises(InputError, match="not a whole number of 20-joint frames"):
        msr_action3d.read_msr_action3d(path)


share = st.floats(-1.0, 1.0, allow_nan=False)


@st.composite
def takes(draw):
    frames = draw(st.integers(1, 5))
    # Joints inside the sensor's view (so their pixels lie inside a 320 x 240 depth image).
    xy = np.array(draw(st.lists(st.tuples(share, share), min_size=frames * 20, max_size=frames * 20)))
    z = np.array(draw(st.lists(st.floats(0.8, 4.0), min_size=frames * 20, max_size=frames * 20)))
    positions = np.stack([xy[:, 0] * 0.5 * z, xy[:, 1] * 0.4 * z, z], axis=1).reshape(frames, 20, 3)
    states = np.array(draw(st.lists(st.sampled_from([1, 2]), min_size=frames * 20, max_size=frames * 20)),
                      dtype=np.uint8).reshape(frames, 20)
    return Take(np.arange(frames) / 30.0, positions, states)


@settings(max_examples=25, deadline=None)
@given(take=takes())
def test_ntu_write_then_import_gives_the_same_joints(tmp_path_factory, take):
    path = tmp_path_factory.mktemp("ntu") / "t.skeleton"
    ntu_skeleton.write_ntu_skeleton(take, path)
    back = ntu_skeleton.read_ntu_skeleton(path)
    np.testing.assert_array_equal(back.positions, take.positions)
    np.testing.assert_array_equal(back.states, take.states)
    np.testing.assert_allclose(back.times, take.times)


@settings(max_examples=25, deadline=None)
@given(take=takes(), screen=st.booleans())
def test_msr_write_then_import_gives_the_same_joints(tmp_path_factory, take, screen):
    path = tmp_path_factory.mktemp("msr") / "t.txt"
    msr_action3d.write_msr_action3d(take, path, "screen" if screen else "world")
    back = msr_action3d.read_msr_action3d(path, fps=30.0)
    assert back.meta["coordinates"] == ("screen" if screen else "world")
    np.testing.assert_allclose(back.positions, take.positions, atol=1e-9 if screen else 0)
    assert (back.states == TrackingState.TRACKED).all()


def test_the_import_command_reads_both_and_says_what_it_dropped(tmp_path):
    ntu = tmp_path / "take.skeleton"
    ntu.write_text(hand_written_ntu())
    done = subprocess.run([sys.executable, "-m", "kiosk_mocap.cli", "import", str(ntu), "-o", str(tmp_path / "ntu.xml")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "(ntu, detected)" in done.stdout and "HandTipLeft" in done.stdout
    assert len(kinect_xml.read_take(tmp_path / "ntu.xml")) == 2
    msr = tmp_path / "a01.txt"
    msr.write_text(hand_written_msr(True))
    done = subprocess.run([sys.executable, "-m", "kiosk_mocap.cli", "import", str(msr), "-o", str(tmp_path / "msr.xml")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "screen coordinates (detected)" in done.stdout
