"""The configuration the job queue reads, and where its spool, shared folder and state are.

`kiosk_mocap.config` and `kiosk_mocap.paths` own the config file and the default folders; this
module only asks them, and until they exist falls back to the same keys with their defaults
(an empty config: SQLite queue under the per-user state folder).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

try:
    from ..config import load_config
    from ..paths import resolve_paths
except ImportError:     # the deployment's config module has not landed yet
    load_config = None
    resolve_paths = None


@dataclass(frozen=True)
class _Queue:
    url: str = ""


@dataclass(frozen=True)
class _Jobs:
    on_new_take: tuple[str, ...] = ("convert", "report")
    profiles: tuple[str, ...] = ("humanik", "thesis", "kinect")
    units: str = "cm"
    formats: tuple[str, ...] = ("bvh",)


@dataclass(frozen=True)
class _Config:
    queue: _Queue = field(default_factory=_Queue)
    jobs: _Jobs = field(default_factory=_Jobs)
    source: Path | None = None


@dataclass(frozen=True)
class Locations:
    spool: Path     # takes/ under it
    shared: Path    # outputs/ under it (the spool unless the config says otherwise)
    state: Path     # the SQLite queue


def read_config(path: str | os.PathLike | None):
    if load_config is not None:
        return load_config(path)
    path = path or os.environ.get("KIOSK_MOCAP_CONFIG")
    if not path:
        return _Config()
    import tomllib
    with open(path, "rb") as stream:
        document = tomllib.load(stream)
    jobs = {k: tuple(v) if isinstance(v, list) else v for k, v in document.get("jobs", {}).items()}
    return _Config(_Queue(**document.get("queue", {})), _Jobs(**jobs), Path(path))


def locations(config, spool: str | os.PathLike | None) -> Locations:
    if resolve_paths is not None:
        found = resolve_paths(config, spool=spool)
        return Locations(Path(found.spool), Path(found.shared), Path(found.state))
    home = Path(os.path.expanduser("~"))
    data = Path(os.environ.get("XDG_DATA_HOME") or home / ".local/share")
    state = Path(os.environ.get("XDG_STATE_HOME") or home / ".local/state")
    root = Path(spool) if spool else data / "kiosk-mocap" / "spool"
    return Locations(root, root, state / "kiosk-mocap")
