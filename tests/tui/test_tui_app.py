"""The app against a real capture service (`kiosk-mocap serve` replaying a rendered kiosk
visit through the virtual Kinect), driven with Textual's Pilot."""

import asyncio
import signal
import time

import numpy as np
import pytest

from kiosk_mocap.formats.sidecar import read_sidecar
from kiosk_mocap.tui.app import TAKES_EVERY_S, MocapApp
from kiosk_mocap.tui.palette import PERSON_CODES
from kiosk_mocap.tui.profile import PROFILES
from kiosk_mocap.tui.widgets.confirm import ConfirmScreen
from kiosk_mocap.tui.widgets.joints import JointStates
from kiosk_mocap.tui.widgets.live import SKELETON, SPHERES, LiveView
from kiosk_mocap.tui.widgets.status import StatusPanel
from kiosk_mocap.tui.widgets.takes import TakeList

SIZE = (100, 32)


async def until(pilot, predicate, timeout_s: float = 60.0, what: str = "it"):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        await pilot.pause(0.1)
    app = pilot.app
    raise AssertionError(f"no {what} within {timeout_s:g} s (last error: {app.last_error})")


async def record_a_visitor(pilot, app, tries: int = 3):
    """r while the scene's visitor is in view, until the recording starts: a visitor still
    walking in may be lost by the end of the countdown (the service then refuses, as the
    thesis did without a skeleton), so try again at the next visit."""
    seen = []
    for _ in range(tries):
        await until(pilot, lambda: app.live is not None and app.live.state == "ready",
                    what="a tracked person")
        await pilot.press("r")
        try:
            await until(pilot, lambda: app.live is not None and app.live.state in ("countdown", "recording"),
                        3, "the countdown")
            seen.append(app.live.state)
            await until(pilot, lambda: app.live is not None and app.live.state == "recording", 5,
                        "the recording")
            return
        except AssertionError:
            await until(pilot, lambda: app.live is not None and app.live.state == "waiting", 20,
                        "the visitor gone")
    raise AssertionError(f"no recording in {tries} visits (saw {seen}; last error {app.last_error})")


def panel_text(app, widget_type) -> str:
    return app.query_one(widget_type).text.plain


def run(scenario):
    asyncio.run(scenario())


def test_the_state_and_counts_follow_the_service(service):
    async def scenario():
        app = MocapApp(service.socket, config=service.config, profile=PROFILES["default"])
        async with app.run_test(size=SIZE) as pilot:
            await until(pilot, lambda: app.live is not None and app.live.state == "ready",
                        what="a tracked person")
            seen = app.live
            await until(pilot, lambda: app.live.seq > seen.seq + 5, what="more events")
            state = app.live
            assert app.link_text == "connected"
            assert f"state   {state.state}" in panel_text(app, StatusPanel)
            counts = state.counts
            assert sum(counts.values()) == 20
            joints = panel_text(app, JointStates)
            assert f"tracked {counts['tracked']}" in joints
            assert f"not tracked {counts['not_tracked']}" in joints
            # The silhouette is on screen: the live view has drawn frames with person cells.
            view = app.query_one(LiveView)
            await until(pilot, lambda: view.frames_shown > 5, 20, "live frames drawn")

            def person_drawn():
                chars, fg, _ = view.shown
                return np.isin(fg, PERSON_CODES).sum() > 20 and (chars == ord("█")).any()
            await until(pilot, person_drawn, 30, "the person drawn")
    run(scenario)


