"""Humanoid BVH hierarchies mapped onto the Kinect joints by their structure, names as hints:
one small hand-written hierarchy per naming scheme (Bandai Namco, the 3ds Max-style CMU
conversion, Mixamo, Truebones' Biped layout), each also with its names replaced by meaningless
ones, sides told by the rest pose, and non-humanoids refused with the missing chain."""

from __future__ import annotations

import re

import pytest

from kiosk_mocap.errors import InputError
from kiosk_mocap.formats import bvh, bvh_import, bvh_structure
from kiosk_mocap.skeleton import JOINT_NAMES

END = None


def hierarchy(tree) -> bvh.BvhSkeleton:
    """A skeleton from nested (name, offset, children); name None is an End Site."""
    lines = ["HIERARCHY"]

    def emit(node, root):
        name, offset, children = node
        if name is None:
            lines.extend(["End Site", "{", "OFFSET " + " ".join(map(str, offset)), "}"])
            return
        lines.extend([("ROOT " if root else "JOINT ") + name, "{", "OFFSET " + " ".join(map(str, offset)),
                      "CHANNELS " + ("6 Xposition Yposition Zposition " if root else "3 ")
                      + "Zrotation Xrotation Yrotation"])
        for child in children:
            emit(child, False)
        lines.append("}")

    emit(tree, True)
    return bvh.parse_bvh("\n".join(lines) + "\nMOTION\nFrames: 0\nFrame Time: 0.0333333\n").skeleton


def sided(build, mirror_x=1.0):
    """Left and right copies of a limb builder (side word, sign of x)."""
    return build("L", mirror_x), build("R", -mirror_x)


def bandai():
    # Bandai Namco Research Motiondataset names, centimetres, T-pose, facing +Z, left on +X.
    arm = lambda s, x: (f"Shoulder_{s}", [x * 3, 12, 0], [(f"UpperArm_{s}", [x * 14, 0, 0], [
        (f"LowerArm_{s}", [x * 28, 0, 0], [(f"Hand_{s}", [x * 25, 0, 0], [(END, [x * 16, 0, 0], [])])])])])
    leg = lambda s, x: (f"UpperLeg_{s}", [x * 9, -6, 0], [(f"LowerLeg_{s}", [0, -42, 0], [
        (f"Foot_{s}", [0, -41, 0], [(f"Toes_{s}", [0, -6, 12], [(END, [0, 0, 6], [])])])])])
    return ("Hips", [0, 95, 0], [*sided(leg), ("Spine", [0, 10, 0], [("Chest", [0, 22, 0], [
        *sided(arm), ("Neck", [0, 18, 0], [("Head", [0, 9, 0], [(END, [0, 20, 0], [])])])])])])


BANDAI = {"HipCenter": "Hips", "Spine": "Spine", "ShoulderCenter": "Neck", "Head": "Head",
          "ShoulderLeft": "UpperArm_L", "ElbowLeft": "LowerArm_L", "WristLeft": "Hand_L",
          "HandLeft": "Hand_L End Site", "HipLeft": "UpperLeg_L", "KneeLeft": "LowerLeg_L",
          "AnkleLeft": "Foot_L", "FootLeft": "Toes_L"}


def cmu_max():
    # The 3ds Max-friendly CMU conversion: LeftHip/LeftKnee..., lowercase hand, thumb beside it.
    def arm(s, x):
        side = "Left" if s == "L" else "Right"
        return (f"{side}Collar", [x * 2, 14, 0], [(f"{side}Shoulder", [x * 15, 2, 0], [
            (f"{side}Elbow", [x * 29, 0, 0], [(f"{side}Wrist", [x * 24, 0, 0], [
                (f"{s.lower()}hand", [x * 6, 0, 0], [(END, [x * 4, 0, 0], [])]),
                (f"{s}Thumb", [x * 2, 0, 3], [(END, [x * 3, 0, 2], [])])])])])])

    def leg(s, x):
        side = "Left" if s == "L" else "Right"
        return (f"{side}Hip", [x * 9, -8, 1], [(f"{side}Knee", [0, -43, 0], [
            (f"{side}Ankle", [0, -42, 0], [(f"{side}Toe", [0, -5, 13], [(END, [0, 0, 4], [])])])])])

    return ("Hips", [0, 98, 0], [*sided(leg), ("Chest", [0, 12, 0], [("Chest2", [0, 20, 0], [
        *sided(arm), ("Neck", [0, 16, 0], [("Head", [0, 10, 0], [(END, [0, 19, 0], [])])])])])])


CMU_MAX = {"HipCenter": "Hips", "Spine": "Chest", "ShoulderCenter": "Neck", "Head": "Head",
           "ShoulderLeft": "LeftShoulder", "ElbowLeft": "LeftElbow", "WristLeft": "LeftWrist",
           "HandLeft": "lhand", "HipLeft": "LeftHip", "KneeLeft": "LeftKnee", "AnkleLeft": "LeftAnkle",
           "FootLeft": "LeftToe"}


