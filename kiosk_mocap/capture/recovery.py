"""Takes cut off by a killed service, closed on the next start.

A take whose sidecar still says "recording" when the service starts (it holds the spool's
lock, so no other service is writing it) lost its recorder: `repair_take` keeps every whole
frame, and the sidecar is marked recovered so that viewers, the take list and the job queue
can tell. A take with no whole frame at all is nothing to keep and is removed.
"""

from __future__ import annotations

import logging

from ..errors import InputError
from ..formats import sidecar as _sidecar
from ..formats.kinect_xml import read_take, repair_take
from ..skeleton import TrackingState
from .spool import Spool, TakeFiles

log = logging.getLogger("kiosk_mocap.capture")

RECOVERED_END = "the service stopped without closing the take (recovered on restart)"


def _needs_repair(take: TakeFiles) -> bool:
    try:
        record = _sidecar.read_sidecar(take.xml)
    except InputError:
        return True
    return record is None or record["status"] == "recording"


def recover_takes(spool: Spool) -> list[dict]:
    """Repair every cut take; the take events to hand on (status recovered or discarded)."""
    events = []
    for take in spool.all_takes():
        if not _needs_repair(take):
            continue
        rel = spool.relative(take.xml)
        try:
            report = repair_take(take.xml)
        except InputError as exc:
            if "no complete frame" in exc.message or "no frames" in exc.message:
                spool.delete(take)
                events.append(_event(take, rel, "discarded", 0, 0.0,
                                     "cut before its first frame was written; removed"))
                continue
            log.error("take %s could not be repaired and was left as it is: %s", take.id, exc)
            continue
        record = _sidecar.read_sidecar(take.xml)
        states = read_take(take.xml).states
        record["meta"].setdefault("capture", {"id": take.id})
        record["meta"]["capture"].update(
            recovered=True, end=RECOVERED_END,
            tracked_share=round(float((states == TrackingState.TRACKED).mean()), 4))
        _sidecar.write_sidecar(take.xml, record)
        events.append(_event(take, rel, "recovered", report.frames_kept,
                             record["duration_s"],
                             f"{RECOVERED_END}: {report.frames_kept} frames kept, "
                             f"{report.bytes_removed} bytes after the last whole frame dropped"))
    return events


def _event(take: TakeFiles, rel: str, status: str, frames: int, duration: float,
           reason: str) -> dict:
    return {"v": 1, "event": "take", "id": take.id, "path": rel, "status": status,
            "reason": reason, "frames": frames, "duration_s": round(duration, 3)}
