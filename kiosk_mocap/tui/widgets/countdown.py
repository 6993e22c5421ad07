"""The countdown in big digits, as large as the widget allows."""

from __future__ import annotations

import math

from .. import digits
from .canvas import CanvasWidget


def countdown_label(seconds: float | None) -> str | None:
    """The whole seconds left as a person counts them (2.4 s left shows 3); None: nothing."""
    if seconds is None or not math.isfinite(seconds) or seconds < 0:
        return None
    return str(max(1, math.ceil(seconds - 1e-6)))


class Countdown(CanvasWidget):
    """Big digits of the seconds left; empty when there is no countdown."""

    DEFAULT_CSS = "Countdown { width: 1fr; height: 1fr; }"

    def __init__(self, *args, most_scale: int = 4, **kwargs):
        super().__init__(*args, **kwargs)
        self.most_scale = most_scale
        self.label: str | None = None
        self.display = False

    def set_seconds(self, seconds: float | None) -> None:
        label = countdown_label(seconds)
        if label != self.label:
            self.label = label
            # An overlay hides what is under it even where it draws nothing.
            self.display = label is not None
            self.redraw()

    def redraw(self) -> None:
        cols, rows = self.size
        if self.label is None or cols <= 0 or rows <= 0:
            self.clear_canvas()
            return
        scale = digits.largest_scale(self.label, cols, rows, self.most_scale)
        self.show(digits.canvas(self.label, scale))
