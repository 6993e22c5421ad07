"""kiosk-mocap jobs: what the queue holds, per take; retry or cancel a job."""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict

from ..errors import InputError
from ..jobs.commandline import add_common, open_jobs
from ..jobs.plan import cancel, live_state, submit
from ..jobs.retention import prune
from ..logsetup import redact
from .arguments import finite_number


def _days(text: str) -> float:
    value = finite_number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more days, not {text}")
    return value


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="list the jobs per take (queued, running, done, failed); retry, cancel, prune",
        description="Without an action: every job per take, its state, attempts and, for a failed "
                    "one, the error. `jobs retry ID...` queues failed (or cancelled, or done) jobs "
                    "again; `jobs cancel ID...` cancels queued or running ones (a running job "
                    "stops before it publishes). `jobs prune` removes the stored results of takes' "
                    "older versions and the records of finished jobs older than --keep-days "
                    "(published results and each take's newest record of a kind are kept).")
    p.add_argument("action", nargs="?", choices=("list", "retry", "cancel", "prune"), default="list",
                   help="list (default), retry, cancel, or prune (what the worker does every hour)")
    p.add_argument("ids", nargs="*", metavar="ID", help="job ids, for retry and cancel")
    p.add_argument("--json", action="store_true", help="print the jobs as JSON")
    p.add_argument("--keep-days", type=_days, metavar="DAYS",
                   help="prune: keep what is younger than this (default [jobs] keep_days, 30; "
                        "nothing younger than an hour is pruned)")
    add_common(p)
    return p


def run(args: argparse.Namespace) -> int:
    jobs = open_jobs(args)
    if args.action in ("list", "prune") and args.ids:
        raise InputError(f"{args.action} takes no job ids", hint="use jobs retry ID or jobs cancel ID")
    if args.action == "list":
        return _list(jobs, args.json)
    if args.action == "prune":
        pruned = prune(jobs, args.keep_days)
        print(json.dumps(asdict(pruned), indent=2) if args.json else f"pruned {pruned.summary()}")
        return 0
    if not args.ids:
        raise InputError(f"jobs {args.action} needs one or more job ids", hint="kiosk-mocap jobs lists them")
    for job_id in args.ids:
        record = jobs.queue.get(job_id)
        if record is None:
            raise InputError(f"no job {job_id!r} in the queue", hint="kiosk-mocap jobs lists them")
        if args.action == "retry":
            if record["state"] in ("queued", "running"):
                print(f"{job_id} is already {record['state']}")
                continue
            submit(jobs, record, force=True)
            print(f"{job_id} queued again")
        else:
            if record["state"] not in ("queued", "running"):
                print(f"{job_id} is {record['state']}: nothing to cancel")
                continue
            cancel(jobs, record)
            print(f"{job_id} cancelled")
    return 0


def _list(jobs, as_json: bool) -> int:
    records = jobs.queue.records()
    beats = jobs.queue.job_beats()
    now = time.time()
    workers = jobs.queue.workers(alive_only=True)
    for record in records:
        record["state"] = live_state(jobs, record, beats)
    if as_json:
        print(json.dumps({"queue": redact(jobs.queue.url) or "sqlite", "workers": workers,
                          "jobs": records}, indent=2))
        return 0
    counts = {}
    for record in records:
        counts[record["state"]] = counts.get(record["state"], 0) + 1
    print(f"queue {redact(jobs.queue.url) or 'SQLite (state folder)'}: "
          + (", ".join(f"{n} {state}" for state, n in sorted(counts.items())) or "no jobs")
          + f"; {len(workers)} worker{'s' if len(workers) != 1 else ''} alive")
    by_take: dict[str, list[dict]] = {}
    for record in records:
        by_take.setdefault(record["take"]["rel"], []).append(record)
    for rel, group in by_take.items():
        print(f"{group[0]['take']['id']}  {rel}")
        for r in group:
            tries = f"{r.get('attempts', 0)} tr{'y' if r.get('attempts', 0) == 1 else 'ies'}"
            age = _age(now - (r.get("finished_at") or r.get("updated_at") or now))
            line = f"  {r['id']:<36} {r['kind']:<12} {r['state']:<22} {tries:<9} {age}"
            if r.get("error") and r["state"] != "done":
                line += f"\n      {r['error'].replace(chr(10), chr(10) + '      ')}"
            print(line)
    return 0


def _age(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s ago"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min ago"
    return f"{seconds / 3600:.1f} h ago"
