"""The capture service: the long-running recorder that owns the sensor, turns people into
takes and is driven over a local socket (docs/capture.md).

- `take`: one fixed-length take from an opened Kinect (the demo's and the tests' loop);
- `service`: the service itself (sensor thread, states, recording, auto mode);
- `server`, `protocol`: the control socket and its JSON-lines protocol;
- `client`: the one client library (ctl, the terminal app and doctor use it);
- `live`, `auto`: pure functions for the viewers' frame and the auto-mode decisions;
- `spool`, `recording`, `recovery`: the take folder, a take being written so that it survives
  crashes, and the repair of cut takes on start.

Nothing is imported here up front: a client (`ctl`) should not pay for loading the tracker.
"""

from __future__ import annotations

_TAKE_NAMES = ("FRAME_TIMEOUT_S", "capture_take", "sensor_meta")
__all__ = list(_TAKE_NAMES)


def __getattr__(name: str):
    if name in _TAKE_NAMES:
        from . import take
        return getattr(take, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
