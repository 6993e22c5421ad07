"""BVH parsing, validation and forward kinematics."""

from __future__ import annotations

import itertools
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kiosk_mocap.errors import InputError
from kiosk_mocap.formats import bvh
from realdata import DATA, full_set

CMU = DATA / "cmu"

# Tabs, runs of spaces, a brace on the JOINT line, a 6-channel root in an unusual order, a joint
# with position channels, a joint without channels, End Sites.
SMALL = """HIERARCHY
ROOT Hips
{
\tOFFSET 1.0   2.0 3.0
\tCHANNELS 6 Zrotation Xposition Yposition Zposition Xrotation Yrotation
\tJOINT Chest {
\t\tOFFSET 0 10 0
\t\tCHANNELS 3 Yrotation Xrotation Zrotation
\t\tJOINT Head
\t\t{
\t\t\tOFFSET 0 5 0
\t\t\tCHANNELS 0
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 0 3 0
\t\t\t}
\t\t}
\t}
\tJOINT Slider
\t{
\t\tOFFSET 4 0 0
\t\tCHANNELS 4 Xposition Zrotation Yposition Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 1 0 0
\t\t}
\t}
}
MOTION
Frames:    2
Frame Time:\t0.033333
0 0 0 0 0 0   0 0 0   0 0 0 0
10 1 2 3 20 30   40 50 60   1.5 70 2.5 80
"""


def test_parses_hierarchy_and_motion(tmp_path):
    path = tmp_path / "small.bvh"
    path.write_text(SMALL.replace("\n", "\r\n"))
    clip = bvh.read_bvh(path)
    skeleton = clip.skeleton
    assert skeleton.names == ("Hips", "Chest", "Head", "Slider")
    assert skeleton.parents.tolist() == [-1, 0, 1, 0]
    np.testing.assert_array_equal(skeleton.offsets, [[1, 2, 3], [0, 10, 0], [0, 5, 0], [4, 0, 0]])
    assert skeleton.channels == (
        ("Zrotation", "Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation"),
        ("Yrotation", "Xrotation", "Zrotation"), (), ("Xposition", "Zrotation", "Yposition", "Xrotation"))
    assert skeleton.end_sites[0] is None and skeleton.end_sites[1] is None
    np.testing.assert_array_equal(skeleton.end_sites[2], [0, 3, 0])
    np.testing.assert_array_equal(skeleton.end_sites[3], [1, 0, 0])
    assert skeleton.channel_count == 13
    assert skeleton.channel_starts.tolist() == [0, 6, 9, 9]
    assert skeleton.rotation_columns().tolist() == [0, 4, 5, 6, 7, 8, 10, 12]
    assert skeleton.position_columns().tolist() == [1, 2, 3, 9, 11]
    assert clip.frame_count == 2 and clip.frame_time == pytest.approx(0.033333)
    np.testing.assert_array_equal(clip.values[1], [10, 1, 2, 3, 20, 30, 40, 50, 60, 1.5, 70, 2.5, 80])


def test_keywords_are_case_insensitive_and_names_may_have_spaces():
    text = SMALL.replace("End Site", "end site").replace("ROOT Hips", "ROOT My Hips")
    clip = bvh.parse_bvh(text.replace("CHANNELS 3 Yrotation", "channels 3 YROTATION"))
    assert clip.skeleton.names[0] == "My Hips"
    assert clip.skeleton.channels[1][0] == "Yrotation"


def _error(text: str) -> InputError:
    with pytest.raises(InputError) as caught:
        bvh.parse_bvh(text, "clip.bvh")
    assert caught.value.exit_code == 2
    assert caught.value.path == "clip.bvh"
    return caught.value


def _line_of(text: str, needle: str, occurrence: int = 0) -> int:
    hits = [i for i, line in enumerate(text.split("\n"), 1) if needle in line]
    return hits[occurrence]


def test_wrong_value_count_names_the_line():
    text = SMALL.replace("10 1 2 3 20 30   40 50 60   1.5 70 2.5 80", "10 1 2 3 20 30 40 50 60 1.5 70 2.5")
    error = _error(text)
    assert error.line == _line_of(text, "10 1 2 3 20")
    assert "12 values, expected 13" in error.message


def test_non_numeric_value_names_the_line_and_value():
    text = SMALL.replace("40 50 60", "40 abc 60")
    error = _error(text)
    assert error.line == _line_of(text, "40 abc 60")
    assert "'abc'" in error.message and "value 8" in error.message


