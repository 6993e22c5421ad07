"""What the p, i and c keys do beyond the screen: read takes for playing, join them, queue jobs.

Takes are read with the format's own reader and joined with `motion.transition.join_takes`,
as `kiosk-mocap interpolate` does; jobs go through `kiosk_mocap.jobs`, the queue's API.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import KioskError
from ..formats.kinect_xml import read_take
from ..motion.transition import join_takes
from ..skeleton import Take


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


def queue_jobs(config, spool: Path | None, kind: str, rows: list) -> list[str]:
    """Queue `kind` jobs for the takes of `rows`: "convert" queues what the config converts a
    finished take into (as the service does), "interpolate" one job joining them all. The
    job ids; CannotQueue says why not."""
    try:
        from ..jobs import Jobs, take_finished
        from ..jobs.plan import plan, submit
    except ImportError:
        raise CannotQueue(f"{kind}: the job queue is not part of this installation") from None
    if spool is None:
        raise CannotQueue(f"{kind}: the spool folder is unknown (give --spool DIR)")
    try:
        paths = [take_path(spool, row) for row in rows]
        if kind == "convert":
            return [job for path in paths for job in take_finished(config, spool, path)]
        jobs = Jobs.open(config, spool)
        return [submit(jobs, plan(jobs, kind, [jobs.spool.ref(path) for path in paths]))]
    except CannotPlay as exc:
        raise CannotQueue(str(exc).replace("play:", f"{kind}:", 1)) from None
    except KioskError as exc:
        raise CannotQueue(f"{kind}: {exc}") from None
