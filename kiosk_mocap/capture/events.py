"""The state event every viewer is sent (docs/capture.md, "Events"), built from the service's
state and the tracked frame."""

from __future__ import annotations

import numpy as np

from ..sensor.depth import DepthIntrinsics
from ..skeleton import TrackingState
from . import protocol as P
from .live import downsample_mask, encode_silhouette, project_joints


def state_event(seq: int, now: float, state: str, message: str, countdown_s: float | None,
                take: dict | None, fps: float, dropped: int, auto: bool,
                free_bytes: int) -> dict:
    """The event without a person in it."""
    return {
        "v": P.VERSION, "event": "state", "seq": seq, "t": round(now, 3),
        "state": state, "message": message,
        "countdown_s": None if countdown_s is None else round(countdown_s, 2),
        "take": take, "fps": round(fps, 1), "dropped_frames": dropped,
        "auto": auto, "free_bytes": free_bytes,
        "person": None, "joints": None, "joints_px": None, "states": None,
        "counts": {"tracked": 0, "inferred": 0, "not_tracked": 20}, "silhouette": None,
    }


def take_event(spool, rec, status: str, reason: str) -> dict:
    """A take finished, discarded or failed (`rec`, a `recording.Recording`, in `spool`)."""
    return {"v": P.VERSION, "event": "take", "id": rec.files.id,
            "path": spool.relative(rec.files.xml), "status": status,
            "reason": reason, "frames": rec.frames,
            "duration_s": round(rec.duration_s, 3)}


def describe_person(event: dict, tracked, flags: dict, intrinsics: DepthIntrinsics,
                    picture: bool = True) -> None:
    """Add the tracked frame to `event`: counts and the person always; with `picture`, the
    silhouette, the joints and their states. flags: "lost"/"switched", whether either happened
    lately."""
    states = tracked.states
    event["counts"] = {"tracked": int((states == TrackingState.TRACKED).sum()),
                       "inferred": int((states == TrackingState.INFERRED).sum()),
                       "not_tracked": int((states == TrackingState.NOT_TRACKED).sum())}
    if tracked.tracked or flags["lost"]:
        event["person"] = {"lost": tracked.tracked == 0, "switched": flags["switched"],
                           "id": tracked.tracked}
    if picture and tracked.tracked:
        event["silhouette"] = encode_silhouette(downsample_mask(
            tracked.players == tracked.tracked))
        event["joints"] = _rounded(tracked.smoothed, 3)
        event["joints_px"] = _rounded(project_joints(tracked.smoothed, intrinsics), 1)
        event["states"] = states.tolist()


def _rounded(values: np.ndarray, digits: int) -> list:
    """Nested lists with nan as None (JSON has no NaN)."""
    out = np.round(values, digits).tolist()
    return [[None if v != v else v for v in row] for row in out]
