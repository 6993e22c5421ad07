"""The service's state in words and figures: link, state, fps, dropped frames, take, disk."""

from __future__ import annotations

from rich.text import Text

from ..model import LiveState, human_bytes
from .lines import TextLines

STATE_STYLES = {"waiting": "dim", "ready": "bold green", "countdown": "bold yellow",
                "recording": "bold red", "stopping": "yellow", "sensor-lost": "bold magenta",
                "error": "bold red"}


def status_text(state: LiveState | None, link: str) -> Text:
    """What the status panel says. `link`: "connected" or why it is not."""
    text = Text()
    text.append("service ", "dim")
    text.append(link + "\n", "green" if link == "connected" else "bold red")
    if state is None:
        return text
    text.append("state   ", "dim")
    text.append(state.state, STATE_STYLES.get(state.state, ""))
    text.append(f"{'  auto' if state.auto else ''}\n", "cyan")
    fps = "-" if state.fps is None else f"{state.fps:.1f}"
    text.append("fps     ", "dim")
    text.append(f"{fps}  dropped {state.dropped_frames}\n",
                "bold red" if state.dropped_frames else "")
    text.append("take    ", "dim")
    if state.take_id:
        elapsed = 0.0 if state.take_elapsed_s is None else state.take_elapsed_s
        text.append(f"{state.take_id}  {elapsed:.1f} s  {state.take_frames or 0} fr\n", "bold")
    else:
        text.append("-\n")
    text.append("disk    ", "dim")
    text.append(f"{human_bytes(state.free_bytes)} free\n")
    text.append("person  ", "dim")
    if state.person_lost:
        text.append("lost\n", "bold magenta")
    elif state.person_switched:
        text.append(f"switched to #{state.person_id}\n", "bold magenta")
    elif state.person_id is not None:
        text.append(f"#{state.person_id}\n")
    else:
        text.append("nobody\n", "dim")
    if state.message:
        text.append(state.message, "italic")
    return text


class StatusPanel(TextLines):
    """A line redrawn only when what it says changes."""

    def show_state(self, state: LiveState | None, link: str) -> None:
        self.show_text(status_text(state, link))
