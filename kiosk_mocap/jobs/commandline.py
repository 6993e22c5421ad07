"""What the job commands share on the command line: --spool, --config, --log-level."""

from __future__ import annotations

import argparse

from ..commands.arguments import add_location_arguments
from ..logsetup import add_log_level_argument, setup_logging
from .plan import Jobs


def add_common(parser: argparse.ArgumentParser, logs: bool = False) -> None:
    add_location_arguments(parser, socket=False)
    if logs:
        add_log_level_argument(parser)


def open_jobs(args: argparse.Namespace, flush_commits: bool = True) -> Jobs:
    if getattr(args, "log_level", None):
        setup_logging(args.log_level)
    return Jobs.open(spool=args.spool, config_path=args.config, flush_commits=flush_commits)
