"""The help screen: every key, and what the live view's colours and marks mean."""

from __future__ import annotations

from rich.table import Table
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Static

KEYS = (
    ("r", "record with a countdown; while counting down or recording: stop"),
    ("p", "play the selected take in a loop; again: stop"),
    ("i", "interpolate between the selected takes: play them joined, and queue the job "
          "that makes the joined take"),
    ("c", "convert the selected takes (queues their jobs)"),
    ("m", "switch between the skeleton and joint spheres"),
    ("arrows, 4 6 8 2", "orbit the view of a played take (the numpad with Num Lock on)"),
    ("PgUp PgDn, + -", "zoom the view of a played take; 5 resets it"),
    ("a", "auto capture on/off: a person who holds still is recorded"),
    ("d", "delete the selected takes (asks first)"),
    ("space", "mark a take in the list (several marked: p, i, c and d use them all)"),
    ("? F1", "this help; Esc closes it"),
    ("q", "quit (not in kiosk mode)"),
)
LEGEND = (
    "Silhouette: blue the tracked person, grey while the tracker has lost them, purple just "
    "after it switched to another person (without colour: solid, light shade, dark shade).",
    "Joints: ● Tracked  ○ Inferred  × NotTracked (O o x on a Linux console).",
    "Spheres: the root (HipCenter) red, the end joints (head, hands, feet) orange, the rest "
    "yellow (yellow and cyan on a 16-colour console).",
)


def help_table() -> Table:
    table = Table.grid(padding=(0, 2))
    table.add_column(style="bold", no_wrap=True)
    table.add_column()
    table.add_row(Text("Keys", "bold underline"), "")
    for key, what in KEYS:
        table.add_row(key, what)
    table.add_row("", "")
    table.add_row(Text("What you see", "bold underline"), "")
    for line in LEGEND:
        table.add_row("", line)
    return table


class HelpScreen(ModalScreen[None]):
    BINDINGS = [Binding("escape,q,question_mark,f1", "dismiss", "Close")]

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="help"):
            yield Static(help_table(), id="help-text")
