"""Running the real capture service for tests: `kiosk-mocap serve` as a process of its own on
a prerendered scene, with its own spool and socket, stopped (and never left running) at the end."""

from __future__ import annotations

import atexit
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from capture_scenes import visit_render

from kiosk_mocap.capture.client import CaptureClient, ServiceUnavailable

_SCENES: dict[str, Path] = {}
_SCENE_ROOT: list[Path] = []


def scene(name: str = "visit") -> Path:
    """A rendered scene, made once per test run."""
    if name not in _SCENES:
        if not _SCENE_ROOT:
            root = Path(tempfile.mkdtemp(prefix="kiosk-mocap-scenes-"))
            atexit.register(shutil.rmtree, root, ignore_errors=True)
            _SCENE_ROOT.append(root)
        _SCENES[name] = visit_render(_SCENE_ROOT[0] / name, empty_s=0.6, walk_s=1.0,
                                     stand_s=5.0)
    return _SCENES[name]


def short_socket_dir() -> Path:
    # Unix socket paths are limited to 107 bytes; pytest's tmp_path can be longer.
    path = Path(tempfile.mkdtemp(prefix="kmc-"))
    return path


class Service:
    """`kiosk-mocap serve` in a child process."""

    def __init__(self, spool: Path, sensor: str, *args: str, socket: Path | None = None,
                 env: dict | None = None, preexec=None):
        self.spool = spool
        self._sockdir = None
        if socket is None:
            self._sockdir = short_socket_dir()
            socket = self._sockdir / "control.sock"
        self.socket = socket
        self.log = spool.parent / f"serve-{os.getpid()}-{time.monotonic_ns()}.log"
        cmd = [sys.executable, "-m", "kiosk_mocap.cli", "serve", "--sensor", sensor,
               "--spool", str(spool), "--socket", str(socket), "--countdown", "0.5",
               "--free-space-floor", "0", "--min-take", "0.5", *args]
        self._log_file = open(self.log, "wb")
        self.proc = subprocess.Popen(cmd, stdout=self._log_file, stderr=subprocess.STDOUT,
                                     env={**os.environ, **(env or {})}, preexec_fn=preexec)
        self.client = CaptureClient(socket, timeout_s=20)

    def wait_streaming(self, timeout_s: float = 90.0) -> dict:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise AssertionError(f"serve exited with {self.proc.returncode}:\n{self.text()}")
            try:
                status = self.client.status()
                if status["state"] != "sensor-lost":
                    return status
            except ServiceUnavailable:
                pass
            time.sleep(0.2)
        raise AssertionError(f"the service did not start streaming:\n{self.text()}")

    def text(self) -> str:
        if not self._log_file.closed:
            self._log_file.flush()
        return self.log.read_text(errors="replace")

    def signal(self, sig: int) -> None:
        self.proc.send_signal(sig)

    def stop(self, timeout_s: float = 20.0) -> int:
        self.client.close()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log_file.close()
        if self._sockdir is not None:
            shutil.rmtree(self._sockdir, ignore_errors=True)
        return self.proc.returncode

    def kill(self) -> None:
        self.proc.kill()
        self.proc.wait()


def tracked_well(event) -> bool:
    """A state event with a person tracked in most of their joints."""
    return event["event"] == "state" and event["state"] == "ready" \
        and event["counts"]["tracked"] >= 10


def start_recording(client, events) -> dict:
    """Record (no countdown) once a person is tracked; the event with 20 frames in the take."""
    wait_for(events, tracked_well, what="a tracked person")
    client.record(countdown_s=0)
    return wait_for(events, lambda e: e["event"] == "state" and e["state"] == "recording"
                    and e["take"]["frames"] >= 20, what="20 recorded frames")


def wait_for(subscription, predicate, timeout_s: float = 60.0, what: str = "an event"):
    """The first event for which predicate(event) is true."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        event = subscription.next(timeout_s=max(0.1, deadline - time.monotonic()))
        if event is not None and predicate(event):
            return event
    raise AssertionError(f"no {what} within {timeout_s:g} s")


_PRIMED = ("import sys\nfrom kiosk_mocap.cli import build_parser, main\nbuild_parser()\n"
           "print('ready', flush=True)\nsys.stdin.readline()\nsys.exit(main(sys.argv[1:]))\n")


class PrimedCtl:
    """`kiosk-mocap ctl ...` in a process that has done its imports and waits for `go()`: on a
    loaded machine a fresh process can take seconds to start, longer than a person stands."""

    def __init__(self, socket: Path, *args: str):
        self.proc = subprocess.Popen([sys.executable, "-c", _PRIMED, "ctl", "--socket",
                                      str(socket), *args], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert self.proc.stdout.readline().strip() == "ready"

    def go(self, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
        out, err = self.proc.communicate("go\n", timeout=timeout_s)
        return subprocess.CompletedProcess(self.proc.args, self.proc.returncode,
                                           out.removeprefix("ready\n"), err)


def ctl(socket: Path, *args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "kiosk_mocap.cli", "ctl", "--socket",
                           str(socket), *args], capture_output=True, text=True,
                          timeout=timeout_s)
