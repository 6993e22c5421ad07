"""The `kiosk-mocap` command.

Exit codes: 0 success, 2 bad input (file or arguments), 1 internal failure.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from . import __version__
from .errors import KioskError

# Subcommand name -> module under kiosk_mocap.commands (each has add_parser and run).
COMMANDS = {
    "demo": "demo",
    "import": "import_",
    "convert": "convert",
    "info": "info",
    "repair": "repair",
}


class _Parser(argparse.ArgumentParser):
    """argparse exits with 2 on bad arguments already; keep its message but add the usage hint."""


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="kiosk-mocap",
                     description="Record, repair, inspect and convert Kinect v1 motion capture.")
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


if __name__ == "__main__":
    sys.exit(main())
