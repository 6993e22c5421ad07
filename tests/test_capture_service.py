"""The capture service as a real process on a real socket: viewers, recording through ctl, the
take against the motion it was rendered from, refusals, the take list."""

import grp
import json
import os
import socket
import subprocess
import time

import numpy as np
import pytest

from capture_helpers import PrimedCtl, Service, ctl, scene, tracked_well, wait_for
from capture_scenes import handover_render
from other_user import python_for

from kiosk_mocap.capture.client import ServiceError, decode_silhouette
from kiosk_mocap.capture.server import Access
from kiosk_mocap.formats import sidecar
from kiosk_mocap.formats.kinect_xml import read_take
from kiosk_mocap.skeleton import JOINT_INDEX, TrackingState


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    spool = tmp_path_factory.mktemp("spool")
    svc = Service(spool, f"replay:{scene()}")
    try:
        svc.wait_streaming()
        yield svc
    finally:
        assert svc.stop() == 0, svc.text()


def test_two_viewers_see_the_person_and_the_skeleton(service):
    with service.client.subscribe(hz=30) as one, service.client.subscribe(hz=5) as two:
        for viewer in (one, two):
            event = wait_for(viewer, tracked_well, what="a tracked person")
            mask = decode_silhouette(event["silhouette"])
            assert mask.shape == (60, 80) and 100 < mask.sum() < 1500
            # the joints drawn on the silhouette lie on it (the hip centre's cell, or next to it)
            u, v = event["joints_px"][JOINT_INDEX["HipCenter"]]
            near = mask[max(0, int(v) - 1):int(v) + 2, max(0, int(u) - 1):int(u) + 2]
            assert near.any()
            assert sum(event["counts"].values()) == 20 and len(event["states"]) == 20
            assert event["person"]["id"] > 0 and not event["person"]["lost"]
            # a few hundred bytes a frame, not a depth frame
            assert len(json.dumps(event)) < 4000
        assert service.client.status()["viewers"] >= 2


def _record_with_ctl(service) -> tuple[str, subprocess.CompletedProcess]:
    """ctl record while the person is in view (tried again, a few times, when a loaded
    machine got to it only after they walked out)."""
    for attempt in range(4):
        command = PrimedCtl(service.socket, "record", "--countdown", "0", "--duration", "1.5")
        with service.client.subscribe(hz=30) as events:
            wait_for(events, tracked_well, what="a tracked person")
            done = command.go()
        if "nobody is tracked" in done.stderr:
            continue
        assert done.returncode == 0, done.stderr + service.text()
        take_id = done.stdout.split()[0]
        take = read_take(next(service.spool.glob(f"takes/*/{take_id}.xml")))
        if ((take.states == TrackingState.TRACKED).sum(axis=1) >= 8).sum() >= 3:
            return take_id, done
    raise AssertionError("no take with the person in it after 4 tries:\n" + service.text())


def test_record_through_ctl_keeps_the_performer(service):
    take_id, done = _record_with_ctl(service)
    assert f"{take_id} finished" in done.stdout
    row = next(t for t in service.client.takes() if t["id"] == take_id)
    xml = service.spool / row["path"]
    assert row["status"] == "finished" and row["frames"] >= 3     # a loaded machine: a few fps
    assert sidecar.verify(xml)
    record = sidecar.read_sidecar(xml)
    assert record["meta"]["capture"]["id"] == take_id
    assert record["meta"]["capture"]["end"] == "the requested duration was reached"
    take = read_take(xml)
    assert 1.2 <= take.times[-1] <= 1.5 + 1 / 60
    # The performer only slides along x: the truth of a frame is the rendered frame whose hip
    # centre is as far across, and then every other Tracked joint must be where it put it.
    truth = read_take(scene() / "truth.xml")
    hip = JOINT_INDEX["HipCenter"]
    seen = (take.states == TrackingState.TRACKED).sum(axis=1) >= 8
    seen &= take.states[:, hip] != TrackingState.NOT_TRACKED
    nearest = np.abs(truth.positions[None, :, hip, 0]
                     - take.positions[seen][:, None, hip, 0]).argmin(axis=1)
    tracked = take.states[seen] == TrackingState.TRACKED
    error = np.linalg.norm(take.positions[seen] - truth.positions[nearest], axis=-1)[tracked]
    assert np.median(error) < 0.12


