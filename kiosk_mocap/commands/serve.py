"""kiosk-mocap serve: the capture service. Owns the sensor, tracks everyone in view, records
takes into the spool, and is driven over its control socket (`kiosk-mocap ctl`, the terminal
app). See docs/capture.md for the states, the protocol and what happens when things go wrong.

Takes go to SPOOL/takes/YYYY-MM-DD/T0042.xml with T0042.json beside them. Stop it with
SIGTERM or Ctrl-C: a take being recorded is closed and kept.
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading

from ..errors import InputError
from ..sensor.select import SENSOR_HELP, parse_sensor_spec
from .arguments import add_location_arguments, finite_number, positive_number

log = logging.getLogger("kiosk_mocap.capture")


def add_parser(subparsers, name):
    from ..logsetup import add_log_level_argument
    p = subparsers.add_parser(
        name, help="run the capture service (sensor, tracking, takes, control socket)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sensor", type=parse_sensor_spec, default=None,
                   metavar="auto|kinect|virtual[:MOTION]|replay:DIR",
                   help=SENSOR_HELP + " (default: the config's [sensor] source, else auto)")
    add_location_arguments(p)
    p.add_argument("--countdown", type=finite_number, default=None, metavar="S",
                   help="seconds of countdown before a take (default 3)")
    auto = p.add_mutually_exclusive_group()
    auto.add_argument("--auto", dest="auto", action="store_true", default=None,
                      help="start in auto mode: a person who steps in and holds still is "
                           "recorded until they leave")
    auto.add_argument("--no-auto", dest="auto", action="store_false")
    p.add_argument("--min-take", type=finite_number, default=None, metavar="S",
                   help="takes shorter than this are discarded (default 2)")
    p.add_argument("--max-take", type=positive_number, default=None, metavar="S",
                   help="a take ends at this length (default 120)")
    p.add_argument("--free-space-floor", type=finite_number, default=None, metavar="MB",
                   help="refuse to start a take with less free space on the spool (default 200)")
    add_log_level_argument(p)
    return p


def load(args: argparse.Namespace, client: bool = False):
    """(config, paths) from --config, --spool and --socket, with their defaults."""
    from ..config import load_config
    from ..paths import resolve_paths
    config = load_config(args.config)
    return config, resolve_paths(config, args.spool, args.socket, client=client)


def take_finished_hook(config, spool):
    """The service -> job queue hook: `kiosk_mocap.jobs.take_finished` when the queue is
    installed, else None (takes are then only recorded)."""
    try:
        from ..jobs import take_finished
    except ImportError:
        return None

    def hand_on(take_xml):
        jobs = take_finished(config, spool, take_xml)
        log.info("take %s queued: %s", take_xml.stem, ", ".join(map(str, jobs)) or "no jobs")
    return hand_on


def run(args: argparse.Namespace) -> int:
    from ..capture.service import CaptureService
    from ..capture.settings import CaptureSettings
    from ..logsetup import setup_logging
    from ..sensor.kinect import NoKinect
    from ..sensor.select import SensorChoice, choose_sensor

    setup_logging(args.log_level)
    config, paths = load(args)
    settings = CaptureSettings.from_config(
        config, countdown_s=args.countdown, auto=args.auto, min_take_s=args.min_take,
        max_take_s=args.max_take, free_space_floor_mb=args.free_space_floor)
    if not 0 <= settings.countdown_s <= 60:
        raise InputError(f"--countdown must be 0..60 s, not {settings.countdown_s:g}")
    if settings.min_take_s < 0 or settings.min_take_s >= settings.max_take_s:
        raise InputError("--min-take must be at least 0 and below --max-take")
    if settings.free_space_floor_mb < 0:
        raise InputError("--free-space-floor must be at least 0")
    spec = args.sensor or parse_sensor_spec(config.sensor.source)
    try:
        sensor = choose_sensor(spec, realtime=True, say=log.warning)
    except NoKinect as exc:
        if spec.kind != "kinect":
            raise
        # A kiosk may boot before its sensor is plugged in: wait for it (sensor-lost).
        from ..sensor.libusb import LibusbTransport
        log.warning("%s; waiting for it to be plugged in", exc.message)
        sensor = SensorChoice(LibusbTransport(), "kinect", "the Kinect (not plugged in yet)")
    service = CaptureService(sensor, paths.spool, paths.socket, settings, config=config,
                             on_take_finished=take_finished_hook(config, paths.spool))
    stop = threading.Event()

    def on_signal(signum, _frame):
        log.info("%s: closing", signal.Signals(signum).name)
        stop.set()

    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, on_signal)
    try:
        service.start()
    except BaseException:
        sensor.close()
        raise
    try:
        while not stop.wait(0.5) and not service.wait(0):
            pass
    finally:
        service.stop()
        sensor.close()
    if service.error is not None:
        log.error("the service stopped after a failure: %s", service.error)
        return 1
    log.info("stopped")
    return 0
