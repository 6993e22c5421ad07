"""A panel of text lines, one widget drawn through Textual's line API: a line that changes
repaints its own rows only.

Panels say what they show as lines of `(text, style)` pieces, plain tuples compared by
value: the status panel's fps changes every frame and repaints one row. A line is drawn as
one segment per piece in the piece's Rich style over the panel's own, which is what
Textual's text rendering makes of it, without its cost per line. (One widget per line costs
Textual a pass over every one of them whenever anything beside the live view changes, and
renders each changed line's text afresh: a large part of the app's CPU over SSH.) A line
wider than the panel wraps, as a Static's text would, through Textual's own text rendering.
"""

from __future__ import annotations

from rich.cells import cell_len
from rich.segment import Segment
from rich.style import Style
from rich.text import Text
from textual.cache import LRUCache
from textual.geometry import Region
from textual.strip import Strip
from textual.visual import Visual, visualize
from textual.widget import Widget

Piece = tuple[str, str]             # text, Rich style ("" for none)
PanelLine = tuple[Piece, ...]
WRAPPED_LINES = 64                  # lines too wide for the panel, kept wrapped


def _cell_len(line: PanelLine) -> int:
    return sum(cell_len(piece) for piece, _ in line)


def as_text(lines: list[PanelLine]) -> Text:
    text = Text()
    for i, line in enumerate(lines):
        if i:
            text.append("\n")
        for piece, style in line:
            text.append(piece, style)
    return text


class TextPanel(Widget):
    DEFAULT_CSS = "TextPanel { height: auto; }"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._lines: list[PanelLine] = []
        self._rows: list[tuple[PanelLine, int]] = []    # per screen row: its line, which part
        self._rows_width = 0                            # ... at this width
        self._wrapped: LRUCache[tuple[PanelLine, int], list[Strip]] = LRUCache(WRAPPED_LINES)
        self._styles: dict[str, Style] = {}

    @property
    def text(self) -> Text:
        """What the panel says (for reading back; drawing never builds it)."""
        return as_text(self._lines)

    def show_lines(self, lines: list[PanelLine]) -> None:
        """Show `lines`; rows whose line is unchanged are left alone."""
        if lines == self._lines:
            return
        width = self.size.width
        if width <= 0 or width != self._rows_width or len(lines) != len(self._lines):
            self._lines = list(lines)
            self._rows, self._rows_width = self._lay_out(width), width
            self.refresh(layout=True)
            return
        rows: list[tuple[PanelLine, int]] = []
        changed: list[int] = []
        for was, line in zip(self._lines, lines):
            parts = self._parts(line, width)
            if line != was:
                changed += range(len(rows), len(rows) + parts)
            rows += [(line, part) for part in range(parts)]
        relaid = len(rows) != len(self._rows)
        self._lines, self._rows = list(lines), rows
        if relaid:
            self.refresh(layout=True)
            return
        if changed:
            self.refresh(*(Region(0, y, width, 1) for y in changed))

    def _parts(self, line: PanelLine, width: int) -> int:
        """How many rows `line` takes at `width` (one, unless it wraps)."""
        return 1 if _cell_len(line) <= width else len(self._strips(line, width))

    def _strips(self, line: PanelLine, width: int) -> list[Strip]:
        """The rows of `line` at `width`."""
        base = self.rich_style
        length = _cell_len(line)
        if length <= width:
            segments = [Segment(text, self._style(style)) for text, style in line if text]
            if length < width:
                segments.append(Segment(" " * (width - length), base))
            return [Strip(segments, width)]
        strips = self._wrapped.get((line, width))
        if strips is None:
            visual = visualize(self, as_text([line]))
            strips = [strip.adjust_cell_length(width, base) for strip in
                      Visual.to_strips(self, visual, width, None, self.visual_style)]
            self._wrapped[line, width] = strips
        return strips

    def _style(self, style: str) -> Style:
        resolved = self._styles.get(style)
        if resolved is None:
            resolved = self.rich_style + Style.parse(style) if style else self.rich_style
            self._styles[style] = resolved
        return resolved

    def _lay_out(self, width: int) -> list[tuple[PanelLine, int]]:
        """Screen rows at `width`: (line, which of its wrapped parts)."""
        if width <= 0:
            return [(line, 0) for line in self._lines]
        return [(line, part) for line in self._lines for part in range(self._parts(line, width))]

    def notify_style_update(self) -> None:
        super().notify_style_update()
        self._wrapped.clear()           # drawn in the old colours (a new theme, CSS reloaded)
        self._styles.clear()
        self.refresh()

    def get_content_height(self, container, viewport, width: int) -> int:
        return len(self._lay_out(width))

    def render_line(self, y: int) -> Strip:
        width = self.size.width
        if width != self._rows_width:
            self._rows, self._rows_width = self._lay_out(width), width
        if 0 <= y < len(self._rows):
            line, part = self._rows[y]
            strips = self._strips(line, width)
            if part < len(strips):          # else laid out for another width: redrawn soon
                return strips[part]
        return Strip.blank(width, self.rich_style)
