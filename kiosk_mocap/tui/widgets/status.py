"""The service's state in words and figures: link, state, fps, dropped frames, take, disk."""

from __future__ import annotations

from ..model import LiveState, human_bytes
from .lines import PanelLine, TextPanel

STATE_STYLES = {"waiting": "dim", "ready": "bold green", "countdown": "bold yellow",
                "recording": "bold red", "stopping": "yellow", "sensor-lost": "bold magenta",
                "error": "bold red"}


def status_lines(state: LiveState | None, link: str) -> list[PanelLine]:
    """What the status panel says. `link`: "connected" or why it is not."""
    lines = [(("service ", "dim"), (link, "green" if link == "connected" else "bold red"))]
    if state is None:
        return lines + [()]
    fps = "-" if state.fps is None else f"{state.fps:.1f}"
    if state.take_id:
        elapsed = 0.0 if state.take_elapsed_s is None else state.take_elapsed_s
        take = (f"{state.take_id}  {elapsed:.1f} s  {state.take_frames or 0} fr", "bold")
    else:
        take = ("-", "")
    if state.person_lost:
        person = ("lost", "bold magenta")
    elif state.person_switched:
        person = (f"switched to #{state.person_id}", "bold magenta")
    elif state.person_id is not None:
        person = (f"#{state.person_id}", "")
    else:
        person = ("nobody", "dim")
    lines += [
        (("state   ", "dim"), (state.state, STATE_STYLES.get(state.state, "")),
         ("  auto" if state.auto else "", "cyan")),
        (("fps     ", "dim"),
         (f"{fps}  dropped {state.dropped_frames}", "bold red" if state.dropped_frames else "")),
        (("take    ", "dim"), take),
        (("disk    ", "dim"), (f"{human_bytes(state.free_bytes)} free", "")),
        (("person  ", "dim"), person),
    ]
    # The message's row stays when there is none, so the panel keeps its height.
    lines.append(((state.message, "italic"),) if state.message else ())
    return lines


class StatusPanel(TextPanel):
    """A line redrawn only when what it says changes."""

    def show_state(self, state: LiveState | None, link: str) -> None:
        self.show_lines(status_lines(state, link))
