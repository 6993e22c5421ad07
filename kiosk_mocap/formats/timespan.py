""".NET TimeSpan strings, as the take XML stores KeyTime: `[-][d.]hh:mm:ss[.fffffff]`.

That is what the thesis's files hold (TimeSpan.ToString()). XmlSerializer itself writes a
TimeSpan property as an xs:duration (`PT0.0446657S`, XmlConvert's form) on .NET Core and
as an empty element on .NET Framework, so the reader also accepts the duration form.

A TimeSpan counts ticks of 100 ns. Everything here works in integer ticks so that a time read
from a file and written back is the same string, and seconds are only a view of the ticks.
"""

from __future__ import annotations

import re

import numpy as np

TICKS_PER_SECOND = 10_000_000
_TICKS_PER_MINUTE = 60 * TICKS_PER_SECOND
_TICKS_PER_HOUR = 60 * _TICKS_PER_MINUTE
TICKS_PER_DAY = 24 * _TICKS_PER_HOUR
# TimeSpan is a signed 64-bit tick count; the reader keeps ticks in int64 arrays too.
MAX_TICKS = 2**63 - 1

# Leading/trailing whitespace is allowed because XmlSerializer trims it from element text.
_TIMESPAN = re.compile(
    r"\s*(?P<sign>-)?(?:(?P<days>\d+)\.)?(?P<hours>\d{1,2}):(?P<minutes>\d{1,2}):(?P<seconds>\d{1,2})"
    r"(?:\.(?P<fraction>\d+))?\s*",
    re.ASCII)


_DURATION = re.compile(
    r"\s*(?P<sign>-)?P(?:(?P<days>\d+)D)?(?:T(?:(?P<hours>\d+)H)?(?:(?P<minutes>\d+)M)?"
    r"(?:(?P<seconds>\d+)(?:\.(?P<fraction>\d+))?S)?)?\s*", re.ASCII)


def _parse_duration(text: str) -> int | None:
    """Ticks of an xs:duration with days, hours, minutes and seconds only; None if it is not one."""
    match = _DURATION.fullmatch(text)
    if match is None or not any(match[g] for g in ("days", "hours", "minutes", "seconds")):
        return None
    if text.rstrip().endswith("T"):
        return None
    fraction = match["fraction"] or ""
    if len(fraction) > 7:
        raise ValueError(f"{text.strip()!r}: at most 7 fraction digits (a TimeSpan counts 100 ns"
                         f" ticks), got {len(fraction)}")
    ticks = (int(match["days"] or 0) * TICKS_PER_DAY + int(match["hours"] or 0) * _TICKS_PER_HOUR
             + int(match["minutes"] or 0) * _TICKS_PER_MINUTE
             + int(match["seconds"] or 0) * TICKS_PER_SECOND + int(fraction.ljust(7, "0") or 0))
    if ticks > MAX_TICKS:
        raise ValueError(f"{text.strip()!r} is beyond the TimeSpan range (about 29,000 years)")
    return -ticks if match["sign"] else ticks


def parse_ticks(text: str) -> int:
    """The number of 100 ns ticks in a TimeSpan string (or its xs:duration form); ValueError
    says what is wrong."""
    if not isinstance(text, str):
        raise ValueError(f"a TimeSpan must be text, not {type(text).__name__}")
    match = _TIMESPAN.fullmatch(text)
    if match is None and "P" in text:
        duration = _parse_duration(text)
        if duration is not None:
            return duration
    if match is None:
        if not text.strip():
            raise ValueError("the time is empty; expected [-][d.]hh:mm:ss[.fffffff]")
        raise ValueError(f"{text.strip()!r} is not a TimeSpan; expected [-][d.]hh:mm:ss[.fffffff]"
                         " such as 00:00:00.0446657")
    hours, minutes, seconds = int(match["hours"]), int(match["minutes"]), int(match["seconds"])
    if hours > 23:
        raise ValueError(f"{text.strip()!r}: hours must be 00-23 (past 24 h a TimeSpan has a day"
                         " prefix, as in 1.01:00:00)")
    if minutes > 59:
        raise ValueError(f"{text.strip()!r}: minutes must be 00-59")
    if seconds > 59:
        raise ValueError(f"{text.strip()!r}: seconds must be 00-59")
    fraction = match["fraction"] or ""
    if len(fraction) > 7:
        raise ValueError(f"{text.strip()!r}: at most 7 fraction digits (a TimeSpan counts 100 ns"
                         f" ticks), got {len(fraction)}")
    ticks = (int(match["days"] or 0) * TICKS_PER_DAY + hours * _TICKS_PER_HOUR
             + minutes * _TICKS_PER_MINUTE + seconds * TICKS_PER_SECOND
             + int(fraction.ljust(7, "0") or 0))
    if ticks > MAX_TICKS:
        raise ValueError(f"{text.strip()!r} is beyond the TimeSpan range (about 29,000 years)")
    return -ticks if match["sign"] else ticks


def parse_timespan(text: str) -> float:
    """Seconds in a TimeSpan string such as `00:00:00.0446657` or `1.02:03:04.5`."""
    return parse_ticks(text) / TICKS_PER_SECOND


def format_ticks(ticks: int) -> str:
    """The TimeSpan string for a tick count, with all 7 fraction digits as the thesis files have."""
    ticks = int(ticks)
    sign = "-" if ticks < 0 else ""
    days, rest = divmod(abs(ticks), TICKS_PER_DAY)
    hours, rest = divmod(rest, _TICKS_PER_HOUR)
    minutes, rest = divmod(rest, _TICKS_PER_MINUTE)
    seconds, fraction = divmod(rest, TICKS_PER_SECOND)
    day_prefix = f"{days}." if days else ""
    return f"{sign}{day_prefix}{hours:02d}:{minutes:02d}:{seconds:02d}.{fraction:07d}"


def seconds_to_ticks(seconds: float) -> int:
    """The nearest tick count; ValueError for a time that is not finite."""
    if not np.isfinite(seconds):
        raise ValueError(f"a time must be finite, got {seconds!r}")
    ticks = int(round(float(seconds) * TICKS_PER_SECOND))
    if abs(ticks) > MAX_TICKS:
        raise ValueError(f"{seconds!r} s is beyond the TimeSpan range (about 29,000 years)")
    return ticks


def format_timespan(seconds: float) -> str:
    """The TimeSpan string for a time in seconds, rounded to the nearest 100 ns tick."""
    return format_ticks(seconds_to_ticks(seconds))


def format_ticks_array(ticks: np.ndarray) -> list[str]:
    """TimeSpan strings for many tick counts at once (the writer's per-chunk path)."""
    ticks = np.asarray(ticks, dtype=np.int64)
    magnitude = np.abs(ticks)
    days, rest = np.divmod(magnitude, TICKS_PER_DAY)
    hours, rest = np.divmod(rest, _TICKS_PER_HOUR)
    minutes, rest = np.divmod(rest, _TICKS_PER_MINUTE)
    seconds, fraction = np.divmod(rest, TICKS_PER_SECOND)
    if not (ticks < 0).any() and not days.any():
        return ["%02d:%02d:%02d.%07d" % fields
                for fields in zip(hours.tolist(), minutes.tolist(), seconds.tolist(), fraction.tolist())]
    return [format_ticks(t) for t in ticks.tolist()]
