"""The `kiosk-mocap` command.

Exit codes: 0 success, 2 bad input (file or arguments, argparse's own code too), 1 a failure
outside the input (a full disk, a missing sensor) or an internal error.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback

from . import __version__
from .errors import KioskError

# Subcommand name -> module under kiosk_mocap.commands (each has add_parser and run).
COMMANDS = {
    "demo": "demo",
    "import": "import_",
    "convert": "convert",
    "maya-script": "maya_script",
    "info": "info",
    "repair": "repair",
    "devices": "devices",
    "tilt": "tilt",
    "led": "led",
    "record-depth": "record_depth",
    "render": "render",
    "train-tracker": "train_tracker",
    "track": "track",
    "eval-tracker": "eval_tracker",
    "eval-real": "eval_real",
    "interpolate": "interpolate",
    "fill": "fill",
    "resample": "resample",
    "report": "report",
    "install-system": "install_system",
    "serve": "serve",
    "ctl": "ctl",
    "doctor": "doctor",
    "worker": "worker",
    "jobs": "jobs",
    "enqueue": "enqueue",
    "batch": "batch",
    "verify-outputs": "verify_outputs",
    "tui": "tui",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="kiosk-mocap", description="Record, repair, inspect and convert Kinect v1 motion capture.")
    parser.add_argument("--version", action="version", version=f"kiosk-mocap {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(f".commands.{module_name}", __package__)
        sub = module.add_parser(subparsers, name)
        sub.set_defaults(run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except KioskError as exc:
        print(f"kiosk-mocap {args.command}: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"kiosk-mocap {args.command}: interrupted; no output was written", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except Exception:
        # A bug, not bad input: say so, and give the details a bug report needs.
        print(f"kiosk-mocap {args.command}: internal error; please report it with the lines below",
              file=sys.stderr)
        traceback.print_exc()
        return 1


if __name__ == "__main__":
    sys.exit(main())
