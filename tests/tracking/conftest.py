"""What several tracking test files use."""

import pytest

from kiosk_mocap.cli import main
from realdata import DATA

WALK = DATA / "cmu" / "cmu_08_02.bvh"


@pytest.fixture(scope="session")
def recording(tmp_path_factory):
    """A fakenect recording of a validation walk, 45 frames rendered with Kinect noise."""
    out = tmp_path_factory.mktemp("rec") / "walk"
    assert main(["render", str(WALK), "-o", str(out), "--frames", "45", "--distance", "2.0",
                 "--seed", "4", "--body", "7"]) == 0
    return out
