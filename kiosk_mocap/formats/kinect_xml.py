"""The thesis take XML: a streaming reader, a live writer, and repair of a cut-off recording.

The layout is what .NET's XmlSerializer writes for `List<SkeletonFrameHistory>` (see
DESIGN.md and ../shared/data/thesis_appendix_a.xml): one `SkeletonFrameHistory` per frame with a
`KeyTime` (a .NET TimeSpan) and 20 `SerializableJoint`s, each a `JointID`, a `TrackingState` and
a `Position` with `X`, `Y`, `Z`. Kinect positions are System.Single, so the reader rounds every
coordinate to float32 exactly as the .NET deserializer would, and the writer prints the shortest
text that reads back as the same float32.

Reading streams with lxml's iterparse and keeps memory flat. Each frame first goes through a
fast path that checks the whole element structure against the canonical layout in a handful of
C-level operations; any frame that differs in any way (joints in another order, a spelling such
as "Not tracked", an extra element, a missing one...) goes through an exact element-by-element
check that either accepts it or raises an InputError naming the line and what is wrong.

Files are untrusted input: a DTD or entity declaration is refused before lxml sees the file, and
the parser is configured not to resolve entities, load DTDs or touch the network either way.
"""

from __future__ import annotations

import array
import functools
import hashlib
import io
import math
import operator
import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, NoReturn

import numpy as np
from lxml import etree

from ..errors import InputError
from ..skeleton import JOINT_COUNT, JOINT_INDEX, JOINT_NAMES, Take
from . import sidecar as _sidecar
from .atomic import atomic_output
from .timespan import TICKS_PER_SECOND, format_ticks, format_ticks_array, parse_ticks, seconds_to_ticks

ROOT_TAG = "ArrayOfSkeletonFrameHistory"
FRAME_TAG = "SkeletonFrameHistory"
XSI_NAMESPACE = "http://www.w3.org/2001/XMLSchema-instance"
XSD_NAMESPACE = "http://www.w3.org/2001/XMLSchema"
# Index = TrackingState value.
STATE_NAMES: tuple[str, ...] = ("NotTracked", "Inferred", "Tracked")
CHUNK_FRAMES = 2048

DOCUMENT_HEAD = (f'<?xml version="1.0"?>\n<{ROOT_TAG} xmlns:xsi="{XSI_NAMESPACE}" '
                 f'xmlns:xsd="{XSD_NAMESPACE}">\n')
DOCUMENT_TAIL = f"</{ROOT_TAG}>\n"

_REPAIR_HINT = "if the recording was cut off, run: kiosk-mocap repair {path}"

# --------------------------------------------------------------------------------------------
# Reading: parser settings and the canonical frame.

_ITERPARSE_OPTIONS = dict(
    events=("end",), tag=FRAME_TAG,
    resolve_entities=False, no_network=True, load_dtd=False,
    # Whitespace between elements, comments and processing instructions carry nothing; dropping
    # them while parsing makes the tree smaller (faster to build and to walk) and lets a frame
    # that has any of them still match the canonical layout.
    remove_blank_text=True, remove_comments=True, remove_pis=True,
)


# Leaf texts come out as KeyTime, then JointID, TrackingState, X, Y, Z for each joint.
_COORDINATES = operator.itemgetter(*[5 * j + k for j in range(JOINT_COUNT) for k in (3, 4, 5)])
_NAME_LIST = list(JOINT_NAMES)
_STATE_CODE = {name: code for code, name in enumerate(STATE_NAMES)}
# Tolerant spellings: case, spaces, underscores and hyphens do not matter ("Not tracked").
_STATE_BY_KEY = {name.lower(): code for code, name in enumerate(STATE_NAMES)}
# float32 rounds anything at or past the midpoint between its largest value and 2**128 to inf.
_FLOAT32_OVERFLOW = 2.0 ** 128 - 2.0 ** 103
_AXES = ("X", "Y", "Z")


# --------------------------------------------------------------------------------------------
# Reading: the prolog, checked on raw bytes before lxml opens the file.

_PROLOG_FIRST_READ = 1 << 16
_PROLOG_LIMIT = 1 << 20
_NAME = re.compile(r"[^\s/>=\"'<]+")
_ROOT_START_TAG = re.compile(
    rf"<{ROOT_TAG}(?:\s+[^\s=/>]+\s*=\s*(?:\"[^\"]*\"|'[^']*'))*\s*(/?)>")


@dataclass(frozen=True)
class _Prolog:
    ascii_compatible: bool      # byte offsets below are valid only when True
    root_end: int | None        # offset just past the root start tag, when the file has one
    root_empty: bool = False    # <ArrayOfSkeletonFrameHistory ... />
    not_xml: bool = False       # text before any element, or a broken start tag: lxml says why


