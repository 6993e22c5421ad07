"""Each joint's tracking state, grouped by limb, and the Tracked/Inferred/NotTracked counts."""

from __future__ import annotations

from ...skeleton import JOINT_INDEX, TrackingState
from ..cells import UNICODE, Glyphs
from ..model import LiveState
from .lines import PanelLine, TextPanel

# Root to end, as the joints chain.
LIMBS = (
    ("trunk", ("HipCenter", "Spine", "ShoulderCenter", "Head")),
    ("arm L", ("ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft")),
    ("arm R", ("ShoulderRight", "ElbowRight", "WristRight", "HandRight")),
    ("leg L", ("HipLeft", "KneeLeft", "AnkleLeft", "FootLeft")),
    ("leg R", ("HipRight", "KneeRight", "AnkleRight", "FootRight")),
)
STATE_STYLE = {TrackingState.TRACKED: "bold green", TrackingState.INFERRED: "yellow",
               TrackingState.NOT_TRACKED: "red"}


def joints_lines(state: LiveState | None, glyphs: Glyphs = UNICODE) -> list[PanelLine]:
    marks = {TrackingState.TRACKED: glyphs.tracked, TrackingState.INFERRED: glyphs.inferred,
             TrackingState.NOT_TRACKED: glyphs.not_tracked}
    # The counts first: on a small terminal the panel is cut at the bottom.
    counts = {} if state is None else state.counts
    lines = [((f"{glyphs.tracked} tracked {counts.get('tracked', 0)}  ", "green"),
              (f"{glyphs.inferred} inferred {counts.get('inferred', 0)}", "yellow")),
             ((f"{glyphs.not_tracked} not tracked {counts.get('not_tracked', 0)}", "red"),)]
    states = None if state is None or state.joint_states is None else state.joint_states.tolist()
    for name, joints in LIMBS:
        if states is None:
            marked = tuple(("· ", "dim") for _ in joints)
        else:
            marked = tuple((marks[s] + " ", STATE_STYLE[s]) for s in
                           (TrackingState(states[JOINT_INDEX[joint]]) for joint in joints))
        lines.append(((f"{name}  ", "dim"), *marked))
    return lines


class JointStates(TextPanel):
    """A limb's line redrawn only when one of its joints changes state, a count's when it
    changes."""

    def show_state(self, state: LiveState | None, glyphs: Glyphs = UNICODE) -> None:
        self.show_lines(joints_lines(state, glyphs))
