"""doctor and a shared folder that /etc/fstab lists but that is not mounted: the failure a lab
sees when the NFS/SMB share did not come up at boot. A real tmpfs mounted and unmounted stands
in for the share; the fstab is a file of the test's own."""

import json
import os
import subprocess

import pytest

from kiosk_mocap.doctor import Context
from kiosk_mocap.doctor import storage


@pytest.mark.skipif(os.geteuid() != 0, reason="mounts a filesystem: needs root")
def test_a_share_in_fstab_that_is_not_mounted(tmp_path, monkeypatch):
    share = tmp_path / "share"
    share.mkdir()
    fstab = tmp_path / "fstab"
    fstab.write_text(f"# the lab's share\nfileserver:/mocap {share} nfs4 defaults,_netdev 0 0\n")
    monkeypatch.setattr(storage, "FSTAB", fstab)
    spool = tmp_path / "spool"
    spool.mkdir()
    config = tmp_path / "config.toml"
    config.write_text(f"[paths]\nspool = {json.dumps(str(spool))}\nshared = {json.dumps(str(share))}\n")
    unmounted = storage.check_shared(Context.load(config))
    assert unmounted.status == "fail" and "not mounted" in unmounted.message
    assert f"sudo mount {share}" in unmounted.fix
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(share)], check=True, timeout=30)
    try:
        mounted = storage.check_shared(Context.load(config))
    finally:
        subprocess.run(["umount", "-l", str(share)], check=True, timeout=30)
    assert mounted.status == "ok" and "tmpfs" in mounted.message, mounted
