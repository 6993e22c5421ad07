"""systemd's notify protocol (sd_notify(3)): READY=1, STATUS=..., WATCHDOG=1, STOPPING=1.

A datagram to the socket named by $NOTIFY_SOCKET ('@' for the abstract namespace); nothing
at all when it is unset, so the service runs the same by hand. The watchdog is pinged from
the capture loop as frames arrive, so a hung sensor stream stops the pings and systemd
restarts the service (WatchdogSec=).
"""

from __future__ import annotations

import os
import socket
import time


def sd_notify(state: str) -> bool:
    """Send `state` to systemd; False when not run under it (or it is not listening)."""
    address = os.environ.get("NOTIFY_SOCKET", "")
    if not address:
        return False
    if address.startswith("@"):
        address = "\0" + address[1:]
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC) as sock:
            sock.connect(address)
            sock.sendall(state.encode("utf-8"))
        return True
    except OSError:
        return False


class Watchdog:
    """WATCHDOG=1 at most every half of $WATCHDOG_USEC; a no-op when systemd set no watchdog."""

    def __init__(self) -> None:
        usec = os.environ.get("WATCHDOG_USEC", "")
        pid = os.environ.get("WATCHDOG_PID", "")
        mine = not pid or pid == str(os.getpid())
        self.interval_s = int(usec) / 2e6 if usec.isdigit() and int(usec) > 0 and mine else None
        self._last = 0.0

    def ping(self) -> None:
        if self.interval_s is None:
            return
        now = time.monotonic()
        if now - self._last >= self.interval_s:
            self._last = now
            sd_notify("WATCHDOG=1")
