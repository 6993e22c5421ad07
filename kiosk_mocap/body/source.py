"""A rendered performer as the virtual Kinect's scene (`sensor.sources.FrameSource`).

`performer_source(motion)` is what `--sensor virtual[:MOTION]` should hand the virtual
Kinect: frames of raw 11-bit disparity (the noise model makes them in the disparity domain
already, so nothing is converted twice), at 30 Hz source time, 640x480, with the calibration
they were made with so the virtual device reports it and the host turns them back into the
same millimetres. The room is seen empty for `lead_in_s` first (the segmentation learns its
background from the first frames), then the performer plays; with `loop` the motion repeats.

Without a motion it is the bundled demo: the CMU walk in `kiosk_mocap/data` (see its
README for the attribution), walked across the view and back, again and again, 2.8 m away.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..sensor.depth import DepthCalibration
from ..sensor.sources import MM, RAW11, SourceFrame
from .motion import FRAME_RATE, Motion
from .scene import render_people
from .sequence import Sequence
from .noise import sense
from .stage import StageOptions, build_sequence

DEMO_MOTION = Path(__file__).resolve().parents[1] / "data" / "cmu_08_02_walk.bvh"


class PerformerSource:
    """Frames from one or more sequences played one after another (and round again)."""

    def __init__(self, sequences: list[Sequence], name: str, loop: bool = True,
                 lead_in_s: float = 0.5, units: str = RAW11):
        if not sequences:
            raise ValueError("a performer source needs at least one sequence")
        self.sequences = sequences
        self.name = name
        self.loop = loop
        self.lead_in = int(round(lead_in_s * FRAME_RATE))
        self.units = units
        self.calibration: DepthCalibration = sequences[0].calibration

    def _out(self, raw: np.ndarray, mm: np.ndarray, k: int) -> SourceFrame:
        data = raw if self.units == RAW11 else mm
        return SourceFrame(data, self.units, k / FRAME_RATE)

    def frames(self) -> Iterator[SourceFrame]:
        k = 0
        first = self.sequences[0]
        empty = render_people(first.background, [])
        for _ in range(self.lead_in):
            seen = sense(empty.depth, empty.cos, first.camera, first.model, first.noise, first.rng)
            yield self._out(seen.raw, seen.mm, k)
            k += 1
        while True:
            for seq in self.sequences:
                for i in range(seq.frame_count):
                    f = seq.frame(i)
                    yield self._out(f.raw, f.mm, k)
                    k += 1
            if not self.loop:
                return


def performer_source(motion: str | os.PathLike | None = None, *, distance: float | None = None,
                     yaw_deg: float | None = None, sensor_height: float = 0.8,
                     tilt_deg: float = 0.0, body: str | int = "average", people: int = 1,
                     boxes: int = 0, noise: bool = True, seed: int = 0, loop: bool = True,
                     lead_in_s: float = 0.5, calibration: DepthCalibration | None = None,
                     units: str = RAW11) -> PerformerSource:
    """The virtual Kinect's performer: `motion` (a BVH or Kinect XML take) or, with None, the
    bundled demo walk. Raises InputError (exit 2 at the command line) for a motion that cannot
    be read or mapped to the Kinect joints."""
    if units not in (RAW11, MM):
        raise ValueError(f"units must be {RAW11!r} or {MM!r}")
    if motion is None:
        walk = Motion.load(DEMO_MOTION)
        d = 2.8 if distance is None else distance
        sequences = [build_sequence(walk, StageOptions(
            distance=d, yaw_deg=yaw, sensor_height=sensor_height, tilt_deg=tilt_deg, body=body,
            people=people, boxes=boxes, noise=noise, seed=seed, calibration=calibration))
            for yaw in (90.0, -90.0)]
        sequences[1].rng = sequences[0].rng         # one noise stream, one room
        name = "virtual performer (CMU walk, across the view and back)"
    else:
        m = Motion.load(motion)
        sequences = [build_sequence(m, StageOptions(
            distance=2.5 if distance is None else distance,
            yaw_deg=0.0 if yaw_deg is None else yaw_deg, sensor_height=sensor_height,
            tilt_deg=tilt_deg, body=body, people=people, boxes=boxes, noise=noise, seed=seed,
            calibration=calibration))]
        name = f"virtual performer ({os.path.basename(os.fspath(motion))})"
    return PerformerSource(sequences, name, loop=loop, lead_in_s=lead_in_s, units=units)
