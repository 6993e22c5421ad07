"""Terminal app benchmark: what the app costs the terminal and the machine while a performer moves.

    python bench/tui.py [--seconds 60] [--size 120x40] [--sensor virtual|replay:DIR]

A capture service (`kiosk-mocap serve`) runs on the virtual Kinect with a performer (the
bundled CMU walk, across the view and back) moving all the time. The app (`kiosk-mocap tui --attach`) then runs in a pseudo-terminal
of the given size, once per profile, each for `--seconds` after a warm-up:

- default: a desktop terminal (TERM=xterm-256color, COLORTERM=truecolor);
- ssh: what sshd hands over (SSH_CONNECTION set, TERM forwarded, COLORTERM not).

Measured from outside the app: bytes it wrote to the terminal per second (everything read from
the pty's master side), its CPU share (utime + stime of the process over the wall time), and
live-view frames per second: screen updates (the pty answers Textual's synchronized-output
probe, so each update arrives bracketed by ?2026h ... ?2026l) that move the cursor into the live
view's region. The baselines, in the same run and the same pty: a bare Textual app with one
static screen-sized text, refreshed at the profile's live-view rate ("bare"): Textual does not
compare a refreshed widget with what the terminal shows, so every refresh resends all its
cells (120x40: about 6.2 KB an update, 62 KB/s at 10 Hz), which is what an app that repaints
its whole screen per frame costs. And the same app never refreshed ("idle", SSH profile only):
after its first paint it sends nothing, the floor an unchanged screen should cost.

Targets (issue 25), SSH profile: at most 40 KB/s, at most 15% of one core, at least 8
live-view frames per second.
"""

from __future__ import annotations

import argparse
import asyncio
import fcntl
import os
import re
import select
import struct
import subprocess
import sys
import tempfile
import termios
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SYNC_START = b"\x1b[?2026h"
SYNC_END = b"\x1b[?2026l"
SYNC_PROBE = b"\x1b[?2026$p"
SYNC_SUPPORTED = b"\x1b[?2026;2$y"
CURSOR_MOVE = re.compile(rb"\x1b\[(\d+);(\d+)H")
TARGETS = {"bytes_per_s": 40_000, "cpu_share": 0.15, "live_fps": 8.0}


# -- the app under test, in a pty -------------------------------------------------------------
class PtyRun:
    """A command in a new pseudo-terminal of `cols` x `rows`, its output counted and parsed."""

    def __init__(self, command: list[str], env: dict, cols: int, rows: int, region):
        self.region = region            # (x, y, width, height) of the live view, 0-based cells
        master, slave = os.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
        self.master = master
        self.process = subprocess.Popen(command, stdin=slave, stdout=slave, stderr=slave, env=env,
                                        cwd=ROOT, start_new_session=True, close_fds=True)
        os.close(slave)
        self.lock = threading.Lock()
        self.bytes = 0
        self.updates = 0
        self.live_updates = 0
        self._pending = b""
        self._stop = threading.Event()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.2)
            if not ready:
                continue
            try:
                data = os.read(self.master, 1 << 16)
            except OSError:
                return
            if not data:
                return
            if SYNC_PROBE in data:
                os.write(self.master, SYNC_SUPPORTED)
            with self.lock:
                self.bytes += len(data)
                self._count_updates(data)

    def _count_updates(self, data: bytes) -> None:
        buffer = self._pending + data
        while True:
            start = buffer.find(SYNC_START)
            if start < 0:
                self._pending = b""
                return
            end = buffer.find(SYNC_END, start)
            if end < 0:
                self._pending = buffer[start:][-(1 << 20):]
                return
            update = buffer[start:end]
            self.updates += 1
            if any(self._in_live_view(int(r) - 1, int(c) - 1) for r, c in CURSOR_MOVE.findall(update)):
                self.live_updates += 1
            buffer = buffer[end + len(SYNC_END):]

    def _in_live_view(self, row: int, col: int) -> bool:
        x, y, width, height = self.region
        return y <= row < y + height and x <= col < x + width

    def counters(self) -> tuple[int, int, int, float]:
        """(bytes, updates, live updates, CPU seconds) so far."""
        with self.lock:
            counts = (self.bytes, self.updates, self.live_updates)
        return (*counts, cpu_seconds(self.process.pid))

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._stop.set()
        self.reader.join(2)
        os.close(self.master)


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def service_fps(socket_path: Path) -> float:
    from kiosk_mocap.capture.client import CaptureClient
    with CaptureClient(socket_path, timeout_s=5) as client:
        return float(client.status()["fps"])


