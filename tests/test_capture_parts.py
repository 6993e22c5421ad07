"""The capture service's pure parts: the viewers' silhouette and joints, the protocol's request
checks, the auto-mode decisions, take ids in the spool."""

import datetime as dt
import json

import numpy as np
import pytest

from kiosk_mocap.capture import protocol as P
from kiosk_mocap.capture.auto import TORSO, AreaLimits, AutoTrigger
from kiosk_mocap.capture.live import (decode_silhouette, downsample_mask, encode_silhouette,
                                      project_joints, run_lengths)
from kiosk_mocap.capture.spool import Spool
from kiosk_mocap.errors import InputError
from kiosk_mocap.sensor.depth import DepthIntrinsics
from kiosk_mocap.skeleton import JOINT_COUNT, JOINT_INDEX, TrackingState


def test_run_lengths_by_hand():
    cells = np.array([[0, 0, 1, 1], [1, 0, 0, 0], [0, 0, 0, 1]], bool)
    assert run_lengths(cells) == bytes([2, 3, 6, 1])
    assert run_lengths(~cells) == bytes([0, 2, 3, 6, 1])
    long = np.zeros((1, 601), bool)
    long[0, -1] = True
    assert run_lengths(long) == bytes([255, 0, 255, 0, 90, 1])


def test_silhouettes_round_trip_and_malformed_ones_are_refused():
    rng = np.random.default_rng(3)
    for share in (0.0, 0.02, 0.5, 1.0):
        cells = rng.random((60, 80)) < share
        obj = encode_silhouette(cells)
        assert json.loads(json.dumps(obj)) == obj
        np.testing.assert_array_equal(decode_silhouette(obj), cells)
    person = np.zeros((60, 80), bool)
    person[10:50, 35:45] = True
    assert len(encode_silhouette(person)["rle"]) < 200
    with pytest.raises(ValueError, match="cover"):
        decode_silhouette({"w": 80, "h": 60, "rle": "AQI="})
    with pytest.raises(ValueError):
        decode_silhouette({"w": 80, "h": 60, "rle": "not base64!"})
    with pytest.raises(ValueError):
        decode_silhouette({"w": 80})


def test_a_cell_is_the_persons_when_three_tenths_of_its_block_are():
    mask = np.zeros((240, 320), bool)
    mask[0:4, 0:4] = True                 # a whole block
    mask[0:4, 4:5] = True                 # a quarter of the next one: not enough
    mask[4:8, 0:2] = True                 # half of the one below: enough
    cells = downsample_mask(mask)
    assert cells.shape == (60, 80)
    assert cells[0, 0] and not cells[0, 1] and cells[1, 0] and cells.sum() == 2


def test_joints_land_where_their_pixels_were():
    # unproject (the depth module's own formula) then project back: the same pixel, scaled
    i = DepthIntrinsics(fx=580.0, fy=580.0, cx=320.0, cy=240.0)
    depth = np.zeros((480, 640), np.uint16)
    depth[50, 100] = 2000
    depth[400, 600] = 3000
    points = i.unproject(depth)
    joints = np.full((JOINT_COUNT, 3), np.nan)
    joints[0], joints[1] = points[50, 100], points[400, 600]
    uv = project_joints(joints, i)
    np.testing.assert_allclose(uv[0], [100 / 8, 50 / 8])
    np.testing.assert_allclose(uv[1], [600 / 8, 400 / 8])
    assert np.isnan(uv[2:]).all()


@pytest.mark.parametrize("line, code", [
    (b"\xff\xfe", P.BAD_REQUEST),
    (b"not json", P.BAD_REQUEST),
    (b"[1, 2]", P.BAD_REQUEST),
    (b'{"id": 1}', P.BAD_REQUEST),
    (b'{"v": 2, "id": 1, "cmd": "status"}', P.BAD_VERSION),
    (b'{"id": 1, "cmd": "launch"}', P.UNKNOWN_COMMAND),
    (b'{"id": 1, "cmd": "record", "args": []}', P.BAD_ARGS),
    (b'{"id": 1, "cmd": "record", "args": {"countdown_s": "3"}}', P.BAD_ARGS),
    (b'{"id": 1, "cmd": "record", "args": {"countdown_s": NaN}}', P.BAD_REQUEST),
    (b'{"id": 1, "cmd": "record", "args": {"count": 3}}', P.BAD_ARGS),
    (b'{"id": 1, "cmd": "auto", "args": {"on": 1}}', P.BAD_ARGS),
    (b'{"id": 1, "cmd": "delete"}', P.BAD_ARGS),
])
def test_bad_requests_get_their_code(line, code):
    with pytest.raises(P.RequestError) as refused:
        P.parse_request(line)
    assert refused.value.code == code and refused.value.message


