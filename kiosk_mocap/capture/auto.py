"""Unattended capture: when a person has stepped into the capture area and held still, and when
they have left it. Pure: fed one observation a frame, it keeps only the last moments.

The person's place is the centre of their Tracked torso joints (HipCenter, Spine,
ShoulderCenter); they are in the area when that lies between the configured distances and
inside the view's middle (not half out of the side of the picture). Holding still means that
place stayed within `STILL_M` for `hold_s` seconds with the same person tracked and in full
view: at most `MAX_UNSEEN` joints NotTracked. Whether a seen joint is reported Tracked or
Inferred is the tracker's confidence, which moves from frame to frame for a person standing
still; counting Tracked joints here made a person whose count hovered around the threshold
wait in front of the kiosk for ever.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from ..skeleton import JOINT_INDEX, TrackingState

TORSO = np.array([JOINT_INDEX[n] for n in ("HipCenter", "Spine", "ShoulderCenter")])
STILL_M = 0.12           # how far the torso may wander while "holding still"
LEAVE_S = 0.5            # out of the area (or nobody tracked) this long: the person has left
MAX_UNSEEN = 4           # joints NotTracked (cut off, hidden) in a frame of a person in full view


@dataclass(frozen=True)
class AreaLimits:
    min_distance_m: float = 1.2
    max_distance_m: float = 3.5
    # |x| / z: the view is about 57 degrees wide (|x|/z < 0.54); keep the torso off its edges
    max_side_ratio: float = 0.4


def torso_centre(positions: np.ndarray, states: np.ndarray) -> np.ndarray | None:
    """(3,) the mean of the Tracked torso joints, or None when none of them is Tracked."""
    seen = states[TORSO] == TrackingState.TRACKED
    if not seen.any():
        return None
    return np.asarray(positions, dtype=np.float64)[TORSO[seen]].mean(axis=0)


def in_area(centre: np.ndarray | None, limits: AreaLimits) -> bool:
    if centre is None or not np.isfinite(centre).all():
        return False
    x, _, z = centre
    return (limits.min_distance_m <= z <= limits.max_distance_m
            and abs(x) <= limits.max_side_ratio * z)


class AutoTrigger:
    """Feed `observe` every frame; it says when a still person invites a take and when the
    person being recorded has gone."""

    def __init__(self, limits: AreaLimits, hold_s: float = 1.0):
        self.limits = limits
        self.hold_s = hold_s
        self._recent: deque[tuple[float, np.ndarray]] = deque()
        self._person = 0
        self._away_since: float | None = None

    def reset(self) -> None:
        self._recent.clear()
        self._away_since = None

    def observe(self, t: float, person: int, positions: np.ndarray, states: np.ndarray) -> None:
        if person != self._person:
            self._person = person
            self._recent.clear()
        centre = torso_centre(positions, states) if person else None
        # Present: tracked, and in the area as far as the torso shows (a turn or a crouch may
        # hide it for a moment without the person having gone).
        present = person != 0 and (centre is None or in_area(centre, self.limits))
        self._away_since = None if present else (self._away_since if self._away_since
                                                 is not None else t)
        in_full_view = int((states == TrackingState.NOT_TRACKED).sum()) <= MAX_UNSEEN
        if present and centre is not None and in_full_view:
            self._recent.append((t, centre))
            while self._recent and self._recent[0][0] < t - self.hold_s - 0.5:
                self._recent.popleft()
        else:
            self._recent.clear()

    def holding_still(self, t: float) -> bool:
        """The person has been in the area for `hold_s` with their torso within STILL_M."""
        if not self._recent or t - self._recent[0][0] < self.hold_s:
            return False
        window = np.array([c for s, c in self._recent if s >= t - self.hold_s])
        return bool(np.linalg.norm(window - window.mean(axis=0), axis=1).max() <= STILL_M)

    def left(self, t: float) -> bool:
        """Nobody in the area for LEAVE_S."""
        return self._away_since is not None and t - self._away_since >= LEAVE_S
