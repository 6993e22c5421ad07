"""The JSON sidecar beside each take: what the thesis XML cannot hold.

`TAKE.json` sits beside `TAKE.xml`. It carries the take's sensor, gravity and other metadata, the
measured timing, the software that wrote it and the SHA-256 of the exact XML bytes, so a take
copied off the kiosk can be checked and a take repaired after a crash keeps its metadata.

A live recording writes a sidecar with status "recording" (no checksum yet) when it starts and
the final one, status "complete", when it closes; finding "recording" beside a take means the
recorder never finished, and `kiosk-mocap repair` rebuilds it.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..errors import InputError
from ..motion.timing import dropped_frames, measured_frame_rate
from .atomic import atomic_output

FORMAT = "kiosk-mocap take sidecar"
FORMAT_VERSION = 1
STATUSES = ("recording", "complete")
# Take.meta keys that have their own place in the sidecar (or, start_offset, in the XML itself).
_OWN_FIELDS = ("sensor", "gravity", "dropped_frames", "start_offset")
_SHA256 = re.compile(r"[0-9a-f]{64}")
_HASH_BLOCK = 1 << 20


def sidecar_path(xml_path: str | os.PathLike) -> Path:
    """TAKE.json for TAKE.xml."""
    return Path(xml_path).with_suffix(".json")


def utc_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def build_sidecar(*, times: np.ndarray, xml_sha256: str | None, xml_bytes: int | None,
                  meta: dict[str, Any] | None = None, status: str = "complete",
                  created: str | None = None, repaired: dict[str, Any] | None = None) -> dict:
    """The sidecar record for a take with these frame times (seconds) and metadata."""
    if status not in STATUSES:
        raise ValueError(f"status must be one of {STATUSES}, got {status!r}")
    meta = dict(meta or {})
    times = np.asarray(times, dtype=np.float64)
    frame_count = len(times)
    try:
        fps = measured_frame_rate(times)
    except ValueError:
        fps = None    # fewer than two distinct frame times: there is no rate to measure
    recorded_drops = meta.get("dropped_frames")
    gravity = meta.get("gravity")
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "status": status,
        "frame_count": frame_count,
        "duration_s": float(times[-1] - times[0]) if frame_count else 0.0,
        "measured_fps": fps,
        # A recorder that counts sensor frames knows its drops better than the time stamps do.
        "dropped_frames": int(recorded_drops) if recorded_drops is not None
        else dropped_frames(times),
        "sensor": _json_safe(meta.get("sensor")),
        "gravity": None if gravity is None else [float(v) for v in np.asarray(gravity).reshape(3)],
        "software": {"name": "kiosk-mocap", "version": __version__},
        "created": created or utc_now(),
        "repaired": _json_safe(repaired),
        "xml_sha256": xml_sha256,
        "xml_bytes": xml_bytes,
        "meta": _json_safe({k: v for k, v in meta.items() if k not in _OWN_FIELDS}),
    }


def take_meta(record: dict) -> dict[str, Any]:
    """Take.meta from a sidecar record: its "meta" plus the sensor and gravity when known."""
    meta = dict(record.get("meta") or {})
    for key in ("sensor", "gravity"):
        if record.get(key) is not None:
            meta[key] = record[key]
    return meta


def write_sidecar(xml_path: str | os.PathLike, record: dict) -> Path:
    """Write the sidecar of `xml_path` atomically; returns its path."""
    path = sidecar_path(xml_path)
    try:
        _check_record(record, path)
    except InputError as exc:    # the record came from code, not from a file
        raise ValueError(exc.message) from None
    text = json.dumps(record, indent=2, ensure_ascii=False, allow_nan=False) + "\n"
    with atomic_output(path) as stream:
        stream.write(text)
    return path


def read_sidecar(xml_path: str | os.PathLike) -> dict | None:
    """The sidecar record of a take, or None when it has none; InputError when it is malformed."""
    path = sidecar_path(xml_path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except UnicodeDecodeError:
        raise InputError("the sidecar is not UTF-8 text", path, hint=_REBUILD_HINT) from None
    except OSError as exc:
        raise InputError(f"cannot read the sidecar: {exc.strerror}", path) from None
    try:
        record = json.loads(text, parse_constant=_refuse_constant)
    except json.JSONDecodeError as exc:
        raise InputError(f"the sidecar is not valid JSON: {exc.msg} (column {exc.colno})", path,
                         line=exc.lineno, hint=_REBUILD_HINT) from None
    except ValueError as exc:
        constant = _JSON_CONSTANT.search(text)
        line = text.count("\n", 0, constant.start()) + 1 if constant else None
        raise InputError(f"the sidecar is not valid JSON: {exc}", path, line=line,
                         hint=_REBUILD_HINT) from None
    _check_record(record, path)
    return record


def file_sha256(path: str | os.PathLike) -> tuple[str, int]:
    """SHA-256 (hex) and size of a file, read in blocks."""
    digest = hashlib.sha256()
    size = 0
    with open(path, "rb") as stream:
        while block := stream.read(_HASH_BLOCK):
            digest.update(block)
            size += len(block)
    return digest.hexdigest(), size


def verify(xml_path: str | os.PathLike) -> bool:
    """True when the take's bytes match the checksum in its sidecar, False when they do not.

    InputError when there is no sidecar or it has no checksum (the recording never finished).
    """
    record = read_sidecar(xml_path)
    if record is None:
        raise InputError("the take has no sidecar to check it against", sidecar_path(xml_path),
                         hint=_REBUILD_HINT)
    if record["xml_sha256"] is None:
        raise InputError("the sidecar has no checksum: the recording was never finished",
                         sidecar_path(xml_path), hint=_REBUILD_HINT)
    if record["xml_bytes"] is not None and os.path.getsize(xml_path) != record["xml_bytes"]:
        return False
    return file_sha256(xml_path)[0] == record["xml_sha256"]


_REBUILD_HINT = "run kiosk-mocap repair on the take to rebuild its sidecar"


# Python's json reads these, but they are not JSON (and no number a sidecar holds is one).
_JSON_CONSTANT = re.compile(r"(?<![\"\w])(?:NaN|-?Infinity)(?![\"\w])")


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def _json_safe(value: Any) -> Any:
    """`value` with numpy scalars and arrays, tuples and paths turned into plain JSON types."""
    if value is None or isinstance(value, (str, bool, int)):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot store {value!r} in the sidecar (JSON has no NaN or Infinity)")
        return value
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise ValueError(f"cannot store a {type(value).__name__} in the sidecar: {value!r}")


def _is_count(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _is_number(value: Any) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def _check_record(record: Any, path: Path) -> None:
    def bad(problem: str):
        raise InputError(f"malformed sidecar: {problem}", path, hint=_REBUILD_HINT)

    if not isinstance(record, dict):
        bad("it must hold a JSON object")
    if record.get("format") != FORMAT:
        bad(f'"format" must be "{FORMAT}"')
    version = record.get("format_version")
    if not _is_count(version) or version == 0:
        bad('"format_version" must be a positive whole number')
    if version > FORMAT_VERSION:
        raise InputError(f"the sidecar has format version {version}; this kiosk-mocap reads up to "
                         f"{FORMAT_VERSION}", path, hint="update kiosk-mocap")
    if record.get("status") not in STATUSES:
        bad(f'"status" must be one of {", ".join(STATUSES)}')
    if not _is_count(record.get("frame_count")):
        bad('"frame_count" must be a whole number >= 0')
    if not _is_number(record.get("duration_s")) or record["duration_s"] < 0:
        bad('"duration_s" must be a number >= 0')
    fps = record.get("measured_fps")
    if fps is not None and (not _is_number(fps) or fps <= 0):
        bad('"measured_fps" must be a positive number or null')
    if not _is_count(record.get("dropped_frames")):
        bad('"dropped_frames" must be a whole number >= 0')
    if record.get("sensor") is not None and not isinstance(record["sensor"], dict):
        bad('"sensor" must be an object or null')
    gravity = record.get("gravity")
    if gravity is not None and not (isinstance(gravity, list) and len(gravity) == 3
                                    and all(_is_number(g) for g in gravity)):
        bad('"gravity" must be three numbers or null')
    software = record.get("software")
    if not (isinstance(software, dict) and isinstance(software.get("name"), str)
            and isinstance(software.get("version"), str)):
        bad('"software" must be an object with a name and a version')
    if not isinstance(record.get("created"), str):
        bad('"created" must be a time stamp')
    if record.get("repaired") is not None and not isinstance(record["repaired"], dict):
        bad('"repaired" must be an object or null')
    sha = record.get("xml_sha256")
    if sha is None:
        if record["status"] == "complete":
            bad('a complete take needs "xml_sha256"')
    elif not (isinstance(sha, str) and _SHA256.fullmatch(sha)):
        bad('"xml_sha256" must be 64 lowercase hex digits')
    size = record.get("xml_bytes")
    if size is not None and not _is_count(size):
        bad('"xml_bytes" must be a whole number >= 0 or null')
    if not isinstance(record.get("meta"), dict):
        bad('"meta" must be an object')
