"""The tracker budget ([capture] tracker_budget_ms): a slower machine keeps its frame rate at
some cost in accuracy, by classifying fewer pixels while the tracker runs over the budget and
more again, up to the tracker's own number, when it is well under it."""

from __future__ import annotations

MIN_POINTS = 300          # the fewest pixels the budget may leave the forest


class TrackerBudget:
    def __init__(self, budget_ms: float, full_points: int):
        self.budget_s = budget_ms / 1000
        self.full_points = full_points
        self.average_s: float | None = None

    def after(self, seconds: float, tracker) -> None:
        """One frame took the tracker `seconds`: adjust its `max_points`."""
        if self.budget_s <= 0:
            return
        self.average_s = seconds if self.average_s is None else \
            0.9 * self.average_s + 0.1 * seconds
        points = tracker.max_points
        if self.average_s > self.budget_s and points > MIN_POINTS:
            tracker.max_points = max(MIN_POINTS, int(points * 0.95))
        elif self.average_s < 0.7 * self.budget_s and points < self.full_points:
            tracker.max_points = min(self.full_points, int(points * 1.05) + 1)
