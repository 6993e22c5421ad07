"""The capture service as a real process on a real socket: viewers, recording through ctl, the
take against the motion it was rendered from, refusals, the take list."""

import json

import numpy as np
import pytest

from capture_helpers import Service, ctl, scene, wait_for

from kiosk_mocap.capture.client import ServiceError, decode_silhouette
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


def tracked_well(event) -> bool:
    return event["event"] == "state" and event["state"] == "ready" \
        and event["counts"]["tracked"] >= 10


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


def test_record_through_ctl_keeps_the_performer(service, tmp_path):
    with service.client.subscribe(hz=30) as events:
        wait_for(events, tracked_well, what="a tracked person")
        done = ctl(service.socket, "record", "--countdown", "0", "--duration", "1.5")
    assert done.returncode == 0, done.stderr + service.text()
    take_id = done.stdout.split()[0]
    row = next(t for t in service.client.takes() if t["id"] == take_id)
    xml = service.spool / row["path"]
    assert row["status"] == "finished" and row["frames"] > 5
    assert sidecar.verify(xml)
    record = sidecar.read_sidecar(xml)
    assert record["meta"]["capture"]["id"] == take_id
    assert record["meta"]["capture"]["end"] == "the requested duration was reached"
    take = read_take(xml)
    assert 1.2 <= take.times[-1] <= 1.5 + 1 / 60
    # Where the person stands in the middle, their Tracked joints are where the standing pose
    # they were rendered from puts them (the truth is the same in every standing frame).
    truth = read_take(scene() / "truth.xml")
    hip = JOINT_INDEX["HipCenter"]
    still = np.flatnonzero((np.abs(np.diff(truth.positions[:, hip, 0])) < 1e-9)
                           & (np.abs(truth.positions[1:, hip, 0]) < 1.0))
    standing_truth = truth.positions[still[len(still) // 2]]
    standing = np.abs(take.positions[:, hip, 0] - standing_truth[hip, 0]) < 0.1
    assert standing.sum() >= 5
    tracked = take.states[standing] == TrackingState.TRACKED
    error = np.linalg.norm(take.positions[standing] - standing_truth, axis=-1)[tracked]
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
    missing = ctl(service.socket, "delete", "T9999")
    assert missing.returncode == 2 and "no take T9999" in missing.stderr
    status = ctl(service.socket, "--json", "status")
    assert status.returncode == 0 and json.loads(status.stdout)["pid"] == service.proc.pid
    tilt = ctl(service.socket, "tilt", "45")
    assert tilt.returncode == 0 and "31" in tilt.stdout        # clamped to the motor's range
    assert ctl(service.socket, "auto", "on").returncode == 0
    assert service.client.status()["auto"] is True
    assert ctl(service.socket, "auto", "off").returncode == 0
    nobody = ctl(service.socket.with_name("nothing.sock"), "status")
    assert nobody.returncode == 1 and "no capture service" in nobody.stderr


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
    service.client.delete(done["id"])
    assert not (service.spool / done["path"]).exists()
    assert done["id"] not in {t["id"] for t in service.client.takes()}
    with pytest.raises(ServiceError) as gone:
        service.client.delete(done["id"])
    assert gone.value.code == "no-such-take"