def measure(command, env, cols, rows, region, warmup_s: float, seconds: float,
            socket_path: Path) -> dict:
    run = PtyRun(command, env, cols, rows, region)
    try:
        time.sleep(warmup_s)
        if run.process.poll() is not None:
            raise SystemExit(f"{' '.join(command)} ended early (exit {run.process.returncode})")
        b0, u0, l0, c0 = run.counters()
        t0 = time.monotonic()
        time.sleep(seconds)
        b1, u1, l1, c1 = run.counters()
        wall = time.monotonic() - t0
        fps = service_fps(socket_path)
    finally:
        run.stop()
    return {"bytes_per_s": (b1 - b0) / wall, "cpu_share": (c1 - c0) / wall,
            "updates_per_s": (u1 - u0) / wall, "live_fps": (l1 - l0) / wall, "service_fps": fps}


# -- the baseline: a bare app repainting a static screen --------------------------------------
def bare_app(hz: float) -> None:
    from rich.text import Text
    from textual.app import App
    from textual.widgets import Static

    cols, rows = os.get_terminal_size(sys.__stderr__.fileno())
    text = Text()
    for y in range(rows):
        line = "".join("kiosk-mocap "[(x + y) % 12] for x in range(cols))
        text.append(line + ("\n" if y < rows - 1 else ""), "bold" if y % 2 else "")

    class Bare(App):
        CSS = "Static { width: 1fr; height: 1fr; }"

        def compose(self):
            yield Static(text)

        def on_mount(self):
            if hz > 0:
                self.set_interval(1 / hz, self.query_one(Static).refresh)

    Bare().run()


# -- the service and the live view's region ---------------------------------------------------
def live_view_region(cols: int, rows: int):
    """Where the live view sits on a screen of this size (the app laid out headless)."""
    from kiosk_mocap.tui.app import MocapApp

    async def lay_out():
        app = MocapApp(None)
        async with app.run_test(size=(cols, rows)) as pilot:
            await pilot.pause()
            region = app.query_one("#live").region
            return region.x, region.y, region.width, region.height

    return asyncio.run(lay_out())


