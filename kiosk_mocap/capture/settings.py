"""The capture service's settings: the config file's [capture], [socket] and [tracker] keys,
with the same defaults when there is no config (docs/capture.md lists them)."""

from __future__ import annotations

from dataclasses import dataclass, fields


@dataclass(frozen=True)
class CaptureSettings:
    countdown_s: float = 3.0
    auto: bool = False
    auto_hold_s: float = 1.0
    auto_min_distance_m: float = 1.2
    auto_max_distance_m: float = 3.5
    min_take_s: float = 2.0
    max_take_s: float = 120.0
    free_space_floor_mb: float = 200
    tracker_budget_ms: float = 12.0
    smoothing: str = "default"
    socket_group: str = "kiosk-mocap"

    @property
    def free_space_floor_bytes(self) -> int:
        return int(self.free_space_floor_mb * (1 << 20))

    @classmethod
    def from_config(cls, config, **overrides) -> "CaptureSettings":
        """From a `config.Config` (or None: the defaults), then `overrides` (None = keep)."""
        values = {}
        capture = getattr(config, "capture", None)
        for f in fields(cls):
            if capture is not None and hasattr(capture, f.name):
                values[f.name] = getattr(capture, f.name)
        tracker = getattr(config, "tracker", None)
        if tracker is not None and hasattr(tracker, "smoothing"):
            values["smoothing"] = tracker.smoothing
        socket = getattr(config, "socket", None)
        if socket is not None and hasattr(socket, "group"):
            values["socket_group"] = socket.group
        values.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**values)
