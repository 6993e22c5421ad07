"""The capture service under a steady load, against the tracker alone in the same run.

    python bench/capture.py [--seconds 120] [--scene DIR] [--keep DIR]
    python bench/capture.py --soak MINUTES [--scene DIR]

The service (`kiosk-mocap serve`, a process of its own) replays a prerendered recording
(`--sensor replay:DIR`, so rendering does not compete with it): real CMU motion (subject 01
on a playground, 10 s forward and back again, looped), made once here or given with --scene. Two viewers stay
subscribed (15 and 30 Hz, decoding every silhouette) while it records one take for
`--seconds`. Printed: per-frame latency from the frame's arrival (its last USB packet) to the
take write, median and p99 (the service's own measurement over the last 4096 frames), the
service's CPU share of one core (from /proc), also without the virtual Kinect's emulated
device and bus (they run in the service's process, but on a real Kinect they are its
hardware), frames dropped, events the viewers got; and the tracker alone (the same model,
one core) on the same frames, in this process, before the service starts. Targets (issue 23): median under 25 ms, p99 under 33 ms, 0 frames dropped,
under 60% of one core.

--soak MINUTES: a kiosk visit scene instead (a person walks in, stands, walks out, again and
again) in auto mode, so a take is recorded every visit, while viewers connect and leave every
few seconds. Printed: the service's resident memory and open file descriptors at rest (auto
mode off for a moment, no take open, no viewer) after the first minute and at the end
(targets: growth under 5 MB, none leaked; any descriptor more at the end is named), takes
recorded and whether every one is valid once the service has stopped (sidecar complete and
matching, readable), frames dropped.
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402

from capture_scenes import playground_render, visit_render  # noqa: E402
from kiosk_mocap.capture.client import CaptureClient, ServiceUnavailable, decode_silhouette  # noqa: E402
from kiosk_mocap.formats import sidecar  # noqa: E402
from kiosk_mocap.formats.fakenect import FakenectReader  # noqa: E402
from kiosk_mocap.formats.kinect_xml import read_take  # noqa: E402
from kiosk_mocap.sensor.depth import (FALLBACK_CALIBRATION, intrinsics_from_calibration,  # noqa: E402
                                      raw_to_mm, raw_to_mm_table)
from kiosk_mocap.tracking.model import TrackerModel  # noqa: E402
from kiosk_mocap.tracking.tracker import Tracker  # noqa: E402

TICK = os.sysconf("SC_CLK_TCK")
BUS_THREAD = "virtual-kinect-iso"      # kiosk_mocap/sensor/virtual/bus.py


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def open_fds(pid: int) -> list[str]:
    """What each of the process's descriptors is open on."""
    fds = Path(f"/proc/{pid}/fd")
    return sorted(os.readlink(fds / fd) for fd in os.listdir(fds))


def tracker_alone(scene: Path, frames: int = 150) -> tuple[float, float]:
    """Median and p99 ms a frame of the tracker by itself on the scene's frames."""
    reader = FakenectReader(scene)
    cal = reader.calibration or FALLBACK_CALIBRATION
    table = raw_to_mm_table(cal)
    tracker = Tracker(intrinsics_from_calibration(cal), TrackerModel.load())
    times = []
    for k, (_, raw) in enumerate(reader.depth_frames()):
        if k >= frames:
            break
        mm = raw_to_mm(raw, table)
        t = time.perf_counter()
        tracker.update(mm)
        times.append(time.perf_counter() - t)
    times = times[15:]                         # the segmentation learning the room first
    return statistics.median(times) * 1e3, float(np.percentile(times, 99)) * 1e3


class Viewer(threading.Thread):
    """A subscribed viewer that decodes what it is sent, for `seconds` or until stopped."""

    def __init__(self, socket: Path, hz: float, seconds: float | None = None):
        super().__init__(daemon=True)
        self.socket, self.hz, self.seconds = socket, hz, seconds
        self.events = 0
        self.silhouettes = 0
        self.stop = threading.Event()

    def run(self) -> None:
        deadline = None if self.seconds is None else time.monotonic() + self.seconds
        try:
            with CaptureClient(self.socket).subscribe(hz=self.hz) as sub:
                while not self.stop.is_set() and (deadline is None or time.monotonic() < deadline):
                    event = sub.next(timeout_s=1.0)
                    if event is None:
                        continue
                    self.events += 1
                    if event.get("silhouette"):
                        decode_silhouette(event["silhouette"])
                        self.silhouettes += 1
        except ServiceUnavailable:
            pass


