"""Reading BVH (Biovision Hierarchy) files and posing their skeletons by forward kinematics.

A BVH file is a HIERARCHY of joints (ROOT, JOINT, End Site, each with an OFFSET from its parent
and a list of CHANNELS) followed by a MOTION block: a frame count, a frame time and one line of
numbers per frame, the channels of every joint in hierarchy order.

Forward kinematics follows the convention of Blender's BVH importer:

- rotations are in degrees, and for channels listed as e.g. ``Zrotation Xrotation Yrotation`` the
  local rotation matrix is ``Rz @ Rx @ Ry`` (the first listed channel is the outermost factor);
- a joint's global transform is ``parent_global @ translate(t) @ local_rotation``, where the
  local translation ``t`` comes from the OFFSET and the position channels.

How OFFSET and position channels combine is where readers disagree, so it is a parameter,
``position_channels``:

- ``"add"`` (the default, the Biovision/Meredith-Maddock reading): ``t = OFFSET + position``;
- ``"replace"`` (what Blender does): a joint with position channels is placed at its position
  channels alone and its OFFSET is ignored (missing position channels count as 0).

The two agree whenever the root OFFSET is zero, as in the CMU files.
"""

from __future__ import annotations

import io
import math
import os
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..errors import InputError

CHANNEL_NAMES: tuple[str, ...] = ("Xposition", "Yposition", "Zposition",
                                  "Xrotation", "Yrotation", "Zrotation")
_CHANNEL_BY_LOWER = {name.lower(): name for name in CHANNEL_NAMES}
_AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}

PositionChannels = Literal["add", "replace"]


@dataclass(frozen=True, eq=False)
class BvhSkeleton:
    """The HIERARCHY of a BVH file.

    names      joint names in file (depth-first) order; End Sites are not joints
    parents    (J,) int, index of each joint's parent, -1 for a root; parents come first
    offsets    (J, 3) float64 OFFSET of each joint from its parent, in file units
    channels   per joint, its channel names in file order, e.g. ("Zrotation", "Yrotation", ...)
    end_sites  per joint, the (3,) OFFSET of its End Site, or None when it has none
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_sites: tuple[np.ndarray | None, ...]

    def __len__(self) -> int:
        return len(self.names)

    @property
    def channel_count(self) -> int:
        return sum(len(c) for c in self.channels)

    @property
    def channel_starts(self) -> np.ndarray:
        """(J,) the column in the motion values where each joint's channels begin."""
        counts = np.array([len(c) for c in self.channels], dtype=np.int64)
        return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def rotation_columns(self) -> np.ndarray:
        """Motion-value columns that hold rotations, in ascending order."""
        return self._columns_ending_with("rotation")

    def position_columns(self) -> np.ndarray:
        return self._columns_ending_with("position")

    def _columns_ending_with(self, suffix: str) -> np.ndarray:
        flat = [c for joint_channels in self.channels for c in joint_channels]
        return np.array([i for i, c in enumerate(flat) if c.endswith(suffix)], dtype=np.int64)


