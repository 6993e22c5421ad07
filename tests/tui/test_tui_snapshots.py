"""Snapshots of the main screen, the kiosk screen and the help screen (pytest-textual-snapshot),
made deterministic: state events recorded from the real service on the virtual Kinect (a
fixed frame source), a fixed clock, no service link, truecolor forced so the terminal running
the tests does not matter. Update with `pytest --snapshot-update` after looking at
snapshot_report.html."""

import json
from pathlib import Path

import pytest

from kiosk_mocap.capture.client import decode_silhouette
from kiosk_mocap.tui.app import MocapApp
from kiosk_mocap.tui.model import parse_state, parse_takes
from kiosk_mocap.tui.profile import PROFILES

EVENTS = [json.loads(line) for line in
          (Path(__file__).parent / "data" / "service-events.jsonl").read_text().splitlines()]
READY, COUNTDOWN, RECORDING = (parse_state(e, decode_silhouette) for e in EVENTS)
TAKES = parse_takes({"takes": [
    {"id": "T0007", "date": "2026-12-21", "path": "takes/2026-12-21/T0007.xml", "frames": 312,
     "duration_s": 10.4, "tracked_share": 0.91, "size_bytes": 2_400_000, "status": "finished",
     "jobs": {"convert": "done", "report": "running"}},
    {"id": "T0006", "date": "2026-12-21", "path": "takes/2026-12-21/T0006.xml", "frames": 95,
     "duration_s": 3.2, "tracked_share": 0.62, "size_bytes": 730_000, "status": "recovered",
     "jobs": {"convert": "failed"}},
]})


@pytest.fixture(autouse=True)
def fixed_terminal(monkeypatch):
    monkeypatch.setenv("COLORTERM", "truecolor")
    monkeypatch.setenv("TERM", "xterm-256color")
    monkeypatch.delenv("NO_COLOR", raising=False)


def still_app(**kwargs) -> MocapApp:
    return MocapApp(None, clock=lambda: 1000.0, **kwargs)


def test_the_main_screen(snap_compare):
    async def show(pilot):
        pilot.app.link_text = "connected"
        pilot.app.query_one("#takes").show_takes(TAKES)
        pilot.app.apply_state(RECORDING)
    assert snap_compare(still_app(), run_before=show, terminal_size=(100, 32))


def test_the_kiosk_screen_counting_down(snap_compare):
    async def show(pilot):
        pilot.app.link_text = "connected"
        pilot.app.apply_state(COUNTDOWN)
    assert snap_compare(still_app(kiosk=True, profile=PROFILES["kiosk"]), run_before=show,
                        terminal_size=(80, 24))


def test_the_help_screen(snap_compare):
    async def show(pilot):
        pilot.app.apply_state(READY)
    assert snap_compare(still_app(), run_before=show, press=["question_mark"],
                        terminal_size=(100, 32))
