"""A skeleton with its animation as node transforms: what every handoff format is written from.

Each format (glTF, FBX through Blender, Maya ASCII) is written from the BVH our converter made,
read back by our BVH reader: the same rest offsets, the same root positions and the same joint
rotations, rounded as the BVH prints them. So every file says exactly what the BVH says, and the
BVH's measured accuracy (convert's table) is the accuracy of each of them.

A node's local transform is translate(offset + animated translation) @ rotation, parent first
(glTF's T·R, Maya's joint without orient, the BVH convention of formats/bvh.py). The rest pose
is the T-pose: every rotation the identity.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..formats import bvh as bvh_format
from ..formats.bvh import Bvh
from ..skeleton import Take

# Metres per unit of the lengths convert writes.
METRES_PER_UNIT = {"cm": 0.01, "m": 1.0, "mm": 0.001}


@dataclass(frozen=True, eq=False)
class Rig:
    """names      (J,) joint names, parents first (BVH order)
    parents    (J,) parent index, -1 for the root
    offsets    (J, 3) rest offset of each joint from its parent, in `units`
    end_sites  per joint, the (3,) offset of its End Site or None
    root       (F, 3) root position per frame, in `units` (the root's rest offset is 0)
    rotations  (F, J, 3, 3) local rotation of every joint per frame (column vectors)
    euler      (F, J, 3) the same rotations as the BVH's degrees, in `rotation_order`
    fps        frames per second; frame k is at k / fps seconds
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    end_sites: tuple[np.ndarray | None, ...]
    root: np.ndarray
    rotations: np.ndarray
    euler: np.ndarray
    rotation_order: str
    fps: float
    units: str

    @property
    def frame_count(self) -> int:
        return int(self.root.shape[0])

    def scaled_to(self, units: str) -> "Rig":
        """The same rig with lengths in other units."""
        factor = METRES_PER_UNIT[self.units] / METRES_PER_UNIT[units]
        return Rig(self.names, self.parents, self.offsets * factor,
                   tuple(None if e is None else e * factor for e in self.end_sites),
                   self.root * factor, self.rotations, self.euler, self.rotation_order,
                   self.fps, units)

    def global_positions(self) -> np.ndarray:
        """(F, J, 3) joint positions by forward kinematics, in `units`."""
        frames, joints = self.rotations.shape[:2]
        positions = np.empty((frames, joints, 3))
        orientations = np.empty_like(self.rotations)
        for joint, parent in enumerate(self.parents):
            if parent < 0:
                positions[:, joint] = self.root + self.offsets[joint]
                orientations[:, joint] = self.rotations[:, joint]
            else:
                positions[:, joint] = positions[:, parent] + orientations[:, parent] @ self.offsets[joint]
                orientations[:, joint] = orientations[:, parent] @ self.rotations[:, joint]
        return positions

    def rest_positions(self) -> np.ndarray:
        """(J, 3) joint positions in the T-pose rest, the root at the origin."""
        rest = np.zeros((len(self.names), 3))
        for joint, parent in enumerate(self.parents):
            rest[joint] = self.offsets[joint] + (rest[parent] if parent >= 0 else 0.0)
        return rest


def rig_from_bvh(clip: Bvh, units: str = "cm") -> Rig:
    """The rig of a BVH written by our converter: the root has position and rotation channels,
    every other joint three rotation channels in one order. `units` are the file's lengths."""
    skeleton = clip.skeleton
    if units not in METRES_PER_UNIT:
        raise InputError(f"unknown units {units!r}", hint=f"choose one of {', '.join(METRES_PER_UNIT)}")
    orders = {"".join(c[0] for c in channels if c.endswith("rotation")) for channels in skeleton.channels}
    root_positions = [c for c in skeleton.channels[0] if c.endswith("position")]
    if len(orders) != 1 or len(next(iter(orders))) != 3 or root_positions != list(bvh_format.CHANNEL_NAMES[:3]) \
            or any(c.endswith("position") for channels in skeleton.channels[1:] for c in channels):
        raise InputError("this BVH is not laid out as kiosk-mocap writes it (root X/Y/Z position, "
                         "then three rotations per joint in one order)", clip.source,
                         hint="convert the take with kiosk-mocap convert, or import the BVH first")
    order = next(iter(orders))
    translations, rotations = bvh_format.local_transforms(skeleton, clip.values)
    rotation_columns = skeleton.rotation_columns()
    euler = clip.values[:, rotation_columns].reshape(clip.frame_count, len(skeleton), 3)
    return Rig(skeleton.names, skeleton.parents.copy(), skeleton.offsets.copy(), skeleton.end_sites,
               translations[:, 0] - skeleton.offsets[0], rotations, euler, order, clip.fps, units)


def bvh_file_from(motion: "Take | str | os.PathLike", folder: Path, units: str = "cm",
                  **convert_options) -> tuple[Path, object | None]:
    """A BVH file of ours for `motion`: a take converted by convert_take (with
    `convert_options`) into `folder`, with convert's report, or the BVH file named."""
    if isinstance(motion, Take):
        from ..convert import convert_take   # the converter imports heavy modules; only here
        bvh_path = Path(folder) / "take.bvh"
        return bvh_path, convert_take(motion, bvh_path, units=units, **convert_options)
    return Path(motion), None


def rig_from(motion: "Take | Bvh | Rig | str | os.PathLike", units: str = "cm",
             **convert_options) -> tuple[Rig, object | None]:
    """A rig from a take (converted by convert_take with `convert_options`; its report is
    returned too), a parsed BVH or a BVH file of ours (in `units`), or a rig as it is."""
    if isinstance(motion, Rig):
        return motion, None
    if isinstance(motion, Bvh):
        return rig_from_bvh(motion, units), None
    with tempfile.TemporaryDirectory(prefix="kiosk-mocap-") as folder:
        bvh_path, report = bvh_file_from(motion, Path(folder), units, **convert_options)
        return rig_from_bvh(bvh_format.read_bvh(bvh_path), units), report
