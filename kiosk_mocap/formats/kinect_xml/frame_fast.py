"""One frame in the canonical layout, checked in a handful of C-level operations (the fast path),
and the conversion of collected texts to arrays.

Kinect positions are System.Single, so every coordinate is rounded to float32 exactly as the
.NET deserializer would.
"""

from __future__ import annotations

import io

import numpy as np
from lxml import etree

from ...skeleton import JOINT_COUNT
from ..timespan import TICKS_PER_SECOND, parse_ticks
from .frame_exact import _coordinate_problem, _fail, tracking_state_code
from .layout import FRAME_TAG, _COORDINATES, _NAME_LIST, _STATE_CODE

def _frame_dtd(prefixes: tuple[str | None, ...]) -> etree.DTD:
    """A DTD of exactly the canonical frame, used only to check frames, never read from a file.

    Validating a frame on its own puts the namespace declarations in scope on it as
    attributes, so the DTD declares those of the file's root.
    """
    declarations = " ".join(("xmlns" if prefix is None else f"xmlns:{prefix}") + " CDATA #IMPLIED"
                            for prefix in prefixes)
    joint_list = ", ".join(["SerializableJoint"] * JOINT_COUNT)
    text = (f"<!ELEMENT {FRAME_TAG} (KeyTime, Joints)>\n"
            + (f"<!ATTLIST {FRAME_TAG} {declarations}>\n" if declarations else "")
            + f"<!ELEMENT Joints ({joint_list})>\n"
            "<!ELEMENT SerializableJoint (JointID, TrackingState, Position)>\n"
            "<!ELEMENT Position (X, Y, Z)>\n"
            + "".join(f"<!ELEMENT {leaf} (#PCDATA)>\n"
                      for leaf in ("KeyTime", "JointID", "TrackingState", "X", "Y", "Z")))
    return etree.DTD(io.StringIO(text))


_LEAF_TEXTS = etree.XPath("descendant::text()", smart_strings=False)
_LEAF_COUNT = 1 + 5 * JOINT_COUNT


def _fast_frame(frame: etree._Element, dtd: etree.DTD) -> tuple[str, int, tuple[str, ...], bytes] | None:
    """(KeyTime text, KeyTime line, coordinate texts, states) of a frame in the canonical
    layout; None for any other frame, which then gets the exact check.

    The DTD pins down every element name, the order, the counts and that only the leaves hold
    text, all in C; the leaf texts then come out in document order without making a Python
    object for any element. KeyTimes and coordinates are only collected here: they are
    converted per chunk, where a bad one is reported with its line (a coordinate by going back
    to its frame).
    """
    if not dtd.validate(frame):
        return None
    texts = _LEAF_TEXTS(frame)
    # An empty leaf has no text node, so a short list means one.
    if len(texts) != _LEAF_COUNT:
        return None
    names = texts[1::5]
    if names != _NAME_LIST and [name.strip() for name in names] != _NAME_LIST:
        return None
    try:
        states = bytes(map(_STATE_CODE.__getitem__, texts[2::5]))
    except KeyError:
        # Another spelling ("Not tracked"): still this path unless one is unknown.
        codes = [tracking_state_code(text) for text in texts[2::5]]
        if None in codes:
            return None
        states = bytes(codes)
    return texts[0], frame[0].sourceline, _COORDINATES(texts), states


class _BadCoordinate(Exception):
    def __init__(self, index: int):
        self.index = index


def _coordinate_values(texts: list) -> np.ndarray:
    """float32-rounded values of coordinate texts, as float64; _BadCoordinate for the first bad one."""
    values = None
    try:
        joined = "".join(texts)
        if joined.isascii() and "_" not in joined:
            values = np.array(texts, dtype=np.float64)
    except (TypeError, ValueError):
        pass
    if values is None:
        for index, text in enumerate(texts):
            if _coordinate_problem(text):
                raise _BadCoordinate(index)
        values = np.array([float(text) for text in texts])
    with np.errstate(over="ignore"):
        single = values.astype(np.float32)
    finite = np.isfinite(single)
    if not finite.all():
        raise _BadCoordinate(int(np.argmin(finite)))
    return single.astype(np.float64)


_KEYTIME_DTYPE = np.dtype("<U16")          # hh:mm:ss.fffffff
_KEYTIME_DIGITS = [0, 1, 3, 4, 6, 7, 9, 10, 11, 12, 13, 14, 15]
_KEYTIME_SEPARATORS = {2: ord(":"), 5: ord(":"), 8: ord(".")}
_FRACTION_WEIGHTS = 10 ** np.arange(6, -1, -1, dtype=np.int64)


def _canonical_ticks(keytimes: list[str]) -> np.ndarray | None:
    """Ticks of KeyTimes all written as hh:mm:ss.fffffff (what the thesis and kiosk-mocap
    write), converted on whole arrays; None when any is written otherwise."""
    text = np.array(keytimes)
    if text.dtype != _KEYTIME_DTYPE:
        return None
    codes = text.view(np.uint32).reshape(len(keytimes), 16).astype(np.int64)
    for column, code in _KEYTIME_SEPARATORS.items():
        if (codes[:, column] != code).any():
            return None
    digits = codes[:, _KEYTIME_DIGITS] - ord("0")
    if ((digits < 0) | (digits > 9)).any():
        return None
    hours = digits[:, 0] * 10 + digits[:, 1]
    minutes = digits[:, 2] * 10 + digits[:, 3]
    seconds = digits[:, 4] * 10 + digits[:, 5]
    if (hours > 23).any() or (minutes > 59).any() or (seconds > 59).any():
        return None
    return ((hours * 60 + minutes) * 60 + seconds) * TICKS_PER_SECOND + digits[:, 6:] @ _FRACTION_WEIGHTS


def _keytime_ticks(keytimes: list, lines: list[int], path: str, first_number: int,
                   all_text: bool) -> np.ndarray:
    """Ticks for a chunk's KeyTimes (texts from the fast path, ticks from the exact one)."""
    if all_text and len(keytimes) >= 32:     # below that, array set-up costs more than it saves
        ticks = _canonical_ticks(keytimes)
        if ticks is not None:
            return ticks
    ticks = np.empty(len(keytimes), dtype=np.int64)
    for index, keytime in enumerate(keytimes):
        if isinstance(keytime, str):
            try:
                keytime = parse_ticks(keytime)
            except ValueError as exc:
                _fail(path, lines[index], first_number + index, f"bad KeyTime: {exc}")
        ticks[index] = keytime
    return ticks
