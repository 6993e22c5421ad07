"""Never lose a take: the service killed with SIGKILL and restarted, stopped with SIGTERM, the
sensor unplugged and replugged, the disk filling up on a real small filesystem, a second
service on the same socket or spool. Real processes, real signals, a real tmpfs."""

import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from capture_helpers import (Service, scene, short_socket_dir, start_recording, tracked_well,
                             wait_for)

from kiosk_mocap.capture.client import CaptureClient, ServiceError
from kiosk_mocap.capture.service import CaptureService
from kiosk_mocap.capture.settings import CaptureSettings
from kiosk_mocap.formats import sidecar
from kiosk_mocap.formats.kinect_xml import read_take
from kiosk_mocap.sensor.select import SensorSpec, choose_sensor


class Notifications:
    """A stand-in for systemd's notify socket: collects what the service sends."""

    def __init__(self, folder):
        self.path = folder / "notify.sock"
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(self.path))
        self.sock.settimeout(0.2)
        self.messages: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        while not self._stop.is_set():
            try:
                self.messages.append(self.sock.recv(4096).decode())
            except socket.timeout:
                continue

    def close(self):
        self._stop.set()
        self._thread.join()
        self.sock.close()


def test_killed_mid_take_then_restarted_the_take_is_recovered_and_handed_on(tmp_path):
    spool = tmp_path / "spool"
    first = Service(spool, f"replay:{scene()}")
    try:
        first.wait_streaming()
        with first.client.subscribe(hz=30) as events:
            recording = start_recording(first.client, events)
            first.kill()                                   # SIGKILL: nothing gets closed
        take_id = recording["take"]["id"]
        frames_seen = recording["take"]["frames"]
    finally:
        first.stop()
    xml = next(spool.glob(f"takes/*/{take_id}.xml"))
    assert sidecar.read_sidecar(xml)["status"] == "recording"
    assert not xml.read_bytes().rstrip().endswith(b"</ArrayOfSkeletonFrameHistory>")

    notify = Notifications(tmp_path)
    again = Service(spool, f"replay:{scene()}", socket=first.socket,
                    env={"NOTIFY_SOCKET": str(notify.path), "WATCHDOG_USEC": "400000"})
    try:
        status = again.wait_streaming()
        assert status["last_take"]["id"] == take_id
        assert status["last_take"]["status"] == "recovered"
        record = sidecar.read_sidecar(xml)
        assert record["status"] == "complete" and sidecar.verify(xml)
        assert record["meta"]["capture"]["recovered"] is True and record["repaired"]
        # every frame written before the kill is there (each one was handed to the kernel)
        assert len(read_take(xml)) >= frames_seen
        row = next(t for t in again.client.takes() if t["id"] == take_id)
        assert row["status"] == "recovered"

        # Two services never share a socket or a spool: the second one refuses and says why.
        for args, why in ((["--spool", str(tmp_path / "other"), "--socket", str(first.socket)],
                           "already listening on this socket"),
                          (["--spool", str(spool), "--socket",
                            str(first.socket.with_name("other.sock"))],
                           "already recording into this spool")):
            second = subprocess.run([sys.executable, "-m", "kiosk_mocap.cli", "serve",
                                     "--sensor", f"replay:{scene()}", *args],
                                    capture_output=True, text=True, timeout=120)
            assert second.returncode == 1 and why in second.stderr, second.stderr
        assert again.client.status()["pid"] == again.proc.pid

        # SIGTERM mid-take: the take is closed cleanly and kept, and the service exits.
        with again.client.subscribe(hz=30) as events:
            recording = start_recording(again.client, events)
        stopped_at = time.monotonic()
        again.signal(signal.SIGTERM)
        assert again.proc.wait(15) == 0
        assert time.monotonic() - stopped_at < 10
        xml2 = next(spool.glob(f"takes/*/{recording['take']['id']}.xml"))
        record = sidecar.read_sidecar(xml2)
        assert record["status"] == "complete" and sidecar.verify(xml2)
        assert record["meta"]["capture"]["end"] == "the service was stopped"
        assert record["meta"]["capture"]["recovered"] is False
        assert "take %s finished" % recording["take"]["id"] in again.text()
    finally:
        again.stop()
        notify.close()
    # systemd heard that it was ready, got watchdog pings while frames came, and the stop
    assert "READY=1" in notify.messages and "STOPPING=1" in notify.messages
    assert notify.messages.count("WATCHDOG=1") >= 3
    assert not first.socket.exists()


