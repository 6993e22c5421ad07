"""Joint positions -> joint rotations of a fixed skeleton, and back by forward kinematics.

Each joint's rotation turns the bone(s) leaving it from the T-pose onto the measured bone(s).
A single bone fixes two of the three degrees of freedom; the twist about the bone comes from
the neighbours:

- HipCenter: the pelvis triangle (spine and both hips) fixes it whole.
- Spine: its bone to ShoulderCenter, twisted by the shoulder line.
- ShoulderCenter: the shoulder triangle (head and both shoulders) fixes it whole.
- Shoulders and hips, elbows and knees: the limb's hinge plane (upper and lower bone). A
  straight limb has no plane, so the hinge axis is blended with the axis the limb would have if
  it had swung from its parent with no twist at all; the blend weight grows with the bend, so
  the twist changes continuously from one frame to the next, never flips.
- Wrists and ankles: the smallest swing from the elbow or knee (there is no third point).
- Head, hands and feet end the chains: no child, no measurable rotation; they follow their
  parent.

Everything is vectorised over frames; matrices act on column vectors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..skeleton import JOINT_COUNT, JOINT_INDEX, PARENTS
from .rotations import frame_from, normalize, shortest_arc

J = JOINT_INDEX
X_AXIS = np.array([1.0, 0.0, 0.0])
Y_AXIS = np.array([0.0, 1.0, 0.0])
Z_AXIS = np.array([0.0, 0.0, 1.0])

# Directions of the single bones in the T-pose (character space: Y up, facing +Z, left +X).
# The bones of the pelvis and shoulder triangles are measured per take instead (rest_pose).
TPOSE_DIRECTIONS = {
    J["ShoulderCenter"]: Y_AXIS,
    J["ElbowLeft"]: X_AXIS, J["WristLeft"]: X_AXIS, J["HandLeft"]: X_AXIS,
    J["ElbowRight"]: -X_AXIS, J["WristRight"]: -X_AXIS, J["HandRight"]: -X_AXIS,
    J["KneeLeft"]: -Y_AXIS, J["AnkleLeft"]: -Y_AXIS, J["FootLeft"]: Z_AXIS,
    J["KneeRight"]: -Y_AXIS, J["AnkleRight"]: -Y_AXIS, J["FootRight"]: Z_AXIS,
}
TRIANGLE_BONES = (J["Spine"], J["HipLeft"], J["HipRight"],
                  J["Head"], J["ShoulderLeft"], J["ShoulderRight"])


@dataclass(frozen=True)
class Limb:
    root: int     # shoulder or hip: its bone is the upper limb
    middle: int   # elbow or knee
    end: int      # wrist or ankle
    tip: int      # hand or foot
    base: int     # the torso joint whose frame the limb hangs from
    hinge: np.ndarray  # the hinge axis in the T-pose: upper x lower bone for a small bend


# In the T-pose an elbow bends the forearm forward (+Z); a knee bends the shin backward (-Z).
LIMBS = (
    Limb(J["ShoulderLeft"], J["ElbowLeft"], J["WristLeft"], J["HandLeft"], J["ShoulderCenter"], -Y_AXIS),
    Limb(J["ShoulderRight"], J["ElbowRight"], J["WristRight"], J["HandRight"], J["ShoulderCenter"], Y_AXIS),
    Limb(J["HipLeft"], J["KneeLeft"], J["AnkleLeft"], J["FootLeft"], J["HipCenter"], X_AXIS),
    Limb(J["HipRight"], J["KneeRight"], J["AnkleRight"], J["FootRight"], J["HipCenter"], X_AXIS),
)

# How strongly a straight limb's twist leans on the no-twist default (about sin 15 degrees): a
# bend much larger than this decides the twist by itself, a smaller one shares it.
HINGE_FALLBACK_WEIGHT = 0.25


def pelvis_frame(p: np.ndarray) -> np.ndarray:
    """Hip line (right to left) as the first axis, the spine bone as the second."""
    return frame_from(p[..., J["HipLeft"], :] - p[..., J["HipRight"], :],
                      p[..., J["Spine"], :] - p[..., J["HipCenter"], :])


def shoulder_frame(p: np.ndarray) -> np.ndarray:
    """Shoulder line (right to left) as the first axis, the neck (to the head) as the second."""
    return frame_from(p[..., J["ShoulderLeft"], :] - p[..., J["ShoulderRight"], :],
                      p[..., J["Head"], :] - p[..., J["ShoulderCenter"], :])


def _rest_of(frame_fn, offsets: np.ndarray) -> np.ndarray:
    """The same frame built from the rest offsets (the triangle in the T-pose)."""
    rest = np.zeros((JOINT_COUNT, 3))
    for j in range(1, JOINT_COUNT):
        rest[j] = rest[PARENTS[j]] + offsets[j]
    return frame_fn(rest)


def _mat_vec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", m, v)


def global_rotations(p: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Global rotation (..., 20, 3, 3) of every joint for positions p (..., 20, 3).

    `offsets` (20, 3) are the T-pose bone vectors (each joint relative to its parent).
    """
    g = np.empty(p.shape[:-2] + (JOINT_COUNT, 3, 3))
    g[..., J["HipCenter"], :, :] = pelvis_frame(p) @ _rest_of(pelvis_frame, offsets).T

    spine, chest = J["Spine"], J["ShoulderCenter"]
    shoulder_line = normalize(p[..., J["ShoulderLeft"], :] - p[..., J["ShoulderRight"], :])
    twist_ref = shoulder_line + 0.05 * g[..., J["HipCenter"], :, 0]
    g[..., spine, :, :] = (frame_from(p[..., chest, :] - p[..., spine, :], twist_ref)
                           @ frame_from(offsets[chest], X_AXIS).T)
    g[..., chest, :, :] = shoulder_frame(p) @ _rest_of(shoulder_frame, offsets).T
    g[..., J["Head"], :, :] = g[..., chest, :, :]

    for limb in LIMBS:
        base = g[..., limb.base, :, :]
        upper = p[..., limb.middle, :] - p[..., limb.root, :]
        lower = p[..., limb.end, :] - p[..., limb.middle, :]
        upper_rest, lower_rest = offsets[limb.middle], offsets[limb.end]
        swing = shortest_arc(upper_rest, np.einsum("...ji,...j->...i", base, upper))
        no_twist_hinge = _mat_vec(base @ swing, limb.hinge)
        hinge = np.cross(normalize(upper), normalize(lower)) + HINGE_FALLBACK_WEIGHT * no_twist_hinge
        g[..., limb.root, :, :] = frame_from(upper, hinge) @ frame_from(upper_rest, limb.hinge).T
        middle = frame_from(lower, hinge) @ frame_from(lower_rest, limb.hinge).T
        g[..., limb.middle, :, :] = middle
        tip_bone = p[..., limb.tip, :] - p[..., limb.end, :]
        end = middle @ shortest_arc(offsets[limb.tip], np.einsum("...ji,...j->...i", middle, tip_bone))
        g[..., limb.end, :, :] = end
        g[..., limb.tip, :, :] = end
    return g


def local_rotations(g: np.ndarray) -> np.ndarray:
    """Each joint's rotation relative to its parent (the root's is its global rotation)."""
    local = np.empty_like(g)
    local[..., 0, :, :] = g[..., 0, :, :]
    parents = PARENTS[1:]
    local[..., 1:, :, :] = np.swapaxes(g[..., parents, :, :], -1, -2) @ g[..., 1:, :, :]
    return local


def forward_kinematics(root: np.ndarray, local: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Joint positions (..., 20, 3) from the root position, local rotations and T-pose offsets."""
    g = np.empty_like(local)
    p = np.empty(local.shape[:-2] + (3,))
    g[..., 0, :, :] = local[..., 0, :, :]
    p[..., 0, :] = root
    for j in range(1, JOINT_COUNT):
        parent = PARENTS[j]
        g[..., j, :, :] = g[..., parent, :, :] @ local[..., j, :, :]
        p[..., j, :] = p[..., parent, :] + _mat_vec(g[..., parent, :, :], offsets[j])
    return p
