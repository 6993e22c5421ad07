"""What the app knows of the service: its live state and its takes, parsed from the socket's
JSON (protocol v1, docs/capture.md) into plain values the widgets draw.

Parsing is strict about shapes and lenient about absence: a field the service leaves out is
None, a field with the wrong shape makes the whole event ValueError (the link drops it and
says so) rather than a half-drawn screen.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..skeleton import JOINT_COUNT

STATES = ("waiting", "ready", "countdown", "recording", "stopping", "sensor-lost", "error")


@dataclass(frozen=True)
class LiveState:
    """One `state` event."""

    state: str
    message: str = ""
    seq: int = 0
    t: float = 0.0
    countdown_s: float | None = None
    take_id: str | None = None
    take_elapsed_s: float | None = None
    take_frames: int | None = None
    fps: float | None = None
    dropped_frames: int = 0
    auto: bool = False
    free_bytes: int | None = None
    person_lost: bool = False
    person_switched: bool = False
    person_id: int | None = None
    joints_px: np.ndarray | None = None     # (20, 2) column, row on the silhouette grid
    joint_states: np.ndarray | None = None  # (20,) TrackingState values
    counts: dict = field(default_factory=dict)
    silhouette: np.ndarray | None = None    # (h, w) bool


@dataclass(frozen=True)
class TakeRow:
    """One take of the `takes` reply."""

    id: str
    date: str
    path: str
    frames: int
    duration_s: float
    tracked_share: float | None
    size_bytes: int
    status: str
    jobs: dict[str, str]


def _array(value, shape: tuple[int, ...], dtype, name: str) -> np.ndarray | None:
    if value is None:
        return None
    array = np.asarray(value, dtype=dtype)
    if array.shape != shape:
        raise ValueError(f"{name} has shape {array.shape}, not {shape}")
    return array


def parse_state(event: dict, decode_silhouette) -> LiveState:
    """A `state` event -> LiveState. `decode_silhouette(obj) -> (h, w) bool` is the capture
    client's. ValueError when the event is malformed."""
    if not isinstance(event, dict) or event.get("event") != "state":
        raise ValueError("not a state event")
    state = event.get("state")
    if state not in STATES:
        raise ValueError(f"unknown state {state!r}")
    take = event.get("take") or {}
    person = event.get("person") or {}
    counts = event.get("counts") or {}
    if not isinstance(take, dict) or not isinstance(person, dict) or not isinstance(counts, dict):
        raise ValueError("take, person and counts must be objects")
    joints_px = _array(event.get("joints_px"), (JOINT_COUNT, 2), np.float64, "joints_px")
    joint_states = _array(event.get("states"), (JOINT_COUNT,), np.uint8, "states")
    silhouette = event.get("silhouette")
    try:
        return LiveState(
            state=state, message=str(event.get("message") or ""), seq=int(event.get("seq", 0)),
            t=float(event.get("t", 0.0)),
            countdown_s=None if event.get("countdown_s") is None else float(event["countdown_s"]),
            take_id=None if take.get("id") is None else str(take["id"]),
            take_elapsed_s=None if take.get("elapsed_s") is None else float(take["elapsed_s"]),
            take_frames=None if take.get("frames") is None else int(take["frames"]),
            fps=None if event.get("fps") is None else float(event["fps"]),
            dropped_frames=int(event.get("dropped_frames") or 0), auto=bool(event.get("auto")),
            free_bytes=None if event.get("free_bytes") is None else int(event["free_bytes"]),
            person_lost=bool(person.get("lost")), person_switched=bool(person.get("switched")),
            person_id=None if person.get("id") is None else int(person["id"]),
            joints_px=joints_px, joint_states=joint_states,
            counts={k: int(v) for k, v in counts.items()},
            silhouette=None if silhouette is None else decode_silhouette(silhouette))
    except (TypeError, KeyError) as exc:
        raise ValueError(f"malformed state event: {exc}") from None


def parse_takes(data: dict) -> list[TakeRow]:
    """The `takes` reply's data -> rows, newest first. ValueError when it is malformed."""
    try:
        rows = [TakeRow(id=str(t["id"]), date=str(t.get("date") or ""), path=str(t["path"]),
                        frames=int(t.get("frames") or 0),
                        duration_s=float(t.get("duration_s") or 0.0),
                        tracked_share=None if t.get("tracked_share") is None else float(t["tracked_share"]),
                        size_bytes=int(t.get("size_bytes") or 0), status=str(t.get("status") or ""),
                        jobs={str(k): str(v) for k, v in (t.get("jobs") or {}).items()})
                for t in data["takes"]]
    except (TypeError, KeyError, AttributeError) as exc:
        raise ValueError(f"malformed takes reply: {exc}") from None
    return sorted(rows, key=lambda row: (row.date, row.id), reverse=True)


def human_bytes(count: int | None) -> str:
    if count is None:
        return "?"
    value = float(count)
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if value < 1000 or unit == "TB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1000
    return f"{value:.1f} TB"
