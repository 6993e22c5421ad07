"""Where kiosk-mocap keeps its takes, its state and its control socket, when nothing says otherwise.

Two sets of defaults. A system installation (run by systemd, which sets `$STATE_DIRECTORY` /
`$RUNTIME_DIRECTORY`, or run as the `kiosk-mocap` user) uses the FHS folders below; anyone else
gets per-user folders under the XDG base directories, so a laptop, a test and a kiosk never
share a spool or a socket by accident.

Precedence everywhere: a command-line flag, then the config file (`[paths]`, `[socket]`), then
these defaults. `resolve_paths` applies it; commands pass their `--spool` / `--socket` flags.
"""

from __future__ import annotations

import os
import pwd
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

SYSTEM_USER = "kiosk-mocap"
SYSTEM_CONFIG = Path("/etc/kiosk-mocap/config.toml")
SYSTEM_SPOOL = Path("/var/spool/kiosk-mocap")
SYSTEM_STATE = Path("/var/lib/kiosk-mocap")
SYSTEM_RUNTIME = Path("/run/kiosk-mocap")
SOCKET_NAME = "control.sock"
QUEUE_DB_NAME = "queue.db"


def _env(environ: Mapping[str, str] | None) -> Mapping[str, str]:
    return os.environ if environ is None else environ


def _current_user() -> str | None:
    try:
        return pwd.getpwuid(os.geteuid()).pw_name
    except KeyError:      # a uid without a passwd entry (containers): not the system user
        return None


def _systemd_directory(environ: Mapping[str, str], name: str) -> Path | None:
    # systemd joins several StateDirectory= entries with ':'; ours is the first.
    value = environ.get(name, "").split(":")[0]
    return Path(value) if value and os.path.isabs(value) else None


def is_system(environ: Mapping[str, str] | None = None) -> bool:
    """True under systemd's StateDirectory=/RuntimeDirectory= or as the kiosk-mocap user."""
    env = _env(environ)
    return (_systemd_directory(env, "STATE_DIRECTORY") is not None
            or _systemd_directory(env, "RUNTIME_DIRECTORY") is not None
            or _current_user() == SYSTEM_USER)


def _xdg(environ: Mapping[str, str], name: str, fallback: str) -> Path:
    # The XDG spec says a relative value is invalid and must be ignored.
    value = environ.get(name, "")
    if value and os.path.isabs(value):
        return Path(value)
    return Path(environ.get("HOME") or os.path.expanduser("~")) / fallback


def default_spool(environ: Mapping[str, str] | None = None) -> Path:
    env = _env(environ)
    if is_system(env):
        return SYSTEM_SPOOL
    return _xdg(env, "XDG_DATA_HOME", ".local/share") / "kiosk-mocap" / "spool"


def default_state(environ: Mapping[str, str] | None = None) -> Path:
    env = _env(environ)
    if is_system(env):
        return _systemd_directory(env, "STATE_DIRECTORY") or SYSTEM_STATE
    return _xdg(env, "XDG_STATE_HOME", ".local/state") / "kiosk-mocap"


def user_socket(environ: Mapping[str, str] | None = None) -> Path:
    """The per-user socket: under $XDG_RUNTIME_DIR, else a folder of this uid under /tmp."""
    env = _env(environ)
    runtime = env.get("XDG_RUNTIME_DIR", "")
    if runtime and os.path.isabs(runtime):
        return Path(runtime) / "kiosk-mocap" / SOCKET_NAME
    return Path(f"/tmp/kiosk-mocap-{os.geteuid()}") / SOCKET_NAME


def system_socket(environ: Mapping[str, str] | None = None) -> Path:
    return (_systemd_directory(_env(environ), "RUNTIME_DIRECTORY") or SYSTEM_RUNTIME) / SOCKET_NAME


def default_socket(environ: Mapping[str, str] | None = None) -> Path:
    """Where a service listens when neither flag nor config names a socket."""
    env = _env(environ)
    return system_socket(env) if is_system(env) else user_socket(env)


def service_socket(environ: Mapping[str, str] | None = None) -> Path:
    """Where a client (ctl, tui, doctor) looks when neither flag nor config names a socket.

    A person logged in over SSH to a kiosk is not the system user, yet the service they mean
    is the system one: their own socket wins when it exists, then the system one, and when
    neither exists the default a service of theirs would use (so the error names it).
    """
    env = _env(environ)
    own = default_socket(env)
    if own.exists():
        return own
    system = system_socket(env)
    return system if system.exists() else own


@dataclass(frozen=True)
class Paths:
    spool: Path     # takes/ and (unless shared says otherwise) outputs/ live under it
    shared: Path    # where outputs/ is published; the spool itself by default
    state: Path     # the SQLite queue, heartbeats
    socket: Path    # the capture service's control socket

    @property
    def queue_db(self) -> Path:
        return self.state / QUEUE_DB_NAME


def resolve_paths(config=None, spool: str | os.PathLike | None = None,
                  socket: str | os.PathLike | None = None, *, client: bool = False,
                  environ: Mapping[str, str] | None = None) -> Paths:
    """Apply the precedence: flag (`spool`, `socket`), then `config` (a config.Config), then
    the defaults. `client=True` looks for a running service's socket (see service_socket)."""
    env = _env(environ)

    def configured(value: str) -> Path | None:
        return Path(value) if value else None

    paths_section = getattr(config, "paths", None)
    socket_section = getattr(config, "socket", None)
    spool_path = (Path(spool) if spool else None) \
        or (paths_section and configured(paths_section.spool)) or default_spool(env)
    shared_path = (paths_section and configured(paths_section.shared)) or spool_path
    state_path = (paths_section and configured(paths_section.state)) or default_state(env)
    socket_path = (Path(socket) if socket else None) \
        or (socket_section and configured(socket_section.path)) \
        or (service_socket(env) if client else default_socket(env))
    return Paths(spool=spool_path, shared=shared_path, state=state_path, socket=socket_path)
