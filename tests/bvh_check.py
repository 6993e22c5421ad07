"""Reading a written BVH back with the BVH reader (a second implementation of forward
kinematics) and putting its joints next to the take's, for the conversion tests."""

from __future__ import annotations

import numpy as np

from kiosk_mocap.formats.bvh import global_transforms, read_bvh
from kiosk_mocap.formats.bvh_write import LEAVES, PROFILES
from kiosk_mocap.motion.space import camera_to_character_rotation, to_character
from kiosk_mocap.skeleton import JOINT_COUNT, PARENTS

SCALE = {"cm": 100.0, "m": 1.0, "mm": 1000.0}


def kinect_joints_from_bvh(path, profile="humanik"):
    """(frames, 20, 3) Kinect joint positions in the file's units, and the Bvh."""
    bvh = read_bvh(path)
    names = PROFILES[profile].names
    positions, orientations = global_transforms(bvh.skeleton, bvh.values)
    out = np.full((bvh.frame_count, JOINT_COUNT, 3), np.nan)
    index = {name: i for i, name in enumerate(bvh.skeleton.names)}
    for joint in range(JOINT_COUNT):
        if joint in names and names[joint] in index:
            out[:, joint] = positions[:, index[names[joint]]]
        elif joint in LEAVES:
            # An End Site of the parent joint (thesis layout).
            parent = index[names[PARENTS[joint]]]
            end = bvh.skeleton.end_sites[parent]
            out[:, joint] = positions[:, parent] + orientations[:, parent] @ end
    return out, bvh


def expected_joints(take, report):
    """The take's joints in the converter's character space and units."""
    rotation = camera_to_character_rotation(take.gravity())
    return to_character(take.positions, rotation, report.floor_height, SCALE[report.units])