def test_unplugged_mid_take_the_take_is_kept_and_capture_resumes(tmp_path):
    finished = []
    choice = choose_sensor(SensorSpec("replay", str(scene())), realtime=True)
    sockets = short_socket_dir()
    service = CaptureService(choice, tmp_path / "spool", sockets / "control.sock",
                             CaptureSettings(countdown_s=0, min_take_s=0.5,
                                             free_space_floor_mb=0),
                             on_take_finished=finished.append)
    service.start()
    client = CaptureClient(sockets / "control.sock")
    try:
        with client.subscribe(hz=30) as events:
            recording = start_recording(client, events)
            unplugged = time.monotonic()
            choice.virtual.unplug()
            seen = []
            wait_for(events, lambda e: seen.append(e) or (
                {"take", "sensor-lost"} <= {x["event"] if x["event"] == "take" else x["state"]
                                            for x in seen}), what="the take and sensor-lost")
            take = next(e for e in seen if e["event"] == "take")
            lost = next(e for e in seen if e["event"] == "state" and e["state"] == "sensor-lost")
            assert lost["t"] - unplugged < 1.0
            assert take["id"] == recording["take"]["id"] and take["status"] == "finished"
            assert "sensor was lost" in take["reason"]
            with pytest.raises(ServiceError) as refused:
                client.record(countdown_s=0)
            assert refused.value.code == "sensor-lost"
            time.sleep(1.0)
            choice.virtual.replug()
            wait_for(events, lambda e: e["event"] == "state"
                     and e["state"] in ("waiting", "ready"), what="capture resuming")
            again = start_recording(client, events)
            client.stop()
            wait_for(events, lambda e: e["event"] == "take" and e["id"] == again["take"]["id"],
                     what="the take after the replug")
    finally:
        client.close()
        service.stop()
        choice.close()
        shutil.rmtree(sockets, ignore_errors=True)
    xml = tmp_path / "spool" / take["path"]
    record = sidecar.read_sidecar(xml)
    assert sidecar.verify(xml) and "sensor was lost" in record["meta"]["capture"]["end"]
    assert len(read_take(xml)) == take["frames"] >= recording["take"]["frames"]
    assert [p.name for p in finished] == [f"{take['id']}.xml", f"{again['take']['id']}.xml"]


@pytest.fixture
def small_disk(tmp_path):
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    mount = tmp_path / "disk"
    mount.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)], check=True)
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def fill(folder, leave_bytes: int) -> None:
    """Fill the filesystem of `folder` until `leave_bytes` are free."""
    with open(folder / "filler", "ab") as f:
        while True:
            free = shutil.disk_usage(folder).free
            if free <= leave_bytes:
                return
            try:
                f.write(b"\0" * min(65536, free - leave_bytes))
                f.flush()
            except OSError:
                return


def test_a_full_disk_keeps_the_take_valid_and_refuses_new_ones(small_disk):
    service = Service(small_disk / "spool", f"replay:{scene()}", "--free-space-floor", "1")
    try:
        service.wait_streaming()
        # below the floor: refused before anything is written
        fill(small_disk, 512 << 10)
        with service.client.subscribe(hz=30) as events:
            wait_for(events, tracked_well, what="a tracked person")
            with pytest.raises(ServiceError) as refused:
                service.client.record(countdown_s=0)
            assert refused.value.code == "low-disk-space" and "floor" in refused.value.message
            (small_disk / "filler").unlink()
            # recording, and then something else fills the disk
            start_recording(service.client, events)
            fill(small_disk, 0)
            take = wait_for(events, lambda e: e["event"] == "take", what="the cut take")
            error = wait_for(events, lambda e: e["event"] == "state" and e["state"] == "error",
                             what="the error state")
            assert "disk is full" in error["message"] and take["id"] in error["message"]
            with pytest.raises(ServiceError) as refused:
                service.client.record(countdown_s=0)
            assert refused.value.code == "low-disk-space"
            xml = small_disk / "spool" / take["path"]
            assert take["status"] == "finished" and sidecar.verify(xml)
            assert len(read_take(xml)) == take["frames"] >= 20
            assert sidecar.read_sidecar(xml)["meta"]["capture"]["end"] == "the disk filled up"
            # room again: capture comes back by itself
            (small_disk / "filler").unlink()
            wait_for(events, lambda e: e["event"] == "state" and e["state"] in ("waiting",
                                                                                  "ready"),
                     what="the service recovering")
        assert service.proc.poll() is None
        assert not list((small_disk / "spool" / "takes").glob("*/.*.part"))
    finally:
        assert service.stop() == 0, service.text()


def test_without_its_sensor_the_service_tells_systemd_it_is_up_and_waits(tmp_path):
    # A kiosk booted with the Kinect unplugged: READY=1 must still come (or systemd restarts it
    # every TimeoutStartSec), the watchdog is pinged while it waits, and ctl can ask why.
    notify = Notifications(tmp_path)
    service = Service(tmp_path / "spool", "kinect",
                      env={"NOTIFY_SOCKET": str(notify.path), "WATCHDOG_USEC": "400000"})
    try:
        deadline = time.monotonic() + 60
        while "READY=1" not in notify.messages and time.monotonic() < deadline:
            assert service.proc.poll() is None, service.text()
            time.sleep(0.1)
        status = service.client.status()
        if status["state"] != "sensor-lost":
            pytest.skip("a Kinect is plugged into this machine")
        assert "READY=1" in notify.messages, service.text()
        assert any(m.startswith("STATUS=sensor-lost") for m in notify.messages)
        pings = notify.messages.count("WATCHDOG=1")
        time.sleep(1.0)
        assert notify.messages.count("WATCHDOG=1") > pings
        assert "Kinect" in status["message"]
    finally:
        service.stop()
        notify.close()
