"""`kiosk-mocap install-system [--prefix /] [--user NAME] [--dry-run]`: put the systemd units,
the udev rule, the gspca blacklist, the sysusers.d and tmpfiles.d files and the config example
in place, make the user and the folders, reload systemd and udev when they are running, and
say what is left to do (enable, start).

The units run this installation's `kiosk-mocap` (the one running this command): install into
a venv under /opt first. An edited /etc/kiosk-mocap/config.toml is never overwritten; the new
example goes beside it as config.toml.example. The other files are ours and are replaced:
change units with drop-ins (`systemctl edit kiosk-mocap-serve`).
"""

from __future__ import annotations

import argparse
import os
import pwd
import shutil
import subprocess
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from ..errors import InputError, KioskError
from ..formats.atomic import atomic_output
from ..paths import SYSTEM_USER

SHIPPED_EXEC = "/opt/kiosk-mocap/bin/kiosk-mocap"   # ExecStart in the shipped units
UNITS = ("kiosk-mocap-serve.service", "kiosk-mocap-worker.service", "kiosk-mocap-tui@.service",
         "kiosk-mocap-batch.service", "kiosk-mocap-batch.timer")
# shipped file -> where it goes under the prefix
PLACES = {**{unit: f"etc/systemd/system/{unit}" for unit in UNITS},
          "kiosk-mocap.sysusers.conf": "etc/sysusers.d/kiosk-mocap.conf",
          "kiosk-mocap.tmpfiles.conf": "etc/tmpfiles.d/kiosk-mocap.conf",
          "60-kinect.rules": "etc/udev/rules.d/60-kinect.rules",
          "blacklist-gspca-kinect.conf": "etc/modprobe.d/blacklist-gspca-kinect.conf",
          "config.toml.example": "etc/kiosk-mocap/config.toml.example"}
CONFIG = "etc/kiosk-mocap/config.toml"


def add_parser(subparsers, name: str) -> argparse.ArgumentParser:
    p = subparsers.add_parser(name, help="install the systemd units, udev rule and config",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--prefix", type=Path, default=Path("/"), metavar="DIR",
                   help="the root to install under (default /; another folder builds an image "
                        "and reloads nothing)")
    p.add_argument("--user", default=SYSTEM_USER, metavar="NAME",
                   help=f"the account the services run as (default {SYSTEM_USER}, made by "
                        "sysusers.d; another name must exist already)")
    p.add_argument("--dry-run", action="store_true",
                   help="print what would be done and change nothing")
    return p


def shipped_files() -> Path:
    """The folder of unit files and friends inside the installed package."""
    return Path(str(resources.files("kiosk_mocap") / "systemd"))


def installed_command() -> Path:
    """The `kiosk-mocap` of this installation: beside this interpreter (a venv), else on PATH."""
    beside = Path(sys.executable).parent / "kiosk-mocap"
    if beside.is_file() and os.access(beside, os.X_OK):
        return beside
    found = shutil.which("kiosk-mocap")
    if found is None:
        raise KioskError("cannot find the installed kiosk-mocap command",
                         hint="install the package into a venv (python3 -m venv /opt/kiosk-mocap && "
                              "/opt/kiosk-mocap/bin/pip install ...) and run its "
                              "/opt/kiosk-mocap/bin/kiosk-mocap install-system")
    return Path(found).absolute()


def render(name: str, text: str, command: Path, user: str) -> str:
    """A shipped file as it is installed: our command in ExecStart, `user` for kiosk-mocap."""
    if name in UNITS:
        text = text.replace(SHIPPED_EXEC, str(command))
        if user != SYSTEM_USER:
            text = text.replace(f"User={SYSTEM_USER}\n", f"User={user}\n")
    elif name == "kiosk-mocap.sysusers.conf" and user != SYSTEM_USER:
        # The group stays (socket clients join it); the account exists already.
        kept = [line for line in text.splitlines(keepends=True) if not line.startswith("u ")]
        text = "".join(kept).replace(f"m {SYSTEM_USER} ", f"m {user} ")
    elif name == "kiosk-mocap.tmpfiles.conf" and user != SYSTEM_USER:
        text = text.replace(f" {SYSTEM_USER} {SYSTEM_USER} ", f" {user} {SYSTEM_USER} ")
    return text


@dataclass
class Report:
    dry_run: bool
    done: list[str]
    todo: list[str]

    def did(self, text: str) -> None:
        self.done.append(("would " if self.dry_run else "") + text)


def write_file(target: Path, text: str, report: Report, mode: int = 0o644) -> None:
    old = target.read_text() if target.is_file() else None
    if old == text:
        report.done.append(f"unchanged {target}")
        return
    report.did(f"{'write' if old is None else 'update'} {target}")
    if report.dry_run:
        return
    target.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(target) as stream:
        stream.write(text)
    os.chmod(target, mode)


def install_config(prefix: Path, example: str, previous_example: str | None,
                   report: Report) -> None:
    """config.toml from the example only when there is none, or it is the unedited example of
    the previous install (then it is updated like any of our files)."""
    config = prefix / CONFIG
    if not config.exists():
        write_file(config, example, report)
        report.todo.append(f"edit {config} (every key is shown with its default)")
        return
    current = config.read_text(errors="replace")
    if current == example:
        report.done.append(f"unchanged {config}")
    elif current == previous_example:
        write_file(config, example, report)
    else:
        report.done.append(f"kept {config}: it has been edited (the new example is "
                           f"{prefix / PLACES['config.toml.example']}; compare with diff)")


