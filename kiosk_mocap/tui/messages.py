"""What the link's worker thread tells the app (posting a message is thread-safe)."""

from __future__ import annotations

from dataclasses import dataclass

from textual.message import Message


@dataclass
class LinkUp(Message):
    """Connected (again) to the service; `status` is its status reply."""

    status: dict


@dataclass
class LinkDown(Message):
    """Not connected: why, and in how many seconds the next try is."""

    reason: str
    retry_in_s: float


@dataclass
class StateArrived(Message):
    """A new state event is waiting in `Link.take_state()` (only the newest is kept)."""


@dataclass
class TakeEvent(Message):
    """A take was finished, discarded or recovered (the service's `take` event)."""

    event: dict


@dataclass
class TakesArrived(Message):
    """The `takes` reply: the take list with their jobs."""

    takes: list


@dataclass
class CommandDone(Message):
    cmd: str
    data: dict


@dataclass
class CommandFailed(Message):
    cmd: str
    code: str
    message: str