def test_r_records_a_take_that_appears_in_the_list_and_p_plays_it(service):
    async def scenario():
        app = MocapApp(service.socket, config=service.config, profile=PROFILES["default"])
        async with app.run_test(size=SIZE) as pilot:
            takes_before = set(app.query_one(TakeList).takes)
            await record_a_visitor(pilot, app)
            take_id = app.live.take_id
            assert f"take    {take_id}" in panel_text(app, StatusPanel)
            # Longer than the service's shortest take (0.5 s); on a busy machine the replay runs
            # slower than 30 Hz, so this may take a while.
            await until(pilot, lambda: (app.live.take_elapsed_s or 0) >= 0.8, 60, "0.8 s recorded")
            await pilot.press("r")
            await until(pilot, lambda: app.live is not None and app.live.state != "recording", 20,
                        "the recording stopped")
            table = app.query_one(TakeList)
            await until(pilot, lambda: take_id in table.takes and table.takes[take_id].status == "finished",
                        60, f"{take_id} finished in the list")
            assert set(table.takes) - takes_before == {take_id}
            row = table.takes[take_id]
            # What the list says is what was written: the take's own sidecar.
            sidecar = read_sidecar(service.spool / row.path)
            assert row.frames == sidecar["frame_count"] > 0
            assert row.duration_s == pytest.approx(sidecar["duration_s"], abs=0.05)
            # Its jobs: the service queued the configured kinds (no worker runs them here).
            await until(pilot, lambda: set(table.takes[take_id].jobs) == {"convert", "report"}, 20,
                        f"{take_id}'s jobs in the list")
            assert set(table.takes[take_id].jobs.values()) <= {"queued", "running", "done"}
            # Select it and play it: the live view turns to the orbit camera.
            table.move_cursor(row=table.get_row_index(take_id))
            table.focus()
            await pilot.press("p")
            await until(pilot, lambda: app.playback is not None, 20, "the take playing")
            view = app.query_one(LiveView)
            assert app.playback.name == take_id and view.playing
            await pilot.pause(0.3)
            skeleton = [cells.copy() for cells in view.shown]
            # m: joint spheres instead of the skeleton, drawn differently.
            await pilot.press("m")
            await pilot.pause(0.2)
            assert view.style_name == SPHERES
            assert not all(np.array_equal(a, b) for a, b in zip(skeleton, view.shown))
            # The orbit keys turn and zoom the camera: the projection changes.
            before = view.orbit
            await pilot.press("left", "left", "up", "pageup")
            assert view.orbit.yaw_deg == before.yaw_deg - 30
            assert view.orbit.pitch_deg == before.pitch_deg + 15
            assert view.orbit.distance_m < before.distance_m
            await pilot.press("m")
            assert view.style_name == SKELETON
            # p again: back to the live view.
            await pilot.press("p")
            assert app.playback is None and not view.playing
            # a: auto capture on, as the service says; and off again.
            await pilot.press("a")
            await until(pilot, lambda: app.live.auto, 10, "auto on")
            await pilot.press("a")
            await until(pilot, lambda: not app.live.auto, 10, "auto off")
            # d asks first; n keeps the take, y deletes it.
            await pilot.press("d")
            assert isinstance(app.screen, ConfirmScreen) and take_id in app.screen.question
            await pilot.press("n")
            assert not isinstance(app.screen, ConfirmScreen)
            await pilot.pause(TAKES_EVERY_S + 0.5)
            assert take_id in table.takes and (service.spool / row.path).exists()
            await pilot.press("d", "y")
            await until(pilot, lambda: take_id not in table.takes, 20, f"{take_id} gone from the list")
            assert not (service.spool / row.path).exists()
    run(scenario)


def test_the_kiosk_cannot_be_quit_and_tells_the_person_what_to_do(service):
    async def scenario():
        app = MocapApp(service.socket, config=service.config, kiosk=True, profile=PROFILES["kiosk"])
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.live is not None, what="the first state")
            for key in ("q", "ctrl+q", "ctrl+c", "ctrl+p", "escape", "ctrl+z"):
                await pilot.press(key)
            await pilot.pause(0.2)
            assert app.is_running and app.return_code is None
            assert len(app.screen_stack) == 1             # no palette, no help, no question
            instruction = str(app.query_one("#instruction").render())
            assert instruction in ("Step onto the mark", "Hold still: recording starts when staff press R",
                                   "Get ready", "Recording: move!", "Saving your take") \
                or instruction.startswith("Done: your take is")
            await pilot.resize_terminal(120, 40)
            await pilot.pause(0.2)
            assert app.is_running and app.query_one(LiveView).size.width > 80
    run(scenario)


def test_the_app_loses_and_regains_the_service(service):
    async def scenario():
        app = MocapApp(service.socket, config=service.config, profile=PROFILES["default"])
        async with app.run_test(size=SIZE) as pilot:
            await until(pilot, lambda: app.live is not None, what="the first state")
            # Stopped as systemd stops it, then started again.
            service.signal(signal.SIGTERM)
            service.proc.wait(30)
            await until(pilot, lambda: app.link_text.startswith("reconnecting"), 20, "reconnecting")
            assert app.live is None and "reconnecting" in panel_text(app, StatusPanel)
            service.restart()
            await until(pilot, lambda: app.link_text == "connected" and app.live is not None,
                        30, "the service back")
            seq = app.live.seq
            await until(pilot, lambda: app.live.seq > seq, 10, "events again")
    run(scenario)
