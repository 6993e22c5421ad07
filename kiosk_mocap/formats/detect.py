"""Telling skeleton file formats apart by their content.

The extension is not consulted (datasets ship .txt, .csv and .dat for the same thing): a BVH file
begins with HIERARCHY, a Kinect XML take is XML with an ArrayOfSkeletonFrameHistory root, and the
two number tables differ in their width (MSRC-12: time + 20 x (x y z w) = 81 numbers a line;
UTKinect: index + 20 x (x y z) = 61).
"""

from __future__ import annotations

import os

from ..errors import InputError
from . import msrc12, utkinect

FORMATS = ("msrc12", "utkinect", "ntu", "msr-action3d", "bvh", "kinect-xml")
_SNIFF_BYTES = 64 * 1024
_SNIFF_LINES = 5
_SUPPORTED = (f"supported: BVH (begins with HIERARCHY), Kinect XML takes, MSRC-12 CSV "
              f"({msrc12.COLUMNS} numbers a line), UTKinect text ({utkinect.COLUMNS} numbers a "
              f"line), NTU RGB+D .skeleton (Kinect v2), MSR Action3D-style text (x y z [c], "
              f"20 lines a frame); name the format with --format if it is one of these")


def detect_format(path: str | os.PathLike) -> str:
    """One of FORMATS for the file at `path`, judged by its first lines."""
    try:
        with open(path, "rb") as stream:
            head = stream.read(_SNIFF_BYTES)
    except FileNotFoundError:
        raise InputError("no such file", path, hint="check the path") from None
    except IsADirectoryError:
        raise InputError("is a folder, not a file", path) from None
    except OSError as exc:
        raise InputError(f"cannot read the file: {exc.strerror}", path) from None
    return detect_format_of_text(head.decode("utf-8", errors="replace"), path,
                                 complete=len(head) < _SNIFF_BYTES)


def detect_format_of_text(head: str, path: str | os.PathLike | None = None,
                          complete: bool = True) -> str:
    """One of FORMATS for a file that begins with `head` (`complete`: head is the whole file)."""
    text = head.lstrip("\ufeff \t\r\n")
    if not text:
        raise InputError("the file is empty", path, hint=_SUPPORTED)
    first_word = text.split(None, 1)[0].upper()
    if first_word == "HIERARCHY":
        return "bvh"
    if text.startswith("<"):
        if "ArrayOfSkeletonFrameHistory" in text or "SkeletonFrameHistory" in text:
            return "kinect-xml"
        raise InputError("an XML file, but not a Kinect XML take (no ArrayOfSkeletonFrameHistory)",
                         path, hint=_SUPPORTED)
    lines = [line for line in text.splitlines() if line.strip()]
    if not complete and len(lines) > 1:
        lines = lines[:-1]  # the sniffed head may end mid-line
    words = [line.split() for line in lines[:_SNIFF_LINES]]
    if all(all(_is_number(w) for w in row) for row in words):
        # NTU: a frame count, a body count, then a 10-value body line (or the next count).
        if len(words) >= 3 and len(words[0]) == 1 and len(words[1]) == 1 and len(words[2]) in (1, 10):
            return "ntu"
        # MSR Action3D: "FRAMES 20" first, or (with no header) 20 lines of x y z [c] a frame:
        # the whole file a multiple of 20 such lines, or a long file's head of 4-number lines.
        if len(words) >= 2 and len(words[0]) == 2 and words[0][1] == "20" and len(words[1]) in (3, 4):
            return "msr-action3d"
        widths_seen = {len(row) for row in words}
        if (complete and widths_seen in ({3}, {4}) and len(lines) % 20 == 0
                and all(len(line.split()) == len(words[0]) for line in lines)) \
                or (not complete and widths_seen == {4}):
            return "msr-action3d"
    widths = set()
    for line in lines[:_SNIFF_LINES]:
        words = line.split()
        if not all(_is_number(w) for w in words):
            widths = set()
            break
        widths.add(len(words))
    if widths == {msrc12.COLUMNS}:
        return "msrc12"
    if widths == {utkinect.COLUMNS}:
        return "utkinect"
    found = (f"lines of {', '.join(str(w) for w in sorted(widths))} numbers" if widths
             else f"a file beginning with {text[:40].splitlines()[0]!r}")
    raise InputError(f"cannot tell the format: {found}", path, hint=_SUPPORTED)


def _is_number(word: str) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True
