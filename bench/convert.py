"""Benchmark: converting a one-hour take to BVH, against parsing the same XML alone.

    python bench/convert.py [--minutes 60] [--repeat 3] [--workdir DIR]

It writes a take of real Kinect motion (the MSRC-12 takes in ../shared/data/msrc12, one after
another with their own timestamps, to 30 frames a second for the given minutes) with the live
TakeWriter, then times in separate processes, `--repeat` times each:

- the floor: lxml iterparse over the file, frame elements cleared as they end (no values read);
- the full conversion: `kiosk-mocap convert TAKE.xml` (read, fix the skeleton, solve rotations,
  resample, write BVH, measure the accuracy). Reading a take this long uses one worker process
  per core (the floor is one process); the workers' peak memory is printed too.

It prints seconds, frames per second and peak RSS for both (medians), and the ratio. Targets:
conversion within 2x of the floor; peak RSS under 200 MB.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path



def peak_rss_mb() -> float:
    """This process's peak resident memory. VmHWM starts afresh at exec, where getrusage's
    ru_maxrss would still count the parent's memory from before the fork."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def child_floor(xml: str) -> int:
    from lxml import etree

    frames = 0
    for _, element in etree.iterparse(xml, events=("end",), tag="SkeletonFrameHistory",
                                      resolve_entities=False, no_network=True):
        frames += 1
        element.clear()
        while element.getprevious() is not None:
            del element.getparent()[0]
    return frames


def child_convert(xml: str) -> int:
    from kiosk_mocap.cli import main

    out = Path(xml).with_suffix(".bvh")
    return main(["convert", xml, "-o", str(out), "--force", "--json"])


def run_child(kind: str, xml: Path) -> dict:
    run = subprocess.run([sys.executable, __file__, "--child", kind, str(xml)],
                         capture_output=True, text=True, check=True)
    return json.loads(run.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--workdir", type=Path)
    parser.add_argument("--child", nargs=2, metavar=("KIND", "XML"), help=argparse.SUPPRESS)
    args = parser.parse_args()

    if args.child:
        kind, xml = args.child
        start = time.perf_counter()
        if kind == "floor":
            child_floor(xml)
        else:
            sys.stdout = sys.stderr       # the command's own report is not the benchmark's
            child_convert(xml)
            sys.stdout = sys.__stdout__
        seconds = time.perf_counter() - start
        # Long takes are parsed by worker processes (one per core): their peak, shared pages
        # counted in full, is reported beside the converting process's own.
        workers_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        print(json.dumps({"seconds": seconds, "rss_mb": peak_rss_mb(), "workers_mb": workers_mb}))
        return

    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="kiosk-bench-"))
    workdir.mkdir(parents=True, exist_ok=True)
    frames = int(args.minutes * 60 * 30)
    xml = workdir / "hour.xml"
    start = time.perf_counter()
    sys.path.insert(0, str(Path(__file__).parent))
    from msrc_take import write_msrc_take
    write_msrc_take(xml, frames)
    print(f"take: {frames} frames ({args.minutes:g} min at 30 fps), {xml.stat().st_size / 1e6:.0f} MB "
          f"of XML, written in {time.perf_counter() - start:.1f} s")

    results = {"floor": [], "convert": []}
    for _ in range(args.repeat):
        for kind in results:
            results[kind].append(run_child(kind, xml))
    print(f"{'':<34} {'seconds':>8} {'frames/s':>10} {'peak RSS MB':>12} {'workers MB':>11}"
          f"   (median of {args.repeat})")
    medians = {}
    for kind, label in (("floor", "lxml iterparse alone (floor)"), ("convert", "XML -> BVH conversion")):
        seconds = statistics.median(r["seconds"] for r in results[kind])
        rss = statistics.median(r["rss_mb"] for r in results[kind])
        workers = statistics.median(r["workers_mb"] for r in results[kind])
        medians[kind] = (seconds, rss)
        print(f"{label:<34} {seconds:>8.2f} {frames / seconds:>10.0f} {rss:>12.0f} {workers:>11.0f}")
    ratio = medians["convert"][0] / medians["floor"][0]
    rss = medians["convert"][1]
    print(f"ratio conversion / floor: {ratio:.2f} (target <= 2.0: {'met' if ratio <= 2.0 else 'NOT met'})")
    print(f"conversion peak RSS: {rss:.0f} MB (target < 200 MB: {'met' if rss < 200 else 'NOT met'})")


if __name__ == "__main__":
    main()