def test_record_is_refused_without_a_skeleton(service):
    with service.client.subscribe(hz=30) as events:
        wait_for(events, lambda e: e["event"] == "state" and e["state"] == "waiting",
                 what="an empty room")
        with pytest.raises(ServiceError) as refused:
            service.client.record(countdown_s=0)
    assert refused.value.code == "no-skeleton"
    assert "nobody is tracked" in refused.value.message


def test_ctl_exit_codes_and_errors(service):
    assert ctl(service.socket, "stop").returncode == 1          # nothing to stop
    bad = ctl(service.socket, "delete", "42")
    assert bad.returncode == 2 and "not a take id" in bad.stderr
    status = ctl(service.socket, "--json", "status")
    assert status.returncode == 0 and json.loads(status.stdout)["pid"] == service.proc.pid
    nobody = ctl(service.socket.with_name("nothing.sock"), "status")
    assert nobody.returncode == 1 and "no capture service" in nobody.stderr


def test_tilt_auto_and_missing_takes_through_the_client(service):
    assert service.client.tilt(45)["degrees"] == 31           # clamped to the motor's range
    assert service.client.auto(True) == {"auto": True} and service.client.status()["auto"]
    assert service.client.auto(False) == {"auto": False}
    with pytest.raises(ServiceError) as missing:
        service.client.delete("T9999")
    assert missing.value.code == "no-such-take" and missing.value.exit_code == 2


def test_takes_and_delete(service):
    with service.client.subscribe(hz=30) as events:
        wait_for(events, tracked_well, what="a tracked person")
        service.client.record(countdown_s=0, duration_s=0.6)
        done = wait_for(events, lambda e: e["event"] == "take", what="the take")
    assert done["status"] == "finished"
    rows = {t["id"]: t for t in service.client.takes()}
    row = rows[done["id"]]
    assert row["path"] == done["path"] and row["size_bytes"] > 0 and 0 < row["tracked_share"] <= 1
    listed = ctl(service.socket, "takes")
    assert done["id"] in listed.stdout
    deleted = ctl(service.socket, "delete", done["id"])
    assert deleted.returncode == 0, deleted.stderr
    # with the take, its queued jobs went (the service's queue: convert and report by default)
    assert deleted.stdout.startswith(f"deleted {done['id']} ({done['path']}); ")
    assert "queued jobs cancelled" in deleted.stdout, deleted.stdout
    assert not (service.spool / done["path"]).exists()
    assert done["id"] not in {t["id"] for t in service.client.takes()}
    with pytest.raises(ServiceError) as gone:
        service.client.delete(done["id"])
    assert gone.value.code == "no-such-take"


def test_the_countdown_counts_down_then_records(service):
    with service.client.subscribe(hz=30) as events:
        wait_for(events, tracked_well, what="a tracked person")
        service.client.record(countdown_s=1.0, duration_s=0.6)
        seen = []
        event = wait_for(events, lambda e: seen.append(e) or e["event"] == "take",
                         what="the take")
    states = [e for e in seen if e["event"] == "state"]
    states = states[next(i for i, e in enumerate(states) if e["state"] == "countdown"):]
    left = [e["countdown_s"] for e in states if e["state"] == "countdown"]
    assert len(left) >= 2 and left == sorted(left, reverse=True) and left[0] <= 1.0
    first_recording = next(i for i, e in enumerate(states) if e["state"] == "recording")
    assert all(e["state"] == "countdown" for e in states[:first_recording])
    # recording began no earlier than the countdown said it would
    assert states[first_recording]["t"] >= states[0]["t"] + states[0]["countdown_s"] - 0.01
    assert event["status"] == "finished"


