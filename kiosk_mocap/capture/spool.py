"""The takes under a spool root: `takes/<YYYY-MM-DD>/<ID>.xml` and `<ID>.json` beside it.

Take ids are `T` and at least four digits, counted up across the whole spool and kept in
`takes/.last-id`, so an id is never given twice (not even after its take was deleted or the
service restarted) and can be read aloud off a screen. One service at a time owns a spool
(`takes/.lock`, an flock held while it runs).
"""

from __future__ import annotations

import datetime as _dt
import errno
import fcntl
import logging
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError, KioskError
from ..formats import sidecar as _sidecar
from ..formats.atomic import atomic_output

log = logging.getLogger("kiosk_mocap.capture")

TAKES = "takes"
ID_PATTERN = re.compile(r"T(\d{4,})")
# what the queue's interpolate jobs make of two or more takes (jobs.kinds.joined_id)
JOINED_PATTERN = re.compile(r"T(\d{4,})(?:\+T\d{4,})+-[a-z]+")
DATE_PATTERN = re.compile(r"\d{4}-\d{2}-\d{2}")
LAST_ID = ".last-id"
LOCK = ".lock"
# A file kept on the spool's disk and given up when the disk fills, so a take cut by a full
# disk can still be closed and its sidecar written.
RESERVE = ".reserve"
RESERVE_BYTES = 256 << 10


class SpoolBusy(KioskError):
    pass


def parse_take_id(text: str) -> int:
    """The number of a take id; InputError for anything that is not one."""
    m = ID_PATTERN.fullmatch(text) if isinstance(text, str) else None
    if m is None:
        raise InputError(f"{text!r} is not a take id (T and four or more digits, e.g. T0042)")
    return int(m.group(1))


def format_take_id(number: int) -> str:
    return f"T{number:04d}"


@dataclass(frozen=True)
class TakeFiles:
    id: str
    date: str
    xml: Path

    @property
    def json(self) -> Path:
        return _sidecar.sidecar_path(self.xml)


class Spool:
    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        self.takes = self.root / TAKES
        self._lock_fd: int | None = None

    # -- ownership -------------------------------------------------------------------------
    def open(self) -> None:
        """Create the folders and take the spool's lock; SpoolBusy when another service has it."""
        try:
            self.takes.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise KioskError(f"cannot create the spool folder: {exc.strerror}", self.takes,
                             hint="choose another --spool, or give this user write access") from None
        fd = os.open(self.takes / LOCK, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip()
            os.close(fd)
            raise SpoolBusy("another capture service is already recording into this spool"
                            + (f" (pid {holder})" if holder else ""), self.root,
                            hint="stop it first, or give this one its own --spool") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        self._lock_fd = fd
        self.keep_reserve()

    def close(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    # -- ids and files -----------------------------------------------------------------------
    def all_takes(self, joined: bool = False) -> list[TakeFiles]:
        """Every take recorded under the spool, oldest id first; `joined`: with the takes
        interpolate jobs made of them, each after the first take it joins."""
        found = []
        if not self.takes.is_dir():
            return found
        patterns = (ID_PATTERN, JOINED_PATTERN) if joined else (ID_PATTERN,)
        for day in self.takes.iterdir():
            if not (day.is_dir() and DATE_PATTERN.fullmatch(day.name)):
                continue
            for xml in day.glob("T*.xml"):
                if any(p.fullmatch(xml.stem) for p in patterns):
                    found.append(TakeFiles(xml.stem, day.name, xml))
        found.sort(key=lambda t: (int(ID_PATTERN.match(t.id).group(1)), t.id))
        return found

    def find(self, take_id: str) -> TakeFiles | None:
        """A recorded or joined take by its id."""
        if not (isinstance(take_id, str) and JOINED_PATTERN.fullmatch(take_id)):
            parse_take_id(take_id)
        for day in sorted(self.takes.glob("*/"), reverse=True):
            xml = day / f"{take_id}.xml"
            if xml.exists():
                return TakeFiles(take_id, day.name, xml)
        return None

    def _last_number(self) -> int:
        try:
            last = int((self.takes / LAST_ID).read_text(encoding="ascii").strip() or 0)
        except (FileNotFoundError, ValueError):
            last = 0
        takes = self.all_takes()
        return max([last] + [parse_take_id(t.id) for t in takes])

    def new_take(self, now: _dt.datetime | None = None) -> TakeFiles:
        """The next take's files (the folder made, the id counted); nothing is created yet
        except the day's folder, and the id is never handed out again."""
        now = now or _dt.datetime.now()
        date = now.strftime("%Y-%m-%d")
        day = self.takes / date
        day.mkdir(exist_ok=True)
        number = self._last_number() + 1
        while (day / f"{format_take_id(number)}.xml").exists():
            number += 1
        with atomic_output(self.takes / LAST_ID) as out:
            out.write(f"{number}\n")
        return TakeFiles(format_take_id(number), date, day / f"{format_take_id(number)}.xml")

    def relative(self, path: Path) -> str:
        return path.relative_to(self.root).as_posix()

    def delete(self, take: TakeFiles) -> None:
        for path in (take.xml, take.json):
            path.unlink(missing_ok=True)
        try:
            take.xml.parent.rmdir()           # the day's folder, once it is empty
        except OSError:
            pass

    # -- space -------------------------------------------------------------------------------
    def free_bytes(self) -> int:
        try:
            return shutil.disk_usage(self.takes).free
        except OSError:
            return 0

    def keep_reserve(self) -> bool:
        """Make sure the reserve file is there (False when the disk has no room for it)."""
        path = self.takes / RESERVE
        try:
            if path.exists() and path.stat().st_size >= RESERVE_BYTES:
                return True
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_CLOEXEC, 0o644)
            try:
                os.posix_fallocate(fd, 0, RESERVE_BYTES)
            finally:
                os.close(fd)
            return True
        except OSError as exc:
            if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
                raise
            path.unlink(missing_ok=True)
            return False

    def give_up_reserve(self) -> None:
        (self.takes / RESERVE).unlink(missing_ok=True)


def take_status(record: dict | None) -> str:
    """How the service reports a take: finished, recovered or recording (a take whose
    recorder is still running or never finished: repair it)."""
    if record is None:
        return "unknown"
    if record["status"] == "recording":
        return "recording"
    capture = (record.get("meta") or {}).get("capture") or {}
    return "recovered" if capture.get("recovered") or record.get("repaired") else "finished"


def describe_take(spool: Spool, take: TakeFiles) -> dict:
    """One row of the `takes` reply (without its jobs)."""
    try:
        record = _sidecar.read_sidecar(take.xml)
    except InputError as exc:
        record = None
        log.warning("take %s: %s", take.id, exc.message)
    try:
        size = take.xml.stat().st_size
    except OSError:
        size = 0
    capture = ((record or {}).get("meta") or {}).get("capture") or {}
    return {"id": take.id, "date": take.date, "path": spool.relative(take.xml),
            "frames": record["frame_count"] if record else None,
            "duration_s": record["duration_s"] if record else None,
            "tracked_share": capture.get("tracked_share"),
            "size_bytes": size, "status": take_status(record),
            "end": capture.get("end"), "created": record["created"] if record else None,
            "jobs": {}}
