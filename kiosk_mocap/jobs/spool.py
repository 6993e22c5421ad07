"""The spool root: takes under `takes/<date>/<id>.xml`, outputs under `outputs/<date>/<id>/`.

Jobs name takes by their path relative to the spool root, so a worker on another machine finds
them under its own mount point of the same folder. A take's fingerprint is the SHA-256 of its
XML and its sidecar: a re-recorded or repaired take has a new one, and so new outputs.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import re
import shutil
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from ..errors import InputError
from ..formats.sidecar import file_sha256, sidecar_path

DATE_FOLDER = re.compile(r"\d{4}-\d{2}-\d{2}")
SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]*")


@dataclass(frozen=True)
class TakeRef:
    """A take as jobs name it."""

    rel: str          # path relative to the spool root, POSIX separators: takes/2026-12-21/T0042.xml
    id: str           # T0042
    date: str         # 2026-12-21

    @property
    def output_rel(self) -> str:
        return f"outputs/{self.date}/{self.id}"


@dataclass(frozen=True)
class Fingerprint:
    xml_sha256: str
    sidecar_sha256: str | None
    xml_bytes: int
    xml_stat: tuple | None = field(default=None, compare=False)   # the stat key the XML hash holds for

    def seen(self) -> dict:
        """What a job's record keeps, for `fingerprint(path, seen)` in the worker."""
        return {"xml_sha256": self.xml_sha256, "xml_bytes": self.xml_bytes,
                "xml_stat": list(self.xml_stat) if self.xml_stat else None}

    @property
    def value(self) -> str:
        digest = hashlib.sha256(f"xml {self.xml_sha256}\nsidecar {self.sidecar_sha256}\n".encode())
        return digest.hexdigest()


class Spool:
    def __init__(self, root: str | os.PathLike, shared: str | os.PathLike | None = None):
        self.root = Path(root).absolute()
        self.shared = Path(shared).absolute() if shared else self.root

    @property
    def takes(self) -> Path:
        return self.root / "takes"

    @property
    def outputs(self) -> Path:
        return self.shared / "outputs"

    def path(self, rel: str) -> Path:
        """The file a job's relative take path names under this machine's mount point."""
        parts = PurePosixPath(rel).parts
        if PurePosixPath(rel).is_absolute() or ".." in parts or not parts or parts[0] != "takes":
            raise InputError(f"{rel!r} is not a take path inside the spool (takes/DATE/ID.xml)")
        return self.root.joinpath(*parts)

    def output_folder(self, take: TakeRef) -> Path:
        return self.outputs / take.date / take.id

    def ref(self, path: str | os.PathLike) -> TakeRef:
        """The TakeRef of a take file inside the spool's takes/ folder."""
        path = Path(path).absolute()
        try:
            rel = path.relative_to(self.root)
        except ValueError:
            raise InputError("the take is not inside the spool", path,
                             hint=f"the spool is {self.root}") from None
        parts = rel.parts
        if len(parts) != 3 or parts[0] != "takes" or not DATE_FOLDER.fullmatch(parts[1]) \
                or path.suffix != ".xml" or not SAFE_NAME.fullmatch(path.stem):
            raise InputError("a take in the spool is takes/YYYY-MM-DD/ID.xml", path)
        return TakeRef(rel.as_posix(), path.stem, parts[1])

    def adopt(self, path: str | os.PathLike, say=print) -> TakeRef:
        """The take's TakeRef; a take outside the spool is first copied (with its sidecar) into
        `takes/<today>/`, and `say` tells the user so."""
        path = Path(path)
        if not path.is_file():
            raise InputError("no such take", path)
        if path.suffix != ".xml":
            raise InputError("a take is a thesis XML file (.xml)", path)
        try:
            return self.ref(path)
        except InputError:
            if path.absolute().is_relative_to(self.root):
                raise
        if not SAFE_NAME.fullmatch(path.stem):
            raise InputError(f"the take's name {path.stem!r} cannot be a take id (letters, digits, "
                             "'.', '_', '+', '-')", path, hint="rename the file first")
        folder = self.takes / _dt.date.today().isoformat()
        target = folder / path.name
        if target.exists():
            if _same_take(path, target):
                say(f"{path} is already in the spool as {target}")
                return self.ref(target)
            raise InputError(f"a different take named {path.name} is already in the spool at {target}",
                             path, hint="rename the file, or enqueue the one in the spool")
        folder.mkdir(parents=True, exist_ok=True)
        for source, dest in ((sidecar_path(path), sidecar_path(target)), (path, target)):
            if source.exists():
                tmp = dest.with_name(f".{dest.name}.part")
                shutil.copyfile(source, tmp)
                _fsync(tmp)
                os.replace(tmp, dest)
        say(f"copied {path} into the spool as {target}")
        return self.ref(target)

    def iter_takes(self, since: str | None = None) -> Iterator[Path]:
        """Every take file under takes/, oldest date first; from `since` (YYYY-MM-DD) on."""
        if not self.takes.is_dir():
            return
        for day in sorted(p for p in self.takes.iterdir() if DATE_FOLDER.fullmatch(p.name)):
            if since and day.name < since:
                continue
            yield from sorted(p for p in day.glob("*.xml") if not p.name.startswith("."))


def fingerprint(path: Path, seen: dict | None = None) -> Fingerprint:
    """The take's fingerprint. `seen` (`Fingerprint.seen()` of an earlier look, as a job's
    record keeps it) spares hashing the XML again when the file was not touched since."""
    xml = _xml_digest(path, seen)
    sidecar = sidecar_path(path)
    sidecar_sha = _digest(sidecar)[0] if sidecar.exists() else None
    return Fingerprint(xml[0], sidecar_sha, xml[1], xml[2])


# A file's inode, size, mtime and ctime change with every write to it (ctime cannot be set by
# hand), so the same four mean the same bytes, as git, rsync and make assume: a day of takes is
# hashed once, not once per reconciler pass and once more in the worker. But a timestamp is
# taken from a clock that ticks every 1-10 ms: a write in the same tick as the look before it
# would keep all four, so a hash is trusted only when it was taken more than RACY_S after the
# file's last change (git's "racy" check).
RACY_S = 0.05
_cache: dict[Path, tuple[tuple, str, int]] = {}


def _stat_key(path: Path) -> tuple | None:
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    return st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns


def _xml_digest(path: Path, seen: dict | None) -> tuple[str, int, tuple | None]:
    if seen and seen.get("xml_stat") and tuple(seen["xml_stat"]) == _stat_key(path):
        return seen["xml_sha256"], seen["xml_bytes"], tuple(seen["xml_stat"])
    return _digest(path)


def _digest(path: Path) -> tuple[str, int, tuple | None]:
    """(SHA-256, size, the stat key it can be trusted for, or None)."""
    before = _stat_key(path)
    cached = _cache.get(path)
    if cached is not None and before is not None and cached[0] == before:
        return cached[1], cached[2], before
    looked_at = time.time()
    sha, size = file_sha256(path)
    trusted = before if before is not None and before == _stat_key(path) \
        and looked_at - before[3] / 1e9 > RACY_S else None
    if trusted is not None:
        if len(_cache) > 4096:
            _cache.clear()
        _cache[path] = (trusted, sha, size)
    return sha, size, trusted


def still_recording(path: Path) -> bool:
    """True while the recorder's sidecar says the take is not finished."""
    try:
        record = json.loads(sidecar_path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(record, dict) and record.get("status") == "recording"


def _same_take(a: Path, b: Path) -> bool:
    return file_sha256(a)[0] == file_sha256(b)[0]


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