def test_a_take_shorter_than_the_minimum_is_discarded_and_says_so(service):
    with service.client.subscribe(hz=30) as events:
        wait_for(events, tracked_well, what="a tracked person")
        service.client.record(countdown_s=0)
        wait_for(events, lambda e: e["event"] == "state" and e["state"] == "recording")
        service.client.stop()
        event = wait_for(events, lambda e: e["event"] == "take", what="the take")
    assert event["status"] == "discarded" and "shorter than the minimum" in event["reason"]
    assert not (service.spool / event["path"]).exists()
    assert not (service.spool / event["path"]).with_suffix(".json").exists()


def test_a_user_outside_the_group_is_refused_by_peer_credentials(service):
    # Open the file-permission gate so that only SO_PEERCRED stands between nobody and us.
    as_nobody, env = python_for("nobody")
    service.socket.parent.chmod(0o755)
    service.socket.chmod(0o666)
    try:
        refused = subprocess.run(
            [*as_nobody, "-m", "kiosk_mocap.cli", "ctl", "--socket", str(service.socket),
             "status"], capture_output=True, text=True, timeout=60, env=env)
    finally:
        service.socket.chmod(0o660)
        service.socket.parent.chmod(0o700)
    assert refused.returncode == 1
    assert "user nobody may not use this capture service" in refused.stderr
    assert "refused a connection from" in service.text() and "(nobody)" in service.text()
    assert service.client.status()["state"] in ("waiting", "ready", "countdown", "recording")


def test_group_members_root_and_the_owner_are_let_in():
    nogroup = grp.getgrnam("nogroup").gr_gid
    access = Access("nogroup")
    assert access.allows(65534, nogroup, ())              # primary group
    assert access.allows(12345, 100, (nogroup,))          # supplementary group
    assert access.allows(0, 0, ()) and access.allows(os.geteuid(), 1, ())
    assert not access.allows(12345, 100, (101,))
    assert not Access("no-such-group-here").allows(12345, 100, (101,))


