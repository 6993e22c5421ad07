"""What the app makes of the service's events and replies, of takes played in a loop, of the
terminal it runs in, and what kiosk mode tells the person at the sensor."""

import base64

import numpy as np
import pytest

from kiosk_mocap.skeleton import JOINT_COUNT, Take, TrackingState
from kiosk_mocap.tui.model import LiveState, human_bytes, parse_state, parse_takes
from kiosk_mocap.tui.playback import Playback, loop_index, visible_positions
from kiosk_mocap.tui.profile import apply_textual_fps, choose_profile
from kiosk_mocap.tui.widgets.instruction import instruction


def decode(obj):
    """A stand-in decoder: the tests here are about the event's other fields."""
    return np.frombuffer(base64.b64decode(obj["bits"]), np.uint8).astype(bool).reshape(obj["h"], obj["w"])


def event(**changes):
    e = {"v": 1, "event": "state", "seq": 12, "t": 104.5, "state": "recording",
         "message": "recording T0042", "countdown_s": None,
         "take": {"id": "T0042", "elapsed_s": 3.2, "frames": 96}, "fps": 30.0,
         "dropped_frames": 2, "auto": True, "free_bytes": 5_000_000_000,
         "person": {"lost": False, "switched": True, "id": 3},
         "joints": [[0.0, 0.0, 2.0]] * JOINT_COUNT, "joints_px": [[40.0, 30.0]] * JOINT_COUNT,
         "states": [2] * 18 + [1, 0], "counts": {"tracked": 18, "inferred": 1, "not_tracked": 1},
         "silhouette": {"w": 2, "h": 1, "bits": base64.b64encode(bytes([0, 1])).decode()}}
    e.update(changes)
    return e


def test_a_state_event_becomes_a_live_state():
    s = parse_state(event(), decode)
    assert (s.state, s.take_id, s.take_elapsed_s, s.take_frames) == ("recording", "T0042", 3.2, 96)
    assert (s.fps, s.dropped_frames, s.auto, s.free_bytes) == (30.0, 2, True, 5_000_000_000)
    assert (s.person_lost, s.person_switched, s.person_id) == (False, True, 3)
    assert s.joints_px.shape == (20, 2) and s.joint_states.tolist()[-2:] == [1, 0]
    assert s.counts == {"tracked": 18, "inferred": 1, "not_tracked": 1}
    assert s.silhouette.tolist() == [[False, True]]


def test_nobody_in_view_leaves_the_skeleton_out():
    s = parse_state(event(state="waiting", take=None, person=None, joints=None, joints_px=None,
                          states=None, silhouette=None), decode)
    assert s.take_id is None and s.joints_px is None and s.silhouette is None and s.person_id is None


@pytest.mark.parametrize("changes", [{"state": "dancing"}, {"joints_px": [[1, 2]] * 19},
                                     {"states": [2] * 21}, {"take": "T0042"}, {"fps": "fast"},
                                     {"event": "take"}])
def test_a_malformed_state_event_is_refused_whole(changes):
    with pytest.raises(ValueError):
        parse_state(event(**changes), decode)


def test_the_take_list_is_newest_first_with_its_jobs():
    data = {"takes": [
        {"id": "T0007", "date": "2026-12-20", "path": "takes/2026-12-20/T0007.xml", "frames": 90,
         "duration_s": 3.0, "tracked_share": 0.93, "size_bytes": 123456, "status": "finished",
         "jobs": {"convert": "done", "report": "running"}},
        {"id": "T0012", "date": "2026-12-21", "path": "takes/2026-12-21/T0012.xml", "frames": 30,
         "duration_s": 1.0, "tracked_share": None, "size_bytes": 1, "status": "recovered", "jobs": {}},
    ]}
    rows = parse_takes(data)
    assert [r.id for r in rows] == ["T0012", "T0007"]
    assert rows[1].jobs == {"convert": "done", "report": "running"} and rows[0].tracked_share is None
    with pytest.raises(ValueError):
        parse_takes({"takes": [{"date": "x"}]})


def test_bytes_for_people():
    assert [human_bytes(n) for n in (None, 999, 12_300, 5_000_000_000)] == ["?", "999 B", "12.3 KB", "5.0 GB"]


def test_a_take_loops_on_its_own_times():
    times = np.array([0.0, 0.1, 0.2, 0.3])                 # 0.4 s a loop with the last frame's 0.1
    assert [loop_index(times, t) for t in (0.0, 0.05, 0.1, 0.31, 0.39, 0.4, 0.45, 4.25)] == \
        [0, 0, 1, 3, 3, 0, 0, 2]
    gappy = np.array([10.0, 10.1, 10.5])                   # a dropped stretch holds the frame
    assert loop_index(gappy, 0.3) == 1


def test_a_played_take_hides_joints_the_format_wrote_as_zeros():
    positions = np.ones((2, JOINT_COUNT, 3))
    positions[1, 5] = 0.0
    states = np.full((2, JOINT_COUNT), TrackingState.TRACKED, np.uint8)
    states[1, 5] = TrackingState.NOT_TRACKED
    take = Take(np.array([0.0, 1 / 30]), positions, states)
    shown = visible_positions(take)
    assert np.isnan(shown[1, 5]).all() and np.isfinite(np.delete(shown.reshape(-1, 3), 25, 0)).all()
    playback = Playback.of("T0001", take, now_s=100.0)
    assert playback.frame(100.0) == 0 and playback.frame(100.04) == 1


def test_the_profile_follows_the_terminal_and_the_user():
    assert choose_profile({}).name == "default"
    ssh = choose_profile({"SSH_CONNECTION": "10.0.0.2 50000 10.0.0.1 22"})
    assert ssh.name == "ssh" and not ssh.mouse and ssh.live_hz < choose_profile({}).live_hz
    assert choose_profile({"SSH_CONNECTION": "x"}, kiosk=True).name == "kiosk"
    assert choose_profile({"SSH_CONNECTION": "x"}, name="default").name == "default"
    assert choose_profile({}, live_hz=4).live_hz == 4
    assert choose_profile({"TEXTUAL_FPS": "12"}).textual_fps == 12
    with pytest.raises(ValueError):
        choose_profile({}, name="fast")
    environ = {}
    apply_textual_fps(ssh, environ)
    assert environ == {"TEXTUAL_FPS": "15"}
    environ = {"TEXTUAL_FPS": "60"}
    apply_textual_fps(ssh, environ)
    assert environ == {"TEXTUAL_FPS": "60"}


def test_the_kiosk_says_what_to_do_now():
    def say(state, **fields):
        return instruction(LiveState(state=state, **fields), "connected")
    assert instruction(None, "reconnecting: no service") == "Please wait: the recorder is starting"
    assert say("waiting") == "Step onto the mark"
    assert say("ready", auto=True) == "Hold still"
    assert say("countdown") == "Get ready"
    assert say("recording") == "Recording: move!"
    assert instruction(LiveState(state="waiting"), "connected", "T0042") == "Done: your take is T0042"
    assert "staff" in say("sensor-lost")
