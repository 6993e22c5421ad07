"""The configuration file: one TOML file, every key optional, every value checked at start.

`load_config(path)` reads `path`, else `$KIOSK_MOCAP_CONFIG`, else `/etc/kiosk-mocap/config.toml`
when it exists, else gives the defaults. A section or key we do not know, a value of the wrong
type or out of range is refused with the file, the line, the key and the reason (InputError):
a kiosk that starts with a typo in its config would otherwise run for months with the default.

Sections, keys and defaults are the dataclasses below; `docs/deploy.md` documents each one and
`systemd/config.toml.example` is a commented copy. Paths that are "" mean the defaults of
`kiosk_mocap.paths` (system or per-user); resolve them with `paths.resolve_paths(config, ...)`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import tomllib
import urllib.parse
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import InputError, KioskError
from .logsetup import redact
from .paths import SYSTEM_CONFIG

ENV_VAR = "KIOSK_MOCAP_CONFIG"

# The kinds that can run for every new take (interpolate needs two takes, so it is run by hand).
NEW_TAKE_KINDS = ("convert", "report", "fill")
OUTPUT_FORMATS = ("bvh", "fbx", "glb", "ma")


class _Bad(ValueError):
    """A value refused by a check; the message is the reason."""


# ---- checks: each takes the TOML value and returns the value to keep, or raises _Bad ----

def _number(low: float | None = None, high: float | None = None, *, above: bool = False,
            whole: bool = False) -> Callable[[Any], Any]:
    def check(value):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _Bad(f"must be a {'whole ' if whole else ''}number, not {_shown(value)}")
        if whole and not isinstance(value, int):
            raise _Bad(f"must be a whole number, not {value!r}")
        if not math.isfinite(value):
            raise _Bad(f"must be a finite number, not {value!r}")
        if low is not None and (value <= low if above else value < low):
            raise _Bad(f"must be {'above' if above else 'at least'} {low:g}, not {value:g}")
        if high is not None and value > high:
            raise _Bad(f"must be at most {high:g}, not {value:g}")
        return value if whole else float(value)
    return check


def _boolean(value):
    if not isinstance(value, bool):
        raise _Bad(f"must be true or false, not {_shown(value)}")
    return value


def _string(value) -> str:
    if not isinstance(value, str):
        raise _Bad(f"must be a string, not {_shown(value)}")
    if any(ord(c) < 32 for c in value):
        raise _Bad("must not contain control characters")
    return value


def _absolute_path_or_default(value) -> str:
    text = _string(value)
    if not text:
        return ""
    expanded = os.path.expanduser(text)
    if not os.path.isabs(expanded):
        raise _Bad(f"must be an absolute path (or \"\" for the default), not {text!r}")
    return os.path.normpath(expanded)


def _one_of(choices: Callable[[], tuple[str, ...]] | tuple[str, ...]):
    def check(value) -> str:
        text = _string(value)
        allowed = choices() if callable(choices) else choices
        if text not in allowed:
            raise _Bad(f"must be one of {', '.join(allowed)}, not {text!r}")
        return text
    return check


def _list_of(choices: Callable[[], tuple[str, ...]] | tuple[str, ...], *, empty: bool):
    def check(value) -> tuple[str, ...]:
        if not isinstance(value, list):
            raise _Bad(f"must be a list of strings such as [\"{_first(choices)}\"], not {_shown(value)}")
        if not value and not empty:
            raise _Bad("must name at least one")
        allowed = choices() if callable(choices) else choices
        seen = []
        for item in value:
            if not isinstance(item, str) or item not in allowed:
                shown = repr(item) if isinstance(item, str) else _shown(item)
                raise _Bad(f"{shown} is not one of {', '.join(allowed)}")
            if item in seen:
                raise _Bad(f"{item!r} is listed twice")
            seen.append(item)
        return tuple(seen)
    return check


def _first(choices) -> str:
    return (choices() if callable(choices) else choices)[0]


def _shown(value) -> str:
    kind = {bool: "a boolean", int: "a number", float: "a number", str: "a string",
            list: "a list", dict: "a table"}.get(type(value), type(value).__name__)
    return f"{kind} ({value!r})" if not isinstance(value, (list, dict)) else kind


def _sensor_source(value) -> str:
    text = _string(value)
    from .sensor.select import parse_sensor_spec   # the --sensor option's own parser
    try:
        parse_sensor_spec(text)
    except Exception as exc:    # argparse.ArgumentTypeError: its message is the reason
        raise _Bad(str(exc)) from None
    return text


_GROUP_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*\$?|[0-9]+")


def _group(value) -> str:
    text = _string(value)
    if not _GROUP_NAME.fullmatch(text):
        raise _Bad(f"must be a group name (or a numeric gid), not {text!r}")
    return text


def _queue_url(value) -> str:
    text = _string(value)
    if not text:
        return ""
    shown = redact(text)
    parsed = urllib.parse.urlsplit(text)
    if parsed.scheme == "sqlite":
        if parsed.netloc or not parsed.path.startswith("/"):
            raise _Bad(f"a SQLite queue is sqlite:///ABSOLUTE/PATH.db (three slashes), not {shown!r}")
        if parsed.path.endswith("/"):
            raise _Bad(f"names a folder, not the queue's database file: {shown!r}")
        return text
    if parsed.scheme in ("redis", "rediss"):
        try:
            port = parsed.port
        except ValueError:
            raise _Bad(f"has a port that is not a number from 1 to 65535: {shown!r}") from None
        if not parsed.hostname:
            raise _Bad(f"names no host: {shown!r} (redis://[:PASSWORD@]HOST:PORT/DB)")
        if port == 0:
            raise _Bad(f"has port 0: {shown!r}")
        db = parsed.path.strip("/")
        if db and not db.isdigit():
            raise _Bad(f"names database {db!r}; a Redis database is a number (redis://HOST:6379/0)")
        return text
    raise _Bad(f"must be \"\" (SQLite under the state folder), sqlite:///PATH.db or "
               f"redis://[:PASSWORD@]HOST:PORT/DB, not {shown!r}")


def _smoothing_presets() -> tuple[str, ...]:
    from .tracking.smoothing import PRESETS
    return tuple(PRESETS)


def _profiles() -> tuple[str, ...]:
    from .formats.bvh_write import PROFILES
    return tuple(PROFILES)


def _units() -> tuple[str, ...]:
    from .convert import UNITS
    return tuple(UNITS)


def _key(default, check):
    return field(default=default, metadata={"check": check})


# ---- the sections ----

@dataclass(frozen=True)
class SensorConfig:
    source: str = _key("auto", _sensor_source)   # auto | kinect | virtual[:MOTION] | replay:DIR


@dataclass(frozen=True)
class PathsConfig:
    spool: str = _key("", _absolute_path_or_default)    # takes/ and outputs/ under it
    state: str = _key("", _absolute_path_or_default)    # the SQLite queue, heartbeats
    shared: str = _key("", _absolute_path_or_default)   # where outputs/ is published


@dataclass(frozen=True)
class SocketConfig:
    path: str = _key("", _absolute_path_or_default)
    group: str = _key("kiosk-mocap", _group)            # its members may connect (SO_PEERCRED)


@dataclass(frozen=True)
class CaptureConfig:
    countdown_s: float = _key(3.0, _number(0, 60))
    auto: bool = _key(False, _boolean)
    auto_hold_s: float = _key(1.0, _number(0, 30))
    auto_min_distance_m: float = _key(1.2, _number(0, 10, above=True))
    auto_max_distance_m: float = _key(3.5, _number(0, 10, above=True))
    min_take_s: float = _key(2.0, _number(0, 3600))
    max_take_s: float = _key(120.0, _number(0, 3600, above=True))
    free_space_floor_mb: int = _key(200, _number(0, whole=True))
    # ms of tracking a frame may take (0 = no budget): a third of the 33 ms frame, so that
    # USB, recording and viewers keep the rest on a box two or three times slower than
    # the one the tracker was measured on (docs/capture.md)
    tracker_budget_ms: float = _key(12.0, _number(0, 1000))


@dataclass(frozen=True)
class QueueConfig:
    url: str = _key("", _queue_url)   # "" = SQLite <state>/queue.db


@dataclass(frozen=True)
class JobsConfig:
    on_new_take: tuple[str, ...] = _key(("convert", "report"), _list_of(NEW_TAKE_KINDS, empty=True))
    profiles: tuple[str, ...] = _key(("humanik", "thesis", "kinect"), _list_of(_profiles, empty=False))
    units: str = _key("cm", _one_of(_units))
    formats: tuple[str, ...] = _key(("bvh",), _list_of(OUTPUT_FORMATS, empty=False))
    # Results of a take's older versions and records of finished jobs are pruned after this.
    keep_days: float = _key(30.0, _number(0, 3650))


@dataclass(frozen=True)
class TrackerConfig:
    smoothing: str = _key("default", _one_of(_smoothing_presets))


# (section, key, key whose value it must be above)
_MUST_BE_ABOVE = [("capture", "auto_max_distance_m", "auto_min_distance_m"),
                  ("capture", "max_take_s", "min_take_s")]


@dataclass(frozen=True)
class Config:
    sensor: SensorConfig = field(default_factory=SensorConfig)
    paths: PathsConfig = field(default_factory=PathsConfig)
    socket: SocketConfig = field(default_factory=SocketConfig)
    capture: CaptureConfig = field(default_factory=CaptureConfig)
    queue: QueueConfig = field(default_factory=QueueConfig)
    jobs: JobsConfig = field(default_factory=JobsConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    source: Path | None = field(default=None, compare=False)   # the file read; None = defaults


SECTIONS: dict[str, type] = {f.name: f.default_factory for f in dataclasses.fields(Config)
                             if f.name != "source"}


def config_path(path: str | os.PathLike | None = None,
                environ: Mapping[str, str] | None = None) -> Path | None:
    """The file load_config reads: `path`, else $KIOSK_MOCAP_CONFIG, else the system file when
    it exists, else None (all defaults)."""
    env = os.environ if environ is None else environ
    if path:
        return Path(path)
    if env.get(ENV_VAR):
        return Path(env[ENV_VAR])
    return SYSTEM_CONFIG if SYSTEM_CONFIG.is_file() else None


def load_config(path: str | os.PathLike | None = None,
                environ: Mapping[str, str] | None = None) -> Config:
    chosen = config_path(path, environ)
    if chosen is None:
        return Config()
    named_by = "--config" if path else (ENV_VAR if chosen != SYSTEM_CONFIG else None)
    try:
        raw = chosen.read_bytes()
    except FileNotFoundError:
        hint = f"check the path given by {named_by}" if named_by else None
        raise InputError("config file not found", path=chosen, hint=hint) from None
    except IsADirectoryError:
        raise InputError("is a folder, not a config file", path=chosen) from None
    except PermissionError:
        raise KioskError("cannot read the config file: permission denied", path=chosen,
                         hint="make it readable by this user (the system one is 0644 root)") from None
    return parse_config(raw, chosen)


def parse_config(raw: bytes, source: Path) -> Config:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"is not UTF-8 text (byte {exc.start})", path=source) from None
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        line = _decode_error_line(str(exc))
        raise InputError(f"not valid TOML: {_without_position(str(exc))}", path=source, line=line,
                         hint="see docs/deploy.md or systemd/config.toml.example") from None

    def refuse(section: str, key: str | None, reason: str):
        where = f"[{section}] {key}" if key else f"[{section}]"
        return InputError(f"{where}: {reason}", path=source, line=_line_of(text, section, key),
                          hint="see docs/deploy.md for every key and its default")

    sections = {}
    for section, table in document.items():
        section_type = SECTIONS.get(section)
        if section_type is None:
            if not isinstance(table, dict):
                raise InputError(f"{section}: a key outside any section; keys belong in one of "
                                 f"{', '.join(f'[{s}]' for s in SECTIONS)}", path=source,
                                 line=_line_of(text, None, section))
            raise refuse(section, None, f"unknown section; known: {', '.join(SECTIONS)}")
        if not isinstance(table, dict):
            raise refuse(section, None, "must be a table ([section] followed by key = value lines)")
        known = {f.name: f for f in dataclasses.fields(section_type)}
        values = {}
        for key, value in table.items():
            if key not in known:
                raise refuse(section, key, f"unknown key; [{section}] has {', '.join(known)}")
            try:
                values[key] = known[key].metadata["check"](value)
            except _Bad as exc:
                raise refuse(section, key, str(exc)) from None
        sections[section] = section_type(**values)
    config = Config(**sections, source=source)
    for section, key, lower_key in _MUST_BE_ABOVE:
        value, lower = getattr(getattr(config, section), key), getattr(getattr(config, section), lower_key)
        if value <= lower:
            raise refuse(section, key, f"must be above {lower_key} ({lower:g}), not {value:g}")
    return config


def _decode_error_line(message: str) -> int | None:
    found = re.search(r"at line (\d+)", message)
    return int(found.group(1)) if found else None


def _without_position(message: str) -> str:
    return re.sub(r"\s*\(at line \d+, column \d+\)", "", message)


def _line_of(text: str, section: str | None, key: str | None) -> int | None:
    """The line that sets `key` in `[section]` (or the section's header), for the message."""
    current = None
    header_line = None
    for number, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        header = re.fullmatch(r"\[\s*([^\]\s]+)\s*\]\s*(#.*)?", stripped)
        if header:
            current = header.group(1).strip("\"'")
            if current == section and header_line is None:
                header_line = number
            continue
        if key is not None and current == section and \
                re.match(rf"[\"']?{re.escape(key)}[\"']?\s*=", stripped):
            return number
    return header_line
