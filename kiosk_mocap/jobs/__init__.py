"""The job queue: every finished take converted and published into the shared folder, exactly once.

huey (SQLite by default, Redis for many kiosks) carries the messages; a ledger in the same
storage, results keyed by the take's fingerprint and the job's settings, atomic publishing and a
reconciler make the results exactly-once on an at-least-once queue (see docs/jobs.md).

For the capture service: `take_finished(config, spool, take_xml)` queues the configured kinds
for a finished take; `jobs_for_takes(config, spool)` gives each take's job states;
`take_deleted(config, spool, take_xml)` cancels a deleted take's jobs and removes its outputs.
"""

from .plan import Jobs, jobs_for_takes, take_deleted, take_finished
from .queue import STALE_S, beat_is_stale


def worker_heartbeats(config, spool=None) -> list[dict]:
    """The workers' last heartbeats, newest first, for `doctor`: name, host, pid, concurrency,
    spool, `at` (Unix time of the beat, written every 10 s) and `alive` (False when its process
    is gone on this machine, or its beat is older than STALE_S seconds)."""
    with Jobs.open(config, spool) as jobs:
        return [{**w, "alive": not beat_is_stale(w)} for w in jobs.queue.workers()]


__all__ = ["Jobs", "STALE_S", "jobs_for_takes", "take_deleted", "take_finished", "worker_heartbeats"]
