"""A widget that shows a `cells.Canvas` through Textual's line API, repainting only the rows
that changed.

Subclasses draw into a canvas of `self.size` and hand it to `show()`. Rows are compared as
runs (text, fg, bg): an unchanged row is neither rebuilt nor sent to the terminal, which is
what keeps an idle scene at almost no bytes over SSH. Styles are built once per code pair and
colour system: a Rich Style caches its escape sequence the first time it is rendered.
"""

from __future__ import annotations

from rich.segment import Segment
from rich.style import Style
from textual.geometry import Region
from textual.strip import Strip
from textual.widget import Widget

from ..cells import UNICODE, VT, Canvas, Glyphs
from ..palette import ANSI, RGB, Code


class CanvasWidget(Widget):
    """Shows the last canvas given to `show`, centred in the widget."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._rows: list[list[tuple[str, int, int]]] = []
        self._offset = (0, 0)
        self._styles: dict[tuple[int, int], Style] = {}
        self._strips: dict[int, Strip] = {}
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
            if self.plain:
                style = Style(bold=fg in (Code.TRACKED, Code.DIGIT))
            else:
                colours = ANSI if self.app.console.color_system == "standard" else RGB
                style = Style(color=colours.get(Code(fg)) if fg else None,
                              bgcolor=colours.get(Code(bg)) if bg else None)
            self._styles[fg, bg] = style
        return style

    # Showing ------------------------------------------------------------------------
    def show(self, canvas: Canvas, shapes: bool = False) -> None:
        """Show `canvas`; repaint the rows that differ from what is on screen. `shapes`: draw
        with block glyphs in colour (as without colour) rather than coloured spaces, so the
        picture is in the text itself (the countdown's digits)."""
        rows = canvas.rows(self.plain or shapes, self.glyphs)
        width, height = self.size
        offset = (max(0, (width - canvas.cols) // 2), max(0, (height - canvas.rows_count) // 2))
        if offset != self._offset or len(rows) != len(self._rows):
            self._offset = offset
            self._rows = rows
            self._strips.clear()
            self.refresh()
        else:
            changed = [y for y, (old, new) in enumerate(zip(self._rows, rows)) if old != new]
            self._rows = rows
            for y in changed:
                self._strips.pop(y, None)
                self.refresh(Region(0, y + offset[1], width, 1))
        self.frames_shown += 1

    def clear_canvas(self) -> None:
        self._rows = []
        self._strips.clear()
        self.refresh()

    def on_resize(self) -> None:
        self._styles.clear()
        self._strips.clear()
        self.redraw()

    def on_show(self) -> None:
        # A widget shown again (display on) may have been drawn at size 0 while hidden.
        self.call_after_refresh(self.redraw)

    def redraw(self) -> None:
        """Draw again at the current size (subclasses)."""

    def render_line(self, y: int) -> Strip:
        width = self.size.width
        row = y - self._offset[1]
        if not 0 <= row < len(self._rows):
            return Strip.blank(width, self.rich_style)
        strip = self._strips.get(row)
        if strip is None:
            left = self._offset[0]
            segments = [Segment(" " * left)] if left else []
            segments += [Segment(text, self._style(fg, bg)) for text, fg, bg in self._rows[row]]
            used = left + sum(len(text) for text, _, _ in self._rows[row])
            if used < width:
                segments.append(Segment(" " * (width - used)))
            strip = Strip(segments, max(used, width)).crop(0, width).apply_style(self.rich_style)
            self._strips[row] = strip
        return strip
