"""The take list and deletion, as the control socket serves them (`takes`, `delete`), with each
take's jobs from the job queue when it is installed (issue 19)."""

from __future__ import annotations

import logging
from pathlib import Path

from ..errors import KioskError
from . import protocol as P
from .spool import Spool, describe_take

log = logging.getLogger("kiosk_mocap.capture")


def list_takes(spool: Spool, recording: str | None, config=None) -> list[dict]:
    """Every take, the joined ones each after the first take it joins; `recording`: the id of
    the take being recorded."""
    rows = [describe_take(spool, t) for t in spool.all_takes(joined=True)]
    jobs = _jobs_for_takes(config, spool.root)
    for row in rows:
        if row["id"] == recording:
            row["status"] = "recording"
        row["jobs"] = jobs.get(row["id"], {})
    return rows


def delete_take(spool: Spool, take_id: str, recording: str | None) -> dict:
    try:
        take = spool.find(take_id)
    except KioskError as exc:
        raise P.ProtocolError(P.BAD_ARGS, exc.message) from None
    if take_id == recording:
        raise P.ProtocolError(P.TAKE_IN_USE, f"{take_id} is being recorded; stop or cancel it "
                                             "first")
    if take is None:
        raise P.ProtocolError(P.NO_SUCH_TAKE, f"there is no take {take_id} in {spool.takes}")
    spool.delete(take)
    log.info("take %s deleted (%s)", take_id, spool.relative(take.xml))
    return {"id": take_id, "path": spool.relative(take.xml)}


def _jobs_for_takes(config, spool: Path) -> dict:
    try:
        from ..jobs import jobs_for_takes
    except ImportError:
        return {}
    try:
        return jobs_for_takes(config, spool)
    except Exception as exc:             # the list still comes, without the jobs
        log.warning("the job queue did not answer: %s", exc)
        return {}
