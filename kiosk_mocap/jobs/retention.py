"""What the job machinery keeps, and for how long (`[jobs] keep_days`, default 30).

Pruned once they are older than that:
- a stored result (`outputs/.results/<fingerprint>/<key>/`) that its take's published folder does
  not hold: the results of a take's older versions, of settings since changed, of deleted takes;
- a finished job's ledger record (done, failed, cancelled, superseded), except the newest of
  its kind for a take that still exists: that one says what happened to the take (and keeps a
  job that failed on bad input, or was cancelled, from being queued again by the reconciler);
- a worker's heartbeat when the worker is gone.
A running job's heartbeat is removed when the job is not running. Nothing younger than an hour
is touched, whatever `keep_days` says: a result stored a moment ago is about to be published.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from .plan import Jobs
from .publish import RESULT_RECORD, RESULTS, published_keys
from .queue import beat_is_stale

GRACE_S = 3600.0
DAY_S = 86400.0


@dataclass
class Pruned:
    results: list[str] = field(default_factory=list)     # result folders, relative to outputs/
    freed_bytes: int = 0                                  # files no published folder links
    records: list[str] = field(default_factory=list)     # job ids
    beats: int = 0

    def __bool__(self) -> bool:
        return bool(self.results or self.records or self.beats)

    def summary(self) -> str:
        return (f"{len(self.results)} stored result{'s' if len(self.results) != 1 else ''} "
                f"({self.freed_bytes / 1e6:.1f} MB freed), {len(self.records)} job record"
                f"{'s' if len(self.records) != 1 else ''}, {self.beats} heartbeat"
                f"{'s' if self.beats != 1 else ''}")


def prune(jobs: Jobs, keep_days: float | None = None, now: float | None = None) -> Pruned:
    keep_s = (jobs.config.jobs.keep_days if keep_days is None else keep_days) * DAY_S
    before = (now or time.time()) - max(keep_s, GRACE_S)
    done = Pruned()
    _prune_results(jobs.spool.outputs, before, done)
    _prune_ledger(jobs, before, done)
    return done


def _prune_results(outputs: Path, before: float, done: Pruned) -> None:
    root = outputs / RESULTS
    if not root.is_dir():
        return
    for by_take in sorted(root.iterdir()):
        if by_take.name.startswith(".") or not by_take.is_dir():
            continue
        for result in sorted(by_take.iterdir()):
            if result.name.startswith("."):
                continue        # being built (the reconciler's sweep removes those of the dead)
            try:
                stamp = (result / RESULT_RECORD).stat().st_mtime
                record = json.loads((result / RESULT_RECORD).read_text(encoding="utf-8"))
            except (OSError, ValueError):
                record, stamp = None, _mtime(result)
            if stamp is None or stamp > before or record is not None and _published(outputs, by_take.name, record):
                continue
            done.freed_bytes += _unshared_bytes(result)
            shutil.rmtree(result, ignore_errors=True)
            done.results.append(result.relative_to(outputs).as_posix())
        try:
            by_take.rmdir()     # the take's last result went
        except OSError:
            pass


def _published(outputs: Path, fingerprint: str, record: dict) -> bool:
    take = PurePosixPath(record.get("take", ""))
    if len(take.parts) != 3:
        return False
    return record.get("key") in published_keys(outputs / take.parts[1] / take.stem, fingerprint)


def _mtime(path: Path) -> float | None:
    try:
        return path.stat().st_mtime
    except OSError:
        return None


def _unshared_bytes(folder: Path) -> int:
    """Bytes removing the folder frees: its files that no published folder links to."""
    total = 0
    for path in folder.iterdir():
        try:
            st = path.stat()
        except OSError:
            continue
        if st.st_nlink == 1:
            total += st.st_size
    return total


def _prune_ledger(jobs: Jobs, before: float, done: Pruned) -> None:
    records = jobs.queue.records()
    newest: dict[tuple[str, str], dict] = {}
    for record in records:      # oldest first: the last one seen of a take and kind is the newest
        newest[(record["take"]["rel"], record["kind"])] = record
    for record in records:
        if record["state"] in ("queued", "running"):
            continue
        if (record.get("finished_at") or record.get("updated_at") or 0) > before:
            continue
        if newest[(record["take"]["rel"], record["kind"])] is record and _take_exists(jobs, record):
            continue
        jobs.queue.delete(record["id"])
        done.records.append(record["id"])
    running = {r["id"] for r in records if r["state"] == "running"}
    for job_id in jobs.queue.job_beats():
        if job_id not in running:
            jobs.queue.forget_job_beat(job_id)
            done.beats += 1
    for worker in jobs.queue.workers():
        if worker["at"] < before and beat_is_stale(worker):
            jobs.queue.forget_worker(worker["name"])
            done.beats += 1


def _take_exists(jobs: Jobs, record: dict) -> bool:
    if not jobs.spool.takes.is_dir():
        return True     # not this queue's spool (a wrong --spool): its takes cannot be told gone
    try:
        return jobs.spool.path(record["take"]["rel"]).is_file()
    except Exception:
        return False
