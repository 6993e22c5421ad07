"""The written BVH read by an independent importer: Blender's own, run headless.

CI installs Debian's blender (see .ci/run) and sets KIOSK_MOCAP_REQUIRE_BLENDER=1, so there
these tests fail rather than skip when Blender is missing.
"""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from kiosk_mocap.convert import convert_take
from kiosk_mocap.formats import msrc12
from kiosk_mocap.formats.bvh_write import LEAVES, PROFILES
from kiosk_mocap.skeleton import JOINT_COUNT, PARENTS

from bvh_check import expected_joints, kinect_joints_from_bvh
from synthetic import rigid_take
from realdata import DATA

BLENDER = shutil.which("blender")
SCRIPT = Path(__file__).parent / "blender" / "bvh_positions.py"

if BLENDER is None:
    if os.environ.get("KIOSK_MOCAP_REQUIRE_BLENDER"):
        raise RuntimeError("Blender is required here (KIOSK_MOCAP_REQUIRE_BLENDER) but not installed")
    pytest.skip("Blender is not installed (apt-get install blender to run this cross-check)",
                allow_module_level=True)


def blender_joints(bvh_path: Path, profile: str, tmp_path: Path) -> np.ndarray:
    """(frames, 20, 3) Kinect joints as Blender's BVH importer poses them."""
    out = tmp_path / "blender.json"
    run = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1",
                          "--python", str(SCRIPT), "--", str(bvh_path), str(out)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    dump = json.loads(out.read_text())
    names = PROFILES[profile].names
    frames = dump["last"] - dump["first"] + 1
    joints = np.full((frames, JOINT_COUNT, 3), np.nan)
    for joint in range(JOINT_COUNT):
        if joint in names:
            joints[:, joint] = dump["heads"][names[joint]]
        if joint in LEAVES and joint not in names:
            joints[:, joint] = dump["tails"][names[PARENTS[joint]]]   # the parent's End Site
        elif joint in LEAVES and PROFILES[profile].leaves_are_end_sites is False:
            pass
    return joints


@pytest.mark.parametrize("profile", ["humanik", "thesis"])
def test_blender_poses_a_rigid_take_within_a_millimetre(tmp_path, profile):
    take, _ = rigid_take(frames=45, seed=21, hinges=True)
    original = take.positions.copy()
    bvh_path = tmp_path / "take.bvh"
    report = convert_take(take, bvh_path, profile=profile)
    take.positions = original
    joints = blender_joints(bvh_path, profile, tmp_path)
    expected = expected_joints(take, report)
    assert joints.shape == expected.shape
    error_mm = np.linalg.norm(joints - expected, axis=-1) * 10
    assert np.nanmax(error_mm) < 1.0, np.nanmax(error_mm)
    assert np.isfinite(error_mm).all()


def test_blender_and_our_reader_agree_on_a_real_kinect_take(tmp_path):
    take = msrc12.read_msrc12(DATA / "msrc12" / "P3_2_11A_p17.csv")
    keep = slice(100, 160)
    take.times, take.positions, take.states = (take.times[keep] - take.times[100],
                                               take.positions[keep], take.states[keep])
    bvh_path = tmp_path / "real.bvh"
    convert_take(take, bvh_path)
    ours, _ = kinect_joints_from_bvh(bvh_path)
    theirs = blender_joints(bvh_path, "humanik", tmp_path)
    np.testing.assert_allclose(theirs, ours, atol=0.01)   # cm: Blender works in float32
