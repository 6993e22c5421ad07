"""The stream of frames: lxml's iterparse over a take, memory flat, turned into arrays a chunk
at a time.

Each frame first goes through the fast path (frame_fast); any other goes through the exact
check (frame_exact), which either accepts it or names the line and what is wrong.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import NoReturn

import numpy as np
from lxml import etree

from ...errors import InputError
from ...skeleton import JOINT_COUNT, JOINT_NAMES
from ..timespan import format_ticks
from .frame_exact import _coordinate_problem, _describe, _exact_frame, _fail
from .frame_fast import _BadCoordinate, _coordinate_values, _fast_frame, _frame_dtd, _keytime_ticks
from .layout import FRAME_TAG, ROOT_TAG, Source, _AXES, _ITERPARSE_OPTIONS, _REPAIR_HINT
from .prolog import _check_document

def _iterparse(source: Source):
    return etree.iterparse(source, **_ITERPARSE_OPTIONS)


_CUT_OFF_MARKERS = ("Premature end", "EndTag: '</' not found", "end of data", "not finished")


def _syntax_error(exc: etree.XMLSyntaxError, path: str) -> InputError:
    message, line = exc.msg or str(exc), exc.lineno
    if not line and len(exc.error_log):
        # With entities left unresolved lxml raises a placeholder ("no element found", line 0);
        # the parser's own report is the last one logged.
        last = exc.error_log[-1]
        message, line = last.message, last.line
    cut_off = any(marker in message for marker in _CUT_OFF_MARKERS)
    return InputError(f"malformed XML: {message}", path, line=line or None,
                      hint=_REPAIR_HINT.format(path=path) if cut_off else None)


class _Chunks:
    """Turns the frames collected by _read_frames into arrays, a chunk at a time, and checks
    what is checked across frames: time order."""

    def __init__(self, path: str, reopen: Callable[[], Source]):
        self.path = path
        self.reopen = reopen
        self.first_number = 1       # number of the first frame of the next chunk
        self.last_ticks: int | None = None
        self.last_line: int | None = None

    def convert(self, keytimes: list, lines: list[int], coordinates: list, states: list[bytes],
                all_text: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        count = len(keytimes)
        first = self.first_number
        ticks = _keytime_ticks(keytimes, lines, self.path, first, all_text)
        steps = np.diff(ticks, prepend=ticks[0] if self.last_ticks is None else self.last_ticks)
        if (steps < 0).any():
            index = int(np.argmax(steps < 0))
            before, before_line = ((int(ticks[index - 1]), lines[index - 1]) if index
                                   else (self.last_ticks, self.last_line))
            _fail(self.path, lines[index], first + index,
                  f"KeyTime {format_ticks(int(ticks[index]))} is earlier than the frame before it "
                  f"({format_ticks(before)}, line {before_line}); frames must be in time order")
        try:
            values = _coordinate_values(coordinates)
        except _BadCoordinate as bad:
            _report_bad_coordinate(self.reopen, self.path, first + bad.index // (3 * JOINT_COUNT),
                                   bad.index % (3 * JOINT_COUNT), coordinates[bad.index])
        self.first_number += count
        self.last_ticks, self.last_line = int(ticks[-1]), lines[-1]
        return (ticks, values.reshape(count, JOINT_COUNT, 3),
                np.frombuffer(b"".join(states), dtype=np.uint8).reshape(count, JOINT_COUNT).copy())


def _read_frames(source: Source, path: str, chunk_frames: int,
                 reopen: Callable[[], Source]) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(ticks int64, positions (n, 20, 3) float64, states (n, 20) uint8) chunks of a take.

    `reopen` gives the same bytes again; it is used only to find the exact line of a bad
    coordinate that the per-chunk conversion found.
    """
    if chunk_frames < 1:
        raise ValueError("chunk_frames must be at least 1")
    chunks = _Chunks(path, reopen)
    events = _iterparse(source)
    root = None
    number = 0                 # frames seen, so the number of the current one
    keytimes: list = []
    lines: list[int] = []
    coordinates: list = []
    states: list[bytes] = []
    all_text = True
    try:
        for _, frame in events:
            number += 1
            parent = frame.getparent()
            if root is None:
                root = frame.getroottree().getroot()
                _check_document(root, path)
                dtd = _frame_dtd(tuple(root.nsmap))
            if parent is not root:
                _fail(path, frame.sourceline, number,
                      f"<{FRAME_TAG}> must be directly inside <{ROOT_TAG}>, not inside "
                      f"{_describe(parent)}")
            parsed = _fast_frame(frame, dtd)
            if parsed is None:
                parsed = _exact_frame(frame, path, number)
                all_text = False
            keytime, line, frame_coordinates, frame_states = parsed
            keytimes.append(keytime)
            lines.append(line)
            coordinates += frame_coordinates
            states.append(frame_states)
            frame.clear()
            while frame.getprevious() is not None:
                del root[0]
            if len(keytimes) == chunk_frames:
                yield chunks.convert(keytimes, lines, coordinates, states, all_text)
                keytimes, lines, coordinates, states, all_text = [], [], [], [], True
    except etree.XMLSyntaxError as exc:
        raise _syntax_error(exc, path) from None
    if root is None:
        _check_document(events.root, path)
    if keytimes:
        yield chunks.convert(keytimes, lines, coordinates, states, all_text)


def _report_bad_coordinate(reopen: Callable[[], Source], path: str, number: int, slot: int,
                           text: str | None) -> NoReturn:
    """Parse again up to frame `number` and let the exact check name the element and its line."""
    events = _iterparse(reopen())
    seen = 0
    try:
        for _, frame in events:
            seen += 1
            if seen == number:
                _exact_frame(frame, path, number)
                break
            frame.clear()
            while frame.getprevious() is not None:
                del frame.getparent()[0]
    except etree.XMLSyntaxError as exc:
        raise _syntax_error(exc, path) from None
    joint, axis = JOINT_NAMES[slot // 3], _AXES[slot % 3]
    shown = "" if text is None else text.strip()
    raise InputError(f"frame {number}: joint {joint}: {axis} {shown!r} "
                     f"{_coordinate_problem(text) or 'is not a usable number'}", path)