def _decode_head(head: bytes) -> tuple[str, bool]:
    """The head as text (offsets equal byte offsets when ASCII-compatible) and whether it is."""
    if head.startswith((b"\xff\xfe", b"\xfe\xff")) or head[:4] in (b"<\x00?\x00", b"\x00<\x00?"):
        codec = "utf-16" if head[:2] in (b"\xff\xfe", b"\xfe\xff") else (
            "utf-16-le" if head[0] == 0x3C else "utf-16-be")
        return head[: len(head) // 2 * 2].decode(codec, errors="replace").lstrip("\ufeff"), False
    if head.startswith(b"\xef\xbb\xbf"):
        return "\0\0\0" + head[3:].decode("latin-1"), True   # keep offsets: the BOM is 3 bytes
    return head.decode("latin-1"), True


def _read_prolog(path: str) -> _Prolog:
    """Check how the file starts; InputError for an empty file, a DTD or a wrong root element."""
    try:
        with open(path, "rb") as stream:
            size = os.fstat(stream.fileno()).st_size
            head = b""
            while True:
                block = stream.read(_PROLOG_FIRST_READ)
                head += block
                at_eof = not block or len(head) >= size
                prolog = _scan_prolog(head, at_eof, path)
                if prolog is not None or at_eof:
                    break
                if len(head) >= _PROLOG_LIMIT:
                    raise InputError(f"no root element in the first {_PROLOG_LIMIT >> 20} MiB: "
                                     "this is not a take", path)
    except FileNotFoundError:
        raise InputError("no such file", path, hint="check the path") from None
    except IsADirectoryError:
        raise InputError("is a folder, not a take", path) from None
    except OSError as exc:
        raise InputError(f"cannot read the file: {exc.strerror}", path) from None
    if prolog is None:
        raise InputError("the file holds no XML element (only a declaration or comments)", path)
    return prolog


def _scan_prolog(head: bytes, at_eof: bool, path: str) -> _Prolog | None:
    """The prolog of a file beginning with `head`, or None when more bytes are needed."""
    text, ascii_compatible = _decode_head(head)
    position = len(text) - len(text.lstrip("\0"))
    if not text[position:].strip():
        if at_eof:
            raise InputError("the file is empty", path, hint="a take is an XML file with frames")
        return None

    def line() -> int:
        return text.count("\n", 0, position) + 1

    def incomplete() -> _Prolog | None:
        return _Prolog(ascii_compatible, None) if at_eof else None

    while True:
        while position < len(text) and text[position] in " \t\r\n":
            position += 1
        if position >= len(text):
            return None
        if text.startswith("<?", position):
            end = text.find("?>", position + 2)
            if end < 0:
                return incomplete()
            position = end + 2
        elif text.startswith("<!--", position):
            end = text.find("-->", position + 4)
            if end < 0:
                return incomplete()
            position = end + 3
        elif text.startswith("<!", position):
            raise InputError("DTDs and entities are not allowed in a take", path, line=line(),
                             hint="a take is plain XML as XmlSerializer writes it; remove the "
                                  "<!DOCTYPE ...> declaration")
        elif text.startswith("<", position):
            name = _NAME.match(text, position + 1)
            name_end = name.end() if name else position + 1
            if name_end >= len(text):
                return incomplete()
            if name is None or name.group() != ROOT_TAG:
                found = f"<{name.group()}>" if name else "no element name"
                raise InputError(f"the root element is {found}, not <{ROOT_TAG}>: this is not a "
                                 "Kinect take", path, line=line())
            tag = _ROOT_START_TAG.match(text, position)
            if tag is None:
                return incomplete() if ">" not in text[position:] else _Prolog(
                    ascii_compatible, None, not_xml=True)
            return _Prolog(ascii_compatible, tag.end(), root_empty=tag.group(1) == "/")
        else:
            return _Prolog(ascii_compatible, None, not_xml=True)


def _check_document(root: etree._Element, path: str) -> None:
    """The root is a take's; and, the second line of defence, the parser saw no DTD that the
    prolog check missed."""
    docinfo = root.getroottree().docinfo
    if docinfo.internalDTD is not None or docinfo.doctype:
        raise InputError("DTDs and entities are not allowed in a take", path)
    if root.tag != ROOT_TAG:
        raise InputError(f"the root element is <{root.tag}>, not <{ROOT_TAG}>: this is not a "
                         "Kinect take", path, line=root.sourceline,
                         hint="a take's elements have no XML namespace" if "}" in root.tag else None)


# --------------------------------------------------------------------------------------------
# Reading: one frame, exactly (the slow path).

def _fail(path: str, line: int | None, number: int | None, message: str,
          hint: str | None = None) -> NoReturn:
    prefix = "" if number is None else f"frame {number}: "
    raise InputError(prefix + message, path, line=line, hint=hint)


def _describe(node: Any) -> str:
    return f"<{node.tag}>" if isinstance(node.tag, str) else "an entity reference"


def _not_allowed(node: Any, parent: etree._Element, path: str, number: int | None,
                 expected: tuple[str, ...]) -> NoReturn:
    listed = ", ".join(f"<{tag}>" for tag in expected)
    _fail(path, node.sourceline, number,
          f"{_describe(node)} is not allowed inside <{parent.tag}> (expected {listed})")


def _leaf_text(element: etree._Element, path: str, number: int | None) -> str:
    for child in element:
        _fail(path, child.sourceline, number,
              f"<{element.tag}> must hold only text, not {_describe(child)}")
    return element.text or ""


def _children(element: etree._Element, wanted: tuple[str, ...], path: str,
              number: int | None) -> dict[str, etree._Element]:
    """The children of `element` by tag: each wanted tag at most once, nothing else."""
    found: dict[str, etree._Element] = {}
    for child in element:
        tag = child.tag
        if tag not in wanted:
            _not_allowed(child, element, path, number, wanted)
        if tag in found:
            _fail(path, child.sourceline, number,
                  f"<{element.tag}> has two <{tag}> elements (the first at line "
                  f"{found[tag].sourceline})")
        found[tag] = child
    return found


def _require(found: dict, tag: str, parent: etree._Element, path: str, number: int | None,
             what: str) -> etree._Element:
    if tag not in found:
        _fail(path, parent.sourceline, number, f"{what} has no <{tag}>")
    return found[tag]


def tracking_state_code(text: str) -> int | None:
    """The TrackingState value for a spelling such as "Tracked" or "Not tracked", else None."""
    code = _STATE_CODE.get(text)
    if code is None:
        key = "".join(text.split()).replace("_", "").replace("-", "").lower()
        code = _STATE_BY_KEY.get(key)
    return code


def _coordinate_problem(text: str | None) -> str | None:
    """Why `text` is not a usable coordinate, or None when it is."""
    if text is None or not text.strip():
        return "is empty"
    # Python's float() takes "1_0" and non-ASCII digits, which no XML number allows.
    if not text.isascii() or "_" in text:
        return "is not a number"
    try:
        value = float(text)
    except ValueError:
        return "is not a number"
    if not math.isfinite(value):
        return "is not a finite number"
    if abs(value) >= _FLOAT32_OVERFLOW:
        return "is too large for a 32-bit float (Kinect positions are System.Single)"
    return None


def _exact_frame(frame: etree._Element, path: str,
                 number: int | None) -> tuple[int, int, list[str], bytes]:
    """(ticks, KeyTime line, 60 coordinate texts in joint order, 20 state codes) of one frame.

    `number` (from 1) names the frame in messages; None when it is not known.
    """
    parts = _children(frame, ("KeyTime", "Joints"), path, number)
    keytime = _require(parts, "KeyTime", frame, path, number, "the frame")
    try:
        ticks = parse_ticks(_leaf_text(keytime, path, number))
    except ValueError as exc:
        _fail(path, keytime.sourceline, number, f"bad KeyTime: {exc}")
    joints = _require(parts, "Joints", frame, path, number, "the frame")
    coordinates: list[str] = [""] * (3 * JOINT_COUNT)
    states = bytearray(JOINT_COUNT)
    seen_at: list[int | None] = [None] * JOINT_COUNT
    for joint in joints:
        if joint.tag != "SerializableJoint":
            _not_allowed(joint, joints, path, number, ("SerializableJoint",))
        fields = _children(joint, ("JointID", "TrackingState", "Position"), path, number)
        joint_id = _require(fields, "JointID", joint, path, number, "the joint")
        name = _leaf_text(joint_id, path, number).strip()
        index = JOINT_INDEX.get(name)
        if index is None:
            _fail(path, joint_id.sourceline, number, f"unknown joint name {name!r}",
                  hint="a joint is one of " + ", ".join(JOINT_NAMES))
        if seen_at[index] is not None:
            _fail(path, joint_id.sourceline, number,
                  f"joint {name} appears twice (the first at line {seen_at[index]})")
        seen_at[index] = joint_id.sourceline
        state_element = _require(fields, "TrackingState", joint, path, number, f"joint {name}")
        state_text = _leaf_text(state_element, path, number)
        code = tracking_state_code(state_text)
        if code is None:
            _fail(path, state_element.sourceline, number,
                  f"joint {name}: unknown tracking state {state_text.strip()!r}",
                  hint="a tracking state is Tracked, Inferred or NotTracked")
        states[index] = code
        position = _require(fields, "Position", joint, path, number, f"joint {name}")
        axes = _children(position, _AXES, path, number)
        for axis, tag in enumerate(_AXES):
            element = _require(axes, tag, position, path, number, f"the Position of joint {name}")
            text = _leaf_text(element, path, number)
            problem = _coordinate_problem(text)
            if problem:
                _fail(path, element.sourceline, number, f"joint {name}: {tag} {text.strip()!r} {problem}")
            coordinates[3 * index + axis] = text
    missing = [JOINT_NAMES[i] for i, line in enumerate(seen_at) if line is None]
    if missing:
        _fail(path, joints.sourceline, number,
              f"missing joint{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
              f"(a frame has all {JOINT_COUNT})")
    return ticks, keytime.sourceline, coordinates, bytes(states)


@functools.lru_cache(maxsize=16)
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


# --------------------------------------------------------------------------------------------
# Reading: the stream of frames.

Source = str | IO[bytes]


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


def _checked_path(path: str | os.PathLike) -> str:
    path = os.fspath(path)
    _read_prolog(path)
    return path


def iter_chunks(path: str | os.PathLike, chunk_frames: int = CHUNK_FRAMES,
                ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The frames of a take in order, in chunks of up to `chunk_frames`.

    Yields (times (n,) float64 seconds from the take's first frame, positions (n, 20, 3)
    float64 metres, states (n, 20) uint8). A take with no frames yields nothing. InputError
    (with the file and line) for anything that is not a valid take.
    """
    path = _checked_path(path)
    first = None
    for ticks, positions, states in _read_frames(path, path, chunk_frames, lambda: path):
        if first is None:
            first = int(ticks[0])
        yield (ticks - first) / TICKS_PER_SECOND, positions, states


def read_take(path: str | os.PathLike, workers: int | None = None) -> Take:
    """The whole take, with the metadata from its sidecar when it has one.

    times count from the first frame; the first KeyTime is kept in meta["start_offset"]
    (seconds) so that writing the take again reproduces its KeyTimes. A long take is parsed by
    `workers` processes at once (default: one per core, for files over PARALLEL_BYTES), each
    taking a run of whole frames; any doubt (an error, a split that does not fall between
    frames) sends the take through the one-process reader, which is the one that reports.
    """
    path = _checked_path(path)
    record = _sidecar.read_sidecar(path)
    parts = _read_in_parallel(path, workers)
    if parts is None:
        parts = list(_read_frames(path, path, CHUNK_FRAMES, lambda: path))
    if not parts:
        raise InputError("the take has no frames", path,
                         hint="a take needs at least one SkeletonFrameHistory")
    ticks = np.concatenate([c[0] for c in parts])
    meta = _sidecar.take_meta(record) if record is not None else {}
    meta["start_offset"] = int(ticks[0]) / TICKS_PER_SECOND
    # Filled part by part (the parts hold float32, which loses nothing: coordinates are
    # System.Single), so the take is never in memory twice at float64.
    positions = np.empty((len(ticks), JOINT_COUNT, 3))
    states = np.empty((len(ticks), JOINT_COUNT), dtype=np.uint8)
    row = 0
    while parts:
        part_ticks, part_positions, part_states = parts.pop(0)
        positions[row:row + len(part_ticks)] = part_positions
        states[row:row + len(part_ticks)] = part_states
        row += len(part_ticks)
    return Take((ticks - ticks[0]) / TICKS_PER_SECOND, positions, states, meta)


# Below this a take is read by one process: starting workers costs more than it saves.
PARALLEL_BYTES = 32 << 20


def _read_in_parallel(path: str, workers: int | None) -> list | None:
    """[(ticks, positions float32, states)] per run of frames, or None to read in one process."""
    size = os.path.getsize(path)
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if size >= PARALLEL_BYTES else 1
    if workers < 2:
        return None
    prolog = _read_prolog(path)
    if not prolog.ascii_compatible or prolog.root_end is None or prolog.root_empty:
        return None
    splits = _frame_starts_near(path, [prolog.root_end + (size - prolog.root_end) * k // workers
                                       for k in range(1, workers)])
    if splits is None:
        return None
    bounds = [prolog.root_end, *splits, size]
    import multiprocessing   # only long takes pay for it

    try:
        with multiprocessing.get_context("fork").Pool(workers) as pool:
            parts = pool.starmap(_read_run, [(path, prolog.root_end, start, end, end == size)
                                             for start, end in zip(bounds, bounds[1:])])
    except (InputError, OSError):
        return None
    if any(part is None for part in parts):
        return None
    parts = [part for part in parts if len(part[0])]
    # Time order across the joins is the one check the runs cannot make on their own.
    if any(a[0][-1] > b[0][0] for a, b in zip(parts, parts[1:])):
        return None
    return parts


def _frame_starts_near(path: str, offsets: list[int]) -> list[int] | None:
    """The first frame start tag at or after each offset; None when one is not found close by."""
    starts = []
    with open(path, "rb") as stream:
        for offset in offsets:
            stream.seek(offset)
            block = stream.read(_SCAN_BLOCK)
            found = block.find(_FRAME_START + b">")
            if found < 0 or (starts and offset + found <= starts[-1]):
                return None
            starts.append(offset + found)
    return starts


def _read_run(path: str, head_end: int, start: int, end: int, last: bool):
    """Worker: the frames in bytes [start, end) of a take, parsed as a document of their own
    (the take's own prolog and root tag in front, the root's end tag behind). None when that
    document is not a valid take; the caller then reads the whole file itself."""
    tail = b"" if last else _ROOT_END
    try:
        with _RunReader(path, head_end, start, end, tail) as source:
            chunks = list(_read_frames(source, path, CHUNK_FRAMES, lambda: path))
    except InputError:
        return None
    if not chunks:
        return np.empty(0, np.int64), np.empty((0, JOINT_COUNT, 3), np.float32), np.empty((0, JOINT_COUNT), np.uint8)
    return (np.concatenate([c[0] for c in chunks]),
            np.concatenate([c[1].astype(np.float32) for c in chunks]),
            np.concatenate([c[2] for c in chunks]))


class _RunReader(io.RawIOBase):
    """Bytes [0, head_end) and [start, end) of a file, then `tail`, as one stream."""

    def __init__(self, path: str, head_end: int, start: int, end: int, tail: bytes):
        super().__init__()
        self._stream = open(path, "rb")
        self._pieces = [(0, head_end), (start, end)]
        self._tail = tail

    def readable(self) -> bool:
        return True

    def readinto(self, buffer) -> int:
        while self._pieces:
            position, stop = self._pieces[0]
            if position >= stop:
                self._pieces.pop(0)
                continue
            self._stream.seek(position)
            data = self._stream.read(min(len(buffer), stop - position))
            if not data:
                raise InputError("the file got shorter while it was being read", self._stream.name)
            self._pieces[0] = (position + len(data), stop)
            buffer[:len(data)] = data
            return len(data)
        data, self._tail = self._tail[:len(buffer)], self._tail[len(buffer):]
        buffer[:len(data)] = data
        return len(data)

    def close(self) -> None:
        self._stream.close()
        super().close()


# --------------------------------------------------------------------------------------------
# Writing.

def _frame_template() -> str:
    joint = ("      <SerializableJoint>\n"
             "        <JointID>{name}</JointID>\n"
             "        <TrackingState>%s</TrackingState>\n"
             "        <Position>\n"
             "          <X>%s</X>\n"
             "          <Y>%s</Y>\n"
             "          <Z>%s</Z>\n"
             "        </Position>\n"
             "      </SerializableJoint>\n")
    return (f"  <{FRAME_TAG}>\n    <KeyTime>%s</KeyTime>\n    <Joints>\n"
            + "".join(joint.format(name=name) for name in JOINT_NAMES)
            + f"    </Joints>\n  </{FRAME_TAG}>\n")


_FRAME_TEMPLATE = _frame_template()
_STATE_NAME_ARRAY = np.array(STATE_NAMES)
_WRITE_CHUNK = 1024


def _prepare(times, positions, states, offset_ticks: int,
             after_ticks: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated (ticks, float32 positions, states) for frames about to be written."""
    times = np.asarray(times, dtype=np.float64).reshape(-1)
    count = len(times)
    positions = np.asarray(positions, dtype=np.float64)
    states = np.asarray(states)
    if positions.shape != (count, JOINT_COUNT, 3):
        raise ValueError(f"positions must be ({count}, {JOINT_COUNT}, 3), got {positions.shape}")
    if states.shape != (count, JOINT_COUNT):
        raise ValueError(f"states must be ({count}, {JOINT_COUNT}), got {states.shape}")
    if count and (states.min() < 0 or states.max() > 2 or not np.array_equal(states, np.round(states))):
        raise ValueError("tracking states must be 0 (NotTracked), 1 (Inferred) or 2 (Tracked)")
    states = states.astype(np.uint8)
    if not np.isfinite(times).all():
        raise ValueError("frame times must be finite")
    ticks = np.rint(times * TICKS_PER_SECOND).astype(np.int64) + offset_ticks
    if count > 1 and (np.diff(ticks) < 0).any():
        raise ValueError(f"frame times go backwards at frame {int(np.argmax(np.diff(ticks) < 0)) + 1}")
    if count and after_ticks is not None and ticks[0] < after_ticks:
        raise ValueError("frame times go backwards: this frame is earlier than the last one written")
    with np.errstate(over="ignore", invalid="ignore"):
        single = positions.astype(np.float32)
    finite = np.isfinite(single).all(axis=2)
    # A NotTracked joint's position means nothing (the SDK reports zeros): a NaN there is only
    # a placeholder, written as 0 so that the file stays readable.
    unusable = ~finite & (states != 0)
    if unusable.any():
        frame, joint = (int(i) for i in np.argwhere(unusable)[0])
        raise ValueError(f"frame {frame}: joint {JOINT_NAMES[joint]} is not finite in 32-bit "
                         f"floats: {positions[frame, joint].tolist()}")
    single[~finite] = 0.0
    return ticks, single, states


def _encode(ticks: np.ndarray, single: np.ndarray, states: np.ndarray) -> bytes:
    """The XML text of prepared frames."""
    count = len(ticks)
    # numpy prints float32 with the shortest digits that read back as the same float32.
    numbers = single.astype(str)
    names = _STATE_NAME_ARRAY[states]
    rows = np.concatenate([names[..., None], numbers], axis=2).reshape(count, 4 * JOINT_COUNT).tolist()
    keytimes = format_ticks_array(ticks)
    template = _FRAME_TEMPLATE
    return "".join([template % (keytime, *row) for keytime, row in zip(keytimes, rows)]).encode("ascii")


def _encode_all(ticks: np.ndarray, single: np.ndarray, states: np.ndarray) -> Iterator[bytes]:
    for start in range(0, len(ticks), _WRITE_CHUNK):
        stop = start + _WRITE_CHUNK
        yield _encode(ticks[start:stop], single[start:stop], states[start:stop])


def _offset_ticks(meta: dict) -> int:
    offset = meta.get("start_offset")
    return 0 if offset is None else seconds_to_ticks(offset)


def _fsync_folder(path: Path) -> None:
    try:
        fd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class TakeWriter:
    """A take written frame by frame while it is recorded.

    Frames go straight into the file so that a crash loses at most what was not yet flushed;
    `kiosk-mocap repair` closes such a file. A sidecar with status "recording" is written at
    once (so the metadata survives a crash) and the final one on close().

    meta is the take's metadata (as Take.meta); it may be updated until close(), e.g. with
    meta["dropped_frames"] counted by the sensor. meta["start_offset"] (seconds) is added to
    every time written.
    """

    def __init__(self, path: str | os.PathLike, meta: dict[str, Any] | None = None, *,
                 overwrite: bool = False):
        self.path = Path(path)
        self.meta = dict(meta or {})
        self._offset = _offset_ticks(self.meta)
        self._digest = hashlib.sha256()
        self._size = 0
        self._ticks = array.array("q")
        self._closed = False
        try:
            self._stream = open(self.path, "wb" if overwrite else "xb")
        except FileExistsError:
            raise InputError(f"{self.path} already exists", self.path,
                             hint="choose another name, or overwrite it on purpose") from None
        except FileNotFoundError:
            raise InputError(f"the folder {self.path.parent} does not exist", self.path) from None
        try:
            self._write(DOCUMENT_HEAD.encode("ascii"))
            self._stream.flush()
            _sidecar.write_sidecar(self.path, _sidecar.build_sidecar(
                times=np.empty(0), xml_sha256=None, xml_bytes=None, meta=self.meta,
                status="recording"))
        except BaseException:
            self._stream.close()
            self.path.unlink(missing_ok=True)
            raise

    @property
    def frame_count(self) -> int:
        return len(self._ticks)

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._digest.update(data)
        self._size += len(data)

    def append(self, time_s: float, positions, states) -> None:
        """One frame: time in seconds, positions (20, 3) metres, states (20,)."""
        self.append_many([time_s], np.asarray(positions)[None], np.asarray(states)[None])

    def append_many(self, times, positions, states) -> None:
        """Several frames: times (n,), positions (n, 20, 3), states (n, 20)."""
        if self._closed:
            raise ValueError("the take is closed")
        ticks, single, states = _prepare(times, positions, states, self._offset,
                                         self._ticks[-1] if self._ticks else None)
        for data in _encode_all(ticks, single, states):
            self._write(data)
        self._ticks.extend(ticks.tolist())

    def flush(self, fsync: bool = False) -> None:
        """Hand the frames so far to the OS; with fsync, also wait until they are on disk."""
        self._stream.flush()
        if fsync:
            os.fsync(self._stream.fileno())

    def close(self) -> None:
        """Finish the document and write the final sidecar."""
        if self._closed:
            return
        self._closed = True
        try:
            self._write(DOCUMENT_TAIL.encode("ascii"))
            self._stream.flush()
            os.fsync(self._stream.fileno())
        finally:
            self._stream.close()
        _fsync_folder(self.path)
        ticks = np.frombuffer(self._ticks, dtype=np.int64) if self._ticks else np.empty(0, np.int64)
        times = (ticks - (ticks[0] if len(ticks) else 0)) / TICKS_PER_SECOND
        _sidecar.write_sidecar(self.path, _sidecar.build_sidecar(
            times=times, xml_sha256=self._digest.hexdigest(), xml_bytes=self._size,
            meta=self.meta, status="complete"))

    def __enter__(self) -> TakeWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        # The frames written so far are valid data even when recording stopped on an error.
        self.close()


class _HashingStream:
    def __init__(self, stream: IO[bytes]):
        self.stream = stream
        self.digest = hashlib.sha256()
        self.size = 0

    def write(self, data: bytes) -> None:
        self.stream.write(data)
        self.digest.update(data)
        self.size += len(data)


def write_take(take: Take, path: str | os.PathLike) -> None:
    """Write a whole take and its sidecar; the XML appears whole or not at all (and replaces
    any file of that name)."""
    if len(take) == 0:
        raise ValueError("a take needs at least one frame")
    meta = dict(take.meta)
    ticks, single, states = _prepare(take.times, take.positions, take.states,
                                     _offset_ticks(meta), None)
    with atomic_output(path, "wb") as stream:
        out = _HashingStream(stream)
        out.write(DOCUMENT_HEAD.encode("ascii"))
        for data in _encode_all(ticks, single, states):
            out.write(data)
        out.write(DOCUMENT_TAIL.encode("ascii"))
    _sidecar.write_sidecar(path, _sidecar.build_sidecar(
        times=(ticks - ticks[0]) / TICKS_PER_SECOND, xml_sha256=out.digest.hexdigest(),
        xml_bytes=out.size, meta=meta, status="complete"))


# --------------------------------------------------------------------------------------------
# Repair of a take whose writer was killed.

_FRAME_END = f"</{FRAME_TAG}>".encode("ascii")
_FRAME_START = f"<{FRAME_TAG}".encode("ascii")
_ROOT_END = f"</{ROOT_TAG}>".encode("ascii")
_REPAIRED_TAIL = b"\n" + DOCUMENT_TAIL.encode("ascii")
_SCAN_BLOCK = 1 << 20


@dataclass(frozen=True)
class RepairReport:
    frames_kept: int
    bytes_removed: int       # bytes of the original after its last complete frame
    xml_rewritten: bool
    sidecar_written: bool
    sidecar_note: str | None = None


def repair(path: str | os.PathLike) -> tuple[int, int]:
    """Close a take whose writer was killed: (frames kept, bytes removed). See repair_take."""
    report = repair_take(path)
    return report.frames_kept, report.bytes_removed


def repair_take(path: str | os.PathLike) -> RepairReport:
    """Keep every complete frame of a cut-off take, drop what follows, close the document.

    The file may be cut anywhere (mid-element, mid-number, mid-frame). The last complete frame
    is found by scanning back from the end, so a take of many GB is never loaded whole; the
    kept part is then copied into a temporary file while being parsed and hashed, and only a
    fully valid result replaces the original. A take that is already closed is left as it is
    (its sidecar is rebuilt if missing or stale), so a second run changes nothing.
    """
    path = os.fspath(path)
    prolog = _read_prolog(path)
    if not prolog.ascii_compatible:
        raise InputError("repair handles UTF-8 takes only (this one is UTF-16)", path)
    if prolog.root_empty:
        raise InputError("the take has no frames, so there is nothing to keep", path)
    if prolog.not_xml:
        raise InputError("this is not a Kinect take: it does not begin with an XML element", path)
    if prolog.root_end is None:
        raise InputError("the file ends before its first frame: there is no complete frame to keep",
                         path)
    size = os.path.getsize(path)
    old, note = _old_sidecar(path)
    with open(path, "rb") as stream:
        stream.seek(max(0, size - 4096))
        closed = stream.read().rstrip().endswith(_ROOT_END)
    if closed:
        return _check_closed_take(path, size, old, note)
    end = _last_complete_frame_end(path, size, prolog.root_end)
    ticks = []
    try:
        with atomic_output(path, "wb") as temporary, \
                _PrefixReader(path, end, _REPAIRED_TAIL, temporary) as reader:
            for chunk_ticks, _, _ in _read_frames(reader, path, CHUNK_FRAMES, lambda: path):
                ticks.append(chunk_ticks)
            reader.drain()
    except InputError as exc:
        raise InputError(exc.message, exc.path, exc.line,
                         hint="the take is damaged before its end, not just cut off; repair only "
                              "trims a cut-off end, and the file was left as it was") from None
    _write_repaired_sidecar(path, np.concatenate(ticks), reader, old, size, end)
    return RepairReport(sum(len(t) for t in ticks), size - end, True, True, note)


def _old_sidecar(path: str) -> tuple[dict | None, str | None]:
    try:
        return _sidecar.read_sidecar(path), None
    except InputError as exc:
        return None, f"the old sidecar was unreadable ({exc.message}); its metadata is lost"


def _check_closed_take(path: str, size: int, old: dict | None, note: str | None) -> RepairReport:
    if (old is not None and old["status"] == "complete" and old["xml_bytes"] == size
            and _sidecar.file_sha256(path)[0] == old["xml_sha256"]):
        return RepairReport(old["frame_count"], 0, False, False, note)
    with _PrefixReader(path, size, b"", None) as reader:
        ticks = [t for t, _, _ in _read_frames(reader, path, CHUNK_FRAMES, lambda: path)]
        reader.drain()
    if not ticks:
        raise InputError("the take has no frames", path)
    ticks = np.concatenate(ticks)
    meta = _sidecar.take_meta(old) if old else {}
    _sidecar.write_sidecar(path, _sidecar.build_sidecar(
        times=(ticks - ticks[0]) / TICKS_PER_SECOND, xml_sha256=reader.digest.hexdigest(),
        xml_bytes=reader.size, meta=meta, status="complete",
        created=old["created"] if old else None, repaired=old["repaired"] if old else None))
    return RepairReport(len(ticks), 0, False, True, note)


def _write_repaired_sidecar(path: str, ticks: np.ndarray, reader: _PrefixReader, old: dict | None,
                            original_size: int, end: int) -> None:
    meta = _sidecar.take_meta(old) if old else {}
    repaired = {"at": _sidecar.utc_now(), "frames_kept": len(ticks),
                "bytes_removed": original_size - end, "original_bytes": original_size}
    _sidecar.write_sidecar(path, _sidecar.build_sidecar(
        times=(ticks - ticks[0]) / TICKS_PER_SECOND, xml_sha256=reader.digest.hexdigest(),
        xml_bytes=reader.size, meta=meta, status="complete",
        created=old["created"] if old else None, repaired=repaired))


class _PrefixReader(io.RawIOBase):
    """The first `limit` bytes of a file followed by `tail`, hashed and copied to `sink` as read."""

    def __init__(self, path: str, limit: int, tail: bytes, sink: IO[bytes] | None):
        super().__init__()
        self._stream = open(path, "rb")
        self._left = limit
        self._tail = tail
        self._sink = sink
        self.digest = hashlib.sha256()
        self.size = 0

    def readable(self) -> bool:
        return True

    def read(self, size: int = -1) -> bytes:
        if size is None or size < 0:
            size = _SCAN_BLOCK
        if self._left > 0:
            data = self._stream.read(min(size, self._left))
            if not data:
                raise InputError("the file got shorter while it was being repaired", self._stream.name)
            self._left -= len(data)
        else:
            data, self._tail = self._tail[:size], self._tail[size:]
        if data:
            self.digest.update(data)
            self.size += len(data)
            if self._sink is not None:
                self._sink.write(data)
        return data

    def readinto(self, buffer) -> int:
        data = self.read(len(buffer))
        buffer[: len(data)] = data
        return len(data)

    def drain(self) -> None:
        """Read what the parser left (nothing, for a valid take) so the hash covers every byte."""
        while self.read(_SCAN_BLOCK):
            pass

    def close(self) -> None:
        self._stream.close()
        super().close()


def _rfind(stream: IO[bytes], pattern: bytes, start: int, stop: int,
           accept: Callable[[bytes, int], bool] = lambda block, index: True) -> int:
    """Offset of the last `pattern` lying within [start, stop) of the file that `accept`s, or -1.

    `accept(block, index)` sees the block holding the match and the match's index in it; the
    block goes on for at least one byte past the match when the file does.
    """
    length = len(pattern)
    block_end = stop            # matches starting at or after block_end were already examined
    while block_end > start:
        block_start = max(start, block_end - _SCAN_BLOCK)
        stream.seek(block_start)
        block = stream.read(block_end + length - block_start)
        index = block.rfind(pattern, 0, stop - block_start)
        while index >= 0:
            if index < block_end - block_start and accept(block, index):
                return block_start + index
            index = block.rfind(pattern, 0, index + length - 1)
        block_end = block_start
    return -1


def _frame_start_at(block: bytes, index: int) -> bool:
    follower = block[index + len(_FRAME_START): index + len(_FRAME_START) + 1]
    return follower in (b">", b" ", b"\t", b"\r", b"\n", b"/")


def _last_complete_frame_end(path: str, size: int, body_start: int) -> int:
    """Offset just past the `</SkeletonFrameHistory>` of the last complete, valid frame."""
    last_problem = None
    with open(path, "rb") as stream:
        stream.seek(0)
        root_start_tag = stream.read(body_start)
        search_end = size
        while True:
            close_at = _rfind(stream, _FRAME_END, body_start, search_end)
            start = -1 if close_at < 0 else _rfind(stream, _FRAME_START, body_start, close_at,
                                                   _frame_start_at)
            if start < 0:
                if last_problem is None:
                    raise InputError("no complete frame to keep: the recording was cut off before "
                                     "its first frame ended", path)
                raise last_problem
            end = close_at + len(_FRAME_END)
            stream.seek(start)
            fragment = stream.read(end - start)
            problem = _single_frame_problem(root_start_tag + b"\n" + fragment + _REPAIRED_TAIL, path)
            if problem is None:
                return end
            if last_problem is None:
                # Lines in the one-frame document, moved to where the frame is in the file.
                frame_line = _count_newlines(stream, start) + 1
                line = frame_line + (problem.line - root_start_tag.count(b"\n") - 2
                                     if problem.line else 0)
                last_problem = InputError(
                    f"no complete frame to keep: the last frame that ends (at line {frame_line}) "
                    f"is not valid: {problem.message}", path, line=line)
            search_end = start


def _count_newlines(stream: IO[bytes], stop: int) -> int:
    stream.seek(0)
    count = 0
    while stop > 0:
        block = stream.read(min(_SCAN_BLOCK, stop))
        if not block:
            break
        count += block.count(b"\n")
        stop -= len(block)
    return count


_FRAGMENT_PARSER = etree.XMLParser(
    resolve_entities=False, no_network=True, load_dtd=False,
    remove_blank_text=True, remove_comments=True, remove_pis=True)


def _single_frame_problem(document: bytes, path: str) -> InputError | None:
    """What is wrong with the one frame in a document of the take's root start tag and that
    frame, or None when it is a valid frame."""
    try:
        root = etree.fromstring(document, _FRAGMENT_PARSER)
    except etree.XMLSyntaxError as exc:
        return _syntax_error(exc, path)
    if len(root) != 1 or root[0].tag != FRAME_TAG:
        return InputError(f"it is not one <{FRAME_TAG}>", path)
    frame = root[0]
    try:
        parsed = _fast_frame(frame, _frame_dtd(tuple(root.nsmap)))
        if parsed is None:
            _exact_frame(frame, path, None)
            return None
        parse_ticks(parsed[0])
        _coordinate_values(list(parsed[2]))
    except InputError as exc:
        return exc
    except (ValueError, _BadCoordinate):
        try:
            _exact_frame(frame, path, None)      # names what is wrong, with its line
        except InputError as exc:
            return exc
        return InputError("a bad KeyTime or coordinate", path, line=frame.sourceline)
    return None
