"""Each joint's tracking state, grouped by limb, and the Tracked/Inferred/NotTracked counts."""

from __future__ import annotations

from rich.text import Text

from ...skeleton import JOINT_INDEX, TrackingState
from ..cells import UNICODE, Glyphs
from ..model import LiveState
from .lines import TextLines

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


def joints_text(state: LiveState | None, glyphs: Glyphs = UNICODE) -> Text:
    marks = {TrackingState.TRACKED: glyphs.tracked, TrackingState.INFERRED: glyphs.inferred,
             TrackingState.NOT_TRACKED: glyphs.not_tracked}
    text = Text()
    # The counts first: on a small terminal the panel is cut at the bottom.
    counts = {} if state is None else state.counts
    text.append(f"{glyphs.tracked} tracked {counts.get('tracked', 0)}  ", "green")
    text.append(f"{glyphs.inferred} inferred {counts.get('inferred', 0)}\n", "yellow")
    text.append(f"{glyphs.not_tracked} not tracked {counts.get('not_tracked', 0)}", "red")
    states = None if state is None else state.joint_states
    for name, joints in LIMBS:
        text.append(f"\n{name}  ", "dim")
        for joint in joints:
            if states is None:
                text.append("· ", "dim")
            else:
                s = TrackingState(int(states[JOINT_INDEX[joint]]))
                text.append(marks[s] + " ", STATE_STYLE[s])
    return text


class JointStates(TextLines):
    """A limb's line redrawn only when one of its joints changes state, a count's when it
    changes."""

    def show_state(self, state: LiveState | None, glyphs: Glyphs = UNICODE) -> None:
        self.show_text(joints_text(state, glyphs))
