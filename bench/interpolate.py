"""Benchmark: joining and gap filling on a one-hour take, against reading the same take alone.

    python bench/interpolate.py [--minutes 60] [--repeat 3] [--workdir DIR]

It writes a take of real Kinect motion (the MSRC-12 takes in ../shared/data/msrc12 one after
another, 30 frames a second, 108,000 frames for an hour) with the live TakeWriter, blanks 0.3 s
of one joint at a random place every 2 seconds (NotTracked), and times in this process,
`--repeat` times each (medians):

- read: kinect_xml.read_take of the file (the baseline);
- join: the take cut in two halves joined again, by slerp and by spline (auto transition);
- fill: every gap up to 0.5 s filled, by each method.

It prints seconds, frames per second and the ratio to the read time.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
from msrc_take import write_msrc_take  # noqa: E402


def timed(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--workdir", type=Path)
    args = parser.parse_args()

    from kiosk_mocap.formats.kinect_xml import read_take
    from kiosk_mocap.motion.fill import METHODS as FILL_METHODS, fill_gaps
    from kiosk_mocap.motion.transition import join_takes
    from kiosk_mocap.skeleton import Take

    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="kiosk-bench-"))
    workdir.mkdir(parents=True, exist_ok=True)
    frames = int(args.minutes * 60 * 30)
    xml = workdir / "hour.xml"
    start = time.perf_counter()
    write_msrc_take(xml, frames, blank_every_s=2.0)
    print(f"take: {frames} frames ({args.minutes:g} min at 30 fps), {xml.stat().st_size / 1e6:.0f} MB "
          f"of XML, written in {time.perf_counter() - start:.1f} s")

    take = read_take(xml)
    half = len(take) // 2
    first = Take(take.times[:half], take.positions[:half], take.states[:half], dict(take.meta))
    second = Take(take.times[half:] - take.times[half], take.positions[half:], take.states[half:])
    rows = [("read_take (baseline)", timed(lambda: read_take(xml), args.repeat))]
    for method in ("slerp", "spline"):
        rows.append((f"join two halves, {method}",
                     timed(lambda m=method: join_takes([first, second], method=m), args.repeat)))
    gaps = None
    for method in FILL_METHODS:
        def run(m=method):
            nonlocal gaps
            gaps = fill_gaps(take.times, take.positions, take.states, m, 0.5)
        rows.append((f"fill, {method}", timed(run, args.repeat)))
    print(f"gaps: {len(gaps.gaps)} ({gaps.filled_samples} joint samples filled, "
          f"{gaps.too_long} too long, {gaps.at_ends} at the ends)")
    base = rows[0][1]
    print(f"{'':<28} {'seconds':>8} {'frames/s':>12} {'x read':>8}   (median of {args.repeat})")
    for label, seconds in rows:
        print(f"{label:<28} {seconds:>8.3f} {frames / seconds:>12.0f} {seconds / base:>8.3f}")


if __name__ == "__main__":
    main()
