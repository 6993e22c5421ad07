"""`kiosk-mocap doctor`: every check of an installation, each ok / warn / fail with the fix.

A check is a function of the `Context` (the config, the resolved paths, who is asking) that
returns one or more `Check`s. The checks live by topic: `sensor` (Kinect, USB permissions,
udev, gspca, libusb), `storage` (config, spool, shared folder, free space), `services` (queue,
worker, capture service, socket group) and `system` (Blender, clock, units). They look at the
real machine, never change it, and each gives up after a few seconds.
"""

from __future__ import annotations

import grp
import os
import pwd
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from ..config import Config, load_config
from ..errors import KioskError
from ..paths import Paths, resolve_paths

OK, WARN, FAIL = "ok", "warn", "fail"
UNIT_DIR = Path("/etc/systemd/system")


@dataclass(frozen=True)
class Check:
    name: str
    status: str          # ok | warn | fail
    message: str         # what was found
    fix: str = ""        # what to do about it (warn and fail)

    def as_dict(self) -> dict:
        return {"name": self.name, "status": self.status, "message": self.message, "fix": self.fix}


@dataclass
class Context:
    config: Config
    config_error: KioskError | None
    paths: Paths
    user: str
    uid: int
    groups: set[int] = field(default_factory=set)     # of this process (what the kernel checks)
    kiosk: bool = False     # the units are installed: what a laptop may lack, a kiosk must have

    @classmethod
    def load(cls, config_path=None, spool=None, socket=None) -> "Context":
        try:
            config, error = load_config(config_path), None
        except KioskError as exc:
            config, error = Config(), exc
        uid = os.geteuid()
        try:
            user = pwd.getpwuid(uid).pw_name
        except KeyError:
            user = str(uid)
        return cls(config, error, resolve_paths(config, spool, socket, client=True), user, uid,
                   set(os.getgroups()) | {os.getegid()},
                   kiosk=(UNIT_DIR / "kiosk-mocap-serve.service").is_file())

    def needed(self) -> str:
        """FAIL on a kiosk, WARN elsewhere."""
        return FAIL if self.kiosk else WARN

    def in_group(self, name: str) -> bool | None:
        """Whether this process has group `name` (None: there is no such group)."""
        try:
            gid = grp.getgrnam(name).gr_gid
        except KeyError:
            return None
        return self.uid == 0 or gid in self.groups


CheckFunction = Callable[[Context], Check | Iterable[Check]]


def all_checks() -> list[CheckFunction]:
    from . import sensor, services, storage, system
    return [*sensor.CHECKS, *storage.CHECKS, *services.CHECKS, *system.CHECKS]


def run_checks(context: Context, checks: list[CheckFunction] | None = None) -> list[Check]:
    results: list[Check] = []
    for check in all_checks() if checks is None else checks:
        try:
            found = check(context)
        except Exception as exc:   # a check that breaks must not hide the others
            name = check.__name__.removeprefix("check_").replace("_", "-")
            found = Check(name, FAIL, f"the check itself failed: {type(exc).__name__}: {exc}",
                          "please report this with the output of `kiosk-mocap doctor --json`")
        results.extend([found] if isinstance(found, Check) else found)
    return results


def existing_ancestor(path: Path) -> Path:
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def writable_folder(path: Path) -> str | None:
    """None when a file can be created and written in `path`, else why not. Writing one is the
    only test that sees a read-only mount, a full disk and permissions alike."""
    import tempfile
    if not path.exists():
        return "does not exist"
    if not path.is_dir():
        return "is not a folder"
    try:
        with tempfile.NamedTemporaryFile(dir=path, prefix=".kiosk-mocap-doctor.") as probe:
            probe.write(b"\0" * 4096)
            probe.flush()
            os.fsync(probe.fileno())
    except OSError as exc:
        return exc.strerror.lower() if exc.strerror else str(exc)
    return None
