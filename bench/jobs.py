"""Benchmark: a day's takes converted through the job queue, against the converter in a loop.

    python bench/jobs.py [--takes 100] [--profiles humanik] [--workdir DIR]

It writes `--takes` takes of 20-60 s of real Kinect motion (the MSRC-12 sequences in
../shared/data/msrc12 played one after another, each take starting from another sequence) with
the live TakeWriter, then, in the same run:

- direct: `read_take` + `convert_take` for every take, one after another in this process (the
  work a convert job does, nothing around it);
- queue, 1 worker and 2 workers: `kiosk-mocap worker` processes on a fresh SQLite queue, already
  started; every take handed over with `take_finished` (as the capture service does), timed until
  the ledger says every job is done (each output stored, published with its manifest, fsynced).

It prints jobs per second for each, the queue's overhead per job against the direct conversion
(target under 5%), and the speed-up of the second worker (target at least 1.7x on 2 cores),
with the medians of the per-job times. The load average is printed before and after: the
speed-up needs two idle cores.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from kiosk_mocap.convert import convert_take  # noqa: E402
from kiosk_mocap.formats.kinect_xml import TakeWriter, read_take  # noqa: E402
from kiosk_mocap.formats.msrc12 import read_msrc12  # noqa: E402

MSRC = ROOT / ".." / "shared" / "data" / "msrc12"
DAY = "2026-12-21"


def write_takes(spool: Path, count: int, seed: int = 0) -> list[Path]:
    rng = np.random.default_rng(seed)
    sources = [read_msrc12(p) for p in sorted(MSRC.glob("*.csv"))]
    sources = [(t.times[s], t.positions[s], t.states[s]) for t in sources
               for s in [t.states.max(axis=1) > 0]]
    folder = spool / "takes" / DAY
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(count):
        frames = int(rng.uniform(20, 60) * 30)
        path = folder / f"T{i + 1:04d}.xml"
        written, offset, index = 0, 0.0, i
        with TakeWriter(path, {"source": "MSRC-12, for bench/jobs.py"}) as writer:
            while written < frames:
                times, positions, states = sources[index % len(sources)]
                n = min(len(times), frames - written)
                writer.append_many(offset + times[:n] - times[0], positions[:n], states[:n])
                written += n
                offset += times[n - 1] - times[0] + float(np.median(np.diff(times)))
                index += 1
        paths.append(path)
    return paths


def direct(paths: list[Path], profiles: list[str], out: Path) -> tuple[float, list[float]]:
    out.mkdir()
    each = []
    start = time.perf_counter()
    for path in paths:
        t0 = time.perf_counter()
        take = read_take(path)
        for profile in profiles:
            copy = type(take)(take.times, take.positions.copy(), take.states.copy(), dict(take.meta))
            convert_take(copy, out / f"{path.stem}.{profile}.bvh", profile=profile, source=str(path))
        each.append(time.perf_counter() - t0)
    return time.perf_counter() - start, each


def through_queue(paths: list[Path], spool: Path, workdir: Path, workers: int, profiles: list[str],
                  name: str) -> tuple[float, list[float]]:
    run = workdir / name
    run.mkdir()
    config = run / "config.toml"
    config.write_text(f'[paths]\nstate = "{run / "state"}"\nshared = "{run / "share"}"\n'
                      f'[jobs]\non_new_take = ["convert"]\nprofiles = {profiles!r}\n'.replace("'", '"'))
    env = {**os.environ, "KIOSK_MOCAP_CONFIG": str(config), "MPLCONFIGDIR": str(run / "mpl")}
    os.environ["KIOSK_MOCAP_CONFIG"] = str(config)
    from kiosk_mocap.jobs import take_finished
    from kiosk_mocap.jobs.plan import Jobs
    procs = []
    try:
        for i in range(workers):
            log = open(run / f"worker{i}.log", "w")
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "kiosk_mocap.cli", "worker", "--spool", str(spool),
                 "--no-reconcile", "--log-level", "warning"], env=env, stdout=log, stderr=log,
                start_new_session=True, cwd=ROOT))
        jobs = Jobs.open(spool=spool)
        _wait(lambda: len(jobs.queue.workers()) == workers, 60)
        time.sleep(1.0)    # the consumers poll the queue from here on
        start = time.perf_counter()
        for path in paths:
            take_finished(None, spool, path)
        _wait(lambda: all(r["state"] == "done" for r in jobs.queue.records()), 3600, interval=0.05)
        elapsed = time.perf_counter() - start
        records = jobs.queue.records()
        bad = [r for r in records if r["state"] != "done"]
        assert not bad and len(records) == len(paths), bad[:3]
        each = [r["finished_at"] - r["started_at"] for r in records]
        return elapsed, each
    finally:
        for proc in procs:
            os.killpg(proc.pid, 2)
        for proc in procs:
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, 9)
                proc.wait()


def _wait(condition, timeout: float, interval: float = 0.2) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise SystemExit(f"timed out after {timeout:g} s")
        time.sleep(interval)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--takes", type=int, default=100)
    parser.add_argument("--profiles", nargs="+", default=["humanik"])
    parser.add_argument("--workdir", type=Path)
    args = parser.parse_args()
    workdir = Path(tempfile.mkdtemp(prefix="bench-jobs-", dir=args.workdir))
    try:
        print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; {os.cpu_count()} cores")
        spool = workdir / "spool"
        t0 = time.perf_counter()
        paths = write_takes(spool, args.takes)
        size = sum(p.stat().st_size for p in paths)
        print(f"wrote {len(paths)} takes of 20-60 s ({size / 1e6:.0f} MB of XML) in "
              f"{time.perf_counter() - t0:.0f} s; profiles {', '.join(args.profiles)}")
        results = {}
        results["direct"] = direct(paths, args.profiles, workdir / "direct")
        print(f"direct:    {results['direct'][0]:7.1f} s")
        results["queue, 1 worker"] = through_queue(paths, spool, workdir, 1, args.profiles, "one")
        print(f"1 worker:  {results['queue, 1 worker'][0]:7.1f} s")
        results["queue, 2 workers"] = through_queue(paths, spool, workdir, 2, args.profiles, "two")
        print(f"2 workers: {results['queue, 2 workers'][0]:7.1f} s")
        n = len(paths)
        print()
        print(f"{'':<18} {'total s':>8} {'jobs/s':>7} {'median s/job':>13}")
        for name, (total, each) in results.items():
            print(f"{name:<18} {total:8.1f} {n / total:7.2f} {statistics.median(each):13.3f}")
        direct_total = results["direct"][0]
        one, two = results["queue, 1 worker"][0], results["queue, 2 workers"][0]
        overhead = (one - direct_total) / n
        print()
        print(f"queue overhead per job (1 worker against direct): {overhead * 1000:.0f} ms, "
              f"{overhead / (direct_total / n) * 100:.1f}% of a direct conversion (target under 5%)")
        median_overhead = statistics.median(results["queue, 1 worker"][1]) - statistics.median(results["direct"][1])
        print(f"  median job time in the worker minus median direct time: {median_overhead * 1000:.0f} ms")
        print(f"speed-up of the second worker: {one / two:.2f}x (target at least 1.7x on 2 cores)")
        print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