def test_a_good_request_and_the_id_echoed():
    req = P.parse_request(P.request_line(7, "record", {"countdown_s": 3, "duration_s": 10}))
    assert (req.id, req.cmd, req.args) == (7, "record", {"countdown_s": 3, "duration_s": 10})
    with pytest.raises(P.RequestError) as refused:
        P.parse_request(b'{"id": "abc", "cmd": "nope"}')
    assert refused.value.request_id == "abc"
    with pytest.raises(P.RequestError) as refused:
        P.parse_request(b'{"id": {"deep": 1}, "cmd": "nope"}')
    assert refused.value.request_id is None


def _standing(x: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    positions = np.zeros((JOINT_COUNT, 3))
    positions[:] = [x, 0.0, z]
    positions[JOINT_INDEX["ShoulderCenter"], 1] = 0.5
    return positions, np.full(JOINT_COUNT, TrackingState.TRACKED, np.uint8)


def test_auto_mode_waits_for_a_still_person_in_the_area_and_sees_them_leave():
    trigger = AutoTrigger(AreaLimits(1.2, 3.5), hold_s=1.0)
    t = 0.0
    # walking in: 1 m/s across, never still for a second
    for k in range(30):
        trigger.observe(t, 1, *_standing(-0.9 + k / 30, 2.5))
        assert not trigger.holding_still(t)
        t += 1 / 30
    # standing (a few mm of sensor noise): still once the last second stayed within 12 cm,
    # the last steps in (3.3 cm a frame) included
    rng = np.random.default_rng(0)
    still = []
    for k in range(40):
        p, s = _standing(0.1, 2.5)
        trigger.observe(t, 1, p + rng.normal(0, 0.005, 3), s)
        still.append(trigger.holding_still(t))
        t += 1 / 30
    assert not any(still[:20]) and all(still[30:])
    assert not trigger.left(t)
    # gone: nobody tracked, and left once that has lasted half a second
    for k in range(20):
        trigger.observe(t, 0, np.full((JOINT_COUNT, 3), np.nan),
                        np.zeros(JOINT_COUNT, np.uint8))
        assert trigger.left(t) == (k > 15)      # 0.5 s after the first frame without them
        t += 1 / 30


def test_auto_mode_takes_a_person_in_full_view_whatever_the_tracker_is_sure_of():
    # standing still, every joint seen, but only 6-10 of them Tracked (the rest Inferred),
    # changing from frame to frame: still after the hold; with the legs cut off (NotTracked),
    # never
    rng = np.random.default_rng(1)
    for unseen, expected in ((0, True), (6, False)):
        trigger = AutoTrigger(AreaLimits(1.2, 3.5), hold_s=1.0)
        for k in range(40):
            positions, states = _standing(0.1, 2.5)
            limbs = np.flatnonzero(~np.isin(np.arange(JOINT_COUNT), TORSO))
            states[rng.choice(limbs, size=int(rng.integers(10, 15)), replace=False)] = \
                TrackingState.INFERRED
            states[limbs[-unseen:] if unseen else []] = TrackingState.NOT_TRACKED
            trigger.observe(k / 30, 1, positions, states)
        assert trigger.holding_still(39 / 30) is expected, unseen


def test_auto_mode_ignores_people_too_near_too_far_or_at_the_side():
    for x, z in ((0.0, 0.8), (0.0, 4.0), (1.2, 2.5)):
        trigger = AutoTrigger(AreaLimits(1.2, 3.5), hold_s=0.5)
        for k in range(40):
            trigger.observe(k / 30, 1, *_standing(x, z))
        assert not trigger.holding_still(39 / 30) and trigger.left(39 / 30)


def test_take_ids_count_up_across_days_deletes_and_restarts(tmp_path):
    spool = Spool(tmp_path)
    spool.open()
    first = spool.new_take(dt.datetime(2026, 12, 21, 10, 0))
    first.xml.write_text("x")
    second = spool.new_take(dt.datetime(2026, 12, 22, 9, 0))
    assert (first.id, second.id) == ("T0001", "T0002")
    assert second.xml.parent.name == "2026-12-22"
    second.xml.write_text("x")
    spool.delete(second)
    spool.close()
    again = Spool(tmp_path)
    again.open()
    assert again.new_take().id == "T0003"          # T0002 is never given twice
    with pytest.raises(InputError):
        again.find("42")
    assert again.find("T0001").xml == first.xml


def test_one_service_per_spool(tmp_path):
    one = Spool(tmp_path)
    one.open()
    with pytest.raises(Exception, match="already recording into this spool"):
        Spool(tmp_path).open()
    one.close()
    Spool(tmp_path).open()
