"""Camera space to character space.

Camera space (takes): metres, +Z out of the sensor, +Y up, +X to the sensor's left; a person
facing the sensor faces -Z. Character space (exports): the character faces +Z with its left
on +X, Y up, floor at 0. The turn between them is 180 degrees about Y, a rotation and never a
mirror, so the character's left stays its left.
"""

from __future__ import annotations

import numpy as np

from .rotations import normalize, shortest_arc

TURN_TO_CHARACTER = np.diag([-1.0, 1.0, -1.0])


def levelling_rotation(gravity: np.ndarray | None) -> np.ndarray:
    """The rotation (camera space) that turns the measured gravity direction to straight down.

    `gravity` points the way things fall, as an accelerometer at rest reports it after sign
    correction; None (unknown) means the sensor is taken to be level.
    """
    if gravity is None:
        return np.eye(3)
    g = normalize(np.asarray(gravity, dtype=np.float64))
    down = np.array([0.0, -1.0, 0.0])
    if np.dot(g, down) < -0.999999:
        raise ValueError("the gravity vector points up: the sensor would be upside down")
    return shortest_arc(g, down)


def camera_to_character_rotation(gravity: np.ndarray | None) -> np.ndarray:
    """One matrix taking camera-space vectors into (unshifted) character space."""
    return TURN_TO_CHARACTER @ levelling_rotation(gravity)


def to_character(positions: np.ndarray, rotation: np.ndarray, floor_height: float = 0.0,
                 scale: float = 1.0) -> np.ndarray:
    """Camera-space points (..., 3) in metres -> character space, floor at 0, times `scale`."""
    out = positions @ rotation.T
    out[..., 1] -= floor_height
    if scale != 1.0:
        out *= scale
    return out


def floor_height(foot_heights: np.ndarray, seen: np.ndarray) -> float:
    """The floor's height from the heights (already levelled) of the two feet over a take.

    In most frames at least one foot stands on the floor, so the lower foot of each frame is a
    floor sample; a low percentile rather than the minimum keeps one noisy frame from sinking
    the floor. `seen` marks which samples were tracked.
    """
    lowest = np.where(seen, foot_heights, np.inf).min(axis=1)
    lowest = lowest[np.isfinite(lowest)]
    if lowest.size == 0:
        return float("nan")
    return float(np.percentile(lowest, 5))
