"""Each unit's ExecStart started as the unit would start it (tests/systemd_units.py: its user and
groups, environment, working directory, state and runtime directories, a real $NOTIFY_SOCKET),
from an installation made by install-system, and seen to come up: serve says READY=1 and pings
the watchdog and answers on its socket, the worker beats, the batch finishes, the app draws the
kiosk screen on a terminal. Then stopped with SIGTERM, as `systemctl stop` does."""

import json
import os
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

from kiosk_mocap.cli import COMMANDS
from kiosk_mocap.doctor import Context
from kiosk_mocap.doctor.services import check_service, check_worker
from other_user import installation_for
from systemd_units import UnitProcess

USER = "nobody"    # exists on every host; the units are installed with --user nobody


def need(command: str):
    if command not in COMMANDS:
        pytest.skip(f"`kiosk-mocap {command}` has not landed yet")


@pytest.fixture(scope="module")
def installed():
    """A test root other users can reach, with an installation nobody may run and the units
    install-system wrote for it."""
    if shutil.which("setpriv") is None or shutil.which("systemd-sysusers") is None:
        pytest.skip("needs setpriv and systemd-sysusers")
    top = Path(tempfile.mkdtemp(prefix="kiosk-mocap-units-"))
    top.chmod(0o755)
    try:
        command = installation_for(USER, top / "opt")
        root = top / "root"
        (root / "etc").mkdir(parents=True)
        (root / "etc/passwd").write_text(f"{USER}:x:65534:65534:{USER}:/nonexistent:/usr/sbin/nologin\n")
        done = subprocess.run([str(command), "install-system", "--prefix", str(root), "--user", USER],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        config = root / "etc/kiosk-mocap/config.toml"
        # The shipped example with the spool moved into the test root (the state and the
        # socket follow $STATE_DIRECTORY and $RUNTIME_DIRECTORY), and a sensor that is here.
        config.write_text(config.read_text()
                          .replace('# source = "auto"', 'source = "virtual:pattern"')
                          .replace('# spool = ""', f'spool = "{root}/var/spool/kiosk-mocap"'))
        yield root, config, command
    finally:
        shutil.rmtree(top, ignore_errors=True)


def unit(installed, name: str, **kwargs) -> UnitProcess:
    root, config, _ = installed
    return UnitProcess(root / "etc/systemd/system" / name, root, config,
                       root / f"{name}.journal", **kwargs)


class NotifySocket:
    """The datagram socket systemd listens on for sd_notify."""

    def __init__(self, path: Path):
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(path))
        path.chmod(0o777)      # the service user sends to it
        self.path = path

    def wait_for(self, wanted: str, timeout_s: float) -> list[str]:
        deadline = time.monotonic() + timeout_s
        seen = []
        while time.monotonic() < deadline:
            self.sock.settimeout(max(0.01, deadline - time.monotonic()))
            try:
                message = self.sock.recv(4096).decode()
            except socket.timeout:
                break
            seen += message.splitlines()
            if wanted in message.splitlines():
                return seen
        raise AssertionError(f"no {wanted} within {timeout_s} s; got {seen}")

    def close(self):
        self.sock.close()


def test_the_installed_units_run_the_installation_as_the_user(installed):
    root, _, command = installed
    serve = unit(installed, "kiosk-mocap-serve.service")
    assert serve.argv[:2] == [str(command), "serve"]
    assert serve.env["STATE_DIRECTORY"] == str(root / "var/lib/kiosk-mocap")
    assert serve.cwd == str(root / "var/lib/kiosk-mocap")
    assert serve.uid == 65534 and (root / "var/spool/kiosk-mocap").stat().st_uid == 65534
    serve.close()


