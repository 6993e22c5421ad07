"""Reading unit files, and starting a unit's ExecStart the way systemd would start it, for tests
on machines where systemd is not PID 1."""

from __future__ import annotations

import contextlib
import os
import shlex
import signal
import subprocess
import uuid
from pathlib import Path


def unit_lines(path: Path) -> dict[str, list[str]]:
    """key -> every value it is given (comments and section headers dropped)."""
    keys: dict[str, list[str]] = {}
    for line in path.read_text().splitlines():
        if "=" in line and not line.lstrip().startswith(("#", ";", "[")):
            key, value = line.split("=", 1)
            keys.setdefault(key.strip(), []).append(value.strip())
    return keys


def _database(root: Path, name: str) -> dict[str, list[str]]:
    return {line.split(":")[0]: line.split(":") for line in (root / "etc" / name).read_text().splitlines()}


class UnitProcess:
    """A unit's ExecStart started as systemd would: its User=, Group=, SupplementaryGroups=
    (numeric ids from the test root's passwd and group, so the names need not exist on the
    host), Environment=, WorkingDirectory=, UMask=, NoNewPrivileges=, StateDirectory= and
    RuntimeDirectory= (made under the test root, owned by the user, their variables set),
    $NOTIFY_SOCKET and $WATCHDOG_USEC for Type=notify, and stdout/stderr to a file named by
    $JOURNAL_STREAM as journald's stream is. The config is the test root's (via
    $KIOSK_MOCAP_CONFIG), since /etc is the host's. Specifiers %S, %t, %I are the test root's."""

    def __init__(self, unit: Path, root: Path, config: Path, log: Path, *, instance: str = "tty9",
                 notify_socket: Path | None = None):
        self.keys = keys = unit_lines(unit)
        specifiers = {"%S": str(root / "var/lib"), "%t": str(root / "run"), "%I": instance,
                      "%i": instance}

        def expand(value: str) -> str:
            for specifier, replacement in specifiers.items():
                value = value.replace(specifier, replacement)
            return value

        self.argv = shlex.split(expand(keys["ExecStart"][0]))
        passwd, group = _database(root, "passwd"), _database(root, "group")
        user = keys["User"][0]
        _, _, uid, primary_gid, _, home, shell = passwd[user]
        gid = group[keys["Group"][0]][2] if "Group" in keys else primary_gid
        supplementary = [group[name][2] for value in keys.get("SupplementaryGroups", [])
                         for name in value.split()]
        self.uid, self.gid = int(uid), int(gid)
        env = {"PATH": "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin", "LANG": "C.UTF-8",
               "HOME": home, "USER": user, "LOGNAME": user, "SHELL": shell,
               "INVOCATION_ID": uuid.uuid4().hex, "KIOSK_MOCAP_CONFIG": str(config)}
        for value in keys.get("Environment", []):
            env.update(item.split("=", 1) for item in shlex.split(value))
        for kind, base, variable in (("StateDirectory", root / "var/lib", "STATE_DIRECTORY"),
                                     ("RuntimeDirectory", root / "run", "RUNTIME_DIRECTORY")):
            if kind in keys:
                folder = base / keys[kind][0]
                folder.mkdir(parents=True, exist_ok=True)
                os.chown(folder, self.uid, self.gid)
                folder.chmod(int(keys.get(kind + "Mode", ["0755"])[0], 8))
                env[variable] = str(folder)
        if keys.get("Type") == ["notify"]:
            env["NOTIFY_SOCKET"] = str(notify_socket)
            if "WatchdogSec" in keys:
                env["WATCHDOG_USEC"] = str(int(float(keys["WatchdogSec"][0]) * 1_000_000))
        self.log_path = log
        self.log = open(log, "ab")
        st = os.fstat(self.log.fileno())
        env["JOURNAL_STREAM"] = f"{st.st_dev}:{st.st_ino}"
        self.env = env
        self.cwd = expand(keys["WorkingDirectory"][0]).lstrip("-") if "WorkingDirectory" in keys else "/"
        self.umask = int(keys.get("UMask", ["0022"])[0], 8)
        self.command = ["setpriv", f"--reuid={uid}", f"--regid={gid}",
                        f"--groups={','.join(supplementary)}" if supplementary else "--clear-groups",
                        *(["--no-new-privs"] if keys.get("NoNewPrivileges") == ["yes"] else []),
                        "--", *self.argv]
        self.process: subprocess.Popen | None = None

    def start(self) -> "UnitProcess":
        # A session of its own stands in for the unit's cgroup: stop and close reach every
        # process the service started (the worker's job processes), as KillMode=control-group.
        self.process = subprocess.Popen(self.command, env=self.env, cwd=self.cwd, umask=self.umask,
                                        stdin=subprocess.DEVNULL, stdout=self.log, stderr=self.log,
                                        start_new_session=True)
        return self

    def _signal_all(self, signum: int) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.process.pid, signum)

    def stop(self, timeout_s: float) -> int:
        """SIGTERM to every process, as `systemctl stop` sends; SIGKILL after `timeout_s`
        (TimeoutStopSec)."""
        assert self.process is not None
        self._signal_all(signal.SIGTERM)
        try:
            return self.process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self._signal_all(signal.SIGKILL)
            self.process.wait(10)
            raise

    def close(self) -> None:
        if self.process is not None:
            self._signal_all(signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.process.wait(10)
        self.log.close()

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")
