"""Prerendered scenes for the capture service's tests and benchmark: fakenect recordings the
virtual Kinect replays (`--sensor replay:DIR`), so that rendering does not compete with the
service for the CPU, with the motion they were rendered from beside them (truth.xml).

- `playground_render(dir)`: real CMU motion in one place, forward and back, for long runs;
- `visit_render(dir)`: a kiosk visit: an empty room, a person (a real Kinect pose from MSRC-12)
  comes in from the side, stands still in the middle, and goes out the other side;
- `handover_render(dir)`: two people of different build: the first comes in and stands, the
  second comes in and stands beside them, then the first leaves while the second stays.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from kiosk_mocap.body.model import BodyShape
from kiosk_mocap.body.motion import FRAME_RATE, Motion, Performer, Placement, truth_take
from kiosk_mocap.body.sequence import Sequence
from kiosk_mocap.body.stage import StageOptions, build_room, build_sequence
from kiosk_mocap.formats.fakenect import FakenectWriter
from kiosk_mocap.formats.kinect_xml import write_take
from kiosk_mocap.formats.msrc12 import read_msrc12
from kiosk_mocap.sensor.protocol import TIMESTAMP_HZ
from kiosk_mocap.skeleton import JOINT_COUNT, JOINT_INDEX, Take, TrackingState

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
PLAYGROUND = DATA / "cmu" / "cmu_01_10.bvh"
POSE = DATA / "msrc12" / "P1_1_3A_p06.csv"
SIDE_M = 2.6           # off the view's side at 2.5 m (the view is about +-1.4 m wide there)


def _write(seq, folder: Path, frames: int, there_and_back: bool = False) -> None:
    """The frames of a staged sequence as a fakenect recording, and its truth.xml; with
    there_and_back, followed by the same frames backwards (so that looped it never jumps)."""
    shown = [(f.raw, f.joints[0]) for f in map(seq.frame, range(frames))]
    if there_and_back:
        shown += shown[-2:0:-1]
    times = np.arange(len(shown)) / FRAME_RATE
    with FakenectWriter(folder, seq.calibration) as writer:
        for k, (raw, _) in enumerate(shown):
            writer.write_depth(raw, (k * TIMESTAMP_HZ // 30) & 0xFFFFFFFF, walltime=times[k])
    truth = np.stack([joints for _, joints in shown])
    write_take(truth_take(times, truth, {"source": "capture test scene"}), folder / "truth.xml")


def playground_render(folder: Path, frames: int = 200) -> Path:
    """A real CMU playground motion (subject 01, clip 10: climbing, swinging) played forward and
    back again, so that looped it never jumps and the same person stays in view."""
    seq = build_sequence(Motion.load(PLAYGROUND), StageOptions(distance=3.0, width=640))
    n = min(frames, seq.frame_count)
    _write(seq, folder, n, there_and_back=True)
    return folder


def standing_pose() -> np.ndarray:
    """(20, 3) a real person standing, camera space: the first fully Tracked frame of an
    MSRC-12 take."""
    take = read_msrc12(POSE)
    whole = np.flatnonzero((take.states == TrackingState.TRACKED).all(axis=1))
    return take.positions[whole[0]]


def visit_motion(empty_s: float = 1.5, walk_s: float = 1.5, stand_s: float = 4.0) -> Take:
    """Off to one side (the room looks empty), in, standing still, out to the other side."""
    return sideways_motion([(empty_s, -SIDE_M, -SIDE_M), (walk_s, -SIDE_M, 0.0),
                            (stand_s, 0.0, 0.0), (walk_s, 0.0, SIDE_M),
                            (empty_s, SIDE_M, SIDE_M)])


def sideways_motion(phases: list[tuple[float, float, float]]) -> Take:
    """The standing pose moved along the room's x: each phase (seconds, from x, to x)."""
    pose = standing_pose()
    pose = pose - np.array([pose[JOINT_INDEX["HipCenter"], 0], 0.0, 0.0])
    xs = np.concatenate([np.linspace(a, b, int(round(s * FRAME_RATE)), endpoint=False)
                         for s, a, b in phases])
    positions = pose[None] + np.stack([xs, np.zeros_like(xs), np.zeros_like(xs)], axis=1)[:, None]
    n = len(xs)
    return Take(np.arange(n) / FRAME_RATE, positions,
                np.full((n, JOINT_COUNT), TrackingState.TRACKED, np.uint8), {})


def visit_render(folder: Path, **phases) -> Path:
    motion = Motion.from_take(visit_motion(**phases), "visit")
    seq = build_sequence(motion, StageOptions(distance=2.5, width=640, wall=4.5))
    _write(seq, folder, seq.frame_count)
    return folder


HANDOVER_X_M = (-0.5, 0.7)      # where the first and the second person stand


def handover_render(folder: Path) -> Path:
    """The first person comes in and stands; 4 s in, the second comes in from the other side
    and stands beside them; then the first leaves and the second stays 5 s more, then leaves.
    truth.xml holds the first person; truth-second.xml the second."""
    first_x, second_x = HANDOVER_X_M
    first = sideways_motion([(0.5, -SIDE_M, -SIDE_M), (0.8, -SIDE_M, first_x),
                             (6.0, first_x, first_x), (0.8, first_x, -SIDE_M),
                             (5.4, -SIDE_M, -SIDE_M)])
    second = sideways_motion([(4.0, SIDE_M, SIDE_M), (0.8, SIDE_M, second_x),
                              (7.9, second_x, second_x), (0.8, second_x, SIDE_M)])
    options = StageOptions(distance=2.5, width=640, wall=4.5)
    # Motion.from_take centres each motion on its mean root position: put it back
    performers = [Performer(Motion.from_take(take, name), shape,
                            Placement(distance=2.5, x=float(take.positions[:, 0, 0].mean())))
                  for take, name, shape in ((first, "first", BodyShape.average()),
                                            (second, "second", BodyShape.random(3)))]
    base = build_sequence(performers[0].motion, options)
    seq = Sequence(base.camera, build_room(performers, performers[0].motion, options),
                   performers, noise=base.noise, seed=options.seed,
                   calibration=options.calibration, frame_count=len(first.times))
    _write(seq, folder, seq.frame_count)
    joints = np.stack([seq.joints(k)[1] for k in range(seq.frame_count)])
    write_take(truth_take(first.times, joints, {"source": "capture test scene"}),
               folder / "truth-second.xml")
    return folder