def start_service(scene: Path, work: Path, *extra: str) -> tuple[subprocess.Popen, Path]:
    socket = Path(tempfile.mkdtemp(prefix="kmc-bench-")) / "control.sock"
    log = open(work / "serve.log", "wb")
    proc = subprocess.Popen([sys.executable, "-m", "kiosk_mocap.cli", "serve", "--sensor",
                             f"replay:{scene}", "--spool", str(work / "spool"), "--socket",
                             str(socket), "--free-space-floor", "0", *extra],
                            stdout=log, stderr=subprocess.STDOUT, cwd=ROOT,
                            # its takes queue jobs: into a queue of its own, not the user's
                            env={**os.environ, "XDG_STATE_HOME": str(work / "state")})
    client = CaptureClient(socket)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SystemExit(f"serve exited: see {work / 'serve.log'}")
        try:
            if client.status()["state"] != "sensor-lost":
                return proc, socket
        except ServiceUnavailable:
            pass
        time.sleep(0.2)
    proc.kill()
    raise SystemExit("the service did not start streaming within 2 minutes")


def stop_service(proc: subprocess.Popen, socket: Path) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    shutil.rmtree(socket.parent, ignore_errors=True)


def wait_for_person(client: CaptureClient, timeout_s: float = 60) -> None:
    deadline = time.monotonic() + timeout_s
    while client.status()["state"] != "ready":
        if time.monotonic() > deadline:
            raise SystemExit("nobody was tracked within a minute")
        time.sleep(0.05)


def steady(args, scene: Path, work: Path) -> None:
    print("tracker alone on the same frames (this process, one core) ...", flush=True)
    alone_med, alone_p99 = tracker_alone(scene)
    proc, socket = start_service(scene, work, "--max-take", str(args.seconds + 30))
    client = CaptureClient(socket)
    try:
        viewers = [Viewer(socket, 15), Viewer(socket, 30)]
        for v in viewers:
            v.start()
        time.sleep(2)
        wait_for_person(client)
        before = client.status()
        cpu0, t0 = cpu_seconds(proc.pid), time.monotonic()
        client.record(countdown_s=0, duration_s=args.seconds)
        while client.status()["state"] in ("countdown", "recording"):
            time.sleep(0.5)
        wall, cpu = time.monotonic() - t0, cpu_seconds(proc.pid) - cpu0
        after = client.status()
        for v in viewers:
            v.stop.set()
            v.join(5)
    finally:
        client.close()
        stop_service(proc, socket)
    take = after["last_take"]
    timing = after["timing"]
    dropped = after["dropped_frames"] - before["dropped_frames"]
    load = os.getloadavg()
    print(f"capture service, {wall:.0f} s recording {take['id']} ({take['frames']} frames, "
          f"{take['status']}) from replay:{scene.name}, two viewers; load average "
          f"{load[0]:.1f} {load[1]:.1f} {load[2]:.1f} on {os.cpu_count()} cores")
    print(f"  arrival -> written: median {timing['latency_ms_median']:.1f} ms, p99 "
          f"{timing['latency_ms_p99']:.1f} ms (last {timing['frames']} frames)   targets < 25, < 33")
    print(f"  tracker alone: median {alone_med:.1f} ms, p99 {alone_p99:.1f} ms; the service's "
          f"median is {timing['latency_ms_median'] / alone_med:.2f}x it (its own tracker step "
          f"{timing['track_ms_median']:.1f} ms)")
    # The virtual Kinect's bus thread is the emulated device and host controller (a real
    # Kinect's hardware) plus our packet reassembly (the driver, which stays on a real one).
    def bus_s(status):
        return status["cpu_s"]["threads"].get(BUS_THREAD, 0.0)
    reassembly = after["cpu_s"]["usb_reassembly"] - before["cpu_s"]["usb_reassembly"]
    emulated = bus_s(after) - bus_s(before) - reassembly
    print(f"  CPU: {100 * cpu / wall:.0f}% of one core, of which the virtual Kinect's emulated "
          f"device {100 * emulated / wall:.0f}%: {100 * (cpu - emulated) / wall:.0f}% without "
          f"it (packet reassembly {100 * reassembly / wall:.1f}% kept)   target < 60%")
    print(f"  frames dropped: {dropped} of {take['frames'] + dropped}; fps {after['fps']:.1f}"
          f"   target 0")
    print(f"  viewers: {viewers[0].events} events at 15 Hz, {viewers[1].events} at 30 Hz "
          f"({viewers[0].silhouettes + viewers[1].silhouettes} silhouettes decoded)")


