"""Turning a humanoid BVH clip (CMU, MotionBuilder/HumanIK, Mixamo, kiosk-mocap's own exports)
into a Kinect take.

Steps, each a pure function:

1. **Map joints** (`map_skeleton`): the hierarchy's structure (`bvh_structure`: the chain from
   the root to the head, two arms leaving the upper spine, two legs reaching down from the hips,
   left and right by the rest pose) places each of the 20 Kinect joints; names are hints that
   choose among the joints the structure allows. Names are compared without case and without a
   namespace prefix (``mixamorig:LeftArm`` -> ``LeftArm``) against `NAME_TABLE`, one naming
   scheme per entry, tried in order; the first scheme whose every point agrees with the
   structure is used as it is. A hierarchy that is not a humanoid is refused saying which chain
   is missing.
2. **Pose** the skeleton by forward kinematics (`bvh.global_transforms`) and read the mapped points.
3. **Units** (`detect_units`): the rest skeleton's standing height in file units (the longer leg's
   bone lengths from ankle to root plus the bone lengths from root to head, plus the head's End
   Site) is compared with a 1.6 m person; the unit among `UNITS` that makes it closest (on a log
   scale) wins, unless the caller names one.
4. **Place** in camera space (`place_in_camera_space`): character space (Y up, faces +Z, left +X)
   turned 180 degrees about Y, so (x, y, z) -> (-x, y, -z) (a rotation, never a mirror), the
   performer's average horizontal root position put `distance` metres straight ahead of the
   sensor (x = 0), and heights measured from the floor (the lowest foot joint over the clip)
   minus `sensor_height`.
5. **Rest frames**: leading frames that are a calibration pose, not motion, are dropped (see
   `leading_rest_frames`). Times are frame * frame time from the first kept frame, at the file's
   rate. Every joint is Tracked: mocap has no occlusion.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..skeleton import JOINT_COUNT, JOINT_INDEX, JOINT_NAMES, Take, TrackingState
from . import bvh, bvh_structure
from .bvh import Bvh, BvhSkeleton, PositionChannels

END = "End Site"


@dataclass(frozen=True)
class Point:
    """A point of a BVH skeleton: at `joint`, or `fraction` of the way from `joint` to `toward`
    (END for the joint's End Site, or another joint's name)."""

    joint: str
    toward: str | None = None
    fraction: float = 0.0

    def __str__(self) -> str:
        if self.toward is None or self.fraction == 0.0:
            return self.joint
        if self.fraction == 1.0:
            return f"{self.joint} {self.toward}" if self.toward == END else self.toward
        return f"{self.fraction:g} of {self.joint}->{self.toward}"


def _end(joint: str) -> Point:
    return Point(joint, END, 1.0)


def _sided(template: dict[str, tuple[Point, ...]], left: str = "Left",
           right: str = "Right") -> dict[str, tuple[Point, ...]]:
    """Expand entries written for the left side (`left` in names) to the right side as well."""
    def swap(name: str) -> str:
        return name.replace(left, right)

    table = dict(template)
    for joint, points in template.items():
        if joint.endswith("Left"):
            table[joint[:-4] + "Right"] = tuple(
                Point(swap(p.joint), None if p.toward is None else
                      (END if p.toward == END else swap(p.toward)), p.fraction) for p in points)
    return {name: table[name] for name in JOINT_NAMES}


NAME_TABLE: dict[str, dict[str, tuple[Point, ...]]] = {
    # kiosk-mocap's "kinect" export and any hierarchy using the SDK names: every joint is itself.
    # Without a joint of their own, the chain ends are their parent's End Site.
    "kinect": _sided({
        "HipCenter": (Point("HipCenter"),),
        "Spine": (Point("Spine"),),
        "ShoulderCenter": (Point("ShoulderCenter"),),
        "Head": (Point("Head"), _end("ShoulderCenter")),
        "ShoulderLeft": (Point("ShoulderLeft"),),
        "ElbowLeft": (Point("ElbowLeft"),),
        "WristLeft": (Point("WristLeft"),),
        "HandLeft": (Point("HandLeft"), _end("WristLeft")),
        "HipLeft": (Point("HipLeft"),),
        "KneeLeft": (Point("KneeLeft"),),
        "AnkleLeft": (Point("AnkleLeft"),),
        "FootLeft": (Point("FootLeft"), _end("AnkleLeft")),
    }),
    # The Bandai Namco Research Motiondataset: "_L"/"_R" suffixes; Spine is the lower back,
    # Chest the upper (where the clavicles start), Hand_L's End Site the hand's end.
    "bandai": _sided({
        "HipCenter": (Point("Hips"),),
        "Spine": (Point("Spine"),),
        "ShoulderCenter": (Point("Neck"),),
        "Head": (Point("Head"),),
        "ShoulderLeft": (Point("UpperArm_L"),),
        "ElbowLeft": (Point("LowerArm_L"),),
        "WristLeft": (Point("Hand_L"),),
        "HandLeft": (_end("Hand_L"),),
        "HipLeft": (Point("UpperLeg_L"),),
        "KneeLeft": (Point("LowerLeg_L"),),
        "AnkleLeft": (Point("Foot_L"),),
        "FootLeft": (Point("Toes_L"), _end("Foot_L")),
    }, left="_L", right="_R"),
    # The 2013 thesis (its Table 4.1, and kiosk-mocap's "thesis" export): each joint is named
    # after the bone that ends at it (LeftUpArm sits at the elbow); the head, hands and feet are
    # End Sites.
    "thesis": _sided({
        "HipCenter": (Point("Hips"), Point("Hip")),
        "Spine": (Point("Chest"),),
        "ShoulderCenter": (Point("Neck"),),
        "Head": (_end("Neck"), Point("Head")),
        "ShoulderLeft": (Point("LeftCollar"),),
        "ElbowLeft": (Point("LeftUpArm"),),
        "WristLeft": (Point("LeftLowArm"),),
        "HandLeft": (_end("LeftLowArm"),),
        "HipLeft": (Point("LeftUpLeg"),),
        "KneeLeft": (Point("LeftLowLeg"),),
        "AnkleLeft": (Point("LeftFoot"),),
        "FootLeft": (_end("LeftFoot"), Point("LeftToe")),
    }),
    # Classic Biovision naming (same words as the thesis, but each joint is named after the bone
    # that starts at it: LeftUpArm is the shoulder, LeftHand the wrist).
    "biovision": _sided({
        "HipCenter": (Point("Hips"), Point("Hip")),
        "Spine": (Point("Chest"),),
        "ShoulderCenter": (Point("Neck"),),
        "Head": (Point("Head"),),
        "ShoulderLeft": (Point("LeftUpArm"),),
        "ElbowLeft": (Point("LeftLowArm"),),
        "WristLeft": (Point("LeftHand"),),
        "HandLeft": (_end("LeftHand"),),
        "HipLeft": (Point("LeftUpLeg"),),
        "KneeLeft": (Point("LeftLowLeg"),),
        "AnkleLeft": (Point("LeftFoot"),),
        "FootLeft": (_end("LeftFoot"),),
    }),
    # MotionBuilder/HumanIK names: the CMU conversion by B. Hahne, Mixamo (after its
    # "mixamorig:" prefix) and kiosk-mocap's "humanik" export.
    # - ShoulderLeft is LeftArm, the shoulder joint; LeftShoulder is the clavicle, which starts
    #   near the neck.
    # - ShoulderCenter is Neck, the base of the neck (in CMU files it coincides with Spine1's
    #   end, where the clavicles start); kiosk-mocap's export has no Neck and puts
    #   ShoulderCenter at Spine1.
    # - Head is the Head joint (the top of the neck); the End Site above it is the top of the
    #   head, not the Kinect head, so it is not used.
    # - HandLeft is LeftHandIndex1, the hand's end where the fingers start (CMU: about 4 cm from
    #   the wrist; rigid with the hand); kiosk-mocap's export calls it LeftFingerBase (in CMU
    #   files LeftFingerBase sits on the wrist, so it comes second).
    # - FootLeft is LeftToeBase, the ball of the foot.
    "motionbuilder": _sided({
        "HipCenter": (Point("Hips"),),
        "Spine": (Point("Spine"),),
        "ShoulderCenter": (Point("Neck"), Point("Spine1")),
        "Head": (Point("Head"),),
        "ShoulderLeft": (Point("LeftArm"),),
        "ElbowLeft": (Point("LeftForeArm"),),
        "WristLeft": (Point("LeftHand"),),
        "HandLeft": (Point("LeftHandIndex1"), Point("LeftHandMiddle1"), Point("LeftFingerBase"),
                     _end("LeftHand")),
        "HipLeft": (Point("LeftUpLeg"),),
        "KneeLeft": (Point("LeftLeg"),),
        "AnkleLeft": (Point("LeftFoot"),),
        "FootLeft": (Point("LeftToeBase"), _end("LeftFoot")),
    }),
}
"""Where each Kinect joint comes from, per naming scheme: {scheme: {Kinect joint: candidates}}.

