"""A stretch of a take as a fixed skeleton's motion: root path and joint rotations, and back.

Interpolating joint positions shortens bones (a chord is shorter than its arc); interpolating
the rotations of a fixed skeleton and rebuilding positions by forward kinematics does not. This
module turns positions into that form with the rotation solver (motion/solve.py) and back.

The rotations are solved in levelled space: camera space turned into character space by
`camera_to_character_rotation` (the person faces +Z, up is +Y), where the solver's T-pose
directions are meant to be, and where "vertical" is the Y axis. Nothing is shifted, so going
back is a single rotation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..skeleton import JOINT_COUNT
from .rest_pose import RestSkeleton
from .rotations import continuous_quats, matrix_to_quat, quat_to_matrix
from .solve import forward_kinematics, global_rotations, hinge_references, local_rotations, smooth_hinges

CHUNK_FRAMES = 4096


@dataclass
class Motion:
    """root (N, 3) HipCenter in levelled space, metres; quats (N, 24, 4) local rotations of the
    full rig (w, x, y, z), each frame's signs continuous with the frame before."""

    root: np.ndarray
    quats: np.ndarray


def level(positions: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Camera space -> levelled space (rotation from camera_to_character_rotation)."""
    return positions @ rotation.T


def unlevel(positions: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Levelled space -> camera space."""
    return positions @ rotation


def solve_motion(times: np.ndarray, levelled: np.ndarray, rest: RestSkeleton) -> Motion:
    """Root path and local rotations for levelled positions (N, 20, 3) with no NotTracked
    garbage in them (fill first). Limb hinges are smoothed over `times`, as the converter does."""
    n = len(levelled)
    hinges = np.concatenate([hinge_references(levelled[i:i + CHUNK_FRAMES], rest.offsets)
                             for i in range(0, n, CHUNK_FRAMES)]) if n else np.zeros((0, 4, 3))
    hinges = smooth_hinges(hinges, times)
    quats = np.empty((n, 24, 4))
    for i in range(0, n, CHUNK_FRAMES):
        chunk = slice(i, i + CHUNK_FRAMES)
        local = local_rotations(global_rotations(levelled[chunk], rest.offsets, hinges[chunk]))
        quats[chunk] = matrix_to_quat(local)
    # Neighbouring frames in the same hemisphere, so differences between them are short turns.
    return Motion(root=levelled[:, 0].copy(), quats=continuous_quats(quats))


def rebuild(root: np.ndarray, quats: np.ndarray, rest: RestSkeleton) -> np.ndarray:
    """Levelled joint positions (N, 20, 3) by forward kinematics of the fixed skeleton."""
    out = np.empty(root.shape[:-1] + (JOINT_COUNT, 3))
    for i in range(0, len(root), CHUNK_FRAMES):
        chunk = slice(i, i + CHUNK_FRAMES)
        out[chunk] = forward_kinematics(root[chunk], quat_to_matrix(quats[chunk]), rest.offsets)[:, :JOINT_COUNT]
    return out
