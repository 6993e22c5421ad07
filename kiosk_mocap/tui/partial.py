"""Send only the changed part of a line: a fix to how Textual writes a partial screen update.

Textual repaints a refreshed region of a widget as "chops", one per widget piece of each line,
and `ChopsUpdate.render_segments` crops a chop at the end of the refreshed span but not at its
start (textual#5625; the source says "TODO: crop to x extents"). A person walking in the middle
of the live view therefore resent every cell from the view's left edge to the change, each
frame: over SSH, most of what the app wrote. `install()` replaces that one method with the
same loop cropping both ends, so a refreshed span costs its own cells and one cursor move.

It is installed only when `ChopsUpdate` still has the shape this was written against
(textual 8.2.8); otherwise Textual's own method stays, which is correct, only wasteful.
"""

from __future__ import annotations

import inspect

from rich.control import Control

EXPECTED_FIELDS = ["self", "chops", "spans", "chop_ends"]
textual_render_segments = None      # Textual's own method, once replaced


def render_segments(self, console) -> str:
    """`ChopsUpdate.render_segments`, with every chop cropped to the span being updated."""
    sequences: list[str] = []
    append = sequences.append
    move_to = Control.move_to
    last_y = self.spans[-1][0]
    for y, x1, x2 in self.spans:
        for end, (x, strip) in zip(self.chop_ends[y], self.chops[y].items()):
            if strip is None or x >= x2 or end <= x1:
                continue
            start = max(x, x1)
            append(move_to(start, y).segment.text)
            append(strip.crop(start - x, min(end, x2) - x).render(console))
        if y != last_y:
            append("\n")
    return "".join(sequences)


def install() -> bool:
    """Put `render_segments` in place; whether it is (False: Textual's shape has changed)."""
    from textual import _compositor

    chops_update = getattr(_compositor, "ChopsUpdate", None)
    if chops_update is None:
        return False
    if chops_update.render_segments is render_segments:
        return True
    try:
        fields = list(inspect.signature(chops_update.__init__).parameters)
    except (TypeError, ValueError):
        return False
    if fields != EXPECTED_FIELDS or not callable(getattr(chops_update, "render_segments", None)):
        return False
    global textual_render_segments
    textual_render_segments = chops_update.render_segments
    chops_update.render_segments = render_segments
    return True
