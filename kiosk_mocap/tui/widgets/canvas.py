"""A widget that shows a `cells.Canvas` through Textual's line API, repainting only the cells
that changed.

Subclasses draw into a canvas of `self.size` and hand it to `show()`. The widget keeps the
screen it last showed as cells and compares the new one with it: only the spans of a row that
differ are refreshed, so the terminal is sent the changed cells and little else (an idle scene
costs nothing; a person walking, the cells around their outline; `partial` makes Textual crop
a span at both ends). Styles are built once per code pair and colour system: a Rich Style
caches its escape sequence the first time it is rendered.
"""

from __future__ import annotations

import numpy as np
from rich.segment import Segment
from rich.style import Style
from textual.geometry import Region
from textual.strip import Strip
from textual.widget import Widget

from ..cells import UNICODE, VT, Canvas, Glyphs, changed_spans, place, row_runs
from ..palette import ANSI, RGB, Code

# Changed cells this few unchanged ones apart are sent as one span (see cells.changed_spans).
SPAN_GAP = 4


class CanvasWidget(Widget):
    """Shows the last canvas given to `show`, centred in the widget."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._cells: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._strips: dict[int, Strip] = {}         # rows drawn, as they are on screen
        self._stale: set[int] = set()               # rows changed since, drawn together
        self._styles: dict[tuple[int, int], Style] = {}
        self.frames_shown = 0

    # What the terminal can show -------------------------------------------------------
    @property
    def plain(self) -> bool:
        """No colour at all (NO_COLOR): shapes and glyphs carry everything."""
        return bool(self.app.no_color)

    @property
    def glyphs(self) -> Glyphs:
        return VT if getattr(self.app, "vt_font", False) else UNICODE

    def _style(self, fg: int, bg: int) -> Style:
        style = self._styles.get((fg, bg))
        if style is None:
            base = self.rich_style
            if self.plain:
                style = base + Style(bold=fg in (Code.TRACKED, Code.DIGIT))
            elif not fg and not bg:
                # Blank cells: the background alone (a foreground would be bytes for nothing).
                style = Style(bgcolor=base.bgcolor)
            else:
                colours = ANSI if self.app.console.color_system == "standard" else RGB
                style = Style(color=colours.get(Code(fg)) if fg else None,
                              bgcolor=colours.get(Code(bg)) if bg else base.bgcolor)
            self._styles[fg, bg] = style
        return style

    # Showing ------------------------------------------------------------------------
    @property
    def shown(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(chars, fg, bg) of what is on screen, each (height, width); None before the first."""
        return self._cells

    def show(self, canvas: Canvas) -> None:
        """Show `canvas` centred; repaint the cells that differ from what is on screen."""
        width, height = self.size
        self._put(place(canvas.cells(self.plain, self.glyphs), height, width))
        self.frames_shown += 1

    def clear_canvas(self) -> None:
        width, height = self.size
        self._put(place(Canvas(0, 0).cells(), height, width))

    def _put(self, cells: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
        old, self._cells = self._cells, cells
        if old is None or old[0].shape != cells[0].shape:
            self._strips.clear()
            self._stale = set(range(cells[0].shape[0]))
            self.refresh()
            return
        spans = changed_spans(old, cells, SPAN_GAP)
        if spans:
            self._stale.update(row for row, _, _ in spans)
            self.refresh(*(Region(x0, row, x1 - x0, 1) for row, x0, x1 in spans))

    def on_resize(self) -> None:
        self._styles.clear()
        self._strips.clear()
        self._stale.clear()
        self._cells = None
        self.redraw()

    def on_show(self) -> None:
        # A widget shown again (display on) may have been drawn at size 0 while hidden.
        self.call_after_refresh(self.redraw)

    def redraw(self) -> None:
        """Draw again at the current size (subclasses)."""

    def render_line(self, y: int) -> Strip:
        width = self.size.width
        cells = self._cells
        if cells is None or not 0 <= y < cells[0].shape[0] or cells[0].shape[1] != width:
            return Strip.blank(width, self.rich_style)
        if y in self._stale or y not in self._strips:
            self._draw_rows(sorted(self._stale | {y}))
        return self._strips[y]

    def _draw_rows(self, rows: list[int]) -> None:
        """Strips for these rows of what is on screen, all in one pass."""
        width = self._cells[0].shape[1]
        style = self._style
        runs = row_runs(*(c[rows] for c in self._cells))
        for y, row in zip(rows, runs):
            self._strips[y] = Strip([Segment(text, style(f, b)) for text, f, b in row], width)
        self._stale.difference_update(rows)
