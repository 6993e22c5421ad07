"""The prolog of a take, checked on raw bytes before lxml opens the file.

Files are untrusted input: a DTD or entity declaration is refused here, before the parser sees
the file (the parser is configured not to resolve entities, load DTDs or touch the network
either way, the second line of defence).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

from lxml import etree

from ...errors import InputError
from .layout import ROOT_TAG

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
