"""How hard the app drives the terminal: the live view's frame cap, Textual's own frame cap and
the mouse, chosen for where it runs (a desk, an SSH link, the kiosk's console).

Over SSH every repaint crosses the network, so the SSH profile asks the service for fewer live
frames and caps Textual's screen updates lower, and leaves the mouse off (any-event tracking
turns every mouse move into input crossing the link). An SSH session is recognised by
`SSH_CONNECTION`, which sshd sets. What the user set wins: `--fps`, `--profile`, and
`TEXTUAL_FPS` in the environment.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, replace


@dataclass(frozen=True)
class Profile:
    name: str
    live_hz: float          # live-view frames asked of the service and drawn, per second
    textual_fps: int        # Textual's cap on screen updates (TEXTUAL_FPS)
    mouse: bool


PROFILES = {
    "default": Profile("default", live_hz=15.0, textual_fps=30, mouse=True),
    "ssh": Profile("ssh", live_hz=10.0, textual_fps=15, mouse=False),
    # A Linux VT has no mouse (gpm sends no escape codes) and nobody at a keyboard.
    "kiosk": Profile("kiosk", live_hz=15.0, textual_fps=20, mouse=False),
}


def choose_profile(environ: Mapping[str, str], kiosk: bool = False, name: str = "auto",
                   live_hz: float | None = None) -> Profile:
    """The profile for this terminal: `name` if given, else kiosk, SSH or default."""
    if name == "auto":
        name = "kiosk" if kiosk else ("ssh" if environ.get("SSH_CONNECTION") else "default")
    try:
        profile = PROFILES[name]
    except KeyError:
        raise ValueError(f"no profile {name!r}; the profiles are {', '.join(PROFILES)}") from None
    if live_hz is not None:
        profile = replace(profile, live_hz=live_hz)
    if environ.get("TEXTUAL_FPS", "").isdigit():
        profile = replace(profile, textual_fps=int(environ["TEXTUAL_FPS"]))
    return profile


def apply_textual_fps(profile: Profile, environ=os.environ) -> None:
    """Textual reads TEXTUAL_FPS once, when it is first imported: call this before that."""
    environ.setdefault("TEXTUAL_FPS", str(profile.textual_fps))
