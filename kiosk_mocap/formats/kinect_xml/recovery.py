"""Repair of a take whose writer was killed: keep every complete frame, close the document.
"""

from __future__ import annotations

import hashlib
import io
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import IO

import numpy as np
from lxml import etree

from ...errors import InputError
from .. import sidecar as _sidecar
from ..atomic import atomic_output
from ..timespan import TICKS_PER_SECOND, parse_ticks
from .frame_exact import _exact_frame
from .frame_fast import _BadCoordinate, _coordinate_values, _fast_frame, _frame_dtd
from .layout import CHUNK_FRAMES, DOCUMENT_TAIL, FRAME_TAG, _FRAME_END, _FRAME_START, _ROOT_END
from .prolog import _read_prolog
from .stream import _read_frames, _syntax_error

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
