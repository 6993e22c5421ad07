"""Joint positions -> joint rotations of a fixed skeleton, and back by forward kinematics.

Each joint's rotation turns the bone(s) leaving it from the T-pose onto the measured bone(s).
A single bone fixes two of the three degrees of freedom; the twist about the bone comes from
the neighbours:

- HipCenter (the pelvis): the triangle of HipCenter and both hips fixes it whole.
- LowerBack, a rig joint at HipCenter: the smallest swing from the pelvis onto the spine bone,
  so bending the back does not have to move the hips (a rigid pelvis-and-spine triangle would).
- Spine: its bone to ShoulderCenter, twisted by the shoulder line.
- ShoulderCenter (the chest): the shoulder triangle (head and both shoulders) fixes it whole.
- Neck and clavicles: the shoulder triangle of a real person is not rigid (shrugging, reaching
  up), so the rig adds three joints at ShoulderCenter, each turning one bone of the triangle
  from the chest's frame by the smallest swing: every Kinect joint is then reached exactly.
  The thesis layout has no such joints and keeps the triangle rigid.
- Shoulders and hips, elbows and knees: the limb's hinge axis (upper x lower bone). A straight
  limb has no hinge plane, and a Kinect often sees a straight limb slightly bent the wrong way,
  so the raw cross product would flip the twist by 180 degrees whenever the limb straightens.
  Knees cannot bend forward: their hinge is the measured one only while it agrees with the
  axis the leg would have after a twist-free swing from the pelvis, fading to that axis as
  they disagree. Elbows do turn their hinge far from any fixed default (arms raised, forearm
  up), so an elbow's hinge is taken from the frames around it, weighted towards clearly bent
  ones and held in the chest's frame: a straightening arm keeps the twist it had.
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


@dataclass(frozen=True)
class Limb:
    root: int     # shoulder or hip: its bone is the upper limb
    middle: int   # elbow or knee
    end: int      # wrist or ankle
    tip: int      # hand or foot
    base: int     # the torso joint whose frame the limb hangs from
    hinge: np.ndarray  # the hinge axis in the T-pose: upper x lower bone for a small bend
    is_leg: bool


# In the T-pose an elbow bends the forearm forward (+Z); a knee bends the shin backward (-Z).
LIMBS = (
    Limb(J["ShoulderLeft"], J["ElbowLeft"], J["WristLeft"], J["HandLeft"], J["ShoulderCenter"], -Y_AXIS, False),
    Limb(J["ShoulderRight"], J["ElbowRight"], J["WristRight"], J["HandRight"], J["ShoulderCenter"], Y_AXIS, False),
    Limb(J["HipLeft"], J["KneeLeft"], J["AnkleLeft"], J["FootLeft"], J["HipCenter"], X_AXIS, True),
    Limb(J["HipRight"], J["KneeRight"], J["AnkleRight"], J["FootRight"], J["HipCenter"], X_AXIS, True),
)

# A straight leg's twist leans on the twist-free axis with this weight (about sin 15 degrees).
KNEE_DEFAULT_WEIGHT = 0.25
# An arm with no clearly bent frame nearby falls back on the twist-free axis; this weight only
# has to make that fallback well defined (bent frames count with sin^3 of their bend).
ELBOW_DEFAULT_WEIGHT = 1e-3
# How far in time an elbow's hinge reaches (seconds): long enough to carry the twist across a
# straightening, short enough to follow a forearm that turns.
ELBOW_HINGE_TIME = 0.25


# The rig: the 20 Kinect joints, three joints at ShoulderCenter and one at HipCenter.
NECK, CLAVICLE_LEFT, CLAVICLE_RIGHT, LOWER_BACK = 20, 21, 22, 23
RIG_SIZE = 24
ABSENT = -2   # in a parents array: this rig node is not part of the layout
# Head and shoulders hang from the neck and clavicles, those from the chest; the spine hangs
# from the lower back, that from the pelvis.
FULL_RIG = np.concatenate([PARENTS, [J["ShoulderCenter"]] * 3, [J["HipCenter"]]])
FULL_RIG[[J["Head"], J["ShoulderLeft"], J["ShoulderRight"], J["Spine"]]] = [NECK, CLAVICLE_LEFT, CLAVICLE_RIGHT, LOWER_BACK]
# The thesis layout: head and shoulders fixed to the chest, the spine fixed to the pelvis.
TRIANGLE_RIG = np.concatenate([PARENTS, [ABSENT] * 4])


def rig_order(parents: np.ndarray) -> list[int]:
    """The nodes of a layout depth-first from the root, children in index order (BVH order)."""
    order: list[int] = []

    def visit(node: int) -> None:
        order.append(node)
        for child in np.flatnonzero(parents == node):
            visit(int(child))

    visit(int(np.flatnonzero(parents == -1)[0]))
    return order


def rig_offsets(offsets: np.ndarray) -> np.ndarray:
    """(24, 3) rest offsets of the rig from the Kinect joints' (20, 3): the added joints sit at
    ShoulderCenter and HipCenter, so the bones below them keep their vectors."""
    return np.concatenate([offsets, np.zeros((RIG_SIZE - JOINT_COUNT, 3))])


def pelvis_frame(p: np.ndarray) -> np.ndarray:
    """Hip line (right to left) as the first axis, from between the hips up to HipCenter as the
    second (a trace of the spine's direction keeps it defined if HipCenter lies on the line)."""
    hip_left, hip_right = p[..., J["HipLeft"], :], p[..., J["HipRight"], :]
    up = p[..., J["HipCenter"], :] - 0.5 * (hip_left + hip_right)
    return frame_from(hip_left - hip_right, up + 1e-4 * (p[..., J["Spine"], :] - p[..., J["HipCenter"], :]))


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


def _base_frames(p: np.ndarray, offsets: np.ndarray) -> dict[int, np.ndarray]:
    return {J["HipCenter"]: pelvis_frame(p) @ _rest_of(pelvis_frame, offsets).T,
            J["ShoulderCenter"]: shoulder_frame(p) @ _rest_of(shoulder_frame, offsets).T}


def _to_local(frame: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...ji,...j->...i", frame, v)


def hinge_references(p: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Per limb (..., 4, 3), this frame's evidence for its hinge axis, in the frame of the torso
    joint it hangs from. Feed it to `smooth_hinges` over time, then to `global_rotations`."""
    bases = _base_frames(p, offsets)
    refs = np.empty(p.shape[:-2] + (len(LIMBS), 3))
    for i, limb in enumerate(LIMBS):
        base = bases[limb.base]
        upper = _to_local(base, p[..., limb.middle, :] - p[..., limb.root, :])
        lower = _to_local(base, p[..., limb.end, :] - p[..., limb.middle, :])
        # The hinge the limb would have after swinging from the T-pose with no twist.
        default = _mat_vec(shortest_arc(offsets[limb.middle], upper), limb.hinge)
        measured = np.cross(normalize(upper), normalize(lower))   # length: sin of the bend
        if limb.is_leg:
            agreement = np.maximum(np.sum(measured * default, axis=-1, keepdims=True), 0.0)
            refs[..., i, :] = normalize(measured) * agreement + KNEE_DEFAULT_WEIGHT * default
        else:
            strength = np.sum(measured * measured, axis=-1, keepdims=True)
            refs[..., i, :] = measured * strength + ELBOW_DEFAULT_WEIGHT * default
    return refs


def smooth_hinges(refs: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Spread each elbow's hinge evidence (N, 4, 3) over neighbouring frames with a two-sided
    exponential window of ELBOW_HINGE_TIME; knees are used as they are."""
    if len(refs) < 2:
        return refs
    dt = float(np.median(np.diff(times)))
    if dt <= 0:
        return refs
    # Beyond eight time constants the window's weight is under 0.04%.
    reach = max(1, int(np.ceil(8 * ELBOW_HINGE_TIME / dt)))
    window = np.exp(-np.abs(np.arange(-reach, reach + 1)) * dt / ELBOW_HINGE_TIME)
    out = refs.copy()
    for i, limb in enumerate(LIMBS):
        if not limb.is_leg:
            for axis in range(3):
                out[:, i, axis] = np.convolve(refs[:, i, axis], window)[reach:reach + len(refs)]
    return out


def global_rotations(p: np.ndarray, offsets: np.ndarray, hinges: np.ndarray | None = None) -> np.ndarray:
    """Global rotation (..., 24, 3, 3) of every rig node for positions p (..., 20, 3).

    `offsets` (20, 3) are the T-pose bone vectors (each joint relative to its parent);
    `hinges` (..., 4, 3) the limbs' hinge references (default: this frame's alone).
    """
    if hinges is None:
        hinges = hinge_references(p, offsets)
    g = np.empty(p.shape[:-2] + (RIG_SIZE, 3, 3))
    bases = _base_frames(p, offsets)
    hips, spine, chest = J["HipCenter"], J["Spine"], J["ShoulderCenter"]
    g[..., hips, :, :] = bases[hips]
    g[..., LOWER_BACK, :, :] = bases[hips] @ shortest_arc(
        offsets[spine], _to_local(bases[hips], p[..., spine, :] - p[..., hips, :]))
    shoulder_line = normalize(p[..., J["ShoulderLeft"], :] - p[..., J["ShoulderRight"], :])
    twist_ref = shoulder_line + 0.05 * bases[hips][..., :, 0]
    g[..., spine, :, :] = (frame_from(p[..., chest, :] - p[..., spine, :], twist_ref)
                           @ frame_from(offsets[chest], X_AXIS).T)
    g[..., chest, :, :] = bases[chest]
    for node, joint in ((NECK, J["Head"]), (CLAVICLE_LEFT, J["ShoulderLeft"]),
                        (CLAVICLE_RIGHT, J["ShoulderRight"])):
        bone = _to_local(bases[chest], p[..., joint, :] - p[..., chest, :])
        g[..., node, :, :] = bases[chest] @ shortest_arc(offsets[joint], bone)
    g[..., J["Head"], :, :] = g[..., NECK, :, :]

    for i, limb in enumerate(LIMBS):
        upper = p[..., limb.middle, :] - p[..., limb.root, :]
        lower = p[..., limb.end, :] - p[..., limb.middle, :]
        hinge = _mat_vec(bases[limb.base], hinges[..., i, :])
        upper_rest, lower_rest = offsets[limb.middle], offsets[limb.end]
        g[..., limb.root, :, :] = frame_from(upper, hinge) @ frame_from(upper_rest, limb.hinge).T
        middle = frame_from(lower, hinge) @ frame_from(lower_rest, limb.hinge).T
        g[..., limb.middle, :, :] = middle
        tip_bone = p[..., limb.tip, :] - p[..., limb.end, :]
        end = middle @ shortest_arc(offsets[limb.tip], _to_local(middle, tip_bone))
        g[..., limb.end, :, :] = end
        g[..., limb.tip, :, :] = end
    return g


def local_rotations(g: np.ndarray, parents: np.ndarray = FULL_RIG) -> np.ndarray:
    """Each node's rotation relative to its parent in a layout (the root's is its global
    rotation; nodes absent from the layout get the identity)."""
    local = np.broadcast_to(np.eye(3), g.shape).copy()
    present = np.flatnonzero(parents != ABSENT)
    root = present[parents[present] == -1]
    children = present[parents[present] >= 0]
    local[..., root, :, :] = g[..., root, :, :]
    local[..., children, :, :] = np.swapaxes(g[..., parents[children], :, :], -1, -2) @ g[..., children, :, :]
    return local


def forward_kinematics(root: np.ndarray, local: np.ndarray, offsets: np.ndarray,
                       parents: np.ndarray = FULL_RIG) -> np.ndarray:
    """Positions (..., 24, 3) of a layout's nodes from the root position, local rotations and
    rest offsets ((20, 3) or (24, 3)); nodes absent from the layout stay at zero."""
    offsets = rig_offsets(offsets) if len(offsets) == JOINT_COUNT else offsets
    g = np.empty_like(local)
    p = np.zeros(local.shape[:-2] + (3,))
    order = rig_order(parents)
    g[..., order[0], :, :] = local[..., order[0], :, :]
    p[..., order[0], :] = root
    for node in order[1:]:
        parent = parents[node]
        g[..., node, :, :] = g[..., parent, :, :] @ local[..., node, :, :]
        p[..., node, :] = p[..., parent, :] + _mat_vec(g[..., parent, :, :], offsets[node])
    return p
