"""kiosk-mocap enqueue: queue a job by hand for takes (copied into the spool when outside it)."""

from __future__ import annotations

import argparse

from ..jobs.commandline import add_common, open_jobs
from ..jobs.kinds import KINDS
from ..jobs.plan import plan, submit


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="queue a job (convert, report, fill, interpolate) for takes",
        description="Queue KIND for each TAKE (interpolate: one job joining all of them, in "
                    "order). A take outside the spool is first copied into its takes/ folder. "
                    "The same job for an unchanged take is queued once: enqueueing it again "
                    "changes nothing (kiosk-mocap jobs retry runs it again). Kinds: "
                    + "; ".join(f"{k.name}: {k.help}" for k in KINDS.values()) + ".")
    p.add_argument("kind", choices=list(KINDS), help="what to do")
    p.add_argument("takes", nargs="+", metavar="TAKE", help="takes, TAKE.xml")
    p.add_argument("--method", help="fill: nearest|linear|spline|pchip; interpolate: thesis|linear|slerp|spline")
    p.add_argument("--profile", action="append", dest="profiles", metavar="PROFILE",
                   help="convert: a BVH profile (repeat for several; default: [jobs] profiles)")
    add_common(p)
    return p


def run(args: argparse.Namespace) -> int:
    jobs = open_jobs(args)
    options = {k: v for k, v in (("method", args.method), ("profiles", args.profiles)) if v}
    refs = [jobs.spool.adopt(t) for t in args.takes]
    groups = [refs] if KINDS[args.kind].many_takes else [[r] for r in refs]
    for group in groups:
        record = plan(jobs, args.kind, group, options)
        existing = jobs.queue.get(record["id"])
        job_id = submit(jobs, record)
        state = jobs.queue.get(job_id)["state"]
        if existing is None or state == "queued" and existing["state"] != "queued":
            print(f"queued {job_id}")
        else:
            print(f"{job_id} is already {state}" + (" (kiosk-mocap jobs retry runs it again)"
                                                    if state in ("done", "failed") else ""))
    return 0
