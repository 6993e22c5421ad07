"""Benchmark: a day's takes converted through the job queue, against the converter in a loop.

    python bench/jobs.py [--takes 100] [--rounds 2] [--profiles humanik] [--workdir DIR]

It writes `--takes` takes of 20-60 s of real Kinect motion (the MSRC-12 sequences in
../shared/data/msrc12 played one after another, each take starting from another sequence) with
the live TakeWriter, then, in the same run:

- direct: the convert job's own build function (`read_take`, then `write_output` for every
  profile, each file written atomically and fsynced as `convert -o` writes it) for every take,
  one after another in a fresh process (as a worker's job runs), into a plain folder: the work
  a convert job does and nothing around it. Direct passes alternate with 1-worker passes
  (`--rounds`, default 2: direct, then each round 1 worker, 2 workers, direct), and each
  1-worker pass is set against the mean of the two direct passes either side of it, so that a
  machine that gets busier or quieter during the run does not count as queue overhead.
- queue, 1 worker and 2 workers (the speed-up: each round's two passes, one after the other):
  `kiosk-mocap worker` processes on a fresh SQLite queue, already
  started; every take handed over with `take_finished` (as the capture service does), timed until
  the ledger says every job is done (each result stored, the take's folder published whole with
  its manifest, durable on the disk).

The queue's overhead is what a job costs beyond that direct conversion: planning it, the
ledger, taking the message, hashing the outputs, the manifest, the barrier that makes the
folder durable and the renames. It is printed three ways: end to end across passes, each
1-worker total against the direct passes either side; end to end within each 1-worker pass,
its wall time less the conversions its jobs ran (timed by the worker), which counts all the
queue adds to the wall time (handing over, pick-up, bookkeeping, gaps) and, measured in the
same pass as the conversions, is not moved by the machine getting faster or slower between
passes (these machines' speed drifted by 1.7x within one run); and paired within each job,
the job's time in the worker minus its own conversion plus the median gap between jobs. Also printed: jobs per
second and the speed-up of the second worker (target at least 1.7x on 2 cores), with the load
average before and after.
"""

from __future__ import annotations

import argparse
import json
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

from kiosk_mocap.formats.kinect_xml import TakeWriter  # noqa: E402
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
    """The convert job's build called in a loop, in a fresh process, as a worker's job runs
    (in this process, which wrote the takes first, the same loop ran 15-20% slower than in a
    worker in two runs: the baseline would have flattered the queue), in a session of its own as
    the workers are (with the kernel's autogroup scheduling, a session's processes share one
    slice of the CPU: on a busy machine a worker in a session of its own converted 5x faster than
    the same loop in this one)."""
    out.mkdir()
    done = subprocess.run([sys.executable, __file__, "--direct", str(out), *args_of(paths, profiles)],
                          capture_output=True, text=True, cwd=ROOT, start_new_session=True)
    if done.returncode:
        raise SystemExit(f"the direct loop failed:\n{done.stderr}")
    times = json.loads(done.stdout)
    return times["total"], times["each"]


def args_of(paths: list[Path], profiles: list[str]) -> list[str]:
    return ["--profiles", *profiles, "--", *map(str, paths)]


def direct_loop(out: Path, paths: list[Path], profiles: list[str]) -> dict:
    from kiosk_mocap.jobs.kinds import KINDS
    settings = {"profiles": profiles, "units": "cm", "formats": ["bvh"]}
    each = []
    start = time.perf_counter()
    for path in paths:
        t0 = time.perf_counter()
        KINDS["convert"].build([path], path.stem, settings, out)
        each.append(time.perf_counter() - t0)
    return {"total": time.perf_counter() - start, "each": each}


def through_queue(paths: list[Path], spool: Path, workdir: Path, workers: int, profiles: list[str],
                  name: str) -> tuple[float, list[dict], float]:
    """Seconds from handing the first take over to the last job done, the jobs' records, and
    seconds from handing it over to the first job's start."""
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
        start = time.time()
        for path in paths:
            take_finished(None, spool, path)
        handed_over = time.time()
        _wait(lambda: all(r["state"] == "done" for r in jobs.queue.records()), 3600, interval=0.25)
        records = jobs.queue.records()
        bad = [r for r in records if r["state"] != "done"]
        assert not bad and len(records) == len(paths), bad[:3]
        for r in records:
            r["during_handover"] = r["started_at"] < handed_over
        pickup = min(r["started_at"] for r in records) - start
        return max(r["finished_at"] for r in records) - start, records, pickup
    finally:
        for proc in procs:
            os.killpg(proc.pid, 2)
        for proc in procs:
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, 9)
                proc.wait()