The first candidate whose joints exist (and whose End Site exists, for END) is used. Right-side
entries mirror the left ones (Left -> Right in every name). In short:

=============== =============== ============= ================ ===========================
Kinect          kinect          thesis        biovision        motionbuilder (CMU, HumanIK,
                                                               Mixamo, kiosk humanik)
=============== =============== ============= ================ ===========================
HipCenter       HipCenter       Hips / Hip    Hips / Hip       Hips
Spine           Spine           Chest         Chest            Spine
ShoulderCenter  ShoulderCenter  Neck          Neck             Neck, else Spine1
Head            Head            Neck End Site Head             Head
ShoulderLeft    ShoulderLeft    LeftCollar    LeftUpArm        LeftArm
ElbowLeft       ElbowLeft       LeftUpArm     LeftLowArm       LeftForeArm
WristLeft       WristLeft       LeftLowArm    LeftHand         LeftHand
HandLeft        HandLeft        LeftLowArm ES LeftHand ES      LeftHandIndex1 / LeftHandMiddle1
                                                               / LeftFingerBase / LeftHand ES
HipLeft         HipLeft         LeftUpLeg     LeftUpLeg        LeftUpLeg
KneeLeft        KneeLeft        LeftLowLeg    LeftLowLeg       LeftLeg
AnkleLeft       AnkleLeft       LeftFoot      LeftFoot         LeftFoot
FootLeft        FootLeft        LeftFoot ES   LeftFoot ES      LeftToeBase / LeftFoot ES
=============== =============== ============= ================ ===========================
(ES = End Site)
"""

CMU_METRES_PER_UNIT = (1.0 / 0.45) * 2.54 / 100.0
UNITS: dict[str, float] = {"mm": 0.001, "cm": 0.01, "in": 0.0254, "cmu": CMU_METRES_PER_UNIT,
                           "m": 1.0}
"""Metres per file unit for each unit name `units` accepts."""

TYPICAL_HEIGHT_M = 1.6
DEFAULT_DISTANCE_M = 2.5
DEFAULT_SENSOR_HEIGHT_M = 0.8
# Forward kinematics holds a 3x3 matrix per joint and frame; posing in chunks keeps an hour-long
# clip to tens of megabytes instead of gigabytes.
_FK_CHUNK_FRAMES = 8192
_FOOT_JOINTS = [JOINT_INDEX[n] for n in ("AnkleLeft", "AnkleRight", "FootLeft", "FootRight")]


@dataclass(frozen=True)
class JointMapping:
    """The naming scheme used and, per Kinect joint, the BVH point that gives it."""

    scheme: str
    points: tuple[Point, ...]
    joint_indices: tuple[int, ...]
    toward_indices: tuple[int | None, ...]   # None: at the joint; -1: its End Site

    def describe(self) -> dict[str, str]:
        return {kinect: str(point) for kinect, point in zip(JOINT_NAMES, self.points)}


def normalise_name(name: str) -> str:
    """The name compared with the table: no namespace prefix ('mixamorig:'), no case."""
    return name.rsplit(":", 1)[-1].strip().lower()


def map_skeleton(skeleton: BvhSkeleton, source: str | None = None) -> JointMapping:
    """Place the 20 Kinect joints on `skeleton` by its structure, names as hints.

    The chains come from `bvh_structure.analyse`. A scheme of NAME_TABLE whose every point
    agrees with the structure (see `_fits`) is used as it is; otherwise the best scheme's
    agreeing points are kept and the rest come from the structure (scheme "<name>+structure",
    or "structure").
    A hierarchy the structure cannot read is still taken when one scheme names every joint."""
    by_name: dict[str, int] = {}
    for index, name in enumerate(skeleton.names):
        by_name.setdefault(normalise_name(name), index)
    try:
        body = bvh_structure.analyse(skeleton)
        reason = ""
    except bvh_structure.NotHumanoid as exc:
        body, reason = None, str(exc)

    def resolve(point: Point) -> tuple[int, int | None] | None:
        joint = by_name.get(normalise_name(point.joint))
        if joint is None:
            return None
        if point.toward is None or point.fraction == 0.0:
            return joint, None
        if point.toward == END:
            return (joint, -1) if skeleton.end_sites[joint] is not None else None
        toward = by_name.get(normalise_name(point.toward))
        return None if toward is None else (joint, toward)

    best: tuple[str, dict[int, tuple[Point, int, int | None]]] | None = None
    for scheme, table in NAME_TABLE.items():
        chosen: dict[int, tuple[Point, int, int | None]] = {}
        for kinect, name in enumerate(JOINT_NAMES):
            for point in table[name]:
                found = resolve(point)
                if found is not None and (body is None or _fits(skeleton, body, kinect, *found)):
                    chosen[kinect] = (point, *found)
                    break
        if len(chosen) == JOINT_COUNT:
            return _mapping(scheme, chosen)
        if best is None or len(chosen) > len(best[1]):
            best = (scheme, chosen)
    if body is None:
        missing = [n for k, n in enumerate(JOINT_NAMES) if k not in best[1]]
        raise InputError(
            f"cannot map this BVH hierarchy to the Kinect joints: it is not a humanoid: {reason}; "
            f"nor do its names place "
            f"{', '.join(missing)} (closest naming scheme: {best[0]}); "
            f"the file's joints are: {', '.join(skeleton.names)}",
            source,
            hint="a humanoid has a chain from the root to the head, two arms leaving the upper "
                 "spine and two legs reaching down from the hips (names known besides: see "
                 "NAME_TABLE in kiosk_mocap/formats/bvh_import.py)")
    chosen = {k: _structural_point(skeleton, body, k) for k in range(JOINT_COUNT)} | best[1]
    scheme = f"{best[0]}+structure" if best[1] else "structure"
    return _mapping(scheme, chosen)


_J = JOINT_INDEX
_MIDLINE = {_J["HipCenter"], _J["Spine"], _J["ShoulderCenter"], _J["Head"]}


def _limb_of(body: "bvh_structure.Humanoid", kinect: int) -> "bvh_structure.Limb":
    name = JOINT_NAMES[kinect]
    side = "Left" if name.endswith("Left") else "Right"
    part = name[:-len(side)]
    return (body.arms if part in ("Shoulder", "Elbow", "Wrist", "Hand") else body.legs)[side]


def _fits(skeleton: BvhSkeleton, body: "bvh_structure.Humanoid", kinect: int, joint: int,
          toward: int | None) -> bool:
    """Whether a point a name gives agrees with the structure: a hand or foot anywhere past
    the wrist or ankle (any finger base will do), the head above the neck, the spine from the
    pelvis up to where the arms leave, the neck where the arms leave or at the joint above,
    every other joint where the structure puts it (there names only choose among joints at one
    place, like a zero-length joint on the wrist)."""
    if toward is not None and toward != -1 and kinect != _J["Spine"]:
        return False
    spine = list(body.spine)
    if kinect in (_J["HandLeft"], _J["HandRight"], _J["FootLeft"], _J["FootRight"]):
        limb = _limb_of(body, kinect)
        return joint != limb.end and _descends(skeleton, joint, limb.end) or (joint, toward) == (limb.end, -1)
    if kinect == _J["Head"]:
        neck = _structural_point(skeleton, body, _J["ShoulderCenter"])[1]
        return joint in spine and (spine.index(joint) > spine.index(neck) or toward == -1
                                   and spine.index(joint) >= spine.index(neck))
    if kinect == _J["ShoulderCenter"]:   # where the arms leave, or the joint above it
        base = spine.index(body.arms_base)
        return toward is None and joint in spine[base:base + 2]
    if kinect == _J["Spine"]:
        inside = lambda j: j in spine and spine.index(body.pelvis) <= spine.index(j) <= spine.index(body.arms_base)
        return inside(joint) and (toward is None or inside(toward))
    joints, _ = bvh_structure.rest_positions(skeleton)
    structural = _structural_point(skeleton, body, kinect)[1]
    return toward is None and np.linalg.norm(joints[joint] - joints[structural]) <= 0.005 * body.height


def _descends(skeleton: BvhSkeleton, joint: int, ancestor: int) -> bool:
    while joint >= 0:
        if joint == ancestor:
            return True
        joint = int(skeleton.parents[joint])
    return False


def _structural_point(skeleton: BvhSkeleton, body: "bvh_structure.Humanoid",
                      kinect: int) -> tuple[Point, int, int | None]:
    """Where the structure alone puts a Kinect joint (see bvh_structure's docstring)."""
    names = skeleton.names
    at = lambda j: (Point(names[j]), j, None)
    end = lambda j: (_end(names[j]), j, -1)
    if kinect not in _MIDLINE:
        limb = _limb_of(body, kinect)
        part = JOINT_NAMES[kinect].removesuffix("Left").removesuffix("Right")
        if part in ("Hand", "Foot"):
            joint, at_end = limb.tip
            return end(joint) if at_end else at(joint)
        return at({"Shoulder": limb.root, "Hip": limb.root, "Elbow": limb.middle, "Knee": limb.middle,
                   "Wrist": limb.end, "Ankle": limb.end}[part])
    joints, _ = bvh_structure.rest_positions(skeleton)
    spine = list(body.spine)
    pelvis, arms_base = spine.index(body.pelvis), spine.index(body.arms_base)
    # ShoulderCenter: the base of the neck, the next chain joint when it is close by.
    neck = arms_base
    if arms_base + 1 < len(spine) and np.linalg.norm(
            joints[spine[arms_base + 1]] - joints[spine[arms_base]]) < 0.12 * body.height:
        neck = arms_base + 1
    if kinect == _J["HipCenter"]:
        return at(body.pelvis)
    if kinect == _J["ShoulderCenter"]:
        return at(spine[neck])
    if kinect == _J["Spine"]:
        # About a quarter of the way up from the pelvis to the neck, as the Kinect's Spine is.
        rise = joints[spine[neck], 1] - joints[body.pelvis, 1]
        between = spine[pelvis + 1:arms_base]
        if between:
            return at(min(between, key=lambda j: abs(joints[j, 1] - joints[body.pelvis, 1] - 0.25 * rise)))
        return (Point(names[body.pelvis], names[spine[neck]], 0.25), body.pelvis, spine[neck])
    # Head: where the last bone of the chain above the neck starts (that bone is the head's).
    above = [(j, False) for j in spine[neck + 1:]]
    if body.head_is_end_site or skeleton.end_sites[spine[-1]] is not None:
        above.append((spine[-1], True))
    position = lambda p: joints[p[0]] + (skeleton.end_sites[p[0]] if p[1] else 0.0)
    merged = []
    for p in above:
        if not merged or np.linalg.norm(position(p) - position(merged[-1])) > 0.005 * body.height:
            merged.append(p)
    if not merged:
        return at(spine[neck])
    joint, at_end = merged[-2] if len(merged) >= 2 else merged[0]
    return end(joint) if at_end else at(joint)


def _mapping(scheme: str, chosen: dict[int, tuple[Point, int, int | None]]) -> JointMapping:
    rows = [chosen[k] for k in range(JOINT_COUNT)]
    return JointMapping(scheme, tuple(r[0] for r in rows), tuple(r[1] for r in rows),
                        tuple(r[2] for r in rows))


def kinect_points(skeleton: BvhSkeleton, values: np.ndarray, mapping: JointMapping,
                  position_channels: PositionChannels = "add") -> np.ndarray:
    """(F, 20, 3) Kinect joint positions in character space and file units."""
    values = np.asarray(values, dtype=np.float64)
    points = np.empty((values.shape[0], JOINT_COUNT, 3))
    for start in range(0, values.shape[0], _FK_CHUNK_FRAMES):
        chunk = slice(start, start + _FK_CHUNK_FRAMES)
        points[chunk] = _kinect_points(skeleton, values[chunk], mapping, position_channels)
    return points


def _kinect_points(skeleton: BvhSkeleton, values: np.ndarray, mapping: JointMapping,
                   position_channels: PositionChannels) -> np.ndarray:
    positions, orientations = bvh.global_transforms(skeleton, values, position_channels)
    needs_ends = any(t == -1 for t in mapping.toward_indices)
    ends = bvh.end_site_positions(skeleton, positions, orientations) if needs_ends else None
    points = np.empty((positions.shape[0], JOINT_COUNT, 3))
    for kinect, (point, joint, toward) in enumerate(
            zip(mapping.points, mapping.joint_indices, mapping.toward_indices)):
        at = positions[:, joint]
        if toward is None:
            points[:, kinect] = at
        else:
            target = ends[:, joint] if toward == -1 else positions[:, toward]
            points[:, kinect] = at + point.fraction * (target - at)
    return points


def standing_height(skeleton: BvhSkeleton, mapping: JointMapping) -> float:
    """Height of the rest skeleton in file units, independent of the rest pose: bone lengths
    along the longer leg from ankle to root, plus from root to head, plus the head's End Site."""
    lengths = np.linalg.norm(skeleton.offsets, axis=1)

    def to_root(joint: int) -> float:
        total = 0.0
        while skeleton.parents[joint] >= 0:
            total += lengths[joint]
            joint = int(skeleton.parents[joint])
        return total

    legs = max(to_root(mapping.joint_indices[JOINT_INDEX[a]]) for a in ("AnkleLeft", "AnkleRight"))
    head_joint = mapping.joint_indices[JOINT_INDEX["Head"]]
    head = to_root(head_joint)
    if mapping.toward_indices[JOINT_INDEX["Head"]] == -1:
        head += mapping.points[JOINT_INDEX["Head"]].fraction * float(
            np.linalg.norm(skeleton.end_sites[head_joint]))
    elif skeleton.end_sites[head_joint] is not None:
        head += float(np.linalg.norm(skeleton.end_sites[head_joint]))
    return legs + head


def detect_units(height_in_file_units: float) -> str:
    """The unit of UNITS that makes a skeleton this tall closest to a 1.6 m person."""
    if not height_in_file_units > 0:
        raise ValueError("the skeleton has no height")
    return min(UNITS, key=lambda u: abs(math.log(height_in_file_units * UNITS[u] / TYPICAL_HEIGHT_M)))


def leading_rest_frames(skeleton: BvhSkeleton, values: np.ndarray) -> int:
    """How many leading frames are a calibration pose rather than motion.

    A frame is a rest frame when its root has no rotation and every rotation channel is a whole
    number of degrees: all zeros (the OFFSET pose many exporters write first), or the CMU/Hahne
    T-pose frame (root rotation 0, a few joints at -21, 21, -16, 11, -8 degrees). Measured
    rotations (four decimals in CMU files) are practically never all whole degrees. If every
    frame qualifies, none is dropped.
    """
    columns = skeleton.rotation_columns()
    if columns.size == 0 or len(values) == 0:
        return 0
    rotations = values[:, columns]
    root_rotations = rotations[:, columns < len(skeleton.channels[0])]
    rest = np.all(rotations == np.round(rotations), axis=1) & np.all(root_rotations == 0, axis=1)
    return 0 if rest.all() else int(np.argmin(rest))


def place_in_camera_space(points_m: np.ndarray, distance: float = DEFAULT_DISTANCE_M,
                          sensor_height: float = DEFAULT_SENSOR_HEIGHT_M) -> np.ndarray:
    """Character-space points (F, 20, 3) in metres -> Kinect camera space, as if the performer
    faced a sensor `distance` m away (average horizontal root position straight ahead) mounted
    `sensor_height` m above the floor (the lowest foot joint over the clip)."""
    camera = points_m * np.array([-1.0, 1.0, -1.0])
    floor = points_m[:, _FOOT_JOINTS, 1].min()
    camera[..., 1] = points_m[..., 1] - floor - sensor_height
    root = camera[:, JOINT_INDEX["HipCenter"]]
    camera[..., 0] -= root[:, 0].mean()
    camera[..., 2] += distance - root[:, 2].mean()
    return camera


def take_from_bvh(clip: Bvh, *, distance: float = DEFAULT_DISTANCE_M,
                  sensor_height: float = DEFAULT_SENSOR_HEIGHT_M, units: str = "auto",
                  fps: float | None = None, drop_rest_frames: bool = True,
                  position_channels: PositionChannels = "add") -> Take:
    """A Kinect take from a parsed BVH clip (see the module docstring for each step)."""
    source = clip.source
    if units != "auto" and units not in UNITS:
        raise InputError(f"unknown units '{units}'", source,
                         hint="use auto or one of " + ", ".join(UNITS))
    if not (math.isfinite(distance) and distance > 0):
        raise InputError(f"the distance must be a positive number of metres, not {distance}")
    if not math.isfinite(sensor_height):
        raise InputError(f"the sensor height must be a number of metres, not {sensor_height}")
    if fps is not None and not (math.isfinite(fps) and fps > 0):
        raise InputError(f"the frame rate must be a positive number, not {fps}")
    if clip.frame_count == 0:
        raise InputError("the BVH file has no frames", source)
    skeleton = clip.skeleton
    mapping = map_skeleton(skeleton, source)
    height_units = standing_height(skeleton, mapping)
    if units == "auto":
        if not height_units > 0:
            raise InputError("cannot tell the units: the skeleton has no height", source,
                             hint="give the units explicitly (--units)")
        unit_name, detected = detect_units(height_units), True
    else:
        unit_name, detected = units, False
    scale = UNITS[unit_name]

    dropped = leading_rest_frames(skeleton, clip.values) if drop_rest_frames else 0
    values = clip.values[dropped:]
    points = kinect_points(skeleton, values, mapping, position_channels) * scale
    positions = place_in_camera_space(points, distance, sensor_height)
    frame_time = clip.frame_time if fps is None else 1.0 / fps
    times = np.arange(len(values)) * frame_time
    states = np.full((len(values), JOINT_COUNT), TrackingState.TRACKED, dtype=np.uint8)
    meta = {
        "source": os.path.basename(source) if source else None,
        "importer": "bvh",
        "bvh_naming": mapping.scheme,
        "bvh_joint_sources": mapping.describe(),
        "units": unit_name,
        "units_detected": detected,
        "metres_per_unit": scale,
        "skeleton_height_m": round(float(height_units * scale), 4),
        "fps": float(1.0 / frame_time),
        "rest_frames_dropped": dropped,
        "position_channels": position_channels,
        "placement": {"distance_m": distance, "sensor_height_m": sensor_height},
    }
    return Take(times, positions, states, meta)


def import_bvh(path: str | os.PathLike, **options) -> Take:
    """Read a BVH file and turn it into a take; `options` are those of take_from_bvh."""
    return take_from_bvh(bvh.read_bvh(path), **options)
