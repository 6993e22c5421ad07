"""Running one job: check the ledger, build the result once, publish it, record how it went.

Bad input (an InputError: the message the command would print) fails the job at once; anything
else (a full disk, a lost mount) is tried again later, MAX_ATTEMPTS times in all, then fails.
Running a job twice is harmless: the result is stored under the job's key by the first run to
finish, and publishing the same results again changes nothing.
"""

from __future__ import annotations

import logging
import os
import shutil
import threading
import time

from ..errors import InputError, KioskError
from .kinds import KINDS
from .plan import Jobs, new_take_jobs, plan, submit
from .durable import fsync_path
from .publish import build_and_publish, hidden_name, withdraw
from .queue import BEAT_S, Worker
from .spool import TakeRef, fingerprint

log = logging.getLogger("kiosk_mocap.jobs")

MAX_ATTEMPTS = 3
RETRY_DELAY_S = 30.0


def run_job(jobs: Jobs, job_id: str, worker: Worker | None = None) -> dict | None:
    """Run the job if the ledger says it should run; its record afterwards (None if unknown)."""
    worker = worker or Worker.me()
    record = jobs.queue.get(job_id)
    if record is None:
        log.warning("job %s is not in the ledger; ignored", job_id)
        return None
    if record["state"] in ("done", "cancelled", "superseded") or \
            record["state"] == "failed" and record.get("input_error"):
        return record
    # The record names its runner, so it is its first heartbeat: one ledger write, not two.
    record.update(state="running", worker=worker.name, attempts=record.get("attempts", 0) + 1,
                  started_at=time.time(), build_s=None, runner=worker.beat())
    jobs.queue.save(record)
    log.info("job %s started (attempt %d)", job_id, record["attempts"])
    stop = threading.Event()
    beating = threading.Thread(target=_beat, args=(jobs, job_id, worker, stop), daemon=True)
    beating.start()
    try:
        outcome = _execute(jobs, record)
    except _Cancelled:
        outcome = "cancelled"
    except InputError as exc:
        return _finish(jobs, record, "failed", str(exc), input_error=True)
    except (KioskError, OSError) as exc:
        return _failed_for_now(jobs, record, str(exc))
    except Exception as exc:    # a bug: record it, and do not retry it forever
        log.exception("job %s: internal error", job_id)
        return _failed_for_now(jobs, record, f"internal error: {type(exc).__name__}: {exc}")
    finally:
        stop.set()
        beating.join()
        if beating.beats:
            jobs.queue.forget_job_beat(job_id)
    return _finish(jobs, record, outcome)


class _Cancelled(Exception):
    """The job was cancelled while it ran: nothing of it is published."""


def _beat(jobs: Jobs, job_id: str, worker: Worker, stop: threading.Event) -> None:
    me = threading.current_thread()
    me.beats = 0
    while not stop.wait(BEAT_S):
        try:
            jobs.queue.beat_job(job_id, worker)
            me.beats += 1
        except Exception:   # a missed beat is retried next time; the job goes on
            log.warning("job %s: could not write its heartbeat", job_id)


def _execute(jobs: Jobs, record: dict) -> str:
    chosen = KINDS[record["kind"]]
    paths = [jobs.spool.path(rel) for rel in record["takes"]]
    for path in paths:
        if not path.is_file():
            raise InputError("the take is gone from the spool", path,
                             hint="it was deleted or moved after the job was queued")
    # The hashes the job was planned with, trusted for a take file not touched since.
    seen = record.get("seen") or [None] * len(paths)
    now = [fingerprint(p, s).value for p, s in zip(paths, seen)]
    if now != record["fingerprints"]:
        # The take changed after this job was queued: its new version gets a job of its own.
        refs = [jobs.spool.ref(p) for p in paths]
        submit(jobs, plan(jobs, record["kind"], refs, _hand_options(record)))
        return "superseded"
    out = TakeRef(record["take"]["rel"], record["take"]["id"], record["take"]["date"])
    if chosen.many_takes:
        _make_take(jobs, record, paths, out)
        return "done"

    def build(folder):
        started = time.perf_counter()
        chosen.build(paths, out.id, record["settings"], folder)
        record["build_s"] = round(time.perf_counter() - started, 4)

    def current():
        if _cancelled(jobs, record):
            raise _Cancelled
        return fingerprint(paths[0], seen[0]).value

    meta = {k: record[k] for k in ("kind", "kind_version", "key", "settings")}
    if not build_and_publish(jobs.spool.outputs, out, fingerprint(paths[0], seen[0]), record["key"],
                             {**meta, "take": out.rel, "job": record["id"]}, build, current):
        return "superseded"
    if not paths[0].exists():
        # Deleted while this was published: whoever deleted it may have removed the outputs
        # before this swap put them back, so they go again.
        withdraw(jobs.spool.outputs, out, set(record["fingerprints"]))
        return "cancelled"
    return "done"


def _hand_options(record: dict) -> dict:
    return {k: v for k, v in record["settings"].items() if k in ("method", "max_gap")}


def _make_take(jobs: Jobs, record: dict, paths, out: TakeRef) -> None:
    """interpolate: build the joined take beside the spool's takes, rename it in, queue its jobs."""
    target = jobs.spool.path(out.rel)
    if not target.is_file():
        staging = target.parent / hidden_name(out.id, "tmp")
        staging.mkdir(parents=True)
        try:
            KINDS[record["kind"]].build(paths, out.id, record["settings"], staging)
            for path in staging.iterdir():
                fsync_path(path)
            # The sidecar first: a take is picked up by its XML, which must find its sidecar.
            os.replace(staging / f"{out.id}.json", target.with_suffix(".json"))
            os.replace(staging / f"{out.id}.xml", target)
            fsync_path(target.parent)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    for job in new_take_jobs(jobs, out):
        submit(jobs, job)


def _cancelled(jobs: Jobs, record: dict) -> bool:
    latest = jobs.queue.get(record["id"])
    return latest is not None and latest["state"] == "cancelled"


def _finish(jobs: Jobs, record: dict, state: str, error: str | None = None,
            input_error: bool = False) -> dict:
    latest = jobs.queue.get(record["id"]) or record
    if latest["state"] == "cancelled" and state != "done":
        state = "cancelled"
    record.update(state=state, error=error, input_error=input_error, finished_at=time.time())
    jobs.queue.save(record)
    if state == "failed":
        log.error("job %s failed: %s", record["id"], error)
    else:
        log.info("job %s %s", record["id"], state)
    return record


def _failed_for_now(jobs: Jobs, record: dict, error: str) -> dict:
    if record["attempts"] >= MAX_ATTEMPTS:
        return _finish(jobs, record, "failed", f"{error} (after {record['attempts']} attempts)")
    delay = RETRY_DELAY_S * 2 ** (record["attempts"] - 1)
    log.warning("job %s: %s; trying again in %.0f s (attempt %d of %d)", record["id"], error, delay,
                record["attempts"], MAX_ATTEMPTS)
    record.update(state="queued", error=error)
    jobs.queue.send(record, delay=delay)
    return record