def start_service(sensor: str, folder: Path) -> tuple[subprocess.Popen, Path]:
    socket_path = folder / "control.sock"
    command = [sys.executable, "-m", "kiosk_mocap.cli", "serve", "--sensor", sensor,
               "--spool", str(folder / "spool"), "--socket", str(socket_path)]
    env = dict(os.environ, XDG_STATE_HOME=str(folder / "state"))
    log = open(folder / "service.log", "w")
    service = subprocess.Popen(command, cwd=ROOT, env=env, stdout=log, stderr=log)
    from kiosk_mocap.capture.client import CaptureClient, ServiceUnavailable
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if service.poll() is not None:
            log.close()
            tail = (folder / "service.log").read_text(errors="replace").splitlines()[-15:]
            raise SystemExit("the service ended (exit %s); its log ends:\n%s"
                             % (service.returncode, "\n".join(tail)))
        try:
            with CaptureClient(socket_path, timeout_s=2) as client:
                if client.status()["state"] == "ready":      # the performer is tracked
                    return service, socket_path
        except ServiceUnavailable:
            pass
        time.sleep(0.5)
    service.terminate()
    raise SystemExit("the service did not see the performer within 120 s")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--warmup", type=float, default=5.0)
    parser.add_argument("--size", default="120x40")
    parser.add_argument("--sensor", default="virtual",
                        help="what the service watches (default virtual: the bundled CMU walk "
                             "across the view and back, rendered live)")
    parser.add_argument("--bare-app", type=float, metavar="HZ", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.bare_app is not None:
        bare_app(args.bare_app)
        return 0
    cols, rows = (int(v) for v in args.size.split("x"))
    from kiosk_mocap.tui.profile import PROFILES

    region = live_view_region(cols, rows)
    base_env = {k: v for k, v in os.environ.items()
                if k not in ("COLORTERM", "SSH_CONNECTION", "TEXTUAL_FPS", "NO_COLOR")}
    environments = {
        "default": dict(base_env, TERM="xterm-256color", COLORTERM="truecolor"),
        "ssh": dict(base_env, TERM="xterm-256color", SSH_CONNECTION="192.0.2.10 50022 192.0.2.1 22"),
    }
    results = {}
    with tempfile.TemporaryDirectory(prefix="kiosk-mocap-bench-tui-") as tmp:
        service, socket_path = start_service(args.sensor, Path(tmp))
        try:
            for name, env in environments.items():
                app = [sys.executable, "-m", "kiosk_mocap.cli", "tui", "--attach", "--socket",
                       str(socket_path)]
                results[name] = measure(app, env, cols, rows, region, args.warmup, args.seconds,
                                        socket_path)
                bare = [sys.executable, str(Path(__file__).resolve()), "--bare-app",
                        str(PROFILES[name].live_hz)]
                bare_env = dict(env, TEXTUAL_FPS=str(PROFILES[name].textual_fps))
                results[name + " bare"] = measure(bare, bare_env, cols, rows, (0, 0, cols, rows),
                                                  args.warmup, args.seconds, socket_path)
            idle = [sys.executable, str(Path(__file__).resolve()), "--bare-app", "0"]
            results["ssh idle"] = measure(idle, dict(environments["ssh"], TEXTUAL_FPS="15"), cols,
                                          rows, (0, 0, cols, rows), args.warmup, args.seconds,
                                          socket_path)
        finally:
            service.terminate()
            service.wait(20)
    print(f"kiosk-mocap tui at {cols}x{rows}, {args.seconds:g} s a run, load {os.getloadavg()[0]:.1f}")
    # CPU ms an update: what one screen update costs, which a busy machine (fewer updates)
    # changes less than the CPU share.
    print(f"{'run':<14}{'KB/s':>9}{'CPU %':>8}{'live fps':>10}{'updates/s':>11}"
          f"{'CPU ms/update':>15}{'service fps':>13}")
    for name, r in results.items():
        per_update = r["cpu_share"] * 1000 / r["updates_per_s"] if r["updates_per_s"] else 0.0
        print(f"{name:<14}{r['bytes_per_s'] / 1000:>9.1f}{r['cpu_share'] * 100:>8.1f}"
              f"{r['live_fps']:>10.1f}{r['updates_per_s']:>11.1f}{per_update:>15.1f}"
              f"{r['service_fps']:>13.1f}")
    for name in environments:
        app, bare = results[name], results[name + " bare"]
        print(f"{name}: bytes {app['bytes_per_s'] / bare['bytes_per_s']:.2f}x the bare app's, "
              f"CPU {app['cpu_share'] / max(bare['cpu_share'], 1e-9):.2f}x")
    ssh = results["ssh"]
    checks = [("bytes/s", ssh["bytes_per_s"] <= TARGETS["bytes_per_s"], f"{ssh['bytes_per_s'] / 1000:.1f} KB/s <= 40"),
              ("CPU", ssh["cpu_share"] <= TARGETS["cpu_share"], f"{ssh['cpu_share'] * 100:.1f}% <= 15%"),
              ("live fps", ssh["live_fps"] >= TARGETS["live_fps"], f"{ssh['live_fps']:.1f} >= 8")]
    for what, ok, detail in checks:
        print(f"ssh target {what}: {'met' if ok else 'NOT met'} ({detail})")
    if ssh["service_fps"] < PROFILES["ssh"].live_hz:
        print(f"note: the service itself processed {ssh['service_fps']:.1f} frames/s, fewer than "
              f"the {PROFILES['ssh'].live_hz:g} the SSH profile asks for: the machine was too busy "
              "for these figures (run it on a quiet one)")
    return 0 if all(ok for _, ok, _ in checks) else 1


if __name__ == "__main__":
    sys.exit(main())
