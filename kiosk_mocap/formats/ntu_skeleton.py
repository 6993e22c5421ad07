"""Kinect v2 skeletons in the NTU RGB+D `.skeleton` text layout (Shahroudy et al., CVPR 2016).

The layout, one value or record a line, whitespace separated:

    FRAMES
    per frame:  BODIES
      per body: bodyID clippedEdges handLeftConfidence handLeftState handRightConfidence
                handRightState isRestricted leanX leanY trackingState          (10 values)
                JOINTS                                                          (25)
        per joint: x y z depthX depthY colorX colorY orientationW orientationX orientationY
                   orientationZ trackingState                                   (12 values)

x, y, z are metres in Kinect v2 camera space, which has the Kinect v1's axes (+X the sensor's
left, +Y up, +Z out of the sensor); trackingState is 0 NotTracked, 1 Inferred, 2 Tracked, as
in v1. The files carry no times: NTU RGB+D was recorded at 30 frames per second.

The 25 Kinect v2 joints map onto the 20 v1 joints by name (SpineBase is HipCenter, SpineMid
Spine, SpineShoulder ShoulderCenter); Neck, HandTipLeft, ThumbLeft, HandTipRight and
ThumbRight have no v1 joint and are dropped (the take's meta lists them). Of several bodies,
the one seen in the most frames is the performer; frames without it are NotTracked.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import InputError
from ..skeleton import JOINT_COUNT, JOINT_NAMES, Take, TrackingState
from .atomic import atomic_output
from .bvh import read_text

V2_JOINTS = ("SpineBase", "SpineMid", "Neck", "Head", "ShoulderLeft", "ElbowLeft", "WristLeft",
             "HandLeft", "ShoulderRight", "ElbowRight", "WristRight", "HandRight", "HipLeft",
             "KneeLeft", "AnkleLeft", "FootLeft", "HipRight", "KneeRight", "AnkleRight",
             "FootRight", "SpineShoulder", "HandTipLeft", "ThumbLeft", "HandTipRight", "ThumbRight")
V2_FOR_V1 = {"HipCenter": "SpineBase", "Spine": "SpineMid", "ShoulderCenter": "SpineShoulder"}
V2_INDEX = np.array([V2_JOINTS.index(V2_FOR_V1.get(name, name)) for name in JOINT_NAMES])
DROPPED = tuple(name for i, name in enumerate(V2_JOINTS) if i not in set(V2_INDEX))
BODY_VALUES, JOINT_VALUES = 10, 12
FPS = 30.0


class _Lines:
    """The file's non-blank lines as word lists, with their line numbers, read front to back."""

    def __init__(self, text: str, source: str | None):
        self.rows = [(n, line.split()) for n, line in enumerate(text.splitlines(), 1) if line.strip()]
        self.pos = 0
        self.source = source

    def numbers(self, count: int, what: str) -> np.ndarray:
        if self.pos >= len(self.rows):
            raise InputError(f"the file ends where {what} was expected", self.source,
                             hint="the file may be truncated")
        line, words = self.rows[self.pos]
        self.pos += 1
        if len(words) != count:
            raise InputError(f"{what}: {len(words)} values, expected {count}", self.source, line)
        try:
            values = np.array(words, dtype=np.float64)
        except ValueError:
            raise InputError(f"{what} is not numbers: {' '.join(words)[:60]}", self.source, line) from None
        if not np.isfinite(values).all():
            raise InputError(f"{what} has a value that is not finite", self.source, line)
        return values

    def count(self, what: str, limit: int) -> int:
        value = self.numbers(1, what)[0]
        if value != int(value) or not 0 <= value <= limit:
            raise InputError(f"{what} {value:g} is not a whole number from 0 to {limit}", self.source,
                             self.rows[self.pos - 1][0])
        return int(value)


def read_ntu_skeleton(path: str | os.PathLike) -> Take:
    """Read an NTU RGB+D .skeleton file as a take; every problem is an InputError with the line."""
    source = os.fspath(path)
    lines = _Lines(read_text(path), source)
    frame_count = lines.count("the frame count", 10_000_000)
    frames: list[dict[int, np.ndarray]] = []
    for frame in range(frame_count):
        bodies = {}
        for body in range(lines.count(f"frame {frame + 1}'s body count", 6)):
            info = lines.numbers(BODY_VALUES, f"frame {frame + 1}, body {body + 1}: the body line")
            joints = lines.count(f"frame {frame + 1}, body {body + 1}: the joint count", 25)
            if joints != len(V2_JOINTS):
                raise InputError(f"a body has {joints} joints; a Kinect v2 skeleton has 25", source,
                                 lines.rows[lines.pos - 1][0])
            bodies[int(info[0])] = np.stack([lines.numbers(JOINT_VALUES, f"frame {frame + 1}, joint {j + 1}")
                                             for j in range(joints)])
        frames.append(bodies)
    if lines.pos != len(lines.rows):
        raise InputError(f"text after the {frame_count} frames the file announces", source,
                         lines.rows[lines.pos][0])
    seen: dict[int, int] = {}
    for bodies in frames:
        for body_id in bodies:
            seen[body_id] = seen.get(body_id, 0) + 1
    if not seen:
        raise InputError("the file holds no skeleton: no frame has a body", source)
    performer = max(seen, key=lambda b: (seen[b], -b))
    positions = np.zeros((frame_count, JOINT_COUNT, 3))
    states = np.zeros((frame_count, JOINT_COUNT), dtype=np.uint8)
    for f, bodies in enumerate(frames):
        if performer in bodies:
            joints = bodies[performer][V2_INDEX]
            positions[f] = joints[:, :3]
            states[f] = np.clip(joints[:, 11], 0, 2).astype(np.uint8)
    states[np.all(positions == 0, axis=2)] = TrackingState.NOT_TRACKED
    has_skeleton = (states != TrackingState.NOT_TRACKED).any(axis=1)
    first = int(np.argmax(has_skeleton))
    meta = {"source": os.path.basename(source), "importer": "ntu", "fps": FPS,
            "kinect_v2_joints_dropped": list(DROPPED), "bodies": len(seen),
            "body_id": performer, "leading_empty_frames_dropped": first,
            "empty_frames": int((~has_skeleton[first:]).sum())}
    return Take(np.arange(frame_count - first) / FPS, positions[first:], states[first:], meta)


def write_ntu_skeleton(take: Take, path: str | os.PathLike, body_id: int = 72057594037931101) -> None:
    """Write a take in the .skeleton layout (one body; the v2-only joints at their nearest v1
    joint, NotTracked: Neck between ShoulderCenter and Head, tips and thumbs at the hands)."""
    nearest = {"Neck": "ShoulderCenter", "HandTipLeft": "HandLeft", "ThumbLeft": "HandLeft",
               "HandTipRight": "HandRight", "ThumbRight": "HandRight"}
    v1 = {name: i for i, name in enumerate(JOINT_NAMES)}
    with atomic_output(path, "w", newline="\r\n") as stream:
        stream.write(f"{len(take)}\n")
        for f in range(len(take)):
            stream.write("1\n")
            stream.write(f"{body_id} 0 1 1 1 1 0 0 0 2\n25\n")
            for name in V2_JOINTS:
                kinect = v1.get({v: k for k, v in V2_FOR_V1.items()}.get(name, name))
                if kinect is None:
                    kinect, state = v1[nearest[name]], 0
                else:
                    state = int(take.states[f, kinect])
                x, y, z = (repr(float(v)) for v in take.positions[f, kinect])
                stream.write(f"{x} {y} {z} 0 0 0 0 1 0 0 0 {state}\n")
