"""The reconciler: what the spool holds against what it should hold, and the queue made to match.

huey loses a message whose consumer was killed, so on every worker start and periodically:
- a running job whose worker is gone (its process is dead, or its heartbeat is older than a
  minute) is queued again;
- a queued job with no message in the queue (lost, or never sent) gets one;
- hidden work folders of killed processes are removed;
- every finished take in the spool whose published folder lacks one of the configured kinds for
  the take's current version gets that job, unless it already failed on bad input (it would only
  fail again: `jobs retry` says otherwise).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

from ..errors import KioskError
from .plan import Jobs, new_take_jobs, output_present, submit
from .publish import sweep
from .queue import beat_is_stale
from .spool import still_recording

log = logging.getLogger("kiosk_mocap.jobs")

# A job queued this recently may have its message in a consumer's hands before it says running.
GRACE_S = 10.0


@dataclass
class Reconciled:
    requeued: list[str] = field(default_factory=list)     # running on a worker that is gone
    resent: list[str] = field(default_factory=list)       # queued without a message
    missing: list[str] = field(default_factory=list)      # outputs the spool lacked
    problems: list[str] = field(default_factory=list)     # takes that could not be looked at

    def __bool__(self) -> bool:
        return bool(self.requeued or self.resent or self.missing)


def reconcile(jobs: Jobs, scan_spool: bool = True) -> Reconciled:
    done = Reconciled()
    now = time.time()
    beats = jobs.queue.job_beats()
    waiting = jobs.queue.waiting_ids()
    for record in jobs.queue.records():
        if record["state"] == "running" and beat_is_stale(jobs.queue.running_beat(record, beats), now):
            log.warning("job %s was running on %s, which is gone; queued again", record["id"], record["worker"])
            record["state"] = "queued"
            jobs.queue.send(record)
            done.requeued.append(record["id"])
        elif record["state"] == "queued" and record["id"] not in waiting \
                and now - record.get("updated_at", 0) > GRACE_S:
            log.warning("job %s was queued without a message in the queue; sent again", record["id"])
            jobs.queue.send(record)
            done.resent.append(record["id"])
    if scan_spool:
        for folder in sweep(jobs.spool.outputs):
            log.info("removed %s, left by a process that is gone", folder)
        for path in jobs.spool.iter_takes():
            if still_recording(path):
                continue
            try:
                take = jobs.spool.ref(path)
                for record in new_take_jobs(jobs, take):
                    known = jobs.queue.get(record["id"])
                    if known and (known["state"] in ("queued", "running", "cancelled")
                                  or known["state"] == "failed" and known.get("input_error")):
                        continue
                    if output_present(jobs, record):
                        continue
                    log.info("take %s lacks its %s outputs; queued", take.rel, record["kind"])
                    submit(jobs, record, force=known is not None)
                    done.missing.append(record["id"])
            except KioskError as exc:
                done.problems.append(f"{path}: {exc.message}")
    return done