@pytest.mark.parametrize("bad", ["nan", "inf", "-Infinity"])
def test_non_finite_value_names_the_line(bad):
    text = SMALL.replace("0 0 0 0 0 0   0 0 0   0 0 0 0", f"0 0 0 0 0 0 0 0 0 0 0 0 {bad}")
    error = _error(text)
    assert error.line == _line_of(text, bad)
    assert "not finite" in error.message


@pytest.mark.parametrize("declared, held", [(3, 2), (1, 2)])
def test_frames_count_mismatch_says_both_counts(declared, held):
    text = SMALL.replace("Frames:    2", f"Frames: {declared}")
    error = _error(text)
    assert f"Frames: {declared}" in error.message and f"holds {held}" in error.message
    assert error.line == _line_of(text, "Frames:")


def test_missing_closing_brace():
    text = SMALL.replace("\t\t\t}\n\t\t}\n\t}\n\tJOINT Slider", "\t\t\t}\n\t\t}\n\tJOINT Slider")
    # Chest is now never closed before the root closes: the root's '}' closes Chest and the
    # hierarchy ends inside the root.
    error = _error(text)
    assert "closing joint Hips" in error.message
    assert error.line == _line_of(text, "MOTION")


def test_extra_closing_brace():
    text = SMALL.replace("}\nMOTION", "}\n}\nMOTION")
    error = _error(text)
    assert "unbalanced braces" in error.message
    assert error.line == _line_of(text, "MOTION") - 1


def test_unknown_keyword_names_the_line():
    text = SMALL.replace("\t\tOFFSET 0 10 0", "\t\tOFFSET 0 10 0\n\t\tSCALE 2")
    error = _error(text)
    assert "unknown keyword 'SCALE'" in error.message
    assert error.line == _line_of(text, "SCALE")


@pytest.mark.parametrize("replace, message", [
    (("CHANNELS 3 Yrotation Xrotation Zrotation", "CHANNELS 3 Yrotation Xrotation"), "says 3 but lists 2"),
    (("CHANNELS 3 Yrotation Xrotation Zrotation", "CHANNELS 3 Yrotation Xrotation Wrotation"),
     "unknown channel 'Wrotation'"),
    (("CHANNELS 3 Yrotation Xrotation Zrotation", "CHANNELS 3 Yrotation Xrotation Yrotation"), "twice"),
    (("CHANNELS 3 Yrotation Xrotation Zrotation", "CHANNELS x Yrotation Xrotation Zrotation"), "not a whole"),
    (("OFFSET 0 10 0", "OFFSET 0 ten 0"), "not a number: 'ten'"),
    (("Frame Time:\t0.033333", "Frame Time: 0"), "not a positive number"),
    (("Frames:    2", "Frames: two"), "not a frame count"),
    (("MOTION\n", "MOTIONS\n"), "no MOTION section"),
    (("HIERARCHY\n", ""), "must begin with HIERARCHY"),
])
def test_header_errors(replace, message):
    text = SMALL.replace(*replace)
    error = _error(text)
    assert message in error.message


def test_missing_file_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        bvh.read_bvh(tmp_path / "missing.bvh")


# ------------------------------------------------------------------ forward kinematics

CHAIN = """HIERARCHY
ROOT Root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Upper
  {
    OFFSET 0 2 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Lower
    {
      OFFSET 3 0 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 1 0 0
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.01
0 0 0 0 0 0 0 0 0 0 0 0
10 20 30 0 0 90 90 0 0 0 90 0
"""


def test_three_joint_chain_against_a_hand_calculation():
    clip = bvh.parse_bvh(CHAIN)
    positions, orientations = bvh.global_transforms(clip.skeleton, clip.values)
    ends = bvh.end_site_positions(clip.skeleton, positions, orientations)
    # Frame 0, no rotation: the offsets simply add up.
    np.testing.assert_allclose(positions[0], [[0, 0, 0], [0, 2, 0], [3, 2, 0]], atol=1e-12)
    np.testing.assert_allclose(ends[0, 2], [4, 2, 0], atol=1e-12)
    assert np.isnan(ends[0, :2]).all()
    # Frame 1: root at (10, 20, 30) turned 90 deg about Y (x -> -z); Upper 90 deg about Z
    # (x -> y); Lower 90 deg about X (y -> z, which does not move its x-pointing End Site).
    # Upper = root + Ry(2 up) = (10, 22, 30).
    # Lower = Upper + Ry Rz (3, 0, 0) = Upper + Ry (0, 3, 0) = (10, 25, 30).
    # End  = Lower + Ry Rz Rx (1, 0, 0) = Lower + Ry Rz (1, 0, 0) = Lower + (0, 1, 0).
    np.testing.assert_allclose(positions[1], [[10, 20, 30], [10, 22, 30], [10, 25, 30]], atol=1e-12)
    np.testing.assert_allclose(ends[1, 2], [10, 26, 30], atol=1e-12)


