"""The fixed skeleton of a take: robust bone lengths and the T-pose offsets built from them.

A Kinect skeleton's bones change length from frame to frame (each joint is estimated on its
own); an exported skeleton must not. Each bone gets the median of its lengths over the frames
where both of its ends were Tracked. The pelvis and shoulder triangles keep the take's own
shape (their median, measured in the triangle's own frame) so a rigid triangle is reproduced
exactly; every other bone points along the T-pose direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..skeleton import BONE_CHILD, JOINT_COUNT, JOINT_INDEX, JOINT_NAMES, MIRROR, PARENTS, Take, TrackingState
from .rotations import normalize
from .solve import TPOSE_DIRECTIONS, pelvis_frame, shoulder_frame

J = JOINT_INDEX
# Triangle frame, its centre joint, its child joints (the midline one first).
TRIANGLES = (
    (pelvis_frame, J["HipCenter"], (J["Spine"], J["HipLeft"], J["HipRight"])),
    (shoulder_frame, J["ShoulderCenter"], (J["Head"], J["ShoulderLeft"], J["ShoulderRight"])),
)


def check_take(take: Take, source: str | None = None, every_joint: bool = True) -> np.ndarray:
    """The checks before a take is given a fixed skeleton: it has frames in time order, some
    joint is seen, and (every_joint) each joint is seen at least once. Returns which joints are
    ever seen; InputError (exit 2) says what is wrong."""
    if len(take) == 0:
        raise InputError("the take has no frames", path=source)
    if np.any(np.diff(take.times) < 0):
        raise InputError("frame times go backwards", path=source)
    seen = (take.states != TrackingState.NOT_TRACKED).any(axis=0)
    if not seen.any():
        raise InputError("no joint is tracked in any frame: there is no motion", path=source)
    if every_joint and not seen.all():
        raise InputError("these joints are never tracked in the take: "
                         + ", ".join(JOINT_NAMES[j] for j in np.flatnonzero(~seen)), path=source,
                         hint="a fixed skeleton needs every joint seen at least once")
    return seen


class NotEnoughData(ValueError):
    """A bone or joint has no usable measurement anywhere in the take."""


@dataclass
class RestSkeleton:
    offsets: np.ndarray         # (20, 3) metres: each joint relative to its parent in the T-pose
    lengths: np.ndarray         # (20,) metres: bone length ending at each joint (root: 0)
    length_spread: np.ndarray   # (20,) metres: median absolute deviation of measured lengths
    samples: np.ndarray         # (20,) how many frames measured each bone


# Long takes are measured this many frames at a time, so temporaries stay small.
CHUNK_FRAMES = 8192


def bone_length_samples(positions: np.ndarray) -> np.ndarray:
    """(N, 19) length of every bone in every frame."""
    lengths = np.empty((len(positions), len(BONE_CHILD)))
    for start in range(0, len(positions), CHUNK_FRAMES):
        chunk = positions[start:start + CHUNK_FRAMES]
        lengths[start:start + CHUNK_FRAMES] = np.linalg.norm(
            chunk[:, BONE_CHILD] - chunk[:, PARENTS[BONE_CHILD]], axis=-1)
    return lengths


def _triangle_shapes(positions: np.ndarray, use: np.ndarray, frame_fn, centre: int,
                     children) -> np.ndarray:
    """(n, 3, 3) the children of `centre` in the triangle's own frame, in the frames `use`."""
    shapes = []
    for start in range(0, len(positions), CHUNK_FRAMES):
        chunk = positions[start:start + CHUNK_FRAMES][use[start:start + CHUNK_FRAMES]]
        frames = frame_fn(chunk)
        shapes.append(np.einsum("nji,nkj->nki", frames, chunk[:, children] - chunk[:, [centre]]))
    return np.concatenate(shapes)


def _usable(states: np.ndarray, joints) -> np.ndarray:
    """Frames where all `joints` were Tracked; if there are none, where all were at least Inferred."""
    tracked = np.all(states[:, joints] == TrackingState.TRACKED, axis=1)
    if tracked.any():
        return tracked
    return np.all(states[:, joints] != TrackingState.NOT_TRACKED, axis=1)


def estimate_rest_skeleton(positions: np.ndarray, states: np.ndarray,
                           symmetric: bool = True) -> RestSkeleton:
    lengths = np.zeros(JOINT_COUNT)
    spread = np.zeros(JOINT_COUNT)
    counts = np.zeros(JOINT_COUNT, dtype=np.int64)
    all_lengths = bone_length_samples(positions)
    for bone, child in enumerate(BONE_CHILD):
        # Left and right bones share one estimate when symmetric: their samples are pooled.
        partners = {child, int(MIRROR[child])} if symmetric else {child}
        pooled = []
        for joint in partners:
            use = _usable(states, [PARENTS[joint], joint])
            pooled.append(all_lengths[use, joint - 1])
        pooled = np.concatenate(pooled)
        if pooled.size == 0:
            raise NotEnoughData(f"the bone {JOINT_NAMES[PARENTS[child]]}-{JOINT_NAMES[child]} is "
                                "never seen in this take")
        lengths[child] = np.median(pooled)
        spread[child] = np.median(np.abs(pooled - lengths[child]))
        counts[child] = pooled.size

    offsets = np.zeros((JOINT_COUNT, 3))
    for joint, direction in TPOSE_DIRECTIONS.items():
        offsets[joint] = direction * lengths[joint]
    for frame_fn, centre, children in TRIANGLES:
        use = _usable(states, [centre, *children])
        if not use.any():
            raise NotEnoughData(f"the joints around {JOINT_NAMES[centre]} are never seen together")
        shape = np.median(_triangle_shapes(positions, use, frame_fn, centre, list(children)), axis=0)
        if symmetric:
            mid, left, right = shape
            left = np.array([(left[0] - right[0]) / 2, (left[1] + right[1]) / 2, (left[2] + right[2]) / 2])
            shape = np.array([[0.0, mid[1], mid[2]], left, left * [-1.0, 1.0, 1.0]])
        for child, vector in zip(children, shape):
            offsets[child] = normalize(vector) * lengths[child]
    return RestSkeleton(offsets=offsets, lengths=lengths, length_spread=spread, samples=counts)


def fill_untracked(times: np.ndarray, positions: np.ndarray, states: np.ndarray) -> np.ndarray:
    """Replace NotTracked joint positions (in place) by interpolating in time between the
    nearest frames where the joint was seen, holding the first/last seen value at the ends.

    Returns the joints never seen at all (left untouched), so the caller can say so.
    """
    never_seen = []
    for joint in range(JOINT_COUNT):
        seen = states[:, joint] != TrackingState.NOT_TRACKED
        if seen.all():
            continue
        if not seen.any():
            never_seen.append(joint)
            continue
        missing = ~seen
        for axis in range(3):
            positions[missing, joint, axis] = np.interp(times[missing], times[seen], positions[seen, joint, axis])
    return np.array(never_seen, dtype=np.int64)
