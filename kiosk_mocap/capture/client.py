"""The client of the capture service's control socket: blocking, one lock per connection, safe
to share between threads (requests queue up on the connection) or to give each thread its own.

    with CaptureClient(path) as c:
        c.status()["state"]
        c.record(countdown_s=3, duration_s=10)
    with CaptureClient(path).subscribe(hz=15) as events:
        for event in events:            # state and take events, as dicts
            ...

Errors: ServiceUnavailable when nothing answers on the socket (or it hangs up), ServiceError
with the service's code and message when it refuses a request.
"""

from __future__ import annotations

import itertools
import json
import os
import socket
import threading
from collections.abc import Iterator
from pathlib import Path

from ..errors import KioskError
from . import protocol as P
from .live import decode_silhouette

__all__ = ["CaptureClient", "ServiceError", "ServiceUnavailable", "Subscription",
           "decode_silhouette"]

DEFAULT_TIMEOUT_S = 10.0


class ServiceUnavailable(KioskError):
    pass


class ServiceError(KioskError):
    """The service refused a request; `code` is the protocol's error code."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code
        self.exit_code = 2 if code in (P.BAD_ARGS, P.BAD_REQUEST, P.UNKNOWN_COMMAND,
                                       P.NO_SUCH_TAKE) else 1


def _connect(path: Path, timeout: float) -> socket.socket:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM | socket.SOCK_CLOEXEC)
    sock.settimeout(timeout)
    try:
        sock.connect(os.fspath(path))
    except FileNotFoundError:
        sock.close()
        raise ServiceUnavailable("no capture service is running here (the socket does not "
                                 "exist)", path, hint="start one with `kiosk-mocap serve`, or "
                                                      "give its --socket") from None
    except ConnectionRefusedError:
        sock.close()
        raise ServiceUnavailable("no capture service answers on this socket (it stopped)",
                                 path, hint="start it again with `kiosk-mocap serve`") from None
    except PermissionError:
        sock.close()
        raise ServiceUnavailable("no permission to connect to the capture service", path,
                                 hint="ask to be added to the service's group") from None
    except OSError as exc:
        sock.close()
        raise ServiceUnavailable(f"cannot connect to the capture service: {exc.strerror or exc}",
                                 path) from None
    return sock


class _LineReader:
    def __init__(self, sock: socket.socket, path: Path):
        self.sock = sock
        self.path = path
        self.buffer = bytearray()

    def read(self) -> dict:
        while True:
            end = self.buffer.find(b"\n")
            if end >= 0:
                line = bytes(self.buffer[:end])
                del self.buffer[:end + 1]
                try:
                    return json.loads(line)
                except ValueError:
                    raise ServiceUnavailable("the service sent a line that is not JSON",
                                             self.path) from None
            try:
                chunk = self.sock.recv(65536)
            except socket.timeout:
                raise
            except OSError as exc:
                raise ServiceUnavailable(f"lost the connection to the capture service: "
                                         f"{exc.strerror or exc}", self.path) from None
            if not chunk:
                raise ServiceUnavailable("the capture service closed the connection", self.path,
                                         hint="it may have stopped; `kiosk-mocap ctl status`")
            self.buffer += chunk


def _check_refusal(message: dict, path: Path) -> None:
    """A reply without an id that is an error: the service refused the connection itself."""
    if message.get("id") is None and message.get("ok") is False:
        err = message.get("error") or {}
        if err.get("code") == P.FORBIDDEN:
            raise ServiceUnavailable(err.get("message", "refused"), path,
                                     hint="ask to be added to the service's group")
        raise ServiceError(err.get("code", P.INTERNAL), err.get("message", "refused"))


class CaptureClient:
    def __init__(self, socket_path: str | os.PathLike, timeout_s: float = DEFAULT_TIMEOUT_S):
        self.path = Path(socket_path)
        self.timeout_s = timeout_s
        self._sock: socket.socket | None = None
        self._reader: _LineReader | None = None
        self._lock = threading.Lock()
        self._ids = itertools.count(1)

    def connect(self) -> "CaptureClient":
        with self._lock:
            if self._sock is None:
                self._sock = _connect(self.path, self.timeout_s)
                self._reader = _LineReader(self._sock, self.path)
        return self

    def close(self) -> None:
        with self._lock:
            if self._sock is not None:
                self._sock.close()
                self._sock = self._reader = None

    def __enter__(self) -> "CaptureClient":
        return self.connect()

    def __exit__(self, *exc) -> None:
        self.close()

    def request(self, cmd: str, **args) -> dict:
        """Send one request and wait for its reply's data; ServiceError when refused."""
        self.connect()
        with self._lock:
            rid = next(self._ids)
            try:
                self._send(P.request_line(rid, cmd, {k: v for k, v in args.items()
                                                     if v is not None}))
                while True:
                    message = self._reader.read()
                    if message.get("id") == rid:
                        break
                    _check_refusal(message, self.path)      # events are not ours to read here
            except socket.timeout:
                self._drop()
                raise ServiceUnavailable(f"the capture service did not answer {cmd} within "
                                         f"{self.timeout_s:g} s", self.path) from None
            except (ServiceUnavailable, OSError) as exc:
                self._drop()
                if isinstance(exc, ServiceUnavailable):
                    raise
                raise ServiceUnavailable(f"lost the connection to the capture service: {exc}",
                                         self.path) from None
        if not message.get("ok"):
            err = message.get("error") or {}
            raise ServiceError(err.get("code", P.INTERNAL), err.get("message", "refused"))
        return message.get("data") or {}

    def _send(self, line: bytes) -> None:
        try:
            self._sock.sendall(line)
        except OSError:
            # The service may have refused us and hung up: its reason is worth more than EPIPE.
            self._sock.settimeout(1.0)
            try:
                _check_refusal(self._reader.read(), self.path)
            except (OSError, ServiceUnavailable, ValueError):
                pass
            raise

    def _drop(self) -> None:
        if self._sock is not None:
            self._sock.close()
        self._sock = self._reader = None

    # -- the commands ------------------------------------------------------------------------
    def status(self) -> dict:
        return self.request("status")

    def record(self, countdown_s: float | None = None, duration_s: float | None = None) -> dict:
        return self.request("record", countdown_s=countdown_s, duration_s=duration_s)

    def stop(self) -> dict:
        return self.request("stop")

    def cancel(self) -> dict:
        return self.request("cancel")

    def auto(self, on: bool) -> dict:
        return self.request("auto", on=bool(on))

    def takes(self) -> list[dict]:
        return self.request("takes")["takes"]

    def delete(self, take_id: str) -> dict:
        return self.request("delete", id=take_id)

    def tilt(self, degrees: float) -> dict:
        return self.request("tilt", degrees=degrees)

    def subscribe(self, hz: float = 15.0) -> "Subscription":
        """Live events on a connection of their own (this client's stays free for requests)."""
        return Subscription(self.path, hz, self.timeout_s)


class Subscription:
    """State and take events as they come. Iterate, or call `next(timeout_s)`."""

    def __init__(self, path: Path, hz: float, timeout_s: float):
        self.path = path
        self._sock = _connect(path, timeout_s)
        self._reader = _LineReader(self._sock, path)
        self._sock.sendall(P.request_line(0, "subscribe", {"hz": hz}))
        while True:
            message = self._reader.read()
            _check_refusal(message, path)
            if message.get("id") == 0:
                break
        if not message.get("ok"):
            err = message.get("error") or {}
            self.close()
            raise ServiceError(err.get("code", P.INTERNAL), err.get("message", "refused"))
        self.hz = message["data"]["hz"]

    def next(self, timeout_s: float | None = None) -> dict | None:
        """The next event, or None when none came within `timeout_s`."""
        self._sock.settimeout(timeout_s)
        try:
            while True:
                message = self._reader.read()
                if "event" in message:
                    return message
        except socket.timeout:
            return None

    def __iter__(self) -> Iterator[dict]:
        while True:
            yield self.next(None)

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> "Subscription":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