def test_channel_order_is_the_matrix_product_order():
    # Root Zrotation 90 then Xrotation 90 as listed: R = Rz(90) @ Rx(90). The Upper offset
    # (0, 2, 0): Rx turns y into z, then Rz leaves z alone -> (0, 0, 2). Had the order been
    # Rx @ Rz, Rz would turn y into -x first -> (-2, 0, 0).
    clip = bvh.parse_bvh(CHAIN)
    values = np.zeros((1, 12))
    values[0, 3:5] = [90, 90]
    positions = bvh.forward_kinematics(clip.skeleton, values)
    np.testing.assert_allclose(positions[0, 1], [0, 0, 2], atol=1e-12)


def _random_chain(orders: list[str]) -> str:
    lines = ["HIERARCHY", "ROOT J0", "{", "OFFSET 0.5 -1 2",
             "CHANNELS 6 Xposition Yposition Zposition " + " ".join(f"{a}rotation" for a in orders[0])]
    for depth, order in enumerate(orders[1:], 1):
        lines += [f"JOINT J{depth}", "{", f"OFFSET {depth} {2 - depth} {0.5 * depth}",
                  "CHANNELS 3 " + " ".join(f"{a}rotation" for a in order)]
    lines += ["End Site", "{", "OFFSET 0 1 1", "}"] + ["}"] * len(orders)
    return "\n".join(lines) + "\nMOTION\nFrames: 0\nFrame Time: 0.01\n"


def _reference_positions(skeleton: bvh.BvhSkeleton, values: np.ndarray, orders: list[str]) -> np.ndarray:
    """Frame by frame with scipy: intrinsic Euler angles in channel order, composed by hand."""
    result = np.zeros((len(values), len(orders) + 1, 3))
    for f, row in enumerate(values):
        position = row[:3] + skeleton.offsets[0]
        rotation = Rotation.from_euler(orders[0], row[3:6], degrees=True)
        result[f, 0] = position
        column = 6
        for joint, order in enumerate(orders[1:], 1):
            position = position + rotation.apply(skeleton.offsets[joint])
            rotation = rotation * Rotation.from_euler(order, row[column:column + 3], degrees=True)
            column += 3
            result[f, joint] = position
        result[f, -1] = position + rotation.apply(skeleton.end_sites[-1])
    return result


@pytest.mark.parametrize("root_order", ["".join(p) for p in itertools.permutations("XYZ")])
def test_random_angles_in_every_channel_order_match_scipy(root_order):
    orders = [root_order] + ["".join(p) for p in itertools.permutations("XYZ")]
    skeleton = bvh.parse_bvh(_random_chain(orders)).skeleton
    rng = np.random.default_rng(sum(map(ord, root_order)))
    values = rng.uniform(-180, 180, size=(50, skeleton.channel_count))
    values[:, :3] = rng.uniform(-100, 100, size=(50, 3))
    positions, orientations = bvh.global_transforms(skeleton, values)
    ends = bvh.end_site_positions(skeleton, positions, orientations)
    got = np.concatenate([positions, ends[:, -1:]], axis=1)
    np.testing.assert_allclose(got, _reference_positions(skeleton, values, orders), atol=1e-9)


def test_position_channels_add_to_or_replace_the_offset():
    text = SMALL.replace("Frames:    2", "Frames: 1").rsplit("\n", 2)[0] + "\n"
    clip = bvh.parse_bvh(text.replace("0 0 0 0 0 0   0 0 0   0 0 0 0", "0 5 6 7 0 0 0 0 0 0 0 0 0"))
    added = bvh.forward_kinematics(clip.skeleton, clip.values)
    replaced = bvh.forward_kinematics(clip.skeleton, clip.values, position_channels="replace")
    np.testing.assert_allclose(added[0, 0], [6, 8, 10])      # OFFSET (1, 2, 3) + (5, 6, 7)
    np.testing.assert_allclose(replaced[0, 0], [5, 6, 7])    # Blender: the OFFSET is ignored
    # Slider has Xposition and Yposition only: added (4, 0, 0) + (0, 0, 0); replaced (0, 0, 0).
    np.testing.assert_allclose(added[0, 3] - added[0, 0], [4, 0, 0])
    np.testing.assert_allclose(replaced[0, 3] - replaced[0, 0], [0, 0, 0])
    with pytest.raises(ValueError):
        bvh.forward_kinematics(clip.skeleton, clip.values, position_channels="ignore")


