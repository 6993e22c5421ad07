"""Jobs planned from takes: their ids, keys and records, and sending them to the queue once.

A job's key is the SHA-256 of its kind, the kind's version, its settings and the fingerprints of
its takes; its id (`T0042-convert-1a2b3c4d`) ends with the key's first digits. The same take
with the same settings is the same job however often it is enqueued; a changed take or other
settings make another.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from .kinds import KINDS, joined_id, kind
from .publish import published_keys, withdraw
from .queue import JobQueue, beat_is_stale
from .settings import locations, read_config
from .spool import Spool, TakeRef, fingerprint, still_recording

log = logging.getLogger("kiosk_mocap.jobs")


@dataclass
class Jobs:
    """What every part of the job machinery needs: the config, the spool and the queue."""

    config: object
    spool: Spool
    queue: JobQueue

    @classmethod
    def open(cls, config=None, spool=None, config_path=None, flush_commits: bool = True) -> Jobs:
        """`flush_commits` False: the worker's queue (see queue.make_huey)."""
        config = config if config is not None else read_config(config_path)
        where = locations(config, spool)
        return cls(config, Spool(where.spool, where.shared),
                   JobQueue(config.queue.url, where.state, flush_commits))

    def __enter__(self) -> Jobs:
        return self

    def __exit__(self, *exc) -> None:
        self.queue.close()


def plan(jobs: Jobs, kind_name: str, takes: list[TakeRef], options: dict | None = None) -> dict:
    """The ledger record of a job (not yet saved or sent)."""
    chosen = kind(kind_name)
    if chosen.many_takes and len(takes) < 2:
        raise InputError(f"{kind_name} needs two or more takes")
    if not chosen.many_takes and len(takes) != 1:
        raise InputError(f"{kind_name} takes one take a job")
    settings = chosen.settings(jobs.config, options or {})
    fingerprints, seen = [], []
    for take in takes:
        path = jobs.spool.path(take.rel)
        if still_recording(path):
            raise InputError("the take is still being recorded (its sidecar says so)", path,
                             hint="wait until it is finished, or run kiosk-mocap repair on it")
        found = fingerprint(path)
        fingerprints.append(found.value)
        seen.append(found.seen())
    key = hashlib.sha256(json.dumps({"kind": kind_name, "version": chosen.version, "settings": settings,
                                     "takes": fingerprints}, sort_keys=True).encode()).hexdigest()
    if chosen.many_takes:
        out = TakeRef(f"takes/{takes[0].date}/{joined_id([t.id for t in takes], settings['method'])}.xml",
                      joined_id([t.id for t in takes], settings["method"]), takes[0].date)
    else:
        out = takes[0]
    return {"id": f"{out.id}-{kind_name}-{key[:8]}", "kind": kind_name, "kind_version": chosen.version,
            "takes": [t.rel for t in takes], "fingerprints": fingerprints, "seen": seen, "settings": settings,
            "key": key, "take": {"id": out.id, "date": out.date, "rel": out.rel},
            "state": "queued", "attempts": 0, "error": None, "enqueued_at": time.time(),
            "finished_at": None, "worker": None}


def submit(jobs: Jobs, record: dict, force: bool = False) -> str:
    """Queue the job unless the same job is already queued, running or done (or failed on bad
    input, which would fail again); `force` queues it again anyway (jobs retry)."""
    existing = jobs.queue.get(record["id"])
    if existing and not force:
        state = existing["state"]
        if state in ("queued", "running") or state == "failed" and existing.get("input_error"):
            return existing["id"]
        if state == "done" and output_present(jobs, existing):
            return existing["id"]
    if existing:
        record["attempts"] = 0 if force else existing.get("attempts", 0)
        record["enqueued_at"] = existing.get("enqueued_at", record["enqueued_at"])
    record.update(state="queued", error=None, input_error=False, finished_at=None)
    jobs.queue.send(record)
    log.info("queued job %s (%s of %s)", record["id"], record["kind"], ", ".join(record["takes"]))
    return record["id"]


def output_present(jobs: Jobs, record: dict) -> bool:
    """Whether the job's result is where it belongs: in the take's published folder, or (for a
    job that makes a take) the take in the spool."""
    if KINDS[record["kind"]].many_takes:
        return jobs.spool.path(record["take"]["rel"]).is_file()
    take = TakeRef(record["take"]["rel"], record["take"]["id"], record["take"]["date"])
    return record["key"] in published_keys(jobs.spool.output_folder(take), record["fingerprints"][0])


def new_take_jobs(jobs: Jobs, take: TakeRef, kinds=None) -> list[dict]:
    """The jobs the config runs for every take (or `kinds`), planned for this take."""
    return [plan(jobs, name, [take]) for name in (jobs.config.jobs.on_new_take if kinds is None else kinds)]


def take_finished(config, spool: Path, take_xml: Path) -> list[str]:
    """The capture service's hook: queue the configured kinds for a finished take; job ids."""
    with Jobs.open(config, spool) as jobs:
        take = jobs.spool.ref(take_xml)
        return [submit(jobs, record) for record in new_take_jobs(jobs, take)]


def cancel(jobs: Jobs, record: dict, why: str | None = None) -> None:
    """Cancel a queued or running job: its message revoked, and a running one stops before it
    publishes (the runner looks at the ledger before it does)."""
    jobs.queue.revoke(record)
    record.update(state="cancelled", error=why)
    jobs.queue.save(record)


def take_deleted(config, spool: Path, take_xml: Path) -> dict:
    """The capture service's delete hook, for a take whose XML and sidecar were just deleted:
    its queued and running jobs (and those of jobs joining it with others) are cancelled, its
    published folder is removed whole and its stored results with it. What was done:
    {"cancelled": [job ids], "removed": [paths relative to outputs/]}."""
    with Jobs.open(config, spool) as jobs:
        take = jobs.spool.ref(take_xml)
        cancelled, fingerprints = [], set()
        for record in jobs.queue.records():
            if take.rel not in record["takes"] and record["take"]["rel"] != take.rel:
                continue
            if record["take"]["rel"] == take.rel:
                fingerprints.add(record["fingerprints"][0])
            if record["state"] in ("queued", "running"):
                cancel(jobs, record, "the take was deleted")
                cancelled.append(record["id"])
        removed = withdraw(jobs.spool.outputs, take, fingerprints)
        log.info("take %s deleted: %d jobs cancelled, %s removed", take.rel, len(cancelled),
                 ", ".join(removed) or "no outputs")
        return {"cancelled": cancelled, "removed": removed}


def jobs_for_takes(config, spool: Path) -> dict[str, dict[str, str]]:
    """{take id: {kind: state}} from the ledger, the newest job of each kind."""
    with Jobs.open(config, spool) as jobs:
        records = list(jobs.queue.records())
    found: dict[str, dict[str, tuple[float, str]]] = {}
    for record in records:
        if record["state"] == "superseded":
            continue
        for rel in record["takes"]:
            take_id = Path(rel).stem
            kinds = found.setdefault(take_id, {})
            stamp = record.get("updated_at", 0)
            if record["kind"] not in kinds or stamp >= kinds[record["kind"]][0]:
                kinds[record["kind"]] = (stamp, record["state"])
    return {take: {k: state for k, (_, state) in kinds.items()} for take, kinds in found.items()}


def live_state(jobs: Jobs, record: dict, beats: dict) -> str:
    """The record's state, with a running job whose worker is gone shown as such."""
    if record["state"] == "running" and beat_is_stale(jobs.queue.running_beat(record, beats)):
        return "running (worker gone)"
    return record["state"]
