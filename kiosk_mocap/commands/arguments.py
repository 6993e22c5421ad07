"""Argument types shared by the subcommands: argparse turns their errors into exit code 2."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..errors import InputError


def finite_number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return value


def positive_number(text: str) -> float:
    value = finite_number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be above 0, not {text}")
    return value


def whole_number(low: int, high: int | None = None):
    """A type for whole numbers from `low` to `high` (no upper limit when None)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
        if value < low or (high is not None and value > high):
            limit = f"{low}..{high}" if high is not None else f"at least {low}"
            raise argparse.ArgumentTypeError(f"must be {limit}, not {value}")
        return value
    return parse


def refuse_to_overwrite(path: Path, force: bool) -> None:
    """An existing output is kept unless the user said --force."""
    if path.exists() and not force:
        raise InputError(f"{path} already exists", hint="use --force to overwrite it or -o to choose another name")


def add_location_arguments(parser: argparse.ArgumentParser, *, spool: bool = True,
                           socket: bool = True) -> None:
    """`--config FILE` and, as the command needs them, `--spool DIR` and `--socket PATH`.

    Resolve them with `config.load_config(args.config)` and
    `paths.resolve_paths(config, args.spool, args.socket)`: flag > config file > default.
    """
    parser.add_argument("--config", type=Path, metavar="FILE",
                        help="the config file (default $KIOSK_MOCAP_CONFIG, else "
                             "/etc/kiosk-mocap/config.toml if it exists)")
    if spool:
        parser.add_argument("--spool", type=Path, metavar="DIR",
                            help="the spool root with takes/ and outputs/ (default from the "
                                 "config, else /var/spool/kiosk-mocap for the system service, "
                                 "~/.local/share/kiosk-mocap/spool for a user)")
    if socket:
        parser.add_argument("--socket", type=Path, metavar="PATH",
                            help="the capture service's control socket (default from the "
                                 "config, else /run/kiosk-mocap/control.sock for the system "
                                 "service, $XDG_RUNTIME_DIR/kiosk-mocap/control.sock for a user)")
