"""Logging for the long-running commands (serve, worker, batch, tui): one line a record on stderr.

Three shapes, picked from where stderr goes:
- the journal (systemd sets $JOURNAL_STREAM to stderr's device:inode): `<6>capture: message`;
  journald adds the time and the unit, and reads the `<N>` prefix as the record's priority, so
  `journalctl -p warning` works;
- a terminal: `14:50:01 INFO  capture: message`, the level coloured (unless $NO_COLOR);
- anything else (a file, a pipe): `2026-12-21T14:50:01 INFO capture: message`, no colours.

A record is always one line (a traceback is folded into it), and passwords in URLs
(`redis://:secret@host`, `?password=secret`) are replaced by `***` before anything is written.
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import sys
import time

LEVELS = ("debug", "info", "warning", "error")

_QUERY_PASSWORD = re.compile(r"(?P<head>[?&](?:password|passwd|pwd)=)[^&\s]+", re.IGNORECASE)
HIDDEN = "***"
_URL = re.compile(r"\b[a-zA-Z][a-zA-Z0-9+.-]*://\S*")


def redact(text: str) -> str:
    """The text with every password of a URL replaced by ***."""
    if "://" not in text and "=" not in text:
        return text
    text = _URL.sub(_redact_url, text)
    return _QUERY_PASSWORD.sub(lambda m: m.group("head") + HIDDEN, text)


def _redact_url(match: re.Match) -> str:
    # The password runs to the last '@' of the URL, as urllib.parse (and redis-py) read it.
    url = match.group(0)
    scheme_end = url.index("://") + 3
    at = url.rfind("@")
    if at < scheme_end:
        return url
    userinfo = url[scheme_end:at]
    if ":" not in userinfo or "/" in userinfo.split(":", 1)[0]:
        return url
    user = userinfo.split(":", 1)[0]
    return url[:scheme_end] + user + ":" + HIDDEN + url[at:]


class RedactingFilter(logging.Filter):
    """Replaces passwords in URLs in a record's message (and its arguments) by ***."""

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        redacted = redact(message)
        if redacted != message:
            record.msg, record.args = redacted, None
        return True


_SYSLOG_PRIORITY = {logging.DEBUG: 7, logging.INFO: 6, logging.WARNING: 4, logging.ERROR: 3,
                    logging.CRITICAL: 2}
_COLOURS = {logging.DEBUG: "\x1b[2m", logging.INFO: "\x1b[32m", logging.WARNING: "\x1b[33m",
            logging.ERROR: "\x1b[31m", logging.CRITICAL: "\x1b[1;31m"}


class OneLineFormatter(logging.Formatter):
    def __init__(self, style: str):
        super().__init__()
        self.shape = style      # "journal", "tty" or "plain"

    def format(self, record: logging.LogRecord) -> str:
        name = record.name.removeprefix("kiosk_mocap.")
        text = record.getMessage()
        if record.exc_info:
            text += " | " + self.formatException(record.exc_info)
        if record.stack_info:
            text += " | " + record.stack_info
        text = redact(" | ".join(line for line in text.splitlines() if line.strip()))
        level = record.levelname
        if self.shape == "journal":
            return f"<{_SYSLOG_PRIORITY.get(record.levelno, 6)}>{name}: {text}"
        if self.shape == "tty":
            stamp = time.strftime("%H:%M:%S", time.localtime(record.created))
            colour = _COLOURS.get(record.levelno, "")
            return f"{stamp} {colour}{level:<7}\x1b[0m {name}: {text}"
        stamp = time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(record.created))
        return f"{stamp} {level} {name}: {text}"


def _stderr_is_journal(stream) -> bool:
    expected = os.environ.get("JOURNAL_STREAM", "")
    if not expected:
        return False
    try:
        st = os.fstat(stream.fileno())
    except (OSError, ValueError, AttributeError):
        return False
    return expected == f"{st.st_dev}:{st.st_ino}"


def _shape(stream) -> str:
    if _stderr_is_journal(stream):
        return "journal"
    isatty = getattr(stream, "isatty", None)
    if isatty is not None and isatty() and not os.environ.get("NO_COLOR") \
            and os.environ.get("TERM") != "dumb":
        return "tty"
    return "plain"


def add_log_level_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--log-level", choices=LEVELS, default="info",
                        help="the least severe records logged to stderr (default info)")


def setup_logging(level: str = "info", stream=None) -> logging.Handler:
    """Send kiosk-mocap's records (and warnings from libraries) to stderr as one-line records.

    Replaces a handler an earlier call installed, so calling it twice does not double lines.
    Returns the handler (tests attach it to a stream of their own).
    """
    if level not in LEVELS:
        raise ValueError(f"log level must be one of {', '.join(LEVELS)}, not {level!r}")
    stream = sys.stderr if stream is None else stream
    handler = logging.StreamHandler(stream)
    handler.setFormatter(OneLineFormatter(_shape(stream)))
    handler.addFilter(RedactingFilter())
    handler.set_name("kiosk-mocap")
    root = logging.getLogger()
    for old in [h for h in root.handlers if h.get_name() == "kiosk-mocap"]:
        root.removeHandler(old)
    root.addHandler(handler)
    # Our own records at the chosen level; libraries' chatter only from warnings up.
    root.setLevel(logging.WARNING)
    logging.getLogger("kiosk_mocap").setLevel(level.upper())
    handler.setLevel(level.upper())
    logging.captureWarnings(True)
    return handler
