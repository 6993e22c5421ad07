import sys
from pathlib import Path

import pytest

# The capture service's test helpers (a real `kiosk-mocap serve` on a prerendered scene) live
# beside the other tests, one folder up.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


class RunningService:
    """The service the app tests talk to; `restart()` stands a new one up on the same socket
    (the reconnect test stops the first)."""

    def __init__(self, spool: Path):
        from capture_helpers import Service, scene
        self.sensor = f"replay:{scene('visit')}"
        self.current = Service(spool, self.sensor)
        self.current.wait_streaming()

    def __getattr__(self, name):
        return getattr(self.current, name)

    def restart(self):
        from capture_helpers import Service
        self.current = Service(self.current.spool, self.sensor, socket=self.current.socket)
        self.current.wait_streaming()
        return self.current


@pytest.fixture(scope="session")
def service(tmp_path_factory):
    running = RunningService(tmp_path_factory.mktemp("tui") / "spool")
    try:
        yield running
    finally:
        running.current.stop()
