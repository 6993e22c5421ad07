"""Doctor's service checks: the queue reachable (the SQLite file writable, Redis answering
PING), a worker alive (its heartbeat), the capture service answering on its socket, and this
user in the socket's group."""

from __future__ import annotations

import sqlite3
import time
import urllib.parse
from pathlib import Path

from ..logsetup import redact
from . import FAIL, OK, WARN, Check, Context, existing_ancestor, writable_folder
from .storage import NETWORK_FILESYSTEMS, mount_of

TIMEOUT_S = 3.0


def _sqlite_path(context: Context) -> Path | None:
    url = context.config.queue.url
    if not url:
        return context.paths.queue_db
    if url.startswith("sqlite:"):
        return Path(urllib.parse.urlsplit(url).path)
    return None


def check_queue(context: Context) -> Check:
    db = _sqlite_path(context)
    return _check_redis(context.config.queue.url) if db is None else _check_sqlite(db, context.user)


def _check_sqlite(db: Path, user: str) -> Check:
    folder = db.parent
    if not db.exists():
        ancestor = existing_ancestor(folder)
        problem = writable_folder(ancestor)
        if problem is None:
            return Check("queue", OK, f"SQLite queue {db} will be made on first use")
        return Check("queue", FAIL, f"the SQLite queue {db} cannot be made: {ancestor} {problem}",
                     f"`sudo install -d -o {user} {folder}`, or set "
                     "[paths] state (or [queue] url) to a place this user may write")
    mount = mount_of(db)
    try:
        # A write transaction taken and given back: shows the file (and its -wal, -shm beside
        # it) can be written, and that no one holds the lock for long.
        connection = sqlite3.connect(db, timeout=TIMEOUT_S)
        try:
            connection.execute("BEGIN IMMEDIATE")
            connection.execute("ROLLBACK")
            tables = connection.execute("SELECT count(*) FROM sqlite_master").fetchone()[0]
        finally:
            connection.close()
    except sqlite3.Error as exc:
        return Check("queue", FAIL, f"the SQLite queue {db} cannot be written: {exc}",
                     f"give this user write access to {db} and {db.parent} (the service user "
                     "owns them: run doctor as that user with `sudo -u kiosk-mocap kiosk-mocap "
                     "doctor`), or check that the disk is not full or read-only")
    if mount and mount[1] in NETWORK_FILESYSTEMS:
        return Check("queue", WARN, f"the SQLite queue {db} is on {mount[1]}: SQLite's locking is "
                     "not safe on a network filesystem", "keep [paths] state on a local disk, or "
                     "use Redis ([queue] url = \"redis://HOST:6379/0\") for several machines")
    return Check("queue", OK, f"SQLite queue {db} is writable ({tables} tables)")


def _check_redis(url: str) -> Check:
    shown = redact(url)
    try:
        import redis
    except ImportError:
        return Check("queue", FAIL, f"the queue is Redis ({shown}) but the redis client is not "
                     "installed", "pip install redis (into the same venv as kiosk-mocap)")
    try:
        client = redis.Redis.from_url(url, socket_timeout=TIMEOUT_S, socket_connect_timeout=TIMEOUT_S)
        started = time.perf_counter()
        client.ping()
        took_ms = (time.perf_counter() - started) * 1e3
        client.close()
    except redis.AuthenticationError as exc:
        return Check("queue", FAIL, f"Redis at {shown} refused the password: {redact(str(exc))}",
                     "put the right password in [queue] url (redis://:PASSWORD@HOST:PORT/DB)")
    except redis.RedisError as exc:
        return Check("queue", FAIL, f"Redis at {shown} does not answer: {redact(str(exc))}",
                     "start it (`sudo systemctl start redis-server`) or correct [queue] url; "
                     "check the network and firewall between here and the Redis host")
    return Check("queue", OK, f"Redis at {shown} answers PING in {took_ms:.1f} ms")


