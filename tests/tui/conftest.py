import sys
from pathlib import Path

import pytest

# The capture service's test helpers (a real `kiosk-mocap serve` on a prerendered scene) live
# beside the other tests, one folder up.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


class RunningService:
    """The service the app tests talk to; `restart()` stands a new one up on the same socket
    (the reconnect test stops the first). Its job queue is its own: a config file naming a
    state folder under `root`, which the service, the apps and any worker are all given."""

    def __init__(self, root: Path):
        from capture_helpers import Service, scene
        from jobs_support import environment

        from kiosk_mocap.config import load_config
        self.config_path = root / "config.toml"
        self.config_path.write_text(f'[paths]\nstate = "{root / "state"}"\n')
        self.config = load_config(self.config_path)
        self.env = environment(root, self.config_path)
        self.sensor = f"replay:{scene('visit')}"
        self.current = Service(root / "spool", self.sensor, env=self.env)
        self._wait_streaming()

    def _wait_streaming(self) -> None:
        try:
            self.current.wait_streaming()
        except BaseException:
            self.current.stop()         # a service that never streamed is not left running
            raise

    def __getattr__(self, name):
        return getattr(self.current, name)

    def restart(self):
        from capture_helpers import Service
        self.current = Service(self.current.spool, self.sensor, socket=self.current.socket,
                               env=self.env)
        self._wait_streaming()
        return self.current


@pytest.fixture(scope="session")
def service(tmp_path_factory):
    running = RunningService(tmp_path_factory.mktemp("tui"))
    try:
        yield running
    finally:
        running.current.stop()
