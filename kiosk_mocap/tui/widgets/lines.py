"""A panel of text lines, each its own widget, so a change to one line repaints that line only
(a panel drawn as one text repaints all of it: the status panel's fps alone, changing every
frame, resent seven lines a frame over SSH). A line that still fits its width is repainted
without laying the screen out again, which `Static.update` would do every time."""

from __future__ import annotations

from rich.text import Text
from textual.containers import Vertical
from textual.widget import Widget


class Line(Widget):
    DEFAULT_CSS = "Line { height: auto; }"

    def __init__(self, text: Text):
        super().__init__()
        self.text = text

    def render(self) -> Text:
        return self.text

    def show(self, text: Text) -> None:
        width = self.size.width
        wraps = width <= 0 or text.cell_len > width or self.text.cell_len > width
        self.text = text
        self.refresh(layout=wraps)


class TextLines(Vertical):
    DEFAULT_CSS = "TextLines { height: auto; }"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._said: list[str] = []
        self._lines: list[Line] = []
        self.text = Text()

    def show_text(self, text: Text) -> None:
        """Show `text`, a line per line of it; unchanged lines are left alone."""
        lines = text.split("\n", allow_blank=True)
        said = [line.markup for line in lines]
        if said == self._said:
            return
        self.text = text
        for i, (line, markup) in enumerate(zip(lines, said)):
            if i >= len(self._lines):
                self._lines.append(Line(line))
                self.mount(self._lines[-1])
            elif i >= len(self._said) or self._said[i] != markup:
                self._lines[i].show(line)
        for gone in self._lines[len(lines):]:
            gone.remove()
        del self._lines[len(lines):]
        self._said = said
