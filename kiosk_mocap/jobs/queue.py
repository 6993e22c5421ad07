"""The queue: huey carries the messages, a ledger in huey's own key-value store is the truth.

huey drops a message when a consumer takes it (SQLite deletes the row, Redis pops it), so a
worker killed mid-job loses the message. The ledger is what survives: one record a job (its
takes, settings, state, attempts, last error), a heartbeat a running job, a heartbeat a worker.
A huey message only says "run job ID"; the reconciler sends it again for a job whose worker
died. The ledger lives in the same storage as the queue (the SQLite file, or Redis), so every
kiosk and worker that shares a queue shares the ledger.
"""

from __future__ import annotations

import functools
import json
import os
import socket
import time
import urllib.parse
import uuid
from dataclasses import dataclass
from pathlib import Path

from ..errors import KioskError
from ..logsetup import redact

NAME = "kiosk-mocap"
JOB = "job:"
JOB_BEAT = "beat:"
WORKER_BEAT = "worker:"
STATES = ("queued", "running", "done", "failed", "cancelled", "superseded")
# A running job's heartbeat is written this often; one older than STALE_S means its worker is gone.
BEAT_S = 5.0
STALE_S = 60.0

_handler = None     # set by the worker: called with a job id for every message


def _run(job_id: str) -> None:
    if _handler is None:
        raise RuntimeError("no job handler: start jobs with kiosk-mocap worker")
    _handler(job_id)


@dataclass(frozen=True)
class Worker:
    """Who runs a job: enough to tell, on the same machine, whether it is still alive."""

    host: str
    boot: str
    pid: int

    @classmethod
    def me(cls) -> Worker:
        return cls(socket.gethostname(), _boot_id(), os.getpid())

    @property
    def name(self) -> str:
        return f"{self.host}:{self.pid}"

    def beat(self) -> dict:
        """A heartbeat of this worker, now."""
        return {"host": self.host, "boot": self.boot, "pid": self.pid, "at": time.time()}

    def alive(self) -> bool | None:
        """True or False when it can be told from here (same machine, same boot), else None."""
        if self.host != socket.gethostname() or self.boot != _boot_id():
            return None
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            pass
        try:    # a killed process nobody has reaped yet is a zombie: gone all the same
            stat = Path(f"/proc/{self.pid}/stat").read_text()
        except OSError:
            return False
        return stat.rsplit(")", 1)[-1].split()[0] not in ("Z", "X")


def _boot_id() -> str:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        return ""


def make_huey(url: str, state: Path, flush_commits: bool = True):
    """huey on SQLite (under `state`, or the file of a sqlite:// URL) or on Redis.

    SQLite flushes every commit to the disk (a queued job survives a power cut) unless
    `flush_commits` is False, as the worker has it: what a worker writes (taking a message, a
    job running, a job done) is safe to lose, since a job run again publishes the same result
    once, so its commits are not flushed one by one (synchronous=NORMAL: in WAL mode a power
    cut may undo the last few, never corrupt the file); the next flushed commit, or a WAL
    checkpoint, takes them to the disk."""
    if not url or url.startswith("sqlite:"):
        from huey import SqliteHuey
        filename = Path(urllib.parse.urlsplit(url).path) if url else state / "queue.db"
        try:
            filename.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise KioskError(f"cannot create the queue's folder: {exc.strerror}", filename.parent,
                             hint="check [paths] state in the config, or the folder's permissions") from None
        # The queue must be on a local disk (WAL).
        return SqliteHuey(NAME, filename=str(filename), timeout=30,
                          storage_class=_storage(2 if flush_commits else 1))
    if url.startswith(("redis://", "rediss://")):
        try:
            from huey import RedisHuey
            import redis  # noqa: F401
        except ImportError:
            raise KioskError("the queue is Redis but the redis client is not installed",
                             hint="pip install 'kiosk-mocap[redis]'") from None
        return RedisHuey(NAME, url=url)
    raise KioskError(f"unknown queue URL {redact(url)!r}",
                     hint='use "" (SQLite), sqlite:///PATH.db or redis://HOST:PORT/DB')


@functools.lru_cache(maxsize=None)
def _storage(synchronous: int):
    """huey's SQLite storage with its commits flushed (2, FULL) or not one by one (1, NORMAL)."""
    from huey.storage import SqliteStorage

    class Storage(SqliteStorage):
        def _create_connection(self):
            conn = super()._create_connection()
            conn.execute(f"pragma synchronous={synchronous}")
            return conn
    return Storage


