"""Our glTF and FBX files read back by independent readers: Blender's glTF and FBX importers,
run headless, and the Open Asset Import Library (`assimp dump`). The joints each reader poses at
several frames are within 1 mm of our own forward kinematics of the BVH the files were written
from, on a take a fixed skeleton made and on a real Kinect take (MSRC-12).

One Blender run reads every file (Blender takes seconds to start). CI installs Blender (with
python3-numpy, which its glTF importer needs) and assimp-utils and sets
KIOSK_MOCAP_REQUIRE_BLENDER=1, so there these tests fail rather than skip.
"""

import os
from pathlib import Path

import numpy as np
import pytest

from kiosk_mocap.convert import convert_take
from kiosk_mocap.formats import msrc12
from kiosk_mocap.handoff.fbx import write_fbx
from kiosk_mocap.handoff.gltf import write_gltf

import readers
from synthetic import rigid_take

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
FILES = ("take.glb", "take.gltf", "take.fbx")
# FBX lengths are centimetres (UnitScaleFactor 1); assimp gives the file's numbers as they are.
ASSIMP_METRES_PER_UNIT = {".glb": 1.0, ".gltf": 1.0, ".fbx": 0.01}

if readers.BLENDER is None or readers.ASSIMP is None:
    if os.environ.get("KIOSK_MOCAP_REQUIRE_BLENDER"):
        raise RuntimeError("Blender and assimp are required here (KIOSK_MOCAP_REQUIRE_BLENDER)")
    pytest.skip("Blender or assimp is not installed (apt-get install blender python3-numpy "
                "assimp-utils to run these cross-checks)", allow_module_level=True)


def real_take():
    take = msrc12.read_msrc12(DATA / "msrc12" / "P3_2_11A_p17.csv")
    keep = slice(100, 190)
    take.times, take.positions, take.states = (take.times[keep] - take.times[keep.start],
                                               take.positions[keep], take.states[keep])
    return take


TAKES = {"synthetic": lambda: rigid_take(frames=45, seed=21, hinges=True)[0], "msrc12": real_take}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """Per take: its folder, the instants checked, our FK of the BVH and Blender's poses."""
    out = {}
    for name, make in TAKES.items():
        folder = tmp_path_factory.mktemp(name)
        report = convert_take(make(), folder / "take.bvh")
        write_gltf(folder / "take.bvh", folder / "take.glb")
        write_gltf(folder / "take.bvh", folder / "take.gltf")
        write_fbx(folder / "take.bvh", folder / "take.fbx")
        last = report.frames_out - 1
        times = np.array([0, 7, last // 2, last - 1, last]) / report.fps
        out[name] = (folder, report.fps, times, readers.bvh_joints(folder / "take.bvh", times))
    return out


@pytest.fixture(scope="module")
def blender_poses(written, tmp_path_factory):
    """{(take, file): poses} from one Blender run over every file."""
    keys = [(name, f) for name in written for f in FILES]
    files = [(written[name][0] / f, written[name][1], written[name][2]) for name, f in keys]
    return dict(zip(keys, readers.blender_joints(files, tmp_path_factory.mktemp("blender"))))


@pytest.mark.parametrize("take", list(TAKES))
@pytest.mark.parametrize("file", FILES)
def test_blender_poses_our_file_within_a_millimetre(written, blender_poses, take, file):
    ours = written[take][3]
    assert readers.largest_error_mm(blender_poses[(take, file)], ours) < 1.0


@pytest.mark.parametrize("take", list(TAKES))
@pytest.mark.parametrize("file", FILES)
def test_assimp_poses_our_file_within_a_millimetre(written, tmp_path, take, file):
    folder, _, times, ours = written[take]
    path = folder / file
    theirs = readers.assimp_joints(path, times, tmp_path, ASSIMP_METRES_PER_UNIT[path.suffix])
    assert readers.largest_error_mm(theirs, ours) < 1.0