@dataclass(frozen=True, eq=False)
class Bvh:
    """A whole BVH file: the skeleton, the motion values (F, channel_count) and the frame time."""

    skeleton: BvhSkeleton
    values: np.ndarray
    frame_time: float
    source: str | None = None

    @property
    def frame_count(self) -> int:
        return int(self.values.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time


# --------------------------------------------------------------------------- reading


def read_text(path: str | os.PathLike) -> str:
    """The file's text (without a byte-order mark); unreadable files are an InputError."""
    try:
        with open(path, encoding="utf-8-sig", errors="replace", newline=None) as stream:
            return stream.read()
    except IsADirectoryError:
        raise InputError("is a folder, not a file", path) from None
    except FileNotFoundError:
        raise InputError("no such file", path, hint="check the path") from None
    except OSError as exc:
        raise InputError(f"cannot read the file: {exc.strerror}", path) from None


def read_bvh(path: str | os.PathLike) -> Bvh:
    """Read and validate a BVH file; every problem is an InputError naming the file and line."""
    return parse_bvh(read_text(path), os.fspath(path))


def parse_bvh(text: str, source: str | None = None) -> Bvh:
    """Parse BVH text; `source` names the file in error messages."""
    lines = text.removeprefix("\ufeff").splitlines()
    first = _next_nonblank(lines, 0)
    if first == len(lines) or lines[first].split()[0].upper() != "HIERARCHY":
        raise InputError("a BVH file must begin with HIERARCHY", source, first + 1)
    motion_line = _find_motion_line(lines, source)
    skeleton = _parse_hierarchy(lines[:motion_line], source)
    if skeleton.channel_count == 0:
        raise InputError("the HIERARCHY has no CHANNELS, so there is no motion to read", source)
    frame_count, frame_time, first_value_line = _parse_motion_header(lines, motion_line, source)
    block = "\n".join(lines[first_value_line:])
    values = parse_number_rows(block, skeleton.channel_count, path=source,
                               first_line=first_value_line + 1, what="frame")
    if values.shape[0] != frame_count:
        raise InputError(
            f"the MOTION block says Frames: {frame_count} but holds {values.shape[0]} frame lines",
            source, _next_nonblank(lines, motion_line + 1) + 1,
            hint="the file may be truncated or the Frames line wrong; fix the count or the data")
    return Bvh(skeleton, values, frame_time, source)


def _find_motion_line(lines: Sequence[str], source: str | None) -> int:
    for i, line in enumerate(lines):
        words = line.split(None, 1)
        if words and words[0].upper() == "MOTION":
            return i
    raise InputError("no MOTION section: this is not a complete BVH file", source)


_TOKEN = re.compile(r"[{}]|[^\s{}]+")


class _Tokens:
    """The hierarchy's tokens with their 1-based line numbers, consumed front to back."""

    def __init__(self, lines: Sequence[str], source: str | None):
        self.source = source
        self.items: list[tuple[str, int]] = [
            (m.group(), number)
            for number, line in enumerate(lines, 1)
            for m in _TOKEN.finditer(line)
        ]
        self.pos = 0
        self.last_line = len(lines)

    def peek(self) -> tuple[str, int] | None:
        return self.items[self.pos] if self.pos < len(self.items) else None

    def take(self, what: str) -> tuple[str, int]:
        item = self.peek()
        if item is None:
            raise InputError(f"the HIERARCHY ends where {what} was expected", self.source,
                             self.last_line + 1)
        self.pos += 1
        return item

    def expect(self, word: str) -> int:
        token, line = self.take(f"'{word}'")
        if token.upper() != word.upper():
            raise InputError(f"expected '{word}', found '{token}'", self.source, line)
        return line

    def rest_of_line(self, line: int) -> list[str]:
        words = []
        while (item := self.peek()) is not None and item[1] == line and item[0] not in "{}":
            words.append(item[0])
            self.pos += 1
        return words

    def number(self, what: str) -> float:
        token, line = self.take(what)
        try:
            value = float(token)
        except ValueError:
            raise InputError(f"{what} is not a number: '{token}'", self.source, line) from None
        if not math.isfinite(value):
            raise InputError(f"{what} is not finite: '{token}'", self.source, line)
        return value


def _parse_hierarchy(lines: Sequence[str], source: str | None) -> BvhSkeleton:
    tokens = _Tokens(lines, source)
    first = tokens.peek()
    if first is None or first[0].upper() != "HIERARCHY":
        raise InputError("a BVH file must begin with HIERARCHY", source, first[1] if first else 1)
    tokens.take("HIERARCHY")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[tuple[float, float, float]] = []
    channels: list[tuple[str, ...]] = []
    end_sites: list[np.ndarray | None] = []

    def parse_joint(parent: int, keyword_line: int) -> None:
        name_words = tokens.rest_of_line(keyword_line)
        if not name_words:
            raise InputError("a ROOT or JOINT needs a name", source, keyword_line)
        name = " ".join(name_words)
        index = len(names)
        names.append(name)
        parents.append(parent)
        offsets.append((0.0, 0.0, 0.0))
        channels.append(())
        end_sites.append(None)
        open_line = tokens.expect("{")
        seen_offset = seen_channels = False
        while True:
            token, line = tokens.take(f"'}}' closing joint {name} (opened at line {open_line})")
            word = token.upper()
            if token == "}":
                break
            if word == "OFFSET":
                if seen_offset:
                    raise InputError(f"joint {name} has a second OFFSET", source, line)
                offsets[index] = _offset(tokens, name)
                seen_offset = True
            elif word == "CHANNELS":
                if seen_channels:
                    raise InputError(f"joint {name} has a second CHANNELS line", source, line)
                channels[index] = _channels(tokens, name, line)
                seen_channels = True
            elif word in ("JOINT", "ROOT"):
                if word == "ROOT":
                    raise InputError(f"ROOT inside joint {name}; nested joints are JOINT",
                                     source, line)
                parse_joint(index, line)
            elif word == "END":
                site_line = tokens.expect("Site")
                if end_sites[index] is not None:
                    raise InputError(f"joint {name} has a second End Site", source, site_line)
                end_sites[index] = _end_site(tokens, name)
            elif token == "{":
                raise InputError("unexpected '{'", source, line)
            else:
                raise InputError(f"unknown keyword '{token}' in joint {name}", source, line,
                                 hint="expected OFFSET, CHANNELS, JOINT, End Site or '}'")
        if not seen_offset:
            raise InputError(f"joint {name} has no OFFSET", source, open_line)

    while (item := tokens.peek()) is not None:
        token, line = item
        tokens.pos += 1
        if token.upper() == "ROOT":
            parse_joint(-1, line)
        elif token == "}":
            raise InputError("unbalanced braces: '}' with no open joint", source, line)
        else:
            raise InputError(f"unknown keyword '{token}' in the HIERARCHY", source, line,
                             hint="expected ROOT or MOTION")
    if not names:
        raise InputError("the HIERARCHY has no ROOT joint", source)
    return BvhSkeleton(tuple(names), np.array(parents, dtype=np.int64),
                       np.array(offsets, dtype=np.float64).reshape(-1, 3),
                       tuple(channels), tuple(end_sites))


def _offset(tokens: _Tokens, name: str) -> tuple[float, float, float]:
    return (tokens.number(f"OFFSET x of {name}"), tokens.number(f"OFFSET y of {name}"),
            tokens.number(f"OFFSET z of {name}"))


def _channels(tokens: _Tokens, name: str, line: int) -> tuple[str, ...]:
    count_token, count_line = tokens.take(f"the channel count of {name}")
    try:
        count = int(count_token)
    except ValueError:
        raise InputError(f"CHANNELS of {name}: the count '{count_token}' is not a whole number",
                         tokens.source, count_line) from None
    if not 0 <= count <= len(CHANNEL_NAMES):
        raise InputError(f"CHANNELS of {name}: {count} channels; a joint has 0 to 6",
                         tokens.source, count_line)
    found = tokens.rest_of_line(count_line)
    if len(found) != count:
        raise InputError(f"CHANNELS of {name} says {count} but lists {len(found)}: {' '.join(found)}",
                         tokens.source, count_line,
                         hint="the channel names must be on the CHANNELS line")
    names = []
    for word in found:
        channel = _CHANNEL_BY_LOWER.get(word.lower())
        if channel is None:
            raise InputError(f"CHANNELS of {name}: unknown channel '{word}'", tokens.source,
                             count_line, hint="channels are " + " ".join(CHANNEL_NAMES))
        if channel in names:
            raise InputError(f"CHANNELS of {name}: '{word}' is listed twice", tokens.source,
                             count_line)
        names.append(channel)
    return tuple(names)


def _end_site(tokens: _Tokens, name: str) -> np.ndarray:
    open_line = tokens.expect("{")
    offset = None
    while True:
        token, line = tokens.take(f"'}}' closing the End Site of {name} (opened at line {open_line})")
        if token == "}":
            break
        if token.upper() == "OFFSET" and offset is None:
            offset = _offset(tokens, f"the End Site of {name}")
        else:
            raise InputError(f"unexpected '{token}' in the End Site of {name}", tokens.source, line,
                             hint="an End Site holds one OFFSET")
    if offset is None:
        raise InputError(f"the End Site of {name} has no OFFSET", tokens.source, open_line)
    return np.array(offset, dtype=np.float64)


_FRAMES = re.compile(r"^\s*Frames\s*:?\s*(\S*)\s*$", re.IGNORECASE)
_FRAME_TIME = re.compile(r"^\s*Frame\s+Time\s*:?\s*(\S*)\s*$", re.IGNORECASE)


def _parse_motion_header(lines: Sequence[str], motion_line: int,
                         source: str | None) -> tuple[int, float, int]:
    """(frame count, frame time, index of the first value line) from the lines after MOTION."""
    if lines[motion_line].split()[1:]:
        raise InputError("unexpected text after MOTION", source, motion_line + 1)
    frames_at = _next_nonblank(lines, motion_line + 1)
    time_at = _next_nonblank(lines, frames_at + 1)
    frames_match = _FRAMES.match(lines[frames_at]) if frames_at < len(lines) else None
    if frames_match is None:
        raise InputError("the line after MOTION must be 'Frames: N'", source, frames_at + 1)
    try:
        frame_count = int(frames_match.group(1))
    except ValueError:
        frame_count = -1
    if frame_count < 0:
        raise InputError(f"Frames: '{frames_match.group(1)}' is not a frame count", source,
                         frames_at + 1)
    time_match = _FRAME_TIME.match(lines[time_at]) if time_at < len(lines) else None
    if time_match is None:
        raise InputError("the line after Frames must be 'Frame Time: SECONDS'", source, time_at + 1)
    try:
        frame_time = float(time_match.group(1))
    except ValueError:
        frame_time = math.nan
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise InputError(f"Frame Time: '{time_match.group(1)}' is not a positive number of seconds",
                         source, time_at + 1)
    return frame_count, frame_time, time_at + 1


def _next_nonblank(lines: Sequence[str], start: int) -> int:
    while start < len(lines) and not lines[start].strip():
        start += 1
    return start


def parse_number_rows(text: str, columns: int, *, path: str | os.PathLike | None,
                      first_line: int = 1, what: str = "row") -> np.ndarray:
    """Lines of whitespace-separated numbers as a (rows, columns) float64 array.

    Blank lines are skipped. Parsing is done by numpy in one pass; only when that fails is the
    block walked line by line, to say which line (counted from `first_line`) is wrong and why:
    the wrong number of values, something that is not a number, or a non-finite number.
    """
    if not text.strip():
        return np.empty((0, columns), dtype=np.float64)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            values = np.loadtxt(io.StringIO(text), dtype=np.float64, comments=None, ndmin=2)
    except (ValueError, UserWarning):
        values = None
    if values is not None and values.shape[1] == columns and np.isfinite(values).all():
        return values
    _diagnose_rows(text, columns, path, first_line, what)
    raise InputError(f"the {what}s could not be read as numbers", path, first_line)


def row_line_number(text: str, row: int, first_line: int = 1) -> int:
    """The line number of row `row` (0-based, blank lines not counted) of a number block."""
    seen = -1
    for number, line in enumerate(text.split("\n"), first_line):
        if line.strip():
            seen += 1
            if seen == row:
                return number
    raise IndexError(f"the block has no row {row}")


def _diagnose_rows(text: str, columns: int, path: str | os.PathLike | None,
                   first_line: int, what: str) -> None:
    for number, line in enumerate(text.split("\n"), first_line):
        words = line.split()
        if not words:
            continue
        if len(words) != columns:
            raise InputError(f"this {what} has {len(words)} values, expected {columns}", path, number)
        for column, word in enumerate(words, 1):
            try:
                value = float(word)
            except ValueError:
                raise InputError(f"value {column} of this {what} is not a number: '{word}'",
                                 path, number) from None
            if not math.isfinite(value):
                raise InputError(f"value {column} of this {what} is not finite: '{word}'",
                                 path, number)


# --------------------------------------------------------------------------- kinematics


def axis_rotations(axis: str, degrees: np.ndarray) -> np.ndarray:
    """(F, 3, 3) right-handed rotation matrices about 'X', 'Y' or 'Z' by `degrees` (F,)."""
    radians = np.radians(np.asarray(degrees, dtype=np.float64))
    cos, sin = np.cos(radians), np.sin(radians)
    a = _AXIS_INDEX[axis]
    b, c = (a + 1) % 3, (a + 2) % 3
    matrices = np.zeros(radians.shape + (3, 3))
    matrices[..., a, a] = 1.0
    matrices[..., b, b] = cos
    matrices[..., b, c] = -sin
    matrices[..., c, b] = sin
    matrices[..., c, c] = cos
    return matrices


def local_transforms(skeleton: BvhSkeleton, values: np.ndarray,
                     position_channels: PositionChannels = "add") -> tuple[np.ndarray, np.ndarray]:
    """Per joint and frame the local translation (F, J, 3) and rotation (F, J, 3, 3)."""
    values = _check_values(skeleton, values)
    if position_channels not in ("add", "replace"):
        raise ValueError(f"position_channels must be 'add' or 'replace', not {position_channels!r}")
    frames, joints = values.shape[0], len(skeleton)
    translations = np.broadcast_to(skeleton.offsets, (frames, joints, 3)).copy()
    rotations = np.broadcast_to(np.eye(3), (frames, joints, 3, 3)).copy()
    for joint, (start, joint_channels) in enumerate(zip(skeleton.channel_starts, skeleton.channels)):
        if any(c.endswith("position") for c in joint_channels) and position_channels == "replace":
            translations[:, joint] = 0.0
        rotation = None
        for column, channel in enumerate(joint_channels, int(start)):
            axis = _AXIS_INDEX[channel[0]]
            if channel.endswith("position"):
                translations[:, joint, axis] += values[:, column]
            else:
                factor = axis_rotations(channel[0], values[:, column])
                rotation = factor if rotation is None else rotation @ factor
        if rotation is not None:
            rotations[:, joint] = rotation
    return translations, rotations


def global_transforms(skeleton: BvhSkeleton, values: np.ndarray,
                      position_channels: PositionChannels = "add") -> tuple[np.ndarray, np.ndarray]:
    """Global joint positions (F, J, 3) and orientations (F, J, 3, 3) in file units."""
    translations, rotations = local_transforms(skeleton, values, position_channels)
    positions = np.empty_like(translations)
    orientations = np.empty_like(rotations)
    for joint, parent in enumerate(skeleton.parents):
        if parent < 0:
            positions[:, joint] = translations[:, joint]
            orientations[:, joint] = rotations[:, joint]
        else:
            parent_orientation = orientations[:, parent]
            positions[:, joint] = positions[:, parent] + np.einsum(
                "fij,fj->fi", parent_orientation, translations[:, joint])
            orientations[:, joint] = parent_orientation @ rotations[:, joint]
    return positions, orientations


def forward_kinematics(skeleton: BvhSkeleton, values: np.ndarray,
                       position_channels: PositionChannels = "add") -> np.ndarray:
    """Global joint positions (F, J, 3), in file units, for motion values (F, channel_count)."""
    return global_transforms(skeleton, values, position_channels)[0]


def end_site_positions(skeleton: BvhSkeleton, positions: np.ndarray,
                       orientations: np.ndarray) -> np.ndarray:
    """(F, J, 3) global End Site position of each joint from `global_transforms`; NaN where a
    joint has no End Site."""
    ends = np.full(positions.shape, np.nan)
    for joint, offset in enumerate(skeleton.end_sites):
        if offset is not None:
            ends[:, joint] = positions[:, joint] + orientations[:, joint] @ offset
    return ends


def rest_values(skeleton: BvhSkeleton, frames: int = 1) -> np.ndarray:
    """Motion values (frames, channel_count) of all zeros: the skeleton as its OFFSETs draw it."""
    return np.zeros((frames, skeleton.channel_count))


def _check_values(skeleton: BvhSkeleton, values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != skeleton.channel_count:
        raise ValueError(f"values must be (frames, {skeleton.channel_count}), got {values.shape}")
    return values
