"""The command itself: every subcommand answers --help, and the exit codes mean what they say."""

import subprocess
import sys

import pytest

from kiosk_mocap.cli import COMMANDS


def kiosk(*args):
    return subprocess.run([sys.executable, "-m", "kiosk_mocap.cli", *args],
                          capture_output=True, text=True, timeout=60)


def test_top_level_help_lists_every_subcommand():
    done = kiosk("--help")
    assert done.returncode == 0
    for name in COMMANDS:
        assert name in done.stdout


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_each_subcommand_has_help(name):
    done = kiosk(name, "--help")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"usage: kiosk-mocap {name}")


def test_unknown_subcommand_and_missing_arguments_exit_2():
    assert kiosk("dance").returncode == 2
    assert kiosk().returncode == 2
    assert kiosk("convert").returncode == 2
