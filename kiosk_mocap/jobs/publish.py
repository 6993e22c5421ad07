"""Results built once, published whole: `outputs/<date>/<id>/` appears all at once or not at all.

A job's files are built in a hidden folder and stored as `outputs/.results/<fingerprint>/<key>/`,
named by the take's fingerprint and the job's key (kind, kind version, settings): the first
run to finish stores the result, a second run of the same job (a retry, a race, the reconciler)
finds it there and keeps its own copy out. Publishing assembles the take's folder from the
results of its current fingerprint (hard links, so nothing is copied twice) and its
`manifest.json`; one barrier (durable.Barrier) puts all of it on the disk, then the result is
renamed into the store and the folder swapped into place in one rename (RENAME_EXCHANGE where
the filesystem has it). After the swap it looks again: a result stored meanwhile by another
worker gets the folder published once more, so the last publisher always sees every result.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import socket
import time
import uuid
from collections.abc import Callable
from pathlib import Path

from .. import __version__
from ..errors import InputError, KioskError
from ..formats.sidecar import file_sha256
from .durable import Barrier, exchange, fsync_path
from .spool import Fingerprint, TakeRef

RESULTS = ".results"
RESULT_RECORD = ".result.json"
MANIFEST = "manifest.json"
MANIFEST_FORMAT = "kiosk-mocap outputs"


def hidden_name(name: str, suffix: str) -> str:
    """A hidden work folder's name, saying which process on which machine made it (the sweep
    removes those of processes that are gone)."""
    return f".{name}~{socket.gethostname()}~{os.getpid()}~{uuid.uuid4().hex[:8]}.{suffix}"


def sweep(outputs: Path, max_age_s: float = 86400.0) -> list[Path]:
    """Remove work folders left by killed processes: at once when the process was on this
    machine and is gone, after `max_age_s` when it was elsewhere. Returns what was removed."""
    from .queue import Worker, _boot_id
    removed = []
    here, boot = socket.gethostname(), _boot_id()
    now = time.time()
    for parent in [*outputs.glob(f"{RESULTS}/*"), *outputs.glob("[0-9]*-*-*")]:
        for entry in parent.glob(".*~*~*~*.*"):
            if entry.suffix not in (".tmp", ".old"):
                continue
            _, host, pid, _ = entry.name[1:].rsplit("~", 3)
            try:
                gone = host == here and pid.isdigit() and not Worker(host, boot, int(pid)).alive()
                old = now - entry.stat().st_mtime > max_age_s
            except (OSError, ValueError):
                continue
            if gone or old:
                shutil.rmtree(entry, ignore_errors=True)
                removed.append(entry)
    return removed


def result_folder(outputs: Path, fingerprint: str, key: str) -> Path:
    return outputs / RESULTS / fingerprint / key


def build_and_publish(outputs: Path, take: TakeRef, fp: Fingerprint, key: str, record: dict,
                      build: Callable[[Path], None], current: Callable[[], str | None]) -> bool:
    """Store this job's result, built by `build(folder)` unless a run stored it before, and
    publish the take's folder with it; False when the take changed (see `publish`).

    The result is built in a hidden folder, hashed, and its record written; the take's new
    folder is assembled from it; then one barrier makes all of it durable before anything is
    renamed: the result into the store, the folder into place."""
    final = result_folder(outputs, fp.value, key)
    if _is_stored(final):
        return publish(outputs, take, fp, current)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.parent / hidden_name(key, "tmp")
    try:
        with Barrier(outputs) as barrier:
            tmp.mkdir()
            build(tmp)
            files = []
            for path in sorted(tmp.iterdir()):
                sha, size = file_sha256(path)
                # Read-only: a published file is a hard link to this one.
                os.chmod(path, 0o444)
                files.append({"path": path.name, "bytes": size, "sha256": sha})
            pending = {**record, "files": files}
            _write_json(tmp / RESULT_RECORD, pending)
            return publish(outputs, take, fp, current, {**pending, "folder": tmp, "final": final},
                           barrier)
    except OSError as exc:
        raise _disk_error(exc, final) from exc
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _is_stored(folder: Path) -> bool:
    try:
        json.loads((folder / RESULT_RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return True


def _store(pending: dict) -> None:
    try:
        os.rename(pending["folder"], pending["final"])
    except OSError as exc:
        if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST):
            raise
        # Another run of the same job stored it first: theirs and ours are the same result.


def stored_results(outputs: Path, fingerprint: str) -> list[dict]:
    """The results stored for a take's fingerprint, the newest per kind (a kind stored again with
    other settings replaces its older result in the folder)."""
    folder = outputs / RESULTS / fingerprint
    newest: dict[str, tuple[int, dict]] = {}
    if not folder.is_dir():
        return []
    for entry in folder.iterdir():
        if entry.name.startswith("."):
            continue          # a result being built, not stored yet
        try:
            record = json.loads((entry / RESULT_RECORD).read_text(encoding="utf-8"))
            stamp = (entry / RESULT_RECORD).stat().st_mtime_ns
        except (OSError, ValueError):
            continue          # not ours
        record["folder"] = entry
        kind = record["kind"]
        if kind not in newest or (stamp, entry.name) > (newest[kind][0], newest[kind][1]["folder"].name):
            newest[kind] = (stamp, record)
    return [newest[k][1] for k in sorted(newest)]


def read_manifest(folder: Path) -> dict | None:
    try:
        return json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def published_keys(folder: Path, fingerprint: str) -> set[str]:
    """The job keys the published folder holds, when it was published from this fingerprint."""
    manifest = read_manifest(folder)
    if not manifest or manifest.get("take", {}).get("fingerprint") != fingerprint:
        return set()
    return {job["key"] for job in manifest.get("jobs", [])}


def publish(outputs: Path, take: TakeRef, fp: Fingerprint, current: Callable[[], str | None],
            pending: dict | None = None, barrier: Barrier | None = None) -> bool:
    """Publish the take's folder from its stored results (and `pending`, a result built but not
    yet stored); False when the take changed (its `current()` fingerprint is another one) and
    this version must not be published."""
    target = outputs / take.date / take.id
    own = barrier is None
    barrier = barrier or Barrier(outputs)
    try:
        for _ in range(10):
            results = stored_results(outputs, fp.value)
            if pending is not None and pending["key"] in {r["key"] for r in results}:
                pending = None      # stored meanwhile by another run of the same job
            if pending is not None:
                # The newest result of its kind, as it will be once stored.
                results = sorted([r for r in results if r["kind"] != pending["kind"]] + [pending],
                                 key=lambda r: r["kind"])
            elif not results or published_keys(target, fp.value) == {r["key"] for r in results}:
                return True
            if current() != fp.value:
                return False
            staging = _assemble(target, take, fp, results)
            try:
                barrier.sync([*staging.iterdir(), staging]
                             + ([*pending["folder"].iterdir(), pending["folder"]] if pending else []))
                if pending is not None:
                    _store(pending)     # stored before the swap: the check below must find it
                    pending = None
                _swap_in(target, staging)
            except BaseException:
                shutil.rmtree(staging, ignore_errors=True)
                raise
    except OSError as exc:
        raise _disk_error(exc, target) from exc
    finally:
        if own:
            barrier.close()
    raise KioskError(f"{target}: the published folder kept changing while it was published",
                     hint="another worker publishes the same take; the reconciler will try again")


def _assemble(target: Path, take: TakeRef, fp: Fingerprint, results: list[dict]) -> Path:
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = target.parent / hidden_name(take.id, "tmp")
    staging.mkdir()
    try:
        files = []
        for result in results:
            for entry in result["files"]:
                _link_or_copy(result["folder"] / entry["path"], staging / entry["path"])
                files.append({**entry, "kind": result["kind"]})
        manifest = {
            "format": MANIFEST_FORMAT, "format_version": 1,
            "take": {"id": take.id, "path": take.rel, "fingerprint": fp.value,
                     "xml_sha256": fp.xml_sha256, "xml_bytes": fp.xml_bytes,
                     "sidecar_sha256": fp.sidecar_sha256},
            "software": {"name": "kiosk-mocap", "version": __version__},
            "jobs": [{"kind": r["kind"], "kind_version": r["kind_version"], "key": r["key"],
                      "settings": r["settings"]} for r in results],
            "files": sorted(files, key=lambda f: f["path"]),
        }
        _write_json(staging / MANIFEST, manifest)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return staging


def _swap_in(target: Path, staging: Path) -> None:
    """Put `staging` (durable already) at `target` in one step; the folder that was there is
    removed after. A folder put where there was none needs no sync after its rename: a power
    cut that loses the rename leaves no folder (the reconciler queues the job again), never a
    partial one."""
    try:
        os.rename(staging, target)      # nothing there yet
        return
    except OSError as exc:
        if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST, errno.EISDIR):
            raise
    old = staging
    if not exchange(staging, target):
        # No RENAME_EXCHANGE (NFS, SMB): move the old folder aside, then rename the new one
        # in; between the two renames the folder is briefly absent, never mixed.
        old = target.parent / hidden_name(target.name, "old")
        os.rename(target, old)
        try:
            os.rename(staging, target)
        except OSError:
            os.rename(old, target)      # the old folder back, rather than none
            raise
    # The swap on the disk before the old files go: a power cut must not undo the one and
    # keep the other.
    fsync_path(target.parent)
    shutil.rmtree(old, ignore_errors=True)


def _link_or_copy(source: Path, dest: Path) -> None:
    try:
        os.link(source, dest)
    except OSError as exc:
        if exc.errno == errno.ENOSPC:
            raise
        shutil.copyfile(source, dest)   # a filesystem without hard links (some SMB mounts)


def _write_json(path: Path, record: dict) -> None:
    """Written, not synced: the barrier after it syncs it with everything else."""
    with open(path, "x", encoding="utf-8") as stream:
        stream.write(json.dumps(record, indent=2, ensure_ascii=False) + "\n")


def _disk_error(exc: OSError, where: Path) -> Exception:
    if exc.errno == errno.ENOSPC:
        return KioskError(f"the disk is full: could not publish {where}",
                          hint="free some space; the outputs published before are untouched and "
                               "the job will run again")
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return KioskError(f"cannot write {where}: {exc.strerror}",
                          hint="check that the worker's user may write the shared folder")
    return exc


def withdraw(outputs: Path, take: TakeRef, fingerprints: set[str]) -> list[str]:
    """Remove the take's published folder whole (renamed out of sight in one step, then
    deleted) and its stored results (under `fingerprints` and the one its manifest names);
    what was removed, relative to `outputs`."""
    target = outputs / take.date / take.id
    removed = []
    fingerprints = set(fingerprints) | {(read_manifest(target) or {}).get("take", {}).get("fingerprint")}
    if target.is_dir():
        hidden = target.parent / hidden_name(take.id, "old")
        try:
            os.rename(target, hidden)
            fsync_path(target.parent)
        except OSError as exc:
            raise _disk_error(exc, target) from exc
        shutil.rmtree(hidden, ignore_errors=True)
        removed.append(target.relative_to(outputs).as_posix())
        _remove_if_empty(target.parent)
    for fingerprint in sorted(f for f in fingerprints if f):
        folder = outputs / RESULTS / fingerprint
        for result in sorted(folder.glob("[!.]*")):
            try:
                record = json.loads((result / RESULT_RECORD).read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if record.get("take") == take.rel:
                shutil.rmtree(result, ignore_errors=True)
                removed.append(result.relative_to(outputs).as_posix())
        _remove_if_empty(folder)
    return removed


def _remove_if_empty(folder: Path) -> None:
    try:
        folder.rmdir()
    except OSError:
        pass


def verify_folder(folder: Path) -> list[str]:
    """What is wrong with a published folder against its manifest (empty when nothing is)."""
    manifest = read_manifest(folder)
    if manifest is None:
        if (folder / MANIFEST).exists():
            return [f"{folder / MANIFEST}: not readable JSON"]
        raise InputError("no manifest.json here", folder, hint="give a folder under outputs/")
    if manifest.get("format") != MANIFEST_FORMAT:
        return [f"{folder / MANIFEST}: not a kiosk-mocap outputs manifest"]
    problems = []
    listed = set()
    for entry in manifest.get("files", []):
        name = entry.get("path", "")
        listed.add(name)
        path = folder / name
        if "/" in name or name.startswith("."):
            problems.append(f"{path}: a name the manifest must not hold")
        elif not path.is_file():
            problems.append(f"{path}: missing")
        else:
            sha, size = file_sha256(path)
            if size != entry.get("bytes"):
                problems.append(f"{path}: {size} bytes, the manifest says {entry.get('bytes')}")
            elif sha != entry.get("sha256"):
                problems.append(f"{path}: its SHA-256 differs from the manifest's")
    for path in sorted(folder.iterdir()):
        if path.name != MANIFEST and path.name not in listed:
            problems.append(f"{path}: not in the manifest")
    return problems
