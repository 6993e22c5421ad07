"""The partial-update fix (tui.partial): a refreshed span is written as its own cells, and the
terminal ends up showing what Textual's own method would have made it show."""

import re

from rich.console import Console
from rich.segment import Segment
from rich.style import Style
from textual._compositor import ChopsUpdate
from textual.strip import Strip

from kiosk_mocap.tui import partial

MOVE = re.compile(r"\x1b\[(\d+);(\d+)H")
SGR = re.compile(r"\x1b\[[\d;]*m")


def play(output: str, screen: list[list[str]]) -> int:
    """Apply cursor moves and text to `screen` (rows of characters), as a terminal would;
    how many cells were written."""
    written, y, x, i = 0, 0, 0, 0
    while i < len(output):
        if m := MOVE.match(output, i):
            y, x = int(m[1]) - 1, int(m[2]) - 1
            i = m.end()
        elif m := SGR.match(output, i):
            i = m.end()
        elif output[i] in "\r\n":
            i += 1
        else:
            screen[y][x] = output[i]
            x, written, i = x + 1, written + 1, i + 1
    return written


def two_widget_line() -> ChopsUpdate:
    """One screen line of 12 cells: a widget at 0-8 (runs aaaa, bbbb) and one at 8-12 (cccc);
    cells 2-6 refreshed."""
    red, blue = Style(color="red"), Style(color="blue")
    chops = [{0: Strip([Segment("aaaa", red), Segment("bbbb", blue)], 8),
              8: Strip([Segment("cccc", red)], 4)}]
    return ChopsUpdate(chops, spans=[(0, 2, 6)], chop_ends=[[8, 12]])


def test_a_refreshed_span_is_written_as_its_own_cells_and_nothing_else():
    assert partial.install()
    console = Console(color_system="truecolor", width=12)
    update = two_widget_line()
    screen = [list("............")]
    written = play(update.render_segments(console), screen)
    assert "".join(screen[0]) == "..aabb......"
    assert written == 4
    # Textual's own method writes from the widget's first cell: the same picture in the span,
    # more cells sent.
    theirs = [list("............")]
    assert play(partial.textual_render_segments(update, console), theirs) == 6
    assert "".join(theirs[0]) == "aaaabb......"


def test_spans_across_widgets_and_lines_paint_what_the_widgets_hold():
    assert partial.install()
    console = Console(color_system="standard", width=12)
    line = two_widget_line().chops[0]
    update = ChopsUpdate([line, dict(line)], spans=[(0, 6, 10), (1, 0, 12)],
                         chop_ends=[[8, 12], [8, 12]])
    screen = [list("............"), list("............")]
    assert play(update.render_segments(console), screen) == 4 + 12
    assert ["".join(row) for row in screen] == ["......bbcc..", "aaaabbbbcccc"]


def test_install_refuses_a_shape_it_was_not_written_for(monkeypatch):
    from textual import _compositor

    class Other:
        def __init__(self, chops, spans):
            pass

        def render_segments(self, console):
            return ""
    monkeypatch.setattr(_compositor, "ChopsUpdate", Other)
    assert not partial.install()
    assert Other.render_segments is not partial.render_segments
