"""Writing BVH: the hierarchy of a fixed 20-joint skeleton in a naming profile, then motion.

Profiles:

- ``humanik`` (default): joint names MotionBuilder's HumanIK characterises automatically; all
  20 Kinect joints are BVH joints plus a neck and two clavicles at ShoulderCenter and a lower
  back at HipCenter (so shrugs, reaches and bends are kept), the five chain ends (head, hands, feet) carry an End Site.
- ``kinect``: the same hierarchy with the Kinect SDK joint names.
- ``thesis``: the layout of the 2013 thesis (its Table 4.1 and BVH sample): 15 joints, the
  head, hands and feet are End Sites, root named ``Hips``.

Every joint has three rotation channels; the channel order is written in the header and is the
order the angles are meant in (for "Zrotation Xrotation Yrotation": R = Rz @ Rx @ Ry).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import BinaryIO

import numpy as np

from ..motion.solve import (CLAVICLE_LEFT, CLAVICLE_RIGHT, FULL_RIG, LOWER_BACK, NECK, RIG_SIZE,
                            TRIANGLE_RIG, rig_order)
from ..skeleton import JOINT_INDEX, JOINT_NAMES
from .numtext import format_rows

J = JOINT_INDEX
LEAVES = (J["Head"], J["HandLeft"], J["HandRight"], J["FootLeft"], J["FootRight"])


@dataclass(frozen=True)
class BvhProfile:
    name: str
    names: dict[int, str]             # rig node -> BVH joint name
    parents: np.ndarray               # rig layout (motion.solve): FULL_RIG or TRIANGLE_RIG
    leaves_are_end_sites: bool        # thesis: head, hands, feet are End Sites, not joints
    rotation_order: str = "ZXY"       # channel order of every joint's rotation, root included

    def children(self, node: int) -> list[int]:
        return [int(c) for c in np.flatnonzero(self.parents == node)]

    def bvh_joints(self) -> list[int]:
        """Rig nodes that are BVH joints (with channels), in hierarchy (depth-first) order."""
        return [n for n in rig_order(self.parents) if not (self.leaves_are_end_sites and n in LEAVES)]


HUMANIK_NAMES = {
    J["HipCenter"]: "Hips", J["Spine"]: "Spine", J["ShoulderCenter"]: "Spine1", J["Head"]: "Head",
    J["ShoulderLeft"]: "LeftArm", J["ElbowLeft"]: "LeftForeArm", J["WristLeft"]: "LeftHand",
    J["HandLeft"]: "LeftFingerBase",
    J["ShoulderRight"]: "RightArm", J["ElbowRight"]: "RightForeArm", J["WristRight"]: "RightHand",
    J["HandRight"]: "RightFingerBase",
    J["HipLeft"]: "LeftUpLeg", J["KneeLeft"]: "LeftLeg", J["AnkleLeft"]: "LeftFoot",
    J["FootLeft"]: "LeftToeBase",
    J["HipRight"]: "RightUpLeg", J["KneeRight"]: "RightLeg", J["AnkleRight"]: "RightFoot",
    J["FootRight"]: "RightToeBase",
    NECK: "Neck", CLAVICLE_LEFT: "LeftShoulder", CLAVICLE_RIGHT: "RightShoulder", LOWER_BACK: "LowerBack",
}
# Table 4.1 of the thesis; its BVH sample names the root "Hips" (the table says "Hip").
THESIS_NAMES = {
    J["HipCenter"]: "Hips", J["Spine"]: "Chest", J["ShoulderCenter"]: "Neck",
    J["ShoulderLeft"]: "LeftCollar", J["ElbowLeft"]: "LeftUpArm", J["WristLeft"]: "LeftLowArm",
    J["ShoulderRight"]: "RightCollar", J["ElbowRight"]: "RightUpArm", J["WristRight"]: "RightLowArm",
    J["HipLeft"]: "LeftUpLeg", J["KneeLeft"]: "LeftLowLeg", J["AnkleLeft"]: "LeftFoot",
    J["HipRight"]: "RightUpLeg", J["KneeRight"]: "RightLowLeg", J["AnkleRight"]: "RightFoot",
}
KINECT_NAMES = dict(enumerate(JOINT_NAMES)) | {NECK: "Neck", CLAVICLE_LEFT: "ClavicleLeft",
                                               CLAVICLE_RIGHT: "ClavicleRight", LOWER_BACK: "LowerBack"}
PROFILES = {
    "humanik": BvhProfile("humanik", HUMANIK_NAMES, FULL_RIG, leaves_are_end_sites=False),
    "kinect": BvhProfile("kinect", KINECT_NAMES, FULL_RIG, leaves_are_end_sites=False),
    "thesis": BvhProfile("thesis", THESIS_NAMES, TRIANGLE_RIG, leaves_are_end_sites=True),
}


def end_site_offsets(offsets: np.ndarray) -> dict[int, np.ndarray]:
    """Where each chain end stops, beyond the last joint: nobody measures the top of the head,
    the fingertips or the toes, so they extend the last bone by a fixed share of its length
    (head: half the neck, pointing up; hand: the hand again; toe: half the foot)."""
    up = np.array([0.0, 1.0, 0.0])
    return {
        J["Head"]: up * 0.5 * np.linalg.norm(offsets[J["Head"]]),
        J["HandLeft"]: offsets[J["HandLeft"]].copy(),
        J["HandRight"]: offsets[J["HandRight"]].copy(),
        J["FootLeft"]: offsets[J["FootLeft"]] * 0.5,
        J["FootRight"]: offsets[J["FootRight"]] * 0.5,
    }


def _channels(order: str) -> str:
    return " ".join(f"{axis}rotation" for axis in order)


def hierarchy_text(profile: BvhProfile, offsets: np.ndarray, decimals: int = 4) -> str:
    """The HIERARCHY section for rig rest offsets (24, 3) in output units; root OFFSET is 0."""
    ends = end_site_offsets(offsets)
    lines = ["HIERARCHY"]

    def vec(v: np.ndarray) -> str:
        return " ".join(f"{x:.{decimals}f}" for x in np.where(np.abs(v) < 0.5 * 10.0 ** -decimals, 0.0, v))

    def joint_block(joint: int, depth: int) -> None:
        pad = "\t" * depth
        if joint == 0:
            lines.append(f"ROOT {profile.names[0]}")
            lines.append("{")
            lines.append(f"\tOFFSET {vec(np.zeros(3))}")
            lines.append(f"\tCHANNELS 6 Xposition Yposition Zposition {_channels(profile.rotation_order)}")
        else:
            lines.append(f"{pad}JOINT {profile.names[joint]}")
            lines.append(f"{pad}{{")
            lines.append(f"{pad}\tOFFSET {vec(offsets[joint])}")
            lines.append(f"{pad}\tCHANNELS 3 {_channels(profile.rotation_order)}")
        children = profile.children(joint)
        for child in children:
            if profile.leaves_are_end_sites and child in LEAVES:
                end_site(offsets[child], depth + 1)
            else:
                joint_block(child, depth + 1)
        if not children:
            end_site(ends[joint], depth + 1)
        lines.append(f"{pad}}}")

    def end_site(offset: np.ndarray, depth: int) -> None:
        pad = "\t" * depth
        lines.extend([f"{pad}End Site", f"{pad}{{", f"{pad}\tOFFSET {vec(offset)}", f"{pad}}}"])

    joint_block(0, 0)
    return "\n".join(lines) + "\n"


class BvhWriter:
    """Streams a BVH file: the header first (the frame count must be known), then motion in
    chunks of any size."""

    def __init__(self, stream: BinaryIO, profile: BvhProfile, offsets: np.ndarray,
                 frame_count: int, frame_time: float, decimals: int = 4):
        if offsets.shape != (RIG_SIZE, 3):
            raise ValueError(f"offsets must be ({RIG_SIZE}, 3)")
        self.stream = stream
        self.profile = profile
        self.decimals = decimals
        self.joints = profile.bvh_joints()
        self.frames_expected = frame_count
        self.frames_written = 0
        header = hierarchy_text(profile, offsets, decimals)
        header += f"MOTION\nFrames: {frame_count}\nFrame Time: {frame_time:.7f}\n"
        stream.write(header.encode("ascii"))

    def write(self, root_position: np.ndarray, euler: np.ndarray) -> None:
        """root_position (n, 3) in output units; euler (n, 24, 3) degrees in the profile's
        channel order, indexed by rig node (only the profile's BVH joints are written)."""
        n = len(root_position)
        if self.frames_written + n > self.frames_expected:
            raise ValueError("more frames than the header announced")
        values = np.concatenate([root_position, euler[:, self.joints].reshape(n, -1)], axis=1)
        self.stream.write(format_rows(values, self.decimals))
        self.frames_written += n

    def close(self) -> None:
        if self.frames_written != self.frames_expected:
            raise ValueError(f"{self.frames_written} frames written, header says {self.frames_expected}")
        self.stream.flush()
