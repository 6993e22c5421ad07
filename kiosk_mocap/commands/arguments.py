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