def check_worker(context: Context) -> Check:
    try:
        from ..jobs import STALE_S, worker_heartbeats
    except ImportError:
        return Check("worker", WARN, "cannot check: this installation has no job queue "
                     "(kiosk_mocap.jobs)", "install a kiosk-mocap with the job queue")
    queue = check_queue(context)
    if queue.status == FAIL:
        return Check("worker", FAIL, "cannot see the workers: the queue is unreachable",
                     "fix the queue first (the queue line)")
    db = _sqlite_path(context)
    if db is not None and not db.exists():   # reading heartbeats would make the file
        return Check("worker", FAIL, f"no worker has run yet (there is no queue at {db})",
                     "`sudo systemctl enable --now kiosk-mocap-worker` (or run `kiosk-mocap worker`)")
    try:
        beats = worker_heartbeats(context.config, context.paths.spool)
    except Exception as exc:
        return Check("worker", FAIL, f"cannot read the workers' heartbeats: {redact(str(exc))}",
                     "read `journalctl -u kiosk-mocap-worker`")
    now = time.time()
    # `alive` also knows a worker killed on this machine within STALE_S; older queues lack it.
    alive = [b for b in beats if b.get("alive", now - b.get("at", 0) <= STALE_S)]
    if alive:
        newest = alive[0]
        return Check("worker", OK, f"{len(alive)} worker(s) alive; newest heartbeat "
                     f"{now - newest['at']:.0f} s ago from {newest.get('host', '?')} "
                     f"pid {newest.get('pid', '?')}")
    if beats:
        return Check("worker", FAIL, f"no worker alive: the last heartbeat is "
                     f"{now - beats[0]['at']:.0f} s old (from {beats[0].get('host', '?')})",
                     "`sudo systemctl restart kiosk-mocap-worker` and read "
                     "`journalctl -u kiosk-mocap-worker`")
    return Check("worker", FAIL, "no worker has ever reported on this queue",
                 "`sudo systemctl enable --now kiosk-mocap-worker` (or run `kiosk-mocap worker`)")


def check_service(context: Context) -> Check:
    try:
        from ..capture.client import CaptureClient, ServiceUnavailable
    except ImportError:
        return Check("service", WARN, "cannot check: this installation has no capture client "
                     "(kiosk_mocap.capture.client)", "install a kiosk-mocap with the capture service")
    socket = context.paths.socket
    try:
        with CaptureClient(socket, timeout_s=TIMEOUT_S) as client:
            status = client.status()
    except ServiceUnavailable as exc:
        return Check("service", FAIL, f"the capture service does not answer on {socket}: "
                     f"{exc.message}", exc.hint or "`sudo systemctl start kiosk-mocap-serve` and "
                     "read `journalctl -u kiosk-mocap-serve`")
    except Exception as exc:
        return Check("service", FAIL, f"the capture service on {socket} did not answer status: "
                     f"{exc}", "read `journalctl -u kiosk-mocap-serve`")
    state = status.get("state", "?")
    detail = status.get("message") or ""
    text = f"the capture service answers on {socket}: {state}" + (f" ({detail})" if detail else "")
    if state in ("error", "sensor-lost"):
        return Check("service", WARN, text, "check the sensor lines above and "
                     "`journalctl -u kiosk-mocap-serve`")
    return Check("service", OK, text)


def check_socket_group(context: Context) -> Check:
    group = context.config.socket.group
    member = context.in_group(group)
    if member is None:
        return Check("socket-group", context.needed(), f"the socket's group {group!r} does not exist",
                     "`sudo kiosk-mocap install-system` makes it (sysusers.d), or set [socket] "
                     "group to an existing group")
    if context.uid == 0:
        return Check("socket-group", OK, f"root may always connect (group {group!r})")
    if member:
        return Check("socket-group", OK, f"{context.user} is in {group!r}, so may use the socket")
    import grp
    listed = context.user in grp.getgrnam(group).gr_mem
    why = " (added, but this session started before: log in again)" if listed else ""
    return Check("socket-group", FAIL, f"{context.user} is not in the socket's group {group!r}{why}",
                 f"`sudo usermod -aG {group} {context.user}`, then log in again")


CHECKS = [check_queue, check_worker, check_service, check_socket_group]
