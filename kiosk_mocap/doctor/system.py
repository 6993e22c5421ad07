"""Doctor's system checks: Blender for the FBX/glTF/Maya outputs, a sane clock (takes are named
by date), and the installed units (their command still there, no getty on the app's tty)."""

from __future__ import annotations

import ctypes
import ctypes.util
import datetime
import os
import re
import shlex
import shutil
import subprocess
import time
from pathlib import Path

from . import FAIL, OK, UNIT_DIR, WARN, Check, Context

BLENDER_FORMATS = {"fbx", "glb", "ma"}
TIME_ERROR = 5   # adjtimex(2): the clock is not synchronised


def find_blender() -> str | None:
    try:
        from ..handoff.fbx import find_blender as handoff_find_blender
    except ImportError:
        named = os.environ.get("KIOSK_MOCAP_BLENDER")
        return (named if os.access(named, os.X_OK) else None) if named else shutil.which("blender")
    return handoff_find_blender()


def check_blender(context: Context) -> Check:
    needed = sorted(BLENDER_FORMATS & set(context.config.jobs.formats))
    blender = find_blender()
    if blender is None:
        if needed:
            return Check("blender", FAIL, f"Blender is not found, and [jobs] formats asks for "
                         f"{', '.join(needed)}", "`sudo apt-get install blender`, or point "
                         "KIOSK_MOCAP_BLENDER at its executable")
        return Check("blender", WARN, "Blender is not found (only needed for fbx, glb and ma "
                     "outputs, which the config does not ask for)", "`sudo apt-get install blender` "
                     "before adding them to [jobs] formats")
    try:
        done = subprocess.run([blender, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return Check("blender", FAIL, f"{blender} does not run: {exc}",
                     "reinstall Blender or point KIOSK_MOCAP_BLENDER at a working one")
    version = re.search(r"Blender (\d+\.\d+(?:\.\d+)?)", done.stdout)
    if done.returncode != 0 or version is None:
        return Check("blender", FAIL, f"{blender} --version failed (exit {done.returncode})",
                     "run it by hand to see why; reinstall Blender")
    return Check("blender", OK, f"Blender {version.group(1)} at {blender}")


def clock_synchronised() -> bool | None:
    """The kernel's view (as timedatectl's NTPSynchronized): None when it cannot be asked."""
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    timex = ctypes.create_string_buffer(512)      # struct timex, modes = 0: read only
    state = libc.adjtimex(timex)
    if state < 0:
        return None
    return state != TIME_ERROR


def check_clock(context: Context) -> Check:
    now = time.time()
    installed = Path(__file__).stat().st_mtime
    today = datetime.date.fromtimestamp(now)
    if now < installed - 86400:
        return Check("clock", FAIL, f"the clock says {today}, before this software was installed "
                     f"({datetime.date.fromtimestamp(installed)}): takes would get wrong dates",
                     "set the time (`sudo timedatectl set-ntp true`, or `sudo date -s ...`); a "
                     "kiosk without network needs an RTC battery")
    takes = context.paths.spool / "takes"
    dated = sorted(p.name for p in takes.glob("????-??-??")) if takes.is_dir() else []
    if dated and dated[-1] > today.isoformat():
        return Check("clock", FAIL, f"the clock says {today} but {takes} has takes dated "
                     f"{dated[-1]}: the clock went back", "set the time (`sudo timedatectl set-ntp "
                     "true`) and check the RTC battery")
    synced = clock_synchronised()
    if synced is False:
        return Check("clock", WARN, f"the clock says {datetime.datetime.now():%Y-%m-%d %H:%M} "
                     "but is not synchronised (NTP)", "`sudo timedatectl set-ntp true` (with "
                     "network), or check the time by hand now and then")
    note = "synchronised" if synced else "synchronisation unknown"
    return Check("clock", OK, f"{datetime.datetime.now():%Y-%m-%d %H:%M %Z}".rstrip() + f" ({note})")


def _exec_start(unit: Path) -> str | None:
    for line in unit.read_text(errors="replace").splitlines():
        if line.startswith("ExecStart="):
            return line.split("=", 1)[1].lstrip("-@:+!")
    return None


def check_units(context: Context) -> list[Check]:
    from ..commands.install_system import UNITS
    installed = [UNIT_DIR / u for u in UNITS if (UNIT_DIR / u).is_file()]
    if not installed:
        return [Check("units", WARN, f"no kiosk-mocap units in {UNIT_DIR} (fine on a laptop; a "
                      "kiosk needs them)", "`sudo /opt/kiosk-mocap/bin/kiosk-mocap install-system`")]
    results = []
    stale = []
    for unit in installed:
        command = _exec_start(unit)
        if command is not None:
            program = shlex.split(command)[0]
            if not os.access(program, os.X_OK):
                stale.append(f"{unit.name} runs {program}, which is not there")
    if stale:
        results.append(Check("units", FAIL, "; ".join(stale), "run install-system again from the "
                             "installation the units should use"))
    else:
        results.append(Check("units", OK, f"{len(installed)} units installed in {UNIT_DIR}"))
    for app in sorted(UNIT_DIR.glob("*.wants/kiosk-mocap-tui@*.service")):
        tty = app.name.removeprefix("kiosk-mocap-tui@").removesuffix(".service")
        getty = list(UNIT_DIR.glob(f"*.wants/getty@{tty}.service"))
        if getty:
            results.append(Check("tty", WARN, f"both the app and a login prompt are enabled on {tty}",
                                 f"`sudo systemctl disable getty@{tty}.service`"))
    return results


CHECKS = [check_blender, check_clock, check_units]
