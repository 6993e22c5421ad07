"""kiosk-mocap batch: process every take whose outputs are missing or out of date (nightly)."""

from __future__ import annotations

import argparse
import datetime as _dt
import logging
import sys
import time
from pathlib import Path

from ..errors import InputError
from ..formats.sidecar import read_sidecar
from ..jobs.commandline import add_common, open_jobs
from ..jobs.plan import new_take_jobs, output_present
from ..jobs.runner import run_job
from ..jobs.spool import still_recording

log = logging.getLogger("kiosk_mocap.batch")
LOG_EVERY_S = 10.0


def iso_date(text: str) -> str:
    try:
        return _dt.date.fromisoformat(text).isoformat()
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a date YYYY-MM-DD: {text!r}") from None


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="convert every take without up-to-date outputs (the nightly batch)",
        description="Find every take (in the spool's takes/, or in the DIRs or files given) whose "
                    "published folder lacks a configured kind ([jobs] on_new_take) for the take "
                    "as it is now, and run those jobs here, one after another. Takes outside the "
                    "spool are copied into it first. A progress bar on a terminal, a log line "
                    f"every {LOG_EVERY_S:g} s otherwise, and a summary; exit code 1 if any job failed.")
    p.add_argument("dirs", nargs="*", metavar="DIR", help="folders of takes or take files (default: the spool's takes/)")
    p.add_argument("--since", type=iso_date, metavar="DATE",
                   help="only takes recorded on or after DATE (a takes/DATE folder or the file's date)")
    add_common(p, logs=True)
    return p


def _candidates(jobs, dirs: list[str], since: str | None) -> list[Path]:
    if not dirs:
        return list(jobs.spool.iter_takes(since))
    found = []
    for name in dirs:
        path = Path(name)
        if path.is_file():
            found.append(path)
        elif path.is_dir():
            found.extend(sorted(p for p in path.rglob("*.xml") if not p.name.startswith(".")
                                and not any(part.startswith(".") for part in p.relative_to(path).parts)))
        else:
            raise InputError("no such take or folder", path)
    if since:
        found = [p for p in found if _recorded_on(p) >= since]
    return found


def _recorded_on(path: Path) -> str:
    if len(path.parent.name) == 10 and path.parent.name[4] == "-":
        return path.parent.name
    return _dt.date.fromtimestamp(path.stat().st_mtime).isoformat()


def _frames(path: Path) -> int:
    try:
        record = read_sidecar(path)
    except InputError:
        record = None
    return int(record["frame_count"]) if record else max(1, path.stat().st_size // 2500)


class _Progress:
    """A bar on a terminal; plain log lines every LOG_EVERY_S otherwise."""

    def __init__(self, total_takes: int, total_frames: int):
        self.total_takes, self.total_frames = total_takes, total_frames
        self.takes = self.frames = 0
        self.start = self.last_log = time.monotonic()
        self.bar = None
        if sys.stderr.isatty() and total_takes:
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                                       TimeRemainingColumn)
            self.bar = Progress(TextColumn("batch"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("takes  {task.fields[fps]} frames/s  left"),
                                TimeRemainingColumn(), transient=False)
            self.task = self.bar.add_task("batch", total=total_takes, fps="-")
            self.bar.start()
            # Records go above the bar (through rich's stand-in for stderr), and a job's own
            # started/done lines are left to the bar.
            self.handlers = [h for h in logging.getLogger().handlers
                             if isinstance(h, logging.StreamHandler) and h.stream is sys.__stderr__]
            for handler in self.handlers:
                handler.setStream(sys.stderr)
            self.jobs_level = logging.getLogger("kiosk_mocap.jobs").level
            logging.getLogger("kiosk_mocap.jobs").setLevel(logging.WARNING)

    def advance(self, frames: int) -> None:
        self.takes += 1
        self.frames += frames
        elapsed = max(time.monotonic() - self.start, 1e-6)
        fps = self.frames / elapsed
        if self.bar is not None:
            self.bar.update(self.task, completed=self.takes, fps=f"{fps:.0f}")
        elif time.monotonic() - self.last_log >= LOG_EVERY_S or self.takes == self.total_takes:
            self.last_log = time.monotonic()
            left = (self.total_frames - self.frames) / fps if fps > 0 else 0.0
            log.info("%d of %d takes, %.0f frames/s, about %.0f s left", self.takes,
                     self.total_takes, fps, left)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            for handler in self.handlers:
                handler.setStream(sys.__stderr__)
            logging.getLogger("kiosk_mocap.jobs").setLevel(self.jobs_level)


def run(args: argparse.Namespace) -> int:
    jobs = open_jobs(args)
    converted, up_to_date, failed, skipped = [], [], [], []
    work = []
    for path in _candidates(jobs, args.dirs, args.since):
        if still_recording(path):
            skipped.append(f"{path}: still being recorded")
            continue
        try:
            take = jobs.spool.adopt(path, say=log.info)
            pending = [r for r in new_take_jobs(jobs, take) if not output_present(jobs, r)]
        except InputError as exc:
            failed.append((str(path), str(exc)))
            continue
        if pending:
            work.append((take, pending, _frames(jobs.spool.path(take.rel))))
        else:
            up_to_date.append(take.id)
    log.info("%d takes to process, %d up to date", len(work), len(up_to_date))
    progress = _Progress(len(work), sum(frames for _, _, frames in work))
    try:
        for take, pending, frames in work:
            reasons = []
            for record in pending:
                record.update(state="queued", attempts=0, error=None, input_error=False)
                jobs.queue.save(record)     # in the ledger, so `jobs` shows it; run here
                done = run_job(jobs, record["id"])
                if done and done["state"] not in ("done", "superseded"):
                    reasons.append(f"{record['kind']}: {done.get('error') or done['state']}")
            if reasons:
                failed.append((take.rel, "; ".join(reasons)))
            else:
                converted.append(take.id)
            progress.advance(frames)
    finally:
        progress.close()
    print(f"batch: {len(converted)} processed, {len(up_to_date)} up to date, {len(failed)} failed"
          + (f", {len(skipped)} skipped" if skipped else ""))
    for where, reason in failed:
        print(f"  failed {where}: {reason}")
    for line in skipped:
        print(f"  skipped {line}")
    return 1 if failed else 0
