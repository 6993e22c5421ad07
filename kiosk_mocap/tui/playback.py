"""Playing a take in a loop by its own times, for the orbit view: pure functions and a small
value holding what a played take needs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..skeleton import Take, TrackingState
from .orbit import floor_height, take_centre


def loop_index(times: np.ndarray, elapsed_s: float) -> int:
    """The frame shown `elapsed_s` after the loop began: the last frame whose time (from the
    take's first) has passed, starting over after the last frame's time plus one frame."""
    n = len(times)
    if n == 0:
        raise ValueError("an empty take cannot be played")
    start = times[0]
    step = float(np.median(np.diff(times))) if n > 1 else 1 / 30
    period = float(times[-1] - start) + step
    t = elapsed_s % period if period > 0 else 0.0
    return int(min(np.searchsorted(times - start, t, side="right") - 1, n - 1))


def visible_positions(take: Take) -> np.ndarray:
    """(N, 20, 3) positions with NaN where a NotTracked joint has no position (the format
    writes zeros there), so the view does not draw them at the camera."""
    positions = take.positions.copy()
    hidden = (take.states == TrackingState.NOT_TRACKED) & np.all(positions == 0, axis=-1)
    positions[hidden] = np.nan
    return positions


@dataclass
class Playback:
    """A take being played: its frames, where the camera looks and where the floor is."""

    name: str
    take: Take
    positions: np.ndarray
    target: np.ndarray
    floor_y: float
    started_s: float

    @classmethod
    def of(cls, name: str, take: Take, now_s: float) -> "Playback":
        return cls(name, take, visible_positions(take), take_centre(take.positions),
                   floor_height(take.positions, take.states), now_s)

    def frame(self, now_s: float) -> int:
        return loop_index(self.take.times, now_s - self.started_s)
