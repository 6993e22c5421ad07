"""Body-part labels, split the way Shotton et al. split them (CVPR 2011, figure 2).

The head and the torso are cut into left/right upper/lower quarters, each limb into an upper
and a lower half with the joints between them (shoulder, elbow, wrist; knee, ankle) as parts
of their own, and hands and feet: 31 parts. "Left" and "right" are the performer's own sides.
Label 0 is "not a body" (floor, wall, furniture, no reading).

Every Kinect joint has parts around it (`JOINT_PARTS`): a body-part classifier's per-part
probabilities can be pooled into joint proposals, which is what the tracker does with them.
"""

from __future__ import annotations

from ..skeleton import JOINT_NAMES

NONE = 0

PART_NAMES: tuple[str, ...] = (
    "none",
    "head_left_upper", "head_right_upper", "head_left_lower", "head_right_lower",
    "neck",
    "torso_left_upper", "torso_right_upper", "torso_left_lower", "torso_right_lower",
    "shoulder_left", "shoulder_right",
    "arm_left_upper", "arm_right_upper",
    "elbow_left", "elbow_right",
    "arm_left_lower", "arm_right_lower",
    "wrist_left", "wrist_right",
    "hand_left", "hand_right",
    "leg_left_upper", "leg_right_upper",
    "knee_left", "knee_right",
    "leg_left_lower", "leg_right_lower",
    "ankle_left", "ankle_right",
    "foot_left", "foot_right",
)
PART_COUNT = len(PART_NAMES) - 1          # 31 body parts, labels 1..31
PART = {name: i for i, name in enumerate(PART_NAMES)}

# The body parts around each Kinect joint.
JOINT_PARTS: dict[str, tuple[str, ...]] = {
    "HipCenter": ("torso_left_lower", "torso_right_lower"),
    "Spine": ("torso_left_upper", "torso_right_upper", "torso_left_lower", "torso_right_lower"),
    "ShoulderCenter": ("neck", "torso_left_upper", "torso_right_upper"),
    "Head": ("head_left_upper", "head_right_upper", "head_left_lower", "head_right_lower"),
    "ShoulderLeft": ("shoulder_left",),
    "ElbowLeft": ("elbow_left",),
    "WristLeft": ("wrist_left",),
    "HandLeft": ("hand_left",),
    "ShoulderRight": ("shoulder_right",),
    "ElbowRight": ("elbow_right",),
    "WristRight": ("wrist_right",),
    "HandRight": ("hand_right",),
    "HipLeft": ("leg_left_upper", "torso_left_lower"),
    "KneeLeft": ("knee_left",),
    "AnkleLeft": ("ankle_left",),
    "FootLeft": ("foot_left",),
    "HipRight": ("leg_right_upper", "torso_right_lower"),
    "KneeRight": ("knee_right",),
    "AnkleRight": ("ankle_right",),
    "FootRight": ("foot_right",),
}
assert tuple(JOINT_PARTS) == JOINT_NAMES
JOINT_PART_LABELS: tuple[tuple[int, ...], ...] = tuple(
    tuple(PART[p] for p in JOINT_PARTS[j]) for j in JOINT_NAMES)

# The same part on the other side of the body (itself for the neck), for mirroring a labelled
# image: label -> label.
MIRROR_PART: tuple[int, ...] = tuple(
    PART[n.replace("left", "\0").replace("right", "left").replace("\0", "right")]
    for n in PART_NAMES)
