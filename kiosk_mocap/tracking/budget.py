"""A time budget per frame for the tracker: under load it classifies fewer pixels and runs
fewer mean-shift seeds, rather than fall behind the sensor, and goes back up to its full
work once frames fit in the budget again.

The tracker's time is about a fixed part (segmentation, fit) plus a part in proportion to
the pixels it classifies and the seeds it runs (the forest walk and the mean shift), so
the budget steers one `level` in [0, 1] that sets both (`FrameBudget.work`): the share of
the tracker's own number of pixels, down to `MIN_POINTS`, then the seeds from 4 down to 2
(two still find two limbs of a pair, `proposals.pair_candidates`). A frame over the budget
lowers the level at once, in proportion to how far over it is; frames well under it raise
it slowly, so one slow moment costs a few frames' accuracy and a lasting load costs the
accuracy it must.
"""

from __future__ import annotations

import math

MIN_POINTS = 300          # the fewest pixels the budget leaves the forest
MIN_SEEDS = 2
FULL_SEEDS = 4


class FrameBudget:
    def __init__(self, budget_ms: float, full_points: int, full_seeds: int = FULL_SEEDS):
        if not (budget_ms > 0 and math.isfinite(budget_ms)):
            raise ValueError(f"a frame budget of {budget_ms} ms")
        self.budget_s = budget_ms / 1000
        self.full_points = full_points
        self.full_seeds = full_seeds
        self.level = 1.0
        self.over = 0                          # frames that ran over the budget
        self.reduced = 0                       # frames given less than the full work
        # a slow frame cuts the level by the share it ran over, at most this much at once
        self.max_cut = 0.5
        self.recover_below = 0.75              # of the budget: frames this fast raise it
        self.recover_step = 0.02               # ~50 fast frames (under 2 s) from 0 to 1

    def work(self) -> tuple[int, int]:
        """(max_points, seeds) for the next frame."""
        if self.level < 1.0:
            self.reduced += 1
        lo = min(MIN_POINTS, self.full_points)
        # the level is the share of the full pixels, down to MIN_POINTS; below that the
        # seeds go, from the full number down to MIN_SEEDS at level 0
        floor = lo / self.full_points
        points = max(lo, int(round(self.full_points * self.level)))
        if self.level >= floor:
            return points, self.full_seeds
        return points, MIN_SEEDS + int((self.full_seeds - MIN_SEEDS) * self.level / floor)

    def after(self, seconds: float) -> None:
        """A frame took `seconds`: set the level for the next."""
        if seconds > self.budget_s:
            self.over += 1
            cut = min(self.max_cut, 1.0 - self.budget_s / seconds)
            self.level = max(0.0, self.level * (1.0 - cut) - 0.01)
        elif seconds < self.recover_below * self.budget_s:
            self.level = min(1.0, self.level + self.recover_step)