class JobQueue:
    def __init__(self, url: str, state: Path, flush_commits: bool = True):
        self.url = url
        self.huey = make_huey(url, state, flush_commits)
        self.task = self.huey.task(name="kiosk_mocap.jobs.run")(_run)

    @property
    def storage(self):
        return self.huey.storage

    def close(self) -> None:
        # huey holds one SQLite connection a storage until it is garbage; the capture service
        # and the app open the queue for every take and every list, so let go of it now
        self.huey.storage.close()

    def _guard(self, action):
        try:
            return action()
        except KioskError:
            raise
        except Exception as exc:
            if type(exc).__module__.startswith(("redis", "sqlite3")):
                raise KioskError(f"the job queue ({redact(self.url) or 'SQLite'}) does not "
                                 f"answer: {exc}", hint="is redis-server running and reachable? "
                                 "kiosk-mocap doctor checks the queue") from None
            raise

    # ---- the ledger ----

    def _get(self, key: str) -> dict | None:
        from huey.constants import EmptyData
        raw = self._guard(lambda: self.storage.peek_data(key))
        return None if raw is EmptyData else json.loads(raw)

    def _put(self, key: str, record: dict) -> None:
        data = json.dumps(record, sort_keys=True).encode()
        self._guard(lambda: self.storage.put_data(key, data))

    def _items(self, prefix: str) -> list[dict]:
        items = self._guard(lambda: self.storage.result_items())
        return [json.loads(v) for k, v in items.items()
                if (k.decode() if isinstance(k, bytes) else k).startswith(prefix)]

    def get(self, job_id: str) -> dict | None:
        return self._get(JOB + job_id)

    def save(self, record: dict) -> None:
        record["updated_at"] = time.time()
        self._put(JOB + record["id"], record)

    def delete(self, job_id: str) -> None:
        self._guard(lambda: self.storage.delete_data(JOB + job_id))

    def records(self) -> list[dict]:
        return sorted(self._items(JOB), key=lambda r: (r.get("enqueued_at", 0), r["id"]))

    def send(self, record: dict, delay: float | None = None) -> None:
        """Queue a message that runs the job (after `delay` seconds). The record is saved first:
        a worker quick enough to run the job at once must find it, and not have its outcome
        overwritten by this save."""
        record["message_id"] = str(uuid.uuid4())
        self.save(record)
        if delay:
            self._guard(lambda: self.task.schedule((record["id"],), delay=delay, id=record["message_id"]))
        else:
            self._guard(lambda: self.huey.enqueue(self.task.s(record["id"], id=record["message_id"])))

    def revoke(self, record: dict) -> None:
        if record.get("message_id"):
            self._guard(lambda: self.huey.revoke_by_id(record["message_id"]))

    def waiting_ids(self) -> set[str]:
        """Job ids that have a message in the queue or the schedule."""
        tasks = self._guard(lambda: list(self.huey.pending()) + list(self.huey.scheduled()))
        return {t.args[0] for t in tasks if t.args and not self.huey.is_revoked(t)}

    # ---- heartbeats ----

    def beat_job(self, job_id: str, worker: Worker) -> None:
        self._put(JOB_BEAT + job_id, {"job": job_id, **worker.beat()})

    def forget_job_beat(self, job_id: str) -> None:
        self._guard(lambda: self.storage.delete_data(JOB_BEAT + job_id))

    def job_beats(self) -> dict[str, dict]:
        return {b["job"]: b for b in self._items(JOB_BEAT)}

    def running_beat(self, record: dict, beats: dict[str, dict]) -> dict | None:
        """The last sign of life of a running job: its newest heartbeat, or the record itself
        (a job names its runner when it starts, and beats every BEAT_S seconds after)."""
        beat = beats.get(record["id"])
        runner = record.get("runner")
        if beat is None or runner is not None and runner["at"] > beat["at"]:
            return runner
        return beat

    def beat_worker(self, record: dict) -> None:
        self._put(WORKER_BEAT + record["name"], {**record, "at": time.time()})

    def forget_worker(self, name: str) -> None:
        self._guard(lambda: self.storage.delete_data(WORKER_BEAT + name))

    def workers(self, alive_only: bool = False) -> list[dict]:
        """The workers' heartbeats (newest first): name, host, boot, pid, concurrency, spool, at;
        with `alive_only`, those of workers that are not known to be gone."""
        beats = sorted(self._items(WORKER_BEAT), key=lambda w: -w["at"])
        return [w for w in beats if not beat_is_stale(w)] if alive_only else beats


def beat_is_stale(beat: dict | None, now: float | None = None) -> bool:
    if beat is None:
        return True
    alive = Worker(beat["host"], beat["boot"], beat["pid"]).alive()
    if alive is not None:
        return not alive
    return (now or time.time()) - beat["at"] > STALE_S