def test_values_of_the_wrong_width_are_refused():
    skeleton = bvh.parse_bvh(CHAIN).skeleton
    with pytest.raises(ValueError, match=r"\(frames, 12\)"):
        bvh.forward_kinematics(skeleton, np.zeros((3, 11)))


# ------------------------------------------------------------------ real files


def test_every_cmu_file_reads():
    files = sorted(full_set("cmu").glob("*.bvh"))
    assert len(files) >= 20
    for path in files:
        clip = bvh.read_bvh(path)
        skeleton = clip.skeleton
        assert len(skeleton) == 31 and skeleton.channel_count == 96, path.name
        assert skeleton.names[0] == "Hips" and skeleton.channels[0][:3] == (
            "Xposition", "Yposition", "Zposition")
        assert all(c == ("Zrotation", "Yrotation", "Xrotation") for c in skeleton.channels[1:])
        assert sum(e is not None for e in skeleton.end_sites) == 7   # head, 2 toes, 2 x 2 hand ends
        assert clip.fps == pytest.approx(120, rel=1e-4)
        header_frames = int(path.read_text().split("Frames:")[1].split()[0])
        assert clip.frame_count == header_frames


def test_cmu_rest_skeleton_is_a_plausible_person():
    clip = bvh.read_bvh(CMU / "cmu_08_01.bvh")
    skeleton = clip.skeleton
    positions = bvh.forward_kinematics(skeleton, bvh.rest_values(skeleton))[0]
    # The OFFSET pose: feet below the hips, head above, left on +X.
    assert positions[skeleton.index("LeftFoot"), 1] < positions[0, 1] < positions[skeleton.index("Head"), 1]
    assert positions[skeleton.index("LeftUpLeg"), 0] > 0 > positions[skeleton.index("RightUpLeg"), 0]


BLENDER_DUMP = Path(__file__).resolve().parent / "blender" / "bvh_positions.py"


def _blender_positions(path: Path, tmp_path: Path) -> dict:
    import json
    import subprocess

    out = tmp_path / "blender.json"
    subprocess.run(["blender", "-b", "--factory-startup", "--python-exit-code", "1",
                    "--python", str(BLENDER_DUMP), "--", str(path), str(out)],
                   check=True, capture_output=True, timeout=120)
    return json.loads(out.read_text())


@pytest.mark.skipif(shutil.which("blender") is None or not BLENDER_DUMP.exists(),
                    reason="needs Blender and tests/blender/bvh_positions.py")
@pytest.mark.parametrize("case", ["cmu", "every-order"])
def test_matches_blenders_own_importer(case, tmp_path):
    if case == "cmu":
        lines = (CMU / "cmu_08_01.bvh").read_text().splitlines()
        at = next(i for i, line in enumerate(lines) if line.startswith("Frames:"))
        lines[at] = "Frames: 40"
        text = "\n".join(lines[:at + 2 + 40]) + "\n"
    else:
        # A root OFFSET that is not zero: Blender ignores it when the root has position
        # channels, which is position_channels="replace".
        orders = ["YXZ"] + ["".join(p) for p in itertools.permutations("XYZ")]
        text = _random_chain(orders)
        skeleton = bvh.parse_bvh(text).skeleton
        rng = np.random.default_rng(7)
        values = rng.uniform(-170, 170, size=(20, skeleton.channel_count))
        body = "\n".join(" ".join(f"{v:.6f}" for v in row) for row in values)
        text = text.replace("Frames: 0", "Frames: 20") + body + "\n"
    path = tmp_path / "clip.bvh"
    path.write_text(text)
    clip = bvh.read_bvh(path)
    mode = "add" if case == "cmu" else "replace"
    positions = bvh.forward_kinematics(clip.skeleton, clip.values, position_channels=mode)
    blender = _blender_positions(path, tmp_path)
    assert blender["last"] - blender["first"] + 1 == clip.frame_count
    scale = np.abs(positions).max()
    for joint, name in enumerate(clip.skeleton.names):
        heads = np.array(blender["heads"][name])
        # Blender keeps poses in 32-bit floats.
        np.testing.assert_allclose(heads, positions[:, joint], rtol=0, atol=2e-6 * scale, err_msg=name)


def test_byte_order_mark_and_blank_lines_before_the_header(tmp_path):
    path = tmp_path / "bom.bvh"
    path.write_bytes(b"\xef\xbb\xbf\n" + SMALL.replace("MOTION\n", "MOTION\n\n").encode())
    assert bvh.read_bvh(path).skeleton.names[0] == "Hips"
    assert bvh.parse_bvh("\ufeff" + SMALL).frame_count == 2
