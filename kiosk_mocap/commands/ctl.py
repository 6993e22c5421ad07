"""kiosk-mocap ctl: drive a running capture service from a script or over SSH.

  kiosk-mocap ctl status
  kiosk-mocap ctl record --countdown 3 --duration 10    (waits until the take is closed)
  kiosk-mocap ctl stop | cancel
  kiosk-mocap ctl auto on|off
  kiosk-mocap ctl takes
  kiosk-mocap ctl delete T0042
  kiosk-mocap ctl tilt 10
  kiosk-mocap ctl watch                                 (events as they come, one a line)

--json prints the service's reply as JSON. Exit codes: 0 done; 1 the service refused (its
error code is printed), is not running, or the take was not kept; 2 bad arguments.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from ..errors import InputError
from .arguments import add_location_arguments, finite_number, positive_number
from .serve import load


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="control a running capture service (status, record, stop, takes, ...)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_location_arguments(p)
    p.add_argument("--json", action="store_true", help="print replies as JSON")
    p.add_argument("--timeout", type=positive_number, default=10.0, metavar="S",
                   help="how long to wait for a reply (default 10 s)")
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    sub.add_parser("status", help="the service's state, sensor, current take, free space")
    rec = sub.add_parser("record", help="record a take (with the countdown), wait until it "
                                        "is closed")
    rec.add_argument("--countdown", type=finite_number, default=None, metavar="S",
                     help="seconds of countdown (default: the service's, 3)")
    rec.add_argument("--duration", type=positive_number, default=None, metavar="S",
                     help="stop after this long (default: until `ctl stop` or the maximum)")
    rec.add_argument("--no-wait", action="store_true",
                     help="return once the countdown has started")
    sub.add_parser("stop", help="stop the countdown or the take being recorded (kept)")
    sub.add_parser("cancel", help="cancel the countdown or the take (discarded)")
    auto = sub.add_parser("auto", help="auto mode on or off")
    auto.add_argument("on", choices=("on", "off"))
    sub.add_parser("takes", help="the takes in the spool, with sizes, durations and jobs")
    delete = sub.add_parser("delete", help="delete a take (its XML and sidecar)")
    delete.add_argument("id", metavar="ID", help="the take's id, e.g. T0042")
    tilt = sub.add_parser("tilt", help="tilt the sensor (degrees, -31..31)")
    tilt.add_argument("degrees", type=finite_number)
    watch = sub.add_parser("watch", help="print live events, one a line, until Ctrl-C")
    watch.add_argument("--hz", type=positive_number, default=2.0,
                       help="state events a second (default 2)")
    watch.add_argument("--count", type=int, default=None, metavar="N",
                       help="stop after N events")
    return p


def _print(args, data: dict, text: str) -> None:
    print(json.dumps(data, indent=2) if args.json else text)


def _size(n: int | None) -> str:
    if n is None:
        return "?"
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024


def _status_text(s: dict) -> str:
    take = s.get("take")
    lines = [f"state     {s['state']}: {s['message']}",
             f"sensor    {s['sensor']}",
             f"spool     {s['spool']} ({_size(s['free_bytes'])} free)",
             f"auto      {'on' if s['auto'] else 'off'}",
             f"frames    {s['frames']} at {s['fps']:.1f} fps, {s['dropped_frames']} dropped",
             f"viewers   {s['viewers']}"]
    if take:
        lines.append(f"take      {take['id']}: {take['elapsed_s']:.1f} s, {take['frames']} frames")
    if s.get("last_take"):
        t = s["last_take"]
        lines.append(f"last take {t['id']} {t['status']}: {t['reason']}")
    return "\n".join(lines)


def _takes_text(takes: list[dict]) -> str:
    if not takes:
        return "no takes yet"
    rows = []
    for t in takes:
        jobs = ", ".join(f"{k} {v}" for k, v in sorted(t["jobs"].items())) or "-"
        share = "-" if t["tracked_share"] is None else f"{100 * t['tracked_share']:.0f}%"
        duration = "-" if t["duration_s"] is None else f"{t['duration_s']:.1f} s"
        rows.append(f"{t['id']:<7} {t['date']}  {duration:>8}  {t['frames'] or 0:>6} frames  "
                    f"{share:>4} tracked  {_size(t['size_bytes']):>9}  {t['status']:<9} {jobs}")
    return "\n".join(rows)


def run(args: argparse.Namespace) -> int:
    from ..capture.client import CaptureClient

    _, paths = load(args, client=True)
    client = CaptureClient(paths.socket, timeout_s=args.timeout)
    with client:
        action = args.action
        if action == "status":
            s = client.status()
            _print(args, s, _status_text(s))
        elif action == "record":
            return _record(args, client)
        elif action in ("stop", "cancel"):
            data = getattr(client, action)()
            what = data.get("id") or "the countdown"
            _print(args, data, f"{action}{'ped' if action == 'stop' else 'led'} {what}")
        elif action == "auto":
            data = client.auto(args.on == "on")
            _print(args, data, f"auto mode {'on' if data['auto'] else 'off'}")
        elif action == "takes":
            takes = client.takes()
            _print(args, {"takes": takes}, _takes_text(takes))
        elif action == "delete":
            data = client.delete(args.id)
            _print(args, data, _deleted_text(data))
        elif action == "tilt":
            data = client.tilt(args.degrees)
            _print(args, data, f"tilting to {data['degrees']:g} degrees")
        elif action == "watch":
            return _watch(args, client)
    return 0


def _record(args, client) -> int:
    if args.countdown is not None and not 0 <= args.countdown <= 60:
        raise InputError(f"--countdown must be 0..60 s, not {args.countdown:g}")
    events = None if args.no_wait else client.subscribe(hz=5)
    try:
        reply = client.record(countdown_s=args.countdown, duration_s=args.duration)
        if events is None:
            _print(args, reply, f"countdown of {reply['countdown_s']:g} s started")
            return 0
        return _wait_for_take(args, client, events, reply)
    finally:
        if events is not None:
            events.close()


def _wait_for_take(args, client, events, reply) -> int:
    """Follow the take started by our record request until it is closed."""
    say = (lambda text: print(text, file=sys.stderr)) if not args.json else (lambda text: None)
    say(f"countdown {reply['countdown_s']:g} s")
    take_id = None
    seen_countdown = False
    stopping = False
    while True:
        try:
            event = events.next(timeout_s=5.0)
            if event is None:
                continue
            if event["event"] == "take":
                if take_id is not None and event["id"] == take_id:
                    _print(args, event, f"{event['id']} {event['status']}: {event['reason']}; "
                                        f"{event['frames']} frames, {event['duration_s']:.1f} s,"
                                        f" {event['path']}")
                    return 0 if event["status"] == "finished" else 1
                continue
            state = event["state"]
            if state == "countdown":
                seen_countdown = True
            elif state == "recording" and event["take"] and take_id is None:
                take_id = event["take"]["id"]
                say(f"recording {take_id} (Ctrl-C stops it and keeps it)")
            elif take_id is None and seen_countdown and state in ("ready", "waiting",
                                                                  "sensor-lost", "error"):
                print(f"kiosk-mocap ctl: not recorded: {event['message']}", file=sys.stderr)
                return 1
        except KeyboardInterrupt:
            if stopping:
                raise
            stopping = True
            say("stopping...")
            time.sleep(0)
            from ..capture.client import ServiceError
            try:
                client.stop()
            except ServiceError:
                pass


def _watch(args, client) -> int:
    with client.subscribe(hz=args.hz) as events:
        n = 0
        try:
            for event in events:
                if args.json:
                    print(json.dumps(event), flush=True)
                elif event["event"] == "take":
                    print(f"take {event['id']} {event['status']}: {event['reason']}", flush=True)
                else:
                    take = event["take"]
                    extra = f" {take['id']} {take['elapsed_s']:.1f}s" if take else ""
                    cd = event["countdown_s"]
                    extra += f" countdown {cd:.1f}" if cd is not None else ""
                    c = event["counts"]
                    print(f"{event['state']:<11} {event['fps']:5.1f} fps  tracked {c['tracked']:2d}"
                          f" inferred {c['inferred']:2d}{extra}", flush=True)
                n += 1
                if args.count is not None and n >= args.count:
                    break
        except KeyboardInterrupt:
            pass
    return 0


def _deleted_text(data: dict) -> str:
    """What `delete` did: the take, and its jobs and published outputs when the queue is there."""
    text = f"deleted {data['id']} ({data['path']})"
    if "cancelled" in data:
        jobs = len(data["cancelled"])
        text += f"; {jobs} queued job{'s' * (jobs != 1)} cancelled"
        text += f"; removed outputs/{', outputs/'.join(data['removed'])}" if data["removed"] \
            else "; it had no published outputs"
    return text
