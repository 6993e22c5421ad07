"""Real takes, real worker processes and a real redis-server for the job queue's tests."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from kiosk_mocap.formats.kinect_xml import TakeWriter
from kiosk_mocap.formats.msrc12 import read_msrc12

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
MSRC = sorted((DATA / "msrc12").glob("*.csv"))
DAY = "2026-12-21"


def write_take(spool: Path, take_id: str, seconds: float, source: int = 0, day: str = DAY) -> Path:
    """A take of real MSRC-12 Kinect motion, `seconds` long (sequences played one after another
    from `source` on), written by the live TakeWriter as the recorder would."""
    path = spool / "takes" / day / f"{take_id}.xml"
    path.parent.mkdir(parents=True, exist_ok=True)
    frames = int(round(seconds * 30))
    written, offset, index = 0, 0.0, source
    with TakeWriter(path, {"source": "MSRC-12, for the job queue's tests"}) as writer:
        while written < frames:
            take = read_msrc12(MSRC[index % len(MSRC)])
            seen = take.states.max(axis=1) > 0
            times, positions, states = take.times[seen], take.positions[seen], take.states[seen]
            n = min(len(times), frames - written)
            writer.append_many(offset + times[:n] - times[0], positions[:n], states[:n])
            written += n
            offset += times[n - 1] - times[0] + float(np.median(np.diff(times)))
            index += 1
    return path


def environment(tmp: Path, config: Path | None = None) -> dict:
    """A process environment whose queue and config are this test's own."""
    env = dict(os.environ)
    env["XDG_STATE_HOME"] = str(tmp / "state")
    env["HOME"] = str(tmp / "home")
    env.pop("STATE_DIRECTORY", None)
    env.pop("RUNTIME_DIRECTORY", None)
    if config is None:
        config = tmp / "empty.toml"
        config.write_text("")
    env["KIOSK_MOCAP_CONFIG"] = str(config)
    env["MPLCONFIGDIR"] = str(tmp / "mpl")
    return env


def kiosk(env: dict, *args, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "kiosk_mocap.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=env)


class Workers:
    """`kiosk-mocap worker` processes, each in its own process group (as systemd would run it),
    stopped (or killed) for sure when the test ends."""

    def __init__(self, env: dict, log_dir: Path):
        self.env, self.log_dir = env, log_dir
        self.procs: list[subprocess.Popen] = []

    def start(self, spool: Path, *extra, env: dict | None = None) -> subprocess.Popen:
        log = open(self.log_dir / f"worker{len(self.procs)}.log", "w")
        proc = subprocess.Popen([sys.executable, "-m", "kiosk_mocap.cli", "worker", "--spool", str(spool),
                                 *map(str, extra)], env=env or self.env, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)
        self.procs.append(proc)
        return proc

    def wait_taking_jobs(self, timeout: float = 120) -> None:
        """Until every worker started so far has a job process taking jobs (on a busy machine
        a worker's start takes seconds, and a test of how workers share jobs must not begin
        with only one of them there)."""
        wait_for(lambda: all("taking jobs" in self.log(i) for i in range(len(self.procs))),
                 timeout, "the workers to take jobs")

    def log(self, index: int) -> str:
        return (self.log_dir / f"worker{index}.log").read_text()

    def kill(self, proc: subprocess.Popen, sig=signal.SIGKILL) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        proc.wait(timeout=30)

    def stop_all(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGINT)
        deadline = time.monotonic() + 20
        for proc in self.procs:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)   # the job processes of a stuck worker too
            proc.wait(timeout=10)


def wait_for(condition, timeout: float, what: str, interval: float = 0.1):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def redis_server(tmp: Path):
    """A real redis-server on a free port, in a folder of its own, stopped at the end."""
    binary = shutil.which("redis-server")
    if binary is None:
        import pytest
        if os.environ.get("CI"):
            pytest.fail("redis-server is not installed; .ci/run installs it (apt-get install redis-server)")
        pytest.skip("redis-server is not installed (apt-get install redis-server); CI runs this test")
    folder = tmp / "redis"
    folder.mkdir()
    port = free_port()
    proc = subprocess.Popen([binary, "--port", str(port), "--bind", "127.0.0.1", "--dir", str(folder),
                             "--save", "", "--appendonly", "no", "--daemonize", "no"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        import redis
        client = redis.Redis(port=port)
        wait_for(lambda: _pings(client), 10, "redis-server to answer")
        yield f"redis://127.0.0.1:{port}/0"
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _pings(client) -> bool:
    try:
        return client.ping()
    except Exception:
        return False
