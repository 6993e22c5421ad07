"""Takes made by a known rigid skeleton, for checks that need an exact answer.

Positions come from forward kinematics written here independently of kiosk_mocap.motion (a
plain loop with scipy's rotations), so a test comparing the converter's output against them
compares two implementations.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from kiosk_mocap.skeleton import JOINT_INDEX, PARENTS, Take

J = JOINT_INDEX


def body_offsets(scale: float = 1.0, asymmetry: float = 0.0) -> np.ndarray:
    """T-pose offsets (metres, character space) of an adult; `asymmetry` lengthens the left side."""
    off = np.zeros((20, 3))
    off[J["Spine"]] = [0, 0.09, -0.01]
    off[J["HipLeft"]] = [0.075, -0.06, 0.01]
    off[J["HipRight"]] = [-0.075, -0.06, 0.01]
    off[J["ShoulderCenter"]] = [0, 0.34, 0]
    off[J["Head"]] = [0, 0.16, 0.02]
    off[J["ShoulderLeft"]] = [0.17, -0.05, -0.01]
    off[J["ShoulderRight"]] = [-0.17, -0.05, -0.01]
    for name, length in (("Elbow", 0.28), ("Wrist", 0.25), ("Hand", 0.08)):
        off[J[name + "Left"]] = [length, 0, 0]
        off[J[name + "Right"]] = [-length, 0, 0]
    for name, vec in (("Knee", [0, -0.42, 0]), ("Ankle", [0, -0.41, 0]), ("Foot", [0, -0.02, 0.12])):
        off[J[name + "Left"]] = vec
        off[J[name + "Right"]] = vec
    for name in ("ElbowLeft", "WristLeft", "HandLeft", "KneeLeft", "AnkleLeft", "FootLeft"):
        off[J[name]] *= 1.0 + asymmetry
    return off * scale


def smooth_angles(rng: np.random.Generator, times: np.ndarray, amplitude: float) -> np.ndarray:
    """(frames, 20, 3) Euler angles in degrees: a sine per joint and axis, so motion is smooth
    and can be evaluated at any instant."""
    t = times[:, None, None]
    freq = rng.uniform(0.1, 1.0, (1, 20, 3))
    phase = rng.uniform(0, 2 * np.pi, (1, 20, 3))
    return amplitude * np.sin(2 * np.pi * freq * t + phase)


def fk(root: np.ndarray, euler_zxy: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Joint positions from ZXY Euler angles (intrinsic, degrees), joint by joint."""
    frames = len(root)
    positions = np.zeros((frames, 20, 3))
    rotations = [None] * 20
    for j in range(20):
        local = Rotation.from_euler("ZXY", euler_zxy[:, j], degrees=True)
        if PARENTS[j] < 0:
            rotations[j] = local
            positions[:, j] = root
        else:
            parent = rotations[PARENTS[j]]
            rotations[j] = parent * local
            positions[:, j] = positions[:, PARENTS[j]] + parent.apply(offsets[j])
    return positions


def anatomical(euler: np.ndarray, amplitude: float) -> np.ndarray:
    """Make elbows and knees hinges that bend one way only, as real ones do: an elbow turns the
    forearm forward by 10-110 degrees, a knee the shin backward by 5-75 degrees."""
    euler = euler.copy()
    bend = euler / amplitude   # each in [-1, 1]
    for side, sign in (("Left", -1.0), ("Right", 1.0)):
        elbow, knee = J["Elbow" + side], J["Knee" + side]
        euler[:, elbow] = [0.0, 0.0, 0.0]
        euler[:, elbow, 2] = sign * (60.0 + 50.0 * bend[:, elbow, 2])
        euler[:, knee] = [0.0, 0.0, 0.0]
        euler[:, knee, 1] = 40.0 + 35.0 * bend[:, knee, 1]
        for joint in (J["Wrist" + side], J["Ankle" + side]):
            euler[:, joint] *= 0.4
    return euler


def rigid_take(frames: int = 300, seed: int = 0, fps: float = 30.0, asymmetry: float = 0.0,
               amplitude: float = 35.0, hinges: bool = False,
               times: np.ndarray | None = None) -> tuple[Take, np.ndarray]:
    """A take in camera space that a fixed skeleton made, and its positions in character space
    (metres). With `hinges`, elbows and knees move like real ones (see `anatomical`); `times`
    samples the same motion at other instants (default: `frames` at `fps`)."""
    rng = np.random.default_rng(seed)
    offsets = body_offsets(rng.uniform(0.9, 1.1), asymmetry)
    t = np.arange(frames) / fps if times is None else np.asarray(times, dtype=np.float64)
    frames = len(t)
    euler = smooth_angles(rng, t, amplitude)
    if hinges:
        euler = anatomical(euler, amplitude)
    euler[:, 0, 0] = 0.0   # keep the pelvis roughly upright, heading free
    euler[:, 0, 1] *= 0.3
    root = np.stack([0.3 * np.sin(0.5 * t), 0.95 + 0.03 * np.sin(2 * t), 0.4 * np.cos(0.3 * t)], axis=1)
    character = fk(root, euler, offsets)
    # Character -> camera: turn 180 degrees about Y, stand 2.5 m in front of a sensor 0.8 m up.
    camera = character * [-1.0, 1.0, -1.0] + [0.0, -0.8, 2.5]
    take = Take(times=t, positions=camera, states=np.full((frames, 20), 2, dtype=np.uint8))
    return take, character