def mixamo():
    # Mixamo, with its namespace, finger chains, HeadTop_End and a twist-free arm.
    n = lambda name: "mixamorig:" + name

    def arm(s, x):
        side = "Left" if s == "L" else "Right"
        fingers = [(n(f"{side}Hand{f}1"), [x * 9, 0, z], [(n(f"{side}Hand{f}2"), [x * 3, 0, 0], [
            (n(f"{side}Hand{f}3"), [x * 2.5, 0, 0], [(END, [x * 2, 0, 0], [])])])])
            for f, z in (("Index", 2), ("Middle", 0), ("Ring", -2))]
        return (n(f"{side}Shoulder"), [x * 5, 11, 0], [(n(f"{side}Arm"), [x * 12, 0, 0], [
            (n(f"{side}ForeArm"), [x * 27, 0, 0], [(n(f"{side}Hand"), [x * 25, 0, 0], fingers)])])])

    def leg(s, x):
        side = "Left" if s == "L" else "Right"
        return (n(f"{side}UpLeg"), [x * 9, -5, 0], [(n(f"{side}Leg"), [0, -42, 0], [
            (n(f"{side}Foot"), [0, -41, 0], [(n(f"{side}ToeBase"), [0, -6, 12], [
                (n(f"{side}Toe_End"), [0, 0, 6], [(END, [0, 0, 0], [])])])])])])

    return (n("Hips"), [0, 96, 0], [*sided(leg), (n("Spine"), [0, 10, 0], [(n("Spine1"), [0, 12, 0], [
        (n("Spine2"), [0, 12, 0], [*sided(arm), (n("Neck"), [0, 15, 0], [(n("Head"), [0, 10, 0], [
            (n("HeadTop_End"), [0, 18, 0], [(END, [0, 0, 0], [])])])])])])])])


MIXAMO = {"HipCenter": "Hips", "Spine": "Spine", "ShoulderCenter": "Neck", "Head": "Head",
          "ShoulderLeft": "LeftArm", "ElbowLeft": "LeftForeArm", "WristLeft": "LeftHand",
          "HandLeft": "LeftHandIndex1", "HipLeft": "LeftUpLeg", "KneeLeft": "LeftLeg",
          "AnkleLeft": "LeftFoot", "FootLeft": "LeftToeBase"}


def truebones():
    # Truebones' 3ds Max Biped layout: the thighs hang from the first spine joint, a twist
    # bone in the forearm, "Bip01 L ..." names.
    def arm(s, x):
        return (f"Bip01 {s} Clavicle", [x * 3, 13, 0], [(f"Bip01 {s} UpperArm", [x * 14, 0, 0], [
            (f"Bip01 {s} Forearm", [x * 28, 0, 0], [(f"Bip01 {s} ForeTwist", [x * 12, 0, 0], [
                (f"Bip01 {s} Hand", [x * 13, 0, 0], [(f"Bip01 {s} Finger0", [x * 8, 0, 0], [
                    (END, [x * 5, 0, 0], [])])])])])])])

    def leg(s, x):
        return (f"Bip01 {s} Thigh", [x * 9, -10, 0], [(f"Bip01 {s} Calf", [0, -43, 0], [
            (f"Bip01 {s} Foot", [0, -41, 0], [(f"Bip01 {s} Toe0", [0, -5, 13], [(END, [0, 0, 5], [])])])])])

    return ("Bip01", [0, 97, 0], [("Bip01 Pelvis", [0, 0, 0], [("Bip01 Spine", [0, 8, 0], [
        *sided(leg), ("Bip01 Spine1", [0, 14, 0], [("Bip01 Spine2", [0, 14, 0], [
            *sided(arm), ("Bip01 Neck", [0, 8, 0], [("Bip01 Head", [0, 10, 0], [(END, [0, 19, 0], [])])])])])])])])


TRUEBONES = {"HipCenter": "Bip01 Spine", "Spine": "Bip01 Spine1", "ShoulderCenter": "Bip01 Neck",
             "Head": "Bip01 Head", "ShoulderLeft": "Bip01 L UpperArm", "ElbowLeft": "Bip01 L Forearm",
             "WristLeft": "Bip01 L Hand", "HandLeft": "Bip01 L Finger0", "HipLeft": "Bip01 L Thigh",
             "KneeLeft": "Bip01 L Calf", "AnkleLeft": "Bip01 L Foot", "FootLeft": "Bip01 L Toe0"}

SCHEMES = {"bandai": (bandai, BANDAI), "cmu_max": (cmu_max, CMU_MAX), "mixamo": (mixamo, MIXAMO),
           "truebones": (truebones, TRUEBONES)}


def expected_points(left: dict[str, str]) -> dict[str, str]:
    """The left side's expectation mirrored to the right side's names."""
    def right(name):
        for a, b in (("Left", "Right"), ("_L", "_R"), (" L ", " R "), ("lhand", "rhand"), ("LThumb", "RThumb")):
            name = name.replace(a, b)
        return name
    out = dict(left)
    for kinect, point in left.items():
        if kinect.endswith("Left"):
            out[kinect[:-4] + "Right"] = right(point)
    return out


