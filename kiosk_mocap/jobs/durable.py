"""Files that survive a power cut, for as few disk cache flushes as it takes.

Every fsync ends in a flush of the disk's write cache, and on a virtual or network disk a flush
costs milliseconds: a job that fsynced each of its files, its record, its manifest and its
folders one by one spent more time flushing than some conversions take. `Barrier` makes
everything written under a folder durable at once: syncfs(2) writes back the whole filesystem
and flushes once, and since Linux 5.8 it reports any write error on that filesystem since the
barrier was opened. Where syncfs is missing (another OS) or cannot report errors (an older
kernel) it falls back to an fsync of every path it is given.
"""

from __future__ import annotations

import ctypes
import errno
import os
from collections.abc import Iterable
from pathlib import Path

_libc = None


def _c() -> ctypes.CDLL:
    global _libc
    if _libc is None:
        _libc = ctypes.CDLL(None, use_errno=True)
    return _libc


def _syncfs_reports_errors() -> bool:
    """syncfs exists and says when writeback failed (Linux 5.8 on)."""
    if not hasattr(_c(), "syncfs") or os.uname().sysname != "Linux":
        return False
    try:
        major, minor = (int(part) for part in os.uname().release.split(".")[:2])
    except ValueError:
        return False
    return (major, minor) >= (5, 8)


SYNCFS = _syncfs_reports_errors()


class Barrier:
    """One point after which everything written under `folder` since the barrier was opened is
    on the disk. Open it before writing (a write error is reported to barriers opened before it).
    """

    def __init__(self, folder: Path, use_syncfs: bool | None = None):
        self.syncfs = SYNCFS if use_syncfs is None else use_syncfs
        self.fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY) if self.syncfs else None

    def sync(self, paths: Iterable[Path]) -> None:
        """Make durable what was written; `paths` (files and the folders holding them) are
        fsynced one by one only where syncfs cannot do it all at once."""
        if self.fd is None:
            for path in paths:
                fsync_path(path)
            return
        if _c().syncfs(self.fd) != 0:
            code = ctypes.get_errno()
            raise OSError(code, os.strerror(code))

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> Barrier:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def fsync_path(path: Path) -> None:
    """fsync a file or a folder; a folder fsync that the filesystem refuses (CIFS before
    Linux 4.17 says EINVAL) is skipped, as borg, restic and rocksdb do."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno != errno.EINVAL or not path.is_dir():
            raise
    finally:
        os.close(fd)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (renameat2 RENAME_EXCHANGE); False where it is unsupported."""
    renameat2 = getattr(_c(), "renameat2", None)
    if renameat2 is None:
        return False
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), os.fspath(b))
