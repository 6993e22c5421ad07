"""Doctor's storage checks: the config valid; the spool, the shared folder and the state folder
there, writable and on the filesystem expected (a share in /etc/fstab mounted, the SQLite queue
on a local disk); free space above the capture floor."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from ..paths import SYSTEM_CONFIG
from . import FAIL, OK, WARN, Check, Context, existing_ancestor, writable_folder

FSTAB = Path("/etc/fstab")
NETWORK_FILESYSTEMS = {"nfs", "nfs4", "cifs", "smb3", "smbfs", "fuse.sshfs", "9p", "ceph", "glusterfs"}


def check_config(context: Context) -> Check:
    if context.config_error is not None:
        return Check("config", FAIL, str(context.config_error).replace("\n  ", "; "),
                     "correct that line (docs/deploy.md lists every key); until then every "
                     "command refuses to start")
    source = context.config.source
    if source is None:
        return Check("config", OK, f"no config file ({SYSTEM_CONFIG} does not exist): "
                                   "the defaults apply")
    return Check("config", OK, f"{source} is valid")


def mount_of(path: Path) -> tuple[Path, str, set[str]] | None:
    """(mount point, filesystem type, options) of the mount holding `path`."""
    best = None
    target = os.path.realpath(path)
    try:
        lines = Path("/proc/self/mountinfo").read_text().splitlines()
    except OSError:
        return None
    for line in lines:
        fields = line.split()
        try:
            point = fields[4].encode().decode("unicode_escape")
            sep = fields.index("-")
            fstype, options = fields[sep + 1], set(fields[5].split(",")) | set(fields[sep + 3].split(","))
        except (IndexError, ValueError):
            continue
        inside = target == point or target.startswith(point.rstrip("/") + "/")
        if inside and (best is None or len(point) >= len(str(best[0]))):
            best = (Path(point), fstype, options)
    return best


def fstab_mount_points() -> list[Path]:
    points = []
    try:
        lines = FSTAB.read_text(errors="replace").splitlines()
    except OSError:
        return points
    for line in lines:
        fields = line.split()
        if len(fields) >= 2 and not fields[0].startswith("#") and fields[1].startswith("/"):
            points.append(Path(fields[1].replace("\\040", " ")))
    return points


def _unmounted_fstab_entry(path: Path) -> Path | None:
    """An /etc/fstab mount point holding `path` that is not mounted now."""
    for point in fstab_mount_points():
        if point != Path("/") and (path == point or point in path.parents) and not os.path.ismount(point):
            return point
    return None


def _folder(name: str, path: Path, role: str, context: Context) -> Check:
    missing_mount = _unmounted_fstab_entry(path)
    if missing_mount is not None:
        return Check(name, FAIL, f"{path} ({role}) is on {missing_mount}, which /etc/fstab lists "
                                 "but is not mounted", f"`sudo mount {missing_mount}` and find out "
                                 "why it was not mounted at boot (`journalctl -b -u "
                                 f"{_mount_unit(missing_mount)}`)")
    if not path.exists():
        ancestor = existing_ancestor(path)
        if writable_folder(ancestor) is None:
            return Check(name, context.needed(), f"{path} ({role}) does not exist yet; "
                         f"{context.user} may make it ({ancestor} is writable)",
                         "the services make it on first use; `sudo kiosk-mocap install-system` "
                         "makes the system ones" if context.kiosk else
                         f"nothing, or `mkdir -p {path}`")
        return Check(name, FAIL, f"{path} ({role}) does not exist, and {context.user} cannot "
                     f"make it in {ancestor}", f"`sudo install -d -o {context.user} {path}` "
                     "(install-system makes the system ones)")
    problem = writable_folder(path)
    mount = mount_of(path)
    where = f" on {mount[1]} at {mount[0]}" if mount else ""
    if problem is not None:
        readonly = mount is not None and "ro" in mount[2]
        fix = (f"the filesystem at {mount[0]} is mounted read-only: remount it read-write "
               f"(`sudo mount -o remount,rw {mount[0]}`) or choose another folder"
               if readonly else
               f"give {context.user} write access (`sudo chown {context.user} {path}`) or "
               "choose another folder in [paths]")
        return Check(name, FAIL, f"{context.user} cannot write in {path} ({role}){where}: {problem}", fix)
    return Check(name, OK, f"{path} ({role}) is writable{where}")


def _mount_unit(point: Path) -> str:
    return ("-".join(p.replace("-", "\\x2d") for p in point.parts[1:]) or "-") + ".mount"


def check_spool(context: Context) -> Check:
    return _folder("spool", context.paths.spool, "the spool: takes/ and outputs/", context)


def check_shared(context: Context) -> Check:
    if context.paths.shared == context.paths.spool:
        return Check("shared", OK, f"outputs are published in the spool ({context.paths.spool})")
    check = _folder("shared", context.paths.shared, "the shared folder for outputs/", context)
    if check.status != OK:
        return check
    mount = mount_of(context.paths.shared)
    if mount and mount[1] not in NETWORK_FILESYSTEMS and \
            mount[0] == (mount_of(Path("/")) or (None,))[0]:
        return Check("shared", WARN, f"{context.paths.shared} is on the root filesystem, not on a "
                     "share of its own: is the share mounted?",
                     "mount the share there (and list it in /etc/fstab), or set [paths] shared = "
                     "\"\" to publish in the spool")
    return check


def check_state(context: Context) -> Check:
    return _folder("state", context.paths.state, "the state folder: queue and heartbeats", context)


def check_free_space(context: Context) -> list[Check]:
    floor_mb = context.config.capture.free_space_floor_mb
    results = []
    seen = set()
    for role, path in (("spool", context.paths.spool), ("shared", context.paths.shared)):
        if not path.exists() or path in seen:
            continue
        seen.add(path)
        usage = shutil.disk_usage(path)
        free_mb = usage.free / 1e6
        text = f"{free_mb:,.0f} MB free on the {role} {path} of {usage.total / 1e6:,.0f} MB"
        fix = (f"free space under {path} (old takes can be moved off: outputs/ holds the "
               "conversions), or lower [capture] free_space_floor_mb")
        if free_mb < floor_mb:
            results.append(Check(f"free-space-{role}", FAIL, f"{text}: below the floor of "
                                 f"{floor_mb} MB, so no take starts", fix))
        elif free_mb < 2 * floor_mb:
            results.append(Check(f"free-space-{role}", WARN, f"{text}: close to the floor of "
                                 f"{floor_mb} MB", fix))
        else:
            results.append(Check(f"free-space-{role}", OK, f"{text} (floor {floor_mb} MB)"))
    return results


CHECKS = [check_config, check_spool, check_shared, check_state, check_free_space]