def _raw(socket_path, payload: bytes, read_s: float = 3.0) -> list[dict]:
    """Send bytes as they are; the reply lines that come back within read_s."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.connect(str(socket_path))
        s.sendall(payload)
        s.settimeout(read_s)
        data = b""
        try:
            while data.count(b"\n") < payload.count(b"\n") or not data:
                chunk = s.recv(65536)
                if not chunk:
                    break
                data += chunk
        except socket.timeout:
            pass
    return [json.loads(line) for line in data.splitlines() if line.strip()]


def test_malformed_oversized_and_random_requests_never_stop_capture(service):
    with service.client.subscribe(hz=30) as events:
        wait_for(events, tracked_well, what="a tracked person")
        service.client.record(countdown_s=0, duration_s=2.0)
        replies = _raw(service.socket, b'not json\n{"cmd":"status"\n[1,2]\n'
                       b'{"id":5,"cmd":"record","args":{"countdown_s":"soon"}}\n'
                       b'{"id":6,"cmd":"status"}\n')
        assert [r.get("error", {}).get("code") for r in replies[:4]] == \
            ["bad-request", "bad-request", "bad-request", "bad-args"]
        assert replies[4]["id"] == 6 and replies[4]["ok"]
        # a line of a megabyte: refused unread, and the connection still answers after it
        big = _raw(service.socket, b"x" * (1 << 20) + b'\n{"id":7,"cmd":"status"}\n')
        assert big[0]["error"]["code"] == "too-large" and big[1]["id"] == 7 and big[1]["ok"]
        rng = np.random.default_rng(5)
        for k in range(20):
            junk = rng.integers(0, 256, int(rng.integers(1, 20000)), dtype=np.uint8).tobytes()
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
                s.connect(str(service.socket))
                s.sendall(junk + (b"\n" if k % 2 else b""))
        done = wait_for(events, lambda e: e["event"] == "take", what="the take")
    assert done["status"] == "finished" and done["frames"] >= 3   # a loaded machine: a few fps
    take = read_take(service.spool / done["path"])
    assert take.times[-1] >= 1.2
    assert service.proc.poll() is None and service.client.status()["state"] != "error"


def test_a_stuck_viewer_is_dropped_and_never_holds_up_the_others(service):
    log_before = len(service.text())
    stuck = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    stuck.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stuck.connect(str(service.socket))
    stuck.sendall(b'{"id":1,"cmd":"subscribe","args":{"hz":30}}\n')   # and never reads
    try:
        with service.client.subscribe(hz=30) as good:
            start = time.monotonic()
            gaps, last, seqs = [], time.monotonic(), []
            while "disconnected: it took no event" not in service.text()[log_before:]:
                event = good.next(timeout_s=5)
                assert event is not None, "the good viewer stopped getting events"
                now = time.monotonic()
                gaps.append(now - last)
                last = now
                seqs.append(event.get("seq"))
                assert now - start < 60, "the stuck viewer was never dropped"
        assert max(gaps) < 2.0 and seqs == sorted(seqs)
    finally:
        stuck.close()
    assert service.proc.poll() is None


def test_auto_mode_records_a_visit_from_standing_still_to_leaving(service):
    assert service.client.auto(True)["auto"] is True
    try:
        with service.client.subscribe(hz=10) as events:
            first = wait_for(events, lambda e: e["event"] == "take", timeout_s=90,
                             what="an auto take")
            second = wait_for(events, lambda e: e["event"] == "take", timeout_s=90,
                              what="a second auto take")
    finally:
        service.client.auto(False)
    for event in (first, second):
        assert event["status"] == "finished" and event["reason"] == "the person left"
        record = sidecar.read_sidecar(service.spool / event["path"])
        assert record["meta"]["capture"]["auto"] is True
    assert first["id"] != second["id"]
    # the second take (auto mode was on for the whole of that visit; the first may have been
    # switched on late in a stand, so its countdown can end as the person starts to leave)
    # begins with the person standing in the middle and ends with them gone or on their way out
    # of the view's side
    take = read_take(service.spool / second["path"])
    hip = take.positions[:, JOINT_INDEX["HipCenter"]]
    seen = take.states[:, JOINT_INDEX["HipCenter"]] != TrackingState.NOT_TRACKED
    assert abs(hip[seen][0, 0]) < 0.3
    assert not seen[-1] or hip[-1, 0] > 0.5


def test_takes_of_two_people_never_merge(tmp_path):
    # The first person is recorded in auto mode; a second steps in beside them and stays when
    # the first leaves: the first take holds only the first person, and the second person gets
    # a take of their own.
    folder = handover_render(tmp_path / "handover")
    first_truth = read_take(folder / "truth.xml").positions[:, JOINT_INDEX["HipCenter"]]
    second_truth = read_take(folder / "truth-second.xml").positions[:, JOINT_INDEX["HipCenter"]]
    first_at, second_at = first_truth[100], second_truth[250]      # both standing

    def towards_second(hips):           # 0 where the first person stands, 1 at the second
        axis = second_at - first_at
        return (hips - first_at) @ axis / (axis @ axis)

    service = Service(tmp_path / "spool", f"replay:{folder}", "--auto")
    try:
        service.wait_streaming()
        with service.client.subscribe(hz=10) as events:
            takes = [wait_for(events, lambda e: e["event"] == "take", timeout_s=90,
                              what=f"auto take {k + 1}") for k in range(2)]
    finally:
        service.stop()
    assert [t["status"] for t in takes] == ["finished", "finished"], takes
    assert takes[0]["id"] != takes[1]["id"]
    for event, side in zip(takes, (lambda s: s < 0.5, lambda s: s > 0.5)):
        take = read_take(service.spool / event["path"])
        seen = take.states[:, JOINT_INDEX["HipCenter"]] != TrackingState.NOT_TRACKED
        where = towards_second(take.positions[seen, JOINT_INDEX["HipCenter"]])
        assert seen.sum() >= 15 and side(where).all(), (event, where.min(), where.max())