def _gaps(records: list[dict]) -> list[float]:
    """Seconds between one job's end and the next one's start, in each worker."""
    gaps = []
    by_worker: dict[str, list[dict]] = {}
    for record in records:
        by_worker.setdefault(record["worker"], []).append(record)
    for runs in by_worker.values():
        runs.sort(key=lambda r: r["started_at"])
        gaps += [b["started_at"] - a["finished_at"] for a, b in zip(runs, runs[1:])]
    return gaps or [0.0]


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
    parser.add_argument("--rounds", type=int, default=2, help="1-worker passes, each between two direct ones")
    parser.add_argument("--direct", type=Path, help=argparse.SUPPRESS)   # the direct loop's process
    parser.add_argument("paths", nargs="*", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.direct:
        print(json.dumps(direct_loop(args.direct, args.paths, args.profiles)))
        return 0
    workdir = Path(tempfile.mkdtemp(prefix="bench-jobs-", dir=args.workdir))
    try:
        print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; {os.cpu_count()} cores")
        spool = workdir / "spool"
        t0 = time.perf_counter()
        paths = write_takes(spool, args.takes)
        # The takes on the disk before anything is timed: else the first phase's fsyncs may
        # wait for the writeback of the XML just written.
        os.sync()
        size = sum(p.stat().st_size for p in paths)
        print(f"wrote {len(paths)} takes of 20-60 s ({size / 1e6:.0f} MB of XML) in "
              f"{time.perf_counter() - t0:.0f} s; profiles {', '.join(args.profiles)}")
        load = lambda: " ".join(f"{x:.2f}" for x in os.getloadavg())  # noqa: E731
        # direct and 1-worker passes alternate, each 1-worker pass set against the mean of the
        # direct passes either side of it, so that a machine getting busier or quieter during
        # the run does not count as queue overhead
        directs = [direct(paths, args.profiles, workdir / "direct0")]
        print(f"direct:    {directs[0][0]:7.1f} s  (load {load()})")
        ones, twos = [], []
        for r in range(args.rounds):
            ones.append(through_queue(paths, spool, workdir, 1, args.profiles, f"one{r}"))
            print(f"1 worker:  {ones[-1][0]:7.1f} s  (load {load()})")
            twos.append(through_queue(paths, spool, workdir, 2, args.profiles, f"two{r}"))
            print(f"2 workers: {twos[-1][0]:7.1f} s  (load {load()})")
            directs.append(direct(paths, args.profiles, workdir / f"direct{r + 1}"))
            print(f"direct:    {directs[-1][0]:7.1f} s  (load {load()})")
        two = statistics.mean(total for total, _, _ in twos)
        two_jobs = [r for _, records, _ in twos for r in records]
        n = len(paths)
        direct_total = statistics.mean(d[0] for d in directs)
        direct_all = [t for d in directs for t in d[1]]
        direct_each = statistics.median(direct_all)
        one = statistics.mean(total for total, _, _ in ones)
        one_jobs = [r for _, records, _ in ones for r in records]
        job_time = lambda r: r["finished_at"] - r["started_at"]  # noqa: E731
        print()
        print(f"{'':<18} {'total s':>8} {'jobs/s':>7} {'median s/job':>13}")
        for name, total, each in (("direct (mean)", direct_total, direct_all),
                                  ("queue, 1 worker", one, [job_time(r) for r in one_jobs]),
                                  ("queue, 2 workers", two, [job_time(r) for r in two_jobs])):
            print(f"{name:<18} {total:8.1f} {n / total:7.2f} {statistics.median(each):13.3f}")
        paired_ends = [total - (a[0] + b[0]) / 2 for (total, _, _), a, b in zip(ones, directs, directs[1:])]
        overhead = statistics.mean(paired_ends) / n
        inside = statistics.median(job_time(r) - r["build_s"] for r in one_jobs if r.get("build_s") is not None)
        gap = statistics.median(_gaps(one_jobs))
        print()
        print(f"queue overhead per job, end to end (each 1-worker pass against the direct passes "
              f"either side): {overhead * 1000:.1f} ms, {overhead / (direct_total / n) * 100:.1f}% of "
              f"a direct conversion (target under 5%); passes: "
              + ", ".join(f"{e / n * 1000:.1f}" for e in paired_ends) + " ms")
        around = statistics.mean((total - sum(r["build_s"] for r in records)) / n
                                 for total, records, _ in ones)
        print(f"  within each 1-worker pass: its wall time less its jobs' own conversions "
              f"(timed by the worker), {around * 1000:.1f} ms a job, "
              f"{around / direct_each * 100:.1f}% of the median direct conversion (the handing "
              f"over, the pick-up, every job's bookkeeping and the gaps between jobs: what the "
              f"queue adds to the wall time, measured in the same pass as the conversions)")
        print(f"  paired, within each job: {inside * 1000:.1f} ms in the job beside its conversion "
              f"+ {gap * 1000:.1f} ms between jobs = {(inside + gap) * 1000:.1f} ms, "
              f"{(inside + gap) / direct_each * 100:.1f}% of the median direct conversion")
        direct_by_take = {p.stem: statistics.mean(d[1][i] for d in directs) for i, p in enumerate(paths)}
        for when, during in (("while this process was still handing takes over (hashing each)", True),
                             ("after", False)):
            ratios = [r["build_s"] / direct_by_take[r["take"]["id"]] for r in one_jobs
                      if r["during_handover"] == during]
            if ratios:
                print(f"  a job's conversion in the worker against the same take's direct one, "
                      f"{when}: median {statistics.median(ratios):.3f}x ({len(ratios)} jobs)")
        for r, (_, records, pickup) in enumerate(ones):
            builds = sum(x["build_s"] for x in records)
            print(f"  1-worker pass {r + 1}: first job started {pickup * 1000:.0f} ms after the first "
                  f"take was handed over; its conversions took {builds:.1f} s in the worker "
                  f"against {(directs[r][0] + directs[r + 1][0]) / 2:.1f} s direct")
        speedups = [a[0] / b[0] for a, b in zip(ones, twos)]
        print(f"speed-up of the second worker: {statistics.mean(speedups):.2f}x (each round's 1-worker "
              f"pass against the 2-worker pass right after it: "
              f"{', '.join(f'{x:.2f}' for x in speedups)}; target at least 1.7x on 2 cores)")
        print(f"load average after: {load()}")
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
