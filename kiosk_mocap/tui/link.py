"""The app's connection to the capture service, run in a worker thread, never the UI's.

`Link.run` subscribes to the service's live state and keeps only the newest event: the app is
told one is waiting (`StateArrived`) and takes it when it gets round to it, so a slow terminal
skips frames instead of queueing them. When the service goes away it says so (`LinkDown`) and
tries again with a growing delay (0.5 s to 5 s) until it is back (`LinkUp`). Commands go on a
short connection of their own, from their own worker, so a slow reply never holds up the
live view. All socket talk is the capture client's (`kiosk_mocap.capture.client`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path

from ..capture.client import CaptureClient, ServiceError, ServiceUnavailable, decode_silhouette
from .messages import (CommandDone, CommandFailed, LinkDown, LinkUp, StateArrived, TakeEvent,
                       TakesArrived)
from .model import LiveState, parse_state, parse_takes

RETRY_FIRST_S = 0.5
RETRY_MOST_S = 5.0
CONNECT_TIMEOUT_S = 2.0
COMMAND_TIMEOUT_S = 10.0
WAKE_EVERY_S = 0.5              # the worker looks up from its read this often


class Link:
    def __init__(self, socket_path: str | Path, live_hz: float, post: Callable):
        self.socket_path = Path(socket_path)
        self.live_hz = live_hz
        self.post = post
        self.connected = False
        self.bad_events = 0
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._latest: LiveState | None = None
        self._waiting = False
        self._subscription = None

    # The live state (worker thread) ---------------------------------------------------
    def run(self) -> None:
        """Subscribe, pass events on, reconnect; returns when `close()` is called."""
        delay = RETRY_FIRST_S
        while not self._stop.is_set():
            try:
                with CaptureClient(self.socket_path, timeout_s=CONNECT_TIMEOUT_S) as client:
                    status = client.status()
                    self._subscription = client.subscribe(hz=self.live_hz)
                self.connected = True
                delay = RETRY_FIRST_S
                self.post(LinkUp(status))
                while not self._stop.is_set():
                    event = self._subscription.next(timeout_s=WAKE_EVERY_S)
                    if event is not None:
                        self._dispatch(event)
                break
            except (ServiceUnavailable, ServiceError) as exc:
                reason = exc.message
            except OSError as exc:          # the socket closed under us by close()
                reason = f"{self.socket_path}: {exc.strerror or exc}"
            finally:
                self._close_subscription()
            if self._stop.is_set():
                break
            self.connected = False
            self.post(LinkDown(reason, delay))
            self._stop.wait(delay)
            delay = min(delay * 2, RETRY_MOST_S)

    def _dispatch(self, event: dict) -> None:
        kind = event.get("event") if isinstance(event, dict) else None
        if kind == "state":
            try:
                state = parse_state(event, decode_silhouette)
            except ValueError:
                self.bad_events += 1        # one bad frame; the next one will do
                return
            with self._lock:
                self._latest = state
                if self._waiting:
                    return
                self._waiting = True
            self.post(StateArrived())
        elif kind == "take":
            self.post(TakeEvent(event))

    def take_state(self) -> LiveState | None:
        """The newest state event (UI thread); None when it was taken already."""
        with self._lock:
            state, self._latest, self._waiting = self._latest, None, False
        return state

    def close(self) -> None:
        self._stop.set()
        self._close_subscription()      # wakes the worker out of its read

    def _close_subscription(self) -> None:
        subscription, self._subscription = self._subscription, None
        if subscription is not None:
            subscription.close()

    # Commands (their own worker thread each) --------------------------------------------
    def command(self, cmd: str, args: dict | None = None) -> None:
        try:
            with CaptureClient(self.socket_path, timeout_s=COMMAND_TIMEOUT_S) as client:
                data = client.request(cmd, **(args or {}))
        except ServiceError as exc:
            self.post(CommandFailed(cmd, exc.code, exc.message))
            return
        except ServiceUnavailable as exc:
            self.post(CommandFailed(cmd, "no-service", exc.message))
            return
        if cmd == "takes":
            try:
                self.post(TakesArrived(parse_takes(data)))
            except ValueError as exc:
                self.post(CommandFailed(cmd, "bad-reply", str(exc)))
        else:
            self.post(CommandDone(cmd, data))
