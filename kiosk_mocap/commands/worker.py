"""kiosk-mocap worker: run queued jobs (convert, report, fill, interpolate) and publish them."""

from __future__ import annotations

import argparse
import logging
import os
import socket
import threading
import time

from ..jobs import queue as job_queue
from ..jobs.commandline import add_common, open_jobs
from ..jobs.plan import Jobs
from ..jobs.reconcile import reconcile
from ..jobs.retention import prune
from ..jobs.runner import run_job
from ..logsetup import redact
from .arguments import positive_number, whole_number

log = logging.getLogger("kiosk_mocap.worker")
HEARTBEAT_S = 10.0
PRUNE_EVERY_S = 3600.0
IDLE_POLL_S = 0.25


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="run queued jobs and publish their outputs into the shared folder",
        description="Take jobs from the queue (SQLite under the state folder, or Redis from "
                    "[queue] url) and run them, --concurrency at a time, each in its own "
                    "process. On start and every --reconcile-every seconds the reconciler "
                    "queues again what a killed worker lost and what the spool lacks. Stop with "
                    "SIGINT (finishes the running jobs) or SIGTERM (stops at once; the jobs run "
                    "again later).")
    p.add_argument("--concurrency", type=whole_number(1, 64), default=1, metavar="N",
                   help="jobs run at once (default 1: a kiosk keeps a core for capture)")
    p.add_argument("--reconcile-every", type=positive_number, default=300.0, metavar="SECONDS",
                   help="how often the reconciler runs (default 300)")
    p.add_argument("--no-reconcile", dest="reconcile", action="store_false",
                   help="do not run the reconciler (another worker on this queue does)")
    add_common(p, logs=True)
    return p


def run(args: argparse.Namespace) -> int:
    # The worker's own commits are not flushed one by one (see jobs.queue.make_huey).
    jobs = open_jobs(args, flush_commits=False)
    # The consumer forks the job processes from its own queue; this process's threads (heartbeat,
    # reconciler) use a second connection, so no SQLite handle is ever shared across a fork.
    monitor = Jobs.open(jobs.config, jobs.spool.root, flush_commits=False)
    monitor.spool = jobs.spool
    job_queue._handler = lambda job_id: run_job(jobs, job_id)
    name = f"{socket.gethostname()}:{os.getpid()}"
    log.info("worker %s: spool %s, outputs %s, queue %s, %d at once", name, jobs.spool.root,
             jobs.spool.outputs, redact(jobs.queue.url) or "SQLite", args.concurrency)
    stop = threading.Event()
    me = job_queue.Worker.me()
    info = {"name": name, "host": me.host, "boot": me.boot, "pid": me.pid,
            "concurrency": args.concurrency, "spool": str(jobs.spool.root), "started": time.time()}
    monitor.queue.beat_worker(info)
    maintain = _Maintenance(monitor)
    if args.reconcile:
        maintain()
    threads = [threading.Thread(target=_every, args=(HEARTBEAT_S, stop, lambda: monitor.queue.beat_worker(info)),
                                daemon=True)]
    if args.reconcile:
        threads.append(threading.Thread(target=_every, args=(args.reconcile_every, stop, maintain),
                                        daemon=True))
    for thread in threads:
        thread.start()
    # Each job process says when it starts taking jobs (the consumer forks them after this
    # point, and on a busy machine that can take seconds).
    jobs.queue.huey.on_startup("taking-jobs")(
        lambda: log.info("worker %s: job process %d taking jobs", name, os.getpid()))
    # SQLite cannot wake a consumer, so an idle one polls: at most every IDLE_POLL_S, so that a
    # take finished after a quiet spell starts converting within that (a poll is one indexed
    # SELECT, well under a millisecond). Redis blocks on the list instead and never polls.
    consumer = jobs.queue.huey.create_consumer(workers=args.concurrency, worker_type="process",
                                               periodic=False, initial_delay=0.05,
                                               max_delay=IDLE_POLL_S)
    try:
        consumer.run()
    finally:
        stop.set()
        try:
            monitor.queue.forget_worker(name)
        except Exception:
            pass
    return 0


class _Maintenance:
    """The reconciler, every time; retention (jobs.retention), at most every PRUNE_EVERY_S."""

    def __init__(self, jobs: Jobs):
        self.jobs = jobs
        self.pruned_at = None

    def __call__(self) -> None:
        try:
            found = reconcile(self.jobs)
        except Exception:
            log.exception("the reconciler failed; it runs again later")
            return
        if found:
            log.info("reconciler: %d queued again from a worker that is gone, %d resent, %d missing outputs queued",
                     len(found.requeued), len(found.resent), len(found.missing))
        for problem in found.problems:
            log.warning("reconciler: %s", problem)
        if self.pruned_at is not None and time.monotonic() - self.pruned_at < PRUNE_EVERY_S:
            return
        self.pruned_at = time.monotonic()
        try:
            pruned = prune(self.jobs)
        except Exception:
            log.exception("pruning failed; it runs again later")
            return
        if pruned:
            log.info("pruned %s", pruned.summary())


def _every(seconds: float, stop: threading.Event, action) -> None:
    while not stop.wait(seconds):
        try:
            action()
        except Exception as exc:
            log.warning("%s", exc)
