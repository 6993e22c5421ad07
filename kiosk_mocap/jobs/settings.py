"""Where the job queue's spool, shared folder and state are, from the config and the defaults."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..config import load_config
from ..paths import resolve_paths


@dataclass(frozen=True)
class Locations:
    spool: Path     # takes/ under it
    shared: Path    # outputs/ under it (the spool unless [paths] shared says otherwise)
    state: Path     # the SQLite queue


def read_config(path: str | os.PathLike | None):
    return load_config(path)


def locations(config, spool: str | os.PathLike | None) -> Locations:
    found = resolve_paths(config, spool=spool)
    return Locations(Path(found.spool), Path(found.shared), Path(found.state))
