"""Sensor benchmark: CPU time per depth frame in the driver, against numpy unpacking alone.

    python bench/sensor.py [--frames 120] [--layouts]

1. The virtual Kinect runs as fast as possible; its isochronous transfers are captured at the
   transport seam, then fed to the driver's DepthStream in this thread: per frame, the CPU time
   (thread CPU clock) of reassembly from packets + 11-bit unpacking + conversion to mm, against
   the baseline of `unpack_11bit` alone on the same frames, measured in the same run.
2. --layouts: the transfer layout question behind the pyusb / python-libusb1 choice. The virtual
   Kinect runs in real time (8000 microframes/s, a packet is lost when no transfer is queued at
   its microframe) and the driver reads with libfreenect's 16 x 16 queued transfers, and with
   one transfer at a time as pyusb's blocking iso read does.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kiosk_mocap.sensor import protocol as P  # noqa: E402
from kiosk_mocap.sensor.depth import unpack_11bit  # noqa: E402
from kiosk_mocap.sensor.kinect import Kinect  # noqa: E402
from kiosk_mocap.sensor.sources import TestPattern  # noqa: E402
from kiosk_mocap.sensor.stream import DepthStream  # noqa: E402
from kiosk_mocap.sensor.virtual import VirtualKinect, VirtualTransport  # noqa: E402


def capture(frames: int) -> tuple[list, Kinect]:
    """Every completed transfer the virtual Kinect delivers for `frames` frames."""
    vk = VirtualKinect(source=TestPattern(count=frames))
    k = Kinect.open(VirtualTransport(vk))
    transfers = []
    done = threading.Event()
    cam = k.camera
    iso = cam.start_iso(P.EP_DEPTH, 1920, P.ISO_TRANSFERS, P.ISO_PACKETS_PER_TRANSFER,
                        lambda pk: (transfers.append([(s, bytes(d)) for s, d in pk]),
                                    vk.stats.frames_sent >= frames and done.set()),
                        lambda e: done.set())
    for reg, value in P.DEPTH_START_SEQUENCE:
        k.commands.write_register(reg, value)
    done.wait(120)
    iso.stop()
    k.close()
    return transfers, k


def driver_cost(transfers, table, max_frames):
    stream = DepthStream(table, max_queue=max_frames + 8)
    per_frame = []
    t_last = time.thread_time_ns()
    for t in transfers:
        stream.on_packets(t)
        while not stream._queue.empty():
            stream.read(timeout=1)
            now = time.thread_time_ns()
            per_frame.append((now - t_last) / 1e6)
            t_last = now
    return per_frame, stream.snapshot()


def baseline_cost(transfers, count):
    # the same packed frames, already whole: what numpy unpacking alone costs
    stream = DepthStream(__import__("numpy").zeros(2048, dtype="uint16"), max_queue=count + 8)
    for t in transfers:
        stream.reassembler.feed(t, frames := [])
        for f in frames:
            stream._queue.put(f)
    packed = [stream._queue.get().data for _ in range(stream._queue.qsize())]
    per = []
    for data in packed:
        t0 = time.thread_time_ns()
        unpack_11bit(data)
        per.append((time.thread_time_ns() - t0) / 1e6)
    return per


def layouts(seconds: float) -> None:
    print(f"\ntransfer layouts, virtual Kinect in real time, {seconds:g} s each:")
    print(f"{'layout':<34}{'frames/s':>9}{'complete':>10}{'lost pkts':>11}{'unqueued':>10}")
    for label, transfers, packets in (("libfreenect 16 x 16 queued", 16, 16),
                                      ("8 x 32 queued", 8, 32),
                                      ("pyusb-style 1 x 1936 (8 frames)", 1, 1936),
                                      ("pyusb-style 1 x 256", 1, 256)):
        vk = VirtualKinect(source=TestPattern(), realtime=True)
        with Kinect.open(VirtualTransport(vk)) as k:
            s = k.start_depth(transfers=transfers, packets_per_transfer=packets, max_queue=64)
            t0 = time.monotonic()
            n = complete = 0
            while time.monotonic() - t0 < seconds:
                try:
                    f = s.read(timeout=1.0)
                except Exception:
                    continue
                n += 1
                complete += f.complete
            elapsed = time.monotonic() - t0
            c = s.snapshot()
        print(f"{label:<34}{n / elapsed:>9.1f}{complete:>10d}{c.lost_packets:>11d}"
              f"{vk.stats.packets_unqueued:>10d}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--layouts", action="store_true")
    ap.add_argument("--seconds", type=float, default=3.0)
    args = ap.parse_args()
    transfers, k = capture(args.frames)
    per_frame, counts = driver_cost(transfers, k.mm_table, args.frames)
    base = baseline_cost(transfers, args.frames)
    # the first frames warm caches and allocators up
    d = statistics.median(per_frame[5:])
    b = statistics.median(base[5:])
    print(f"frames: {counts.frames} ({counts.packets} packets, {counts.lost_packets} lost)")
    print(f"driver: reassembly + unpack + mm   median {d:.3f} ms/frame "
          f"(p90 {statistics.quantiles(per_frame[5:], n=10)[-1]:.3f})")
    print(f"baseline: numpy unpack_11bit alone median {b:.3f} ms/frame")
    print(f"ratio driver / baseline: {d / b:.2f}")
    print(f"target < 3 ms/frame: {'met' if d < 3 else 'NOT met'} "
          f"({d * 30 / 10:.1f}% of one core at 30 Hz)")
    if args.layouts:
        layouts(args.seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
