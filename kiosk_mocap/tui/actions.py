"""What the p, i and c keys do beyond the screen: read takes for playing, join them, queue jobs.

Takes are read with the format's own reader and joined with `motion.transition.join_takes`,
as `kiosk-mocap interpolate` does; jobs go through `kiosk_mocap.jobs`, the queue's API.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

from ..errors import KioskError
from ..formats.kinect_xml import read_take
from ..motion.transition import join_takes
from ..skeleton import Take

log = logging.getLogger("kiosk_mocap.tui")


class CannotPlay(Exception):
    """A take that cannot be played, with the reason in words."""


def take_path(spool: Path | None, row) -> Path:
    path = Path(row.path)
    if path.is_absolute():
        return path
    if spool is None:
        raise CannotPlay(f"play: the spool folder of {row.id} is unknown (give --spool DIR)")
    return spool / path


def load_for_playback(spool: Path | None, rows: list, join: bool) -> tuple[str, Take]:
    """(name, take) to play: one take, or the selected takes joined with transitions."""
    try:
        takes = [read_take(take_path(spool, row)) for row in rows]
        if not join:
            return rows[0].id, takes[0]
        names = [row.id for row in rows]
        return " + ".join(names), join_takes(takes, names).take
    except KioskError as exc:
        raise CannotPlay(f"play: {exc}") from None
    except OSError as exc:
        raise CannotPlay(f"play: cannot read {exc.filename or ''}: {os.strerror(exc.errno or 0)}") from None


class CannotQueue(Exception):
    """Jobs that could not be queued, with the reason in words."""


def queue_jobs(config, spool: Path | None, kind: str, rows: list) -> list[tuple[str, str]]:
    """Queue `kind` for the takes of `rows`: "convert" one job a take, "interpolate" one job
    joining them all. (job id, its state now) for each: "queued", or "running"/"done" when the
    same job was there already (the queue runs a job once). CannotQueue says why not."""
    try:
        from ..jobs import Jobs
        from ..jobs.plan import plan, submit
    except ImportError:
        raise CannotQueue(f"{kind}: the job queue is not part of this installation") from None
    if spool is None:
        raise CannotQueue(f"{kind}: the spool folder is unknown (give --spool DIR)")
    try:
        paths = [take_path(spool, row) for row in rows]
        with Jobs.open(config, spool) as jobs:
            refs = [jobs.spool.ref(path) for path in paths]
            groups = [[ref] for ref in refs] if kind == "convert" else [refs]
            queued = [submit(jobs, plan(jobs, kind, group)) for group in groups]
            return [(job, (jobs.queue.get(job) or {}).get("state", "queued")) for job in queued]
    except CannotPlay as exc:
        raise CannotQueue(str(exc).replace("play:", f"{kind}:", 1)) from None
    except KioskError as exc:
        raise CannotQueue(f"{kind}: {exc}") from None


def workers_running(config, spool: Path | None) -> int | None:
    """How many job workers are running for this queue (their heartbeats are fresh); None when
    the queue cannot tell (not installed here, the spool unknown, the queue unreadable)."""
    try:
        from ..jobs import worker_heartbeats
    except ImportError:
        return None
    if spool is None:
        return None
    try:
        return sum(1 for beat in worker_heartbeats(config, spool) if beat["alive"])
    except (KioskError, OSError) as exc:
        log.info("the job queue did not say which workers run: %s", exc)
        return None