def mapped(skeleton) -> dict[str, str]:
    mapping = bvh_import.map_skeleton(skeleton)
    return {k: str(p).removeprefix("mixamorig:") for k, p in zip(JOINT_NAMES, mapping.points)}


def renamed(tree, names: dict):
    """Every name replaced by j0, j1, ... except twist bones' (told by name only)."""
    name, offset, children = tree
    if name is not None and "Twist" not in name:
        names[f"j{len(names)}"] = name
        name = f"j{len(names) - 1}"
    return (name, offset, [renamed(c, names) for c in children])


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_each_scheme_maps_onto_the_kinect_joints(scheme):
    build, left = SCHEMES[scheme]
    assert mapped(hierarchy(build())) == expected_points(left)


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_the_structure_alone_finds_the_same_joints(scheme):
    # Names replaced by j0, j1, ...: only the structure is left to go by.
    build, left = SCHEMES[scheme]
    names: dict[str, str] = {}
    skeleton = hierarchy(renamed(build(), names))
    mapping = bvh_import.map_skeleton(skeleton)
    assert mapping.scheme == "structure"
    found = {}
    for kinect, point in zip(JOINT_NAMES, mapping.points):
        text = re.sub(r"\bj\d+\b", lambda m: names[m.group()], str(point))
        found[kinect] = text.removeprefix("mixamorig:")
    assert found == expected_points(left)


def test_left_and_right_come_from_the_rest_pose_not_the_names():
    # Left and Right swapped in every name: the joints on +X (the character's left when it
    # faces +Z, as its feet say) are still the left ones.
    def swap(tree):
        name, offset, children = tree
        if name is not None:
            name = name.replace("_L", "\0").replace("_R", "_L").replace("\0", "_R")
        return (name, offset, [swap(c) for c in children])

    got = mapped(hierarchy(swap(bandai())))
    assert got["ElbowLeft"] == "LowerArm_R" and got["FootRight"] == "Toes_L"


def test_a_character_facing_minus_z_has_its_left_on_minus_x():
    def turn(tree):   # 180 degrees about Y: x and z change sign
        name, offset, children = tree
        return (name, [-offset[0], offset[1], -offset[2]], [turn(c) for c in children])

    names: dict[str, str] = {}
    skeleton = hierarchy(renamed(turn(bandai()), names))
    analysis = bvh_structure.analyse(skeleton)
    assert analysis.sides_from == "feet"
    assert names[skeleton.names[analysis.arms["Left"].middle]] == "LowerArm_L"


def test_a_quadruped_is_refused_naming_the_chain():
    leg = lambda x, z: ("leg", [x, -5, z], [("shin", [0, -40, 0], [(END, [0, -5, 5], [])])])
    tree = ("pelvis", [0, 50, 0], [leg(10, 0), leg(-10, 0), ("spine", [0, 0, 60], [
        leg(10, 0), leg(-10, 0), ("head", [0, 20, 20], [(END, [0, 5, 10], [])])])])
    with pytest.raises(bvh_structure.NotHumanoid, match="4 leg chains"):
        bvh_structure.analyse(hierarchy(tree))
    with pytest.raises(InputError, match="not a humanoid: 4 leg chains.*the file's joints are"):
        bvh_import.map_skeleton(hierarchy(tree))


def test_a_one_armed_hierarchy_is_refused_naming_the_arm_chain():
    tree = bandai()
    name, offset, (left_leg, right_leg, spine) = tree
    chest = spine[2][0]
    one_arm = (chest[0], chest[1], [c for c in chest[2] if c[0] != "Shoulder_R"])
    tree = (name, offset, [left_leg, right_leg, (spine[0], spine[1], [one_arm])])
    with pytest.raises(InputError, match="one arm chain leaving the upper spine"):
        bvh_import.map_skeleton(hierarchy(tree))


def test_the_real_cmu_files_map_as_their_names_say_and_the_structure_agrees():
    # Every real file keeps the mapping its names gave before the structure was read (the takes
    # come out byte for byte as before), and the structure alone finds the same joints.
    from pathlib import Path

    data = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "cmu"
    for path in sorted(data.glob("*.bvh")):
        hierarchy_text = path.read_text().split("MOTION", 1)[0]   # the motion is not needed
        skeleton = bvh.parse_bvh(hierarchy_text + "MOTION\nFrames: 0\nFrame Time: 0.01\n").skeleton
        mapping = bvh_import.map_skeleton(skeleton)
        assert mapping.scheme == "motionbuilder", path.name
        body = bvh_structure.analyse(skeleton)
        alone = [bvh_import._structural_point(skeleton, body, k)[1:] for k in range(len(JOINT_NAMES))]
        assert alone == list(zip(mapping.joint_indices, mapping.toward_indices)), path.name
