"""The control socket's protocol, version 1 (docs/capture.md): newline-delimited JSON, UTF-8,
one minified object a line. Both ends use this module: the service to check requests and
build replies, the client to build requests.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

VERSION = 1
MAX_LINE = 64 << 10          # a request line longer than this is refused, unread
STATES = ("waiting", "ready", "countdown", "recording", "stopping", "sensor-lost", "error")

# What each command accepts: argument name -> (type check, description for the error).
_NUMBER = (lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)
           and math.isfinite(v), "a number")
_BOOL = (lambda v: isinstance(v, bool), "true or false")
_STRING = (lambda v: isinstance(v, str), "a string")
COMMANDS: dict[str, dict[str, tuple]] = {
    "status": {},
    "subscribe": {"hz": _NUMBER},
    "record": {"countdown_s": _NUMBER, "duration_s": _NUMBER},
    "stop": {},
    "cancel": {},
    "auto": {"on": _BOOL},
    "takes": {},
    "delete": {"id": _STRING},
    "tilt": {"degrees": _NUMBER},
}
REQUIRED = {"auto": ("on",), "delete": ("id",), "tilt": ("degrees",)}

# Error codes (the message says the rest, in words).
BAD_REQUEST = "bad-request"          # not JSON, not an object, no "cmd"
BAD_VERSION = "bad-version"
TOO_LARGE = "too-large"
UNKNOWN_COMMAND = "unknown-command"
BAD_ARGS = "bad-args"
FORBIDDEN = "forbidden"              # the peer's user may not use this service
NO_SKELETON = "no-skeleton"
BUSY = "busy"                        # already counting down or recording
NOT_RECORDING = "not-recording"
SENSOR_LOST = "sensor-lost"
LOW_DISK_SPACE = "low-disk-space"
NO_SUCH_TAKE = "no-such-take"
TAKE_IN_USE = "take-in-use"
TILT_UNAVAILABLE = "tilt-unavailable"
SHUTTING_DOWN = "shutting-down"
INTERNAL = "internal"


class ProtocolError(Exception):
    """A request the service refuses: a code from the list above and a message for a person."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code
        self.message = message


@dataclass(frozen=True)
class Request:
    id: Any
    cmd: str
    args: dict


def encode(obj: dict) -> bytes:
    return json.dumps(obj, separators=(",", ":"), ensure_ascii=False,
                      allow_nan=False).encode("utf-8") + b"\n"


def request_line(request_id: int, cmd: str, args: dict | None = None) -> bytes:
    return encode({"v": VERSION, "id": request_id, "cmd": cmd, "args": args or {}})


def reply(request_id: Any, data: dict | None = None) -> dict:
    return {"v": VERSION, "id": request_id, "ok": True, "data": data or {}}


def error_reply(request_id: Any, code: str, message: str) -> dict:
    return {"v": VERSION, "id": request_id, "ok": False,
            "error": {"code": code, "message": message}}


def _id_of(obj: Any) -> Any:
    # Echo an id only when it is one a client could have meant (a number or a short string).
    rid = obj.get("id") if isinstance(obj, dict) else None
    if isinstance(rid, bool) or not isinstance(rid, (int, str)) or (
            isinstance(rid, str) and len(rid) > 64):
        return None
    return rid


def parse_request(line: bytes) -> Request:
    """A request line -> Request; ProtocolError (carrying the id when one was readable)."""
    try:
        obj = json.loads(line.decode("utf-8"), parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError) as exc:
        raise RequestError(None, BAD_REQUEST, f"the request is not JSON text: {exc}") from None
    rid = _id_of(obj)
    if not isinstance(obj, dict):
        raise RequestError(None, BAD_REQUEST, "a request is a JSON object")
    if obj.get("v", VERSION) != VERSION:
        raise RequestError(rid, BAD_VERSION, f"this service speaks protocol version {VERSION}, "
                                             f"not {obj.get('v')!r}")
    cmd = obj.get("cmd")
    if not isinstance(cmd, str):
        raise RequestError(rid, BAD_REQUEST, 'a request needs "cmd", the command\'s name')
    if cmd not in COMMANDS:
        raise RequestError(rid, UNKNOWN_COMMAND, f"no command {cmd[:40]!r}; the commands are "
                                                 + ", ".join(COMMANDS))
    args = obj.get("args", {})
    if args is None:
        args = {}
    if not isinstance(args, dict):
        raise RequestError(rid, BAD_ARGS, '"args" must be an object')
    accepted = COMMANDS[cmd]
    for name, value in args.items():
        if name not in accepted:
            allowed = ", ".join(accepted) or "no arguments"
            raise RequestError(rid, BAD_ARGS, f"{cmd} takes {allowed}, not {name[:40]!r}")
        check, what = accepted[name]
        if value is not None and not check(value):
            raise RequestError(rid, BAD_ARGS, f"{cmd}: {name} must be {what}")
    for name in REQUIRED.get(cmd, ()):
        if args.get(name) is None:
            raise RequestError(rid, BAD_ARGS, f"{cmd} needs {name}")
    return Request(rid, cmd, args)


class RequestError(ProtocolError):
    def __init__(self, request_id: Any, code: str, message: str):
        super().__init__(code, message)
        self.request_id = request_id


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")