def run_tool(argv: list[str], report: Report, why: str) -> bool:
    if shutil.which(argv[0]) is None:
        report.todo.append(f"{why}: `{' '.join(argv)}` ({argv[0]} is not installed here)")
        return False
    report.did(f"run {' '.join(argv)}")
    if report.dry_run:
        return True
    done = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    if done.returncode != 0:
        detail = (done.stderr or done.stdout).strip().splitlines()
        raise KioskError(f"{' '.join(argv)} failed (exit {done.returncode})"
                         + (f": {detail[-1]}" if detail else ""),
                         hint="fix what it says and run install-system again; files written so "
                              "far are complete and stay in place")
    return True


def systemd_running(prefix: Path) -> bool:
    return prefix == Path("/") and os.path.isdir("/run/systemd/system")


def udev_running(prefix: Path) -> bool:
    return prefix == Path("/") and os.path.exists("/run/udev/control")


def check_user(user: str, prefix: Path) -> None:
    if user in ("root", "0"):
        raise InputError("--user root: the services must not run as root",
                         hint=f"leave --user out to run them as the {SYSTEM_USER} system user")
    if user == SYSTEM_USER:
        return
    if prefix == Path("/"):
        try:
            pwd.getpwnam(user)
            return
        except KeyError:
            pass
    else:
        passwd = prefix / "etc/passwd"
        names = {line.split(":")[0] for line in passwd.read_text().splitlines()} \
            if passwd.is_file() else set()
        if user in names:
            return
    raise InputError(f"--user {user}: there is no such account in {prefix / 'etc/passwd'}",
                     hint=f"create it first, or leave --user out to get the {SYSTEM_USER} "
                          "system user")

def run(args) -> int:
    prefix = args.prefix.absolute()
    if not prefix.is_dir():
        raise InputError(f"--prefix {prefix}: not a folder")
    check_user(args.user, prefix)
    command = installed_command()
    report = Report(args.dry_run, [], [])
    source = shipped_files()
    print(f"kiosk-mocap install-system: {'dry run, nothing is changed; ' if args.dry_run else ''}"
          f"installing into {prefix} for services running as {args.user}, with {command}")
    package = Path(__file__).resolve().parents[1]
    if not package.is_relative_to(Path(sys.prefix).resolve()):
        print(f"  note: {package} is a source checkout (an editable install); the units will "
              "run it from there. A kiosk is better served by a plain install into /opt.")

    example = prefix / PLACES["config.toml.example"]
    previous_example = example.read_text(errors="replace") if example.is_file() else None
    for name, place in PLACES.items():
        text = render(name, (source / name).read_text(), command, args.user)
        write_file(prefix / place, text, report)
    install_config(prefix, (source / "config.toml.example").read_text(), previous_example, report)

    root_flag = [] if prefix == Path("/") else [f"--root={prefix}"]
    run_tool(["systemd-sysusers", *root_flag, str(prefix / PLACES["kiosk-mocap.sysusers.conf"])],
             report, "create the user and groups")
    # The folders, owned by the user just made; at boot tmpfiles does this by itself.
    run_tool(["systemd-tmpfiles", *root_flag, "--create",
              str(prefix / PLACES["kiosk-mocap.tmpfiles.conf"])], report, "create the folders")
    if systemd_running(prefix):
        run_tool(["systemctl", "daemon-reload"], report, "reload systemd")
    elif prefix == Path("/"):
        report.todo.append("systemd is not running (PID 1 is not systemd): the units take "
                           "effect at the next boot with systemd")
    if udev_running(prefix):
        run_tool(["udevadm", "control", "--reload-rules"], report, "reload udev's rules")
        run_tool(["udevadm", "trigger", "--subsystem-match=usb", "--attr-match=idVendor=045e"],
                 report, "apply the rule to a Kinect already plugged in")
    else:
        report.todo.append("udev is not running here: the rule applies from the next boot "
                           "(replug a Kinect that is already plugged in)")
    if os.path.isdir("/sys/module/gspca_kinect") and prefix == Path("/"):
        report.todo.append("unload the kernel's webcam driver now: `modprobe -r gspca_kinect` "
                           "(the blacklist keeps it away after the next boot)")

    report.todo += [
        "start the services: `systemctl enable --now kiosk-mocap-serve.service "
        "kiosk-mocap-worker.service kiosk-mocap-batch.timer`",
        "on a kiosk screen: `systemctl disable --now getty@tty1.service && "
        "systemctl enable --now kiosk-mocap-tui@tty1.service`",
        f"let a person use ctl and tui over SSH: `usermod -aG {SYSTEM_USER} NAME` (they log in again)",
        "check it all: `kiosk-mocap doctor`",
    ]
    for line in report.done:
        print(f"  {line}")
    print("Left to do:")
    for number, line in enumerate(report.todo, 1):
        print(f"  {number}. {line}")
    return 0

