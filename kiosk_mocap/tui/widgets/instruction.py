"""Kiosk mode's short instruction for the person in front of the sensor."""

from __future__ import annotations

from textual.widgets import Static

from ..model import LiveState


def instruction(state: LiveState | None, link: str, done_take: str | None = None) -> str:
    """What to tell the person now. `done_take`: the take just finished, shown until the next
    person steps up."""
    if link != "connected" or state is None:
        return "Please wait: the recorder is starting"
    if state.state == "sensor-lost":
        return "The sensor is not connected: please tell a member of staff"
    if state.state == "error":
        return "The recorder has a problem: please tell a member of staff"
    if state.state == "countdown":
        return "Get ready"
    if state.state == "recording":
        return "Recording: move!"
    if state.state == "stopping":
        return "Saving your take"
    if done_take and state.state == "waiting":
        return f"Done: your take is {done_take}"
    if state.state == "ready":
        if done_take:
            return f"Done: your take is {done_take}"
        return "Hold still" if state.auto else "Hold still: recording starts when staff press R"
    return "Step onto the mark"


class Instruction(Static):
    DEFAULT_CSS = "Instruction { width: 1fr; height: auto; content-align: center middle; }"

    def show_instruction(self, text: str) -> None:
        if str(self.content) != text:
            self.update(text)
