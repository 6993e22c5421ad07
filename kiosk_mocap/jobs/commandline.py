"""What the job commands share on the command line: --spool, --config, --log-level."""

from __future__ import annotations

import argparse
import logging
import sys

from .plan import Jobs

try:
    from ..logsetup import LEVELS, setup_logging
except ImportError:     # until the deployment's logging module lands
    LEVELS = ("debug", "info", "warning", "error")

    def setup_logging(level: str = "info", stream=None):
        logging.basicConfig(stream=stream or sys.stderr, level=level.upper(),
                            format="%(levelname)s %(name)s: %(message)s")
        logging.getLogger("kiosk_mocap").setLevel(level.upper())


def add_common(parser: argparse.ArgumentParser, logs: bool = False) -> None:
    parser.add_argument("--spool", metavar="DIR",
                        help="the spool root holding takes/ and outputs/ (default: [paths] spool "
                             "in the config, else the system or per-user spool)")
    parser.add_argument("--config", metavar="FILE",
                        help="the config file (default: $KIOSK_MOCAP_CONFIG, then "
                             "/etc/kiosk-mocap/config.toml)")
    if logs:
        parser.add_argument("--log-level", choices=LEVELS, default="info",
                            help="the least severe records logged to stderr (default info)")


def open_jobs(args: argparse.Namespace) -> Jobs:
    if getattr(args, "log_level", None):
        setup_logging(args.log_level)
    return Jobs.open(spool=args.spool, config_path=args.config)
