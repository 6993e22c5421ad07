"""kiosk-mocap tui: the terminal app, a viewer and remote control of the capture service.

It connects to the service on its socket. When none is running it starts one in this process
on the sensor of `--sensor` (default: the config's, else auto, which says when it falls back
to the virtual Kinect), so `kiosk-mocap tui` works on a laptop with nothing else set up; the
embedded service stops, closing a take it was recording, when the app ends.
"""

from __future__ import annotations

import argparse
import logging
import os
from pathlib import Path

from ..sensor.select import SENSOR_HELP, parse_sensor_spec
from ..tui.profile import PROFILES, apply_textual_fps, choose_profile
from .arguments import add_location_arguments, positive_number

log = logging.getLogger("kiosk_mocap.tui")


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="the terminal app: live view, record, play, interpolate, convert (the main job)",
        description="The live depth silhouette with the tracked skeleton, the service's state, a "
                    "countdown in big digits and the take list with its jobs; keys as in the "
                    "thesis (r record, p play, i interpolate, c convert, m model, a auto, d "
                    "delete, ? help). Connects to the running capture service, or starts one in "
                    "this process when none is running.")
    add_location_arguments(p)
    p.add_argument("--sensor", type=parse_sensor_spec, default=None,
                   metavar="auto|kinect|virtual[:MOTION]|replay:DIR",
                   help="for a service started here when none is running; " + SENSOR_HELP
                        + " (default: the config's [sensor] source, else auto)")
    p.add_argument("--attach", action="store_true",
                   help="only connect to a service, never start one: until one answers, the app "
                        "says it is waiting for it (what the kiosk unit uses)")
    p.add_argument("--kiosk", action="store_true",
                   help="the kiosk screen: full screen, big countdown, an instruction for the "
                        "person at the sensor; no quit key (systemd starts it again)")
    p.add_argument("--profile", choices=("auto", *PROFILES), default="auto",
                   help="frame rates and mouse: auto (default) picks ssh when SSH_CONNECTION is "
                        "set, kiosk with --kiosk, else default")
    p.add_argument("--fps", type=positive_number, metavar="N",
                   help="live-view frames per second (default 15, 10 over SSH)")
    return p


def run(args: argparse.Namespace) -> int:
    from ..config import load_config
    from ..paths import resolve_paths

    profile = choose_profile(os.environ, args.kiosk, args.profile, args.fps)
    apply_textual_fps(profile)          # before Textual is imported
    config = load_config(args.config)
    found = resolve_paths(config, args.spool, args.socket, client=True)
    service = None
    banner = None
    spool = args.spool
    if not args.attach and not service_answers(found.socket):
        own = resolve_paths(config, args.spool, args.socket)
        service, banner = start_service(config, args.sensor, own.spool, own.socket)
        found, spool = own, own.spool
    from ..tui.app import MocapApp

    app = MocapApp(found.socket, spool=spool, profile=profile, kiosk=args.kiosk,
                   vt_font=os.environ.get("TERM") == "linux", config=config, banner=banner,
                   end_on_signals=True, on_terminal_gone=None if service is None else service.stop)
    try:
        app.run(mouse=profile.mouse)
    finally:
        if service is not None:
            service.stop()
    return app.return_code or 0


def service_answers(socket_path: Path) -> bool:
    from ..capture.client import CaptureClient, ServiceUnavailable
    try:
        with CaptureClient(socket_path, timeout_s=2.0) as client:
            client.status()
    except ServiceUnavailable:
        return False
    return True


def start_service(config, sensor_spec, spool: Path, socket_path: Path):
    """A capture service in this process; (service, what to tell the user)."""
    from ..capture.service import CaptureService
    from ..capture.settings import CaptureSettings
    from ..sensor.select import choose_sensor
    from .serve import take_finished_hook

    said = []
    spec = sensor_spec or parse_sensor_spec(config.sensor.source)
    choice = choose_sensor(spec, say=said.append)
    _log_to_file(config, spool)
    # Finished takes are queued for conversion, as `serve` queues them.
    service = CaptureService(choice, spool, socket_path, CaptureSettings.from_config(config),
                             config=config, on_take_finished=take_finished_hook(config, spool))
    try:
        service.start()
    except BaseException:
        choice.close()
        raise
    banner = " ".join(said + [f"No capture service was running: started one here on "
                              f"{choice.description}."])
    return service, banner


def _log_to_file(config, spool: Path) -> None:
    """The embedded service's log goes to a file: lines on stderr would tear the screen."""
    from ..logsetup import setup_logging
    from ..paths import resolve_paths

    state = resolve_paths(config, spool).state
    state.mkdir(parents=True, exist_ok=True)
    setup_logging("info", open(state / "tui-service.log", "a", encoding="utf-8", buffering=1))