def test_serve_comes_up_notifies_and_pings_the_watchdog_then_stops_on_sigterm(installed):
    need("serve")
    root, config, _ = installed
    notify = NotifySocket(root / "notify.sock")
    serve = unit(installed, "kiosk-mocap-serve.service", notify_socket=notify.path)
    try:
        serve.start()
        notify.wait_for("READY=1", 90)
        notify.wait_for("WATCHDOG=1", float(serve.keys["WatchdogSec"][0]))
        control = root / "run/kiosk-mocap/control.sock"
        from kiosk_mocap.capture.client import CaptureClient
        with CaptureClient(control, timeout_s=10) as client:
            status = client.status()
        assert status["state"] in ("waiting", "ready")
        assert control.stat().st_uid == 65534          # made by the unit's user
        # doctor's service check sees it answer, and then not
        context = Context.load(config, socket=control)
        assert check_service(context).status == "ok"
        assert serve.stop(float(serve.keys["TimeoutStopSec"][0])) == 0
        stopped = check_service(context)
        assert stopped.status == "fail" and "does not answer" in stopped.message
    finally:
        serve.close()
        notify.close()
    log = serve.output().splitlines()
    assert log and all(line.startswith("<") for line in log), log    # journald's priority prefix


def test_the_worker_comes_up_and_beats(installed):
    need("worker")
    root, config, _ = installed
    from kiosk_mocap.config import load_config
    from kiosk_mocap.jobs import worker_heartbeats
    worker = unit(installed, "kiosk-mocap-worker.service")
    try:
        worker.start()
        deadline = time.monotonic() + 60
        beats = []
        while not beats and time.monotonic() < deadline and worker.process.poll() is None:
            time.sleep(0.5)
            if (root / "var/lib/kiosk-mocap/queue.db").exists():
                with pytest.MonkeyPatch.context() as env:
                    env.setenv("STATE_DIRECTORY", worker.env["STATE_DIRECTORY"])
                    beats = worker_heartbeats(load_config(config), root / "var/spool/kiosk-mocap")
        assert beats, worker.output()
        with pytest.MonkeyPatch.context() as env:
            env.setenv("STATE_DIRECTORY", worker.env["STATE_DIRECTORY"])
            alive = check_worker(Context.load(config))
        assert alive.status == "ok", alive
        # killed as by the OOM killer: its last beat is fresh, but its process is gone
        worker.process.kill()
        worker.process.wait(10)
        with pytest.MonkeyPatch.context() as env:
            env.setenv("STATE_DIRECTORY", worker.env["STATE_DIRECTORY"])
            gone = check_worker(Context.load(config))
        assert gone.status == "fail" and "no worker alive" in gone.message, gone
    finally:
        worker.close()


def test_the_nightly_batch_runs_to_the_end(installed):
    need("batch")
    batch = unit(installed, "kiosk-mocap-batch.service")
    try:
        batch.start()
        assert batch.process.wait(120) == 0, batch.output()
    finally:
        batch.close()


def connected(screen: str) -> bool:
    """The kiosk's instruction once the app hears a streaming service: step up, or hold still
    when someone is in view already (the virtual performer may be there from the first frame)."""
    text = screen.lower()
    return "step onto the mark" in text or "hold still" in text


def test_the_app_draws_on_a_terminal_while_serve_runs(installed):
    need("serve")
    need("tui")
    if shutil.which("tmux") is None:
        pytest.skip("tmux is not installed")
    root, _, _ = installed
    notify = NotifySocket(root / "notify-tui.sock")
    serve = unit(installed, "kiosk-mocap-serve.service", notify_socket=notify.path)
    app = unit(installed, "kiosk-mocap-tui@.service", instance="tty1")
    session = f"kiosk-mocap-unit-{os.getpid()}"
    try:
        serve.start()
        notify.wait_for("READY=1", 90)
        # StandardInput=tty: a terminal of its own, here a tmux pane of the VT's size
        env = " ".join(f"{k}={json.dumps(v)}" for k, v in app.env.items())
        inner = f"cd {app.cwd} && env -i {env} {' '.join(map(json.dumps, app.command))}"
        subprocess.run(["tmux", "new-session", "-d", "-s", session, "-x", "80", "-y", "25", inner],
                       check=True, timeout=30)
        deadline = time.monotonic() + 60
        screen = ""
        while time.monotonic() < deadline:
            time.sleep(1)
            screen = subprocess.run(["tmux", "capture-pane", "-p", "-t", session],
                                    capture_output=True, text=True, timeout=30).stdout
            if connected(screen):
                break
        assert connected(screen), screen
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True, timeout=30)
        serve.close()
        app.close()
        notify.close()
