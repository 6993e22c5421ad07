"""What each pixel or cell of the live view is, as a small integer, and its colours.

Drawing functions write these codes into uint8 grids; only the widget turns them into
terminal colours, once per colour system. 0 is always "nothing": the widget's background.
"""

from __future__ import annotations

import enum

from ..skeleton import JOINT_INDEX


class Code(enum.IntEnum):
    EMPTY = 0
    PERSON = 1            # the tracked person's silhouette
    PERSON_LOST = 2       # ... while the tracker has lost them (the thesis changed the colour)
    PERSON_SWITCHED = 3   # ... just after another person was taken
    BONE = 4
    FLOOR = 5
    TRACKED = 6           # joint markers by tracking state
    INFERRED = 7
    NOT_TRACKED = 8
    SPHERE_ROOT = 9       # joint spheres, coloured as the thesis colours them
    SPHERE_END = 10
    SPHERE_INNER = 11
    DIGIT = 12            # the countdown's big digits


# Truecolor / 256-colour terminals get these; Rich downgrades them for 256 colours.
RGB: dict[Code, str] = {
    Code.PERSON: "#3a8fd8",
    Code.PERSON_LOST: "#7a7a7a",
    Code.PERSON_SWITCHED: "#c678dd",
    Code.BONE: "#d8ecff",
    Code.FLOOR: "#4e8a3e",
    Code.TRACKED: "#5fd75f",
    Code.INFERRED: "#ffd75f",
    Code.NOT_TRACKED: "#ff5f5f",
    Code.SPHERE_ROOT: "#e02020",
    Code.SPHERE_END: "#ff9020",
    Code.SPHERE_INNER: "#f0e040",
    Code.DIGIT: "#ffd75f",
}

# A Linux VT has 8 background colours and shows the bright ones as the plain ones (Textual
# #5907): the 8 base ANSI colours only, so every code stays distinct where it can.
ANSI: dict[Code, str] = {
    Code.PERSON: "blue",
    Code.PERSON_LOST: "white",
    Code.PERSON_SWITCHED: "magenta",
    Code.BONE: "cyan",
    Code.FLOOR: "green",
    Code.TRACKED: "green",
    Code.INFERRED: "yellow",
    Code.NOT_TRACKED: "red",
    Code.SPHERE_ROOT: "red",
    Code.SPHERE_END: "yellow",
    Code.SPHERE_INNER: "cyan",
    Code.DIGIT: "yellow",
}

# The thesis's joint spheres: the root red, the end joints orange, the rest one colour.
END_JOINTS = tuple(JOINT_INDEX[name] for name in
                   ("Head", "HandLeft", "HandRight", "FootLeft", "FootRight"))
ROOT_JOINT = JOINT_INDEX["HipCenter"]


def sphere_code(joint: int) -> Code:
    if joint == ROOT_JOINT:
        return Code.SPHERE_ROOT
    return Code.SPHERE_END if joint in END_JOINTS else Code.SPHERE_INNER


PERSON_CODES = (Code.PERSON, Code.PERSON_LOST, Code.PERSON_SWITCHED)