def quiet_moment(client: CaptureClient, timeout_s: float = 60) -> tuple[float, list[str]]:
    """Resident MB and open descriptors with auto mode off, no take open and no viewer: the
    same state at the start and the end, so that a take's two descriptors (the XML and its
    fsync twin) or a viewer's socket are not counted as leaks."""
    client.auto(False)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        status = client.status()
        if status["state"] in ("waiting", "ready") and status["viewers"] == 0:
            break
        time.sleep(0.5)
    else:
        raise SystemExit(f"the service did not come to rest: {status['state']}, "
                         f"{status['viewers']} viewers")
    return rss_mb(status["pid"]), open_fds(status["pid"])


def soak(args, scene: Path, work: Path) -> None:
    proc, socket = start_service(scene, work, "--auto", "--countdown", "1", "--min-take", "1")
    client = CaptureClient(socket)
    stop = threading.Event()
    comings = []

    def viewers_come_and_go() -> None:
        rng = random.Random(1)
        while not stop.is_set():
            v = Viewer(socket, rng.choice((2, 5, 15, 30)), seconds=rng.uniform(1, 8))
            v.start()
            comings.append(v)
            stop.wait(rng.uniform(0.5, 4))
            while len([c for c in comings if c.is_alive()]) > 3:
                stop.wait(0.2)

    def churn_for(seconds: float) -> None:
        stop.clear()
        churn = threading.Thread(target=viewers_come_and_go, daemon=True)
        churn.start()
        time.sleep(seconds)
        stop.set()
        churn.join(10)
        for v in comings:
            v.join(10)

    try:
        # a first minute of takes and viewers: what is made once (the queue's connection,
        # caches) is made before the start is measured
        churn_for(min(60, args.soak * 60 / 4))
        start = (*quiet_moment(client), client.status())
        client.auto(True)
        churn_for(args.soak * 60)
        end = (*quiet_moment(client), client.status())
    finally:
        client.close()
        stop_service(proc, socket)
    # every take in the spool, the one SIGTERM closed included, checked once the service is gone
    xmls = sorted((work / "spool" / "takes").glob("*/*.xml"))
    valid = 0
    for xml in xmls:
        try:
            if sidecar.verify(xml) and sidecar.read_sidecar(xml)["status"] == "complete":
                read_take(xml)
                valid += 1
            else:
                print(f"  {xml.name}: its sidecar does not match it or says it is unfinished")
        except Exception as exc:                 # reported, not raised: the soak goes on
            print(f"  {xml.name}: {exc}")
    load = os.getloadavg()
    print(f"soak: {args.soak:g} min of auto mode on replay:{scene.name}, {len(comings)} "
          f"viewers came and went; load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    print(f"  resident memory {start[0]:.1f} MB -> {end[0]:.1f} MB ({end[0] - start[0]:+.1f} MB)"
          f"   target growth < 5 MB")
    print(f"  open file descriptors {len(start[1])} -> {len(end[1])}   target none leaked")
    for target, more in sorted((Counter(end[1]) - Counter(start[1])).items()):
        print(f"    {more} more at the end: {target}")
    print(f"  takes: {len(xmls)} recorded, {valid} valid   target all valid")
    print(f"  frames dropped during the soak: {end[2]['dropped_frames'] - start[2]['dropped_frames']}"
          f" of {end[2]['frames'] - start[2]['frames']}   target 0")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--soak", type=float, default=None, metavar="MINUTES")
    ap.add_argument("--scene", type=Path, default=None,
                    help="a prerendered recording to replay (default: rendered here)")
    ap.add_argument("--keep", type=Path, default=None, help="keep the spool and log here")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="kiosk-mocap-bench-"))
    try:
        scene = args.scene
        if scene is None:
            print("rendering the scene ...", flush=True)
            scene = (visit_render(work / "visit") if args.soak else
                     playground_render(work / "playground"))
        (soak if args.soak else steady)(args, scene, work)
    finally:
        if args.keep is not None:
            shutil.copytree(work, args.keep, dirs_exist_ok=True,
                            ignore=shutil.ignore_patterns("playground", "visit"))
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
