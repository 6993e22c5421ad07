"""The Maya script (kiosk-mocap maya-script): only the standard library and Maya, and its
Maya-free functions give the same numbers as our own reader and converter: the take as our
reader reads it, the spheres where the converter puts the joints, and the joint skeleton with
the rest offsets, root positions and rotations of our humanik BVH, whose forward kinematics
(written here with scipy's rotations) poses the BVH's joints. Its maya.cmds layer is not tested
here (no Maya)."""

import ast
import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kiosk_mocap.convert import convert_take
from kiosk_mocap.formats import kinect_xml, msrc12
from kiosk_mocap.formats.bvh import read_bvh
from kiosk_mocap.formats.bvh_write import HUMANIK_NAMES, PROFILES
from kiosk_mocap.handoff.maya_ascii import rotate_order, time_unit, write_maya_ascii
from kiosk_mocap.handoff.rig import rig_from_bvh
from kiosk_mocap.motion.solve import FULL_RIG
from kiosk_mocap.motion.timing import COMMON_RATES
from kiosk_mocap.skeleton import JOINT_COUNT, TrackingState

from bvh_check import expected_joints, kinect_joints_from_bvh
from realdata import DATA
from synthetic import rigid_take
from test_maya_ascii import parse_scene

# A tilted sensor (its take's sidecar says so): both the script and convert level the take.
TILTED = [0.08, -0.98, 0.15]
# The BVH prints 4 decimals (cm, degrees); the script keeps its numbers unrounded.
PRINTED = 5e-5


@pytest.fixture(scope="module")
def script(tmp_path_factory):
    path = tmp_path_factory.mktemp("maya") / "kinect_xml_to_maya.py"
    done = subprocess.run([sys.executable, "-m", "kiosk_mocap.cli", "maya-script", "-o", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    spec = importlib.util.spec_from_file_location("kinect_xml_to_maya", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return path, module


def test_the_script_imports_only_the_standard_library_and_maya(script):
    path, _ = script
    tree = ast.parse(path.read_text())
    modules = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
               for alias in node.names}
    modules |= {node.module.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert modules <= set(sys.stdlib_module_names) | {"maya"}, modules
    # Whole curves at once: keys are added per curve, never a setKeyframe per frame.
    calls = {node.func.attr for node in ast.walk(tree) if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)}
    assert "addKeys" in calls and "setKeyframe" not in calls


@pytest.mark.parametrize("source", ["thesis", "msrc12"])
def test_it_reads_a_take_as_our_reader_does(script, tmp_path, source):
    _, maya = script
    if source == "thesis":
        path = DATA / "thesis_appendix_a.xml"
    else:
        path = tmp_path / "take.xml"
        kinect_xml.write_take(msrc12.read_msrc12(DATA / "msrc12" / "P1_1_3A_p06.csv"), path)
    ours = kinect_xml.read_take(path)
    times, positions, states = maya.read_take(str(path))
    np.testing.assert_allclose(times, ours.times, atol=1e-9)
    np.testing.assert_array_equal(np.array(positions), ours.positions)
    np.testing.assert_array_equal(np.array(states), ours.states)


def test_hostile_and_bad_files_are_refused_with_the_reason(script, tmp_path):
    _, maya = script
    text = (DATA / "thesis_appendix_a.xml").read_text()
    bomb = tmp_path / "bomb.xml"
    bomb.write_text(text.replace('<?xml version="1.0"?>',
                                 '<?xml version="1.0"?>\n<!DOCTYPE a [<!ENTITY lol "lol">]>'))
    with pytest.raises(maya.TakeError, match="bomb.xml:2: the file declares a DOCTYPE"):
        maya.read_take(str(bomb))
    bad = tmp_path / "bad.xml"
    bad.write_text(text.replace("<X>-0.000794850464</X>", "<X>NaN</X>"))
    with pytest.raises(maya.TakeError, match="frame 1, joint HipCenter: a coordinate is not a finite"):
        maya.read_take(str(bad))
    with pytest.raises(maya.TakeError, match="cannot read"):
        maya.read_take(str(tmp_path / "missing.xml"))


def test_sphere_keys_are_the_converter_s_character_space(script, tmp_path):
    # A real take with NotTracked joints: the script's fill, floor and turn against the
    # converter's (its positions after filling, in its character space, in cm).
    _, maya = script
    take = msrc12.read_msrc12(DATA / "msrc12" / "P2_1_4_p07.csv")
    assert (take.states == TrackingState.NOT_TRACKED).any()
    take.meta["gravity"] = TILTED
    path = tmp_path / "take.xml"
    kinect_xml.write_take(take, path)
    take = kinect_xml.read_take(path)
    times, positions, states = maya.read_take(str(path))
    keys = maya.sphere_keys(times, positions, states, fps=30.0, gravity=maya.read_gravity(str(path)))
    report = convert_take(take, tmp_path / "take.bvh")    # fills take.positions in place
    expected = expected_joints(take, report)
    for j, name in enumerate(maya.JOINT_NAMES):
        got = np.array([[v for _, v in keys[name][axis]] for axis in ("translateX", "translateY", "translateZ")]).T
        np.testing.assert_allclose(got, expected[:, j], atol=1e-9)
    frames = np.array([f for f, _ in keys["Head"]["translateY"]])
    np.testing.assert_allclose(frames, 1 + take.times * 30.0)
    assert len(keys) == JOINT_COUNT and maya.frame_rate(times) == 30.0


def test_the_script_s_tables_are_the_package_s(script):
    _, maya = script
    assert list(maya.RIG_PARENTS) == list(FULL_RIG)
    assert maya.HUMANIK_NAMES == tuple(HUMANIK_NAMES[node] for node in range(len(FULL_RIG)))
    assert maya.ROTATION_ORDER == PROFILES["humanik"].rotation_order
    assert maya.MAYA_ROTATE_ORDER == rotate_order(maya.ROTATION_ORDER)
    assert maya.COMMON_RATES == COMMON_RATES
    for rate in COMMON_RATES:
        if rate in maya.MAYA_TIME_UNITS:
            assert maya.MAYA_TIME_UNITS[rate] == time_unit(rate)
        else:
            with pytest.raises(Exception):
                time_unit(rate)


def script_pose(skeleton):
    """(frames, 20, 3) the Kinect joints by forward kinematics of the script's keys, the way
    Maya poses a joint with jointOrient zero: translate, then rotate in order yxz."""
    names = [name for name, _, _ in skeleton["joints"]]
    curves = {(joint, attribute): np.array(values) for joint, attribute, values in skeleton["curves"]}
    frames = len(skeleton["frames"])
    positions = np.zeros((frames, len(names), 3))
    rotations = []
    for joint, (_, parent, offset) in enumerate(skeleton["joints"]):
        angles = np.stack([curves[joint, "rotate" + axis] for axis in "ZXY"], axis=1)
        local = Rotation.from_euler("ZXY", angles, degrees=True)
        if parent < 0:
            positions[:, joint] = np.stack([curves[joint, "translate" + a] for a in "XYZ"], axis=1) + offset
            rotations.append(local)
        else:
            positions[:, joint] = positions[:, parent] + rotations[parent].apply(offset)
            rotations.append(rotations[parent] * local)
    return positions[:, [names.index(HUMANIK_NAMES[j]) for j in range(JOINT_COUNT)]]


def _synthetic_take():
    take, _ = rigid_take(frames=150, seed=7, hinges=True)
    return take


def _real_take():
    # Its last 15 seconds, where the person is lost for a while (every joint NotTracked in some
    # frames), on a tilted sensor.
    take = msrc12.read_msrc12(DATA / "msrc12" / "P2_1_4_p07.csv")
    keep = slice(len(take) - 450, len(take))
    assert (take.states[keep] == TrackingState.NOT_TRACKED).all(axis=1).any()
    take.times, take.positions, take.states = (take.times[keep] - take.times[keep.start],
                                               take.positions[keep], take.states[keep])
    take.meta["gravity"] = TILTED
    return take


@pytest.mark.parametrize("make_take", [_synthetic_take, _real_take], ids=["synthetic", "msrc12"])
def test_the_skeleton_is_the_humanik_bvh_s(script, tmp_path, make_take):
    _, maya = script
    path = tmp_path / "take.xml"
    kinect_xml.write_take(make_take(), path)
    take = kinect_xml.read_take(path)
    report = convert_take(take, tmp_path / "take.bvh")     # fills take.positions in place
    rig = rig_from_bvh(read_bvh(tmp_path / "take.bvh"))
    times, positions, states = maya.read_take(str(path))
    skeleton = maya.skeleton_keys(times, positions, states, maya.read_gravity(str(path)))

    # The hierarchy, names and rest offsets (cm) of the BVH.
    assert [name for name, _, _ in skeleton["joints"]] == list(rig.names)
    assert [parent for _, parent, _ in skeleton["joints"]] == list(rig.parents)
    np.testing.assert_allclose([offset for _, _, offset in skeleton["joints"]], rig.offsets, rtol=0, atol=PRINTED)
    # The frames and every curve: the root's translation, each joint's rotation.
    assert skeleton["fps"] == report.fps == 30
    assert skeleton["frames"] == list(range(1, rig.frame_count + 1))
    curves = {(joint, attribute): values for joint, attribute, values in skeleton["curves"]}
    assert len(curves) == 3 + 3 * len(rig.names)
    root = np.stack([curves[0, "translate" + axis] for axis in "XYZ"], axis=1)
    np.testing.assert_allclose(root, rig.root, rtol=0, atol=PRINTED)
    for joint in range(len(rig.names)):
        angles = np.stack([curves[joint, "rotate" + axis] for axis in rig.rotation_order], axis=1)
        np.testing.assert_allclose(angles, rig.euler[:, joint], rtol=0, atol=2 * PRINTED)
    # Posed, the skeleton's joints are the BVH's (to 0.01 mm), and for the take a fixed skeleton
    # made, where the take's joints are (to 1 mm: the converter's accuracy on it).
    posed = script_pose(skeleton)
    bvh_joints, _ = kinect_joints_from_bvh(tmp_path / "take.bvh")
    np.testing.assert_allclose(posed, bvh_joints, rtol=0, atol=1e-3)
    if make_take is _synthetic_take:
        np.testing.assert_allclose(posed, expected_joints(take, report), rtol=0, atol=0.1)
    # The Maya ASCII scene convert writes has the same curves, key for key.
    write_maya_ascii(tmp_path / "take.bvh", tmp_path / "take.ma")
    keys = parse_scene((tmp_path / "take.ma").read_text())["keys"]
    for (joint, attribute), values in curves.items():
        scene_keys = keys[f"{rig.names[joint]}_{attribute}"]
        assert list(scene_keys[:, 0]) == skeleton["frames"]
        np.testing.assert_allclose(scene_keys[:, 1], values, rtol=0, atol=2 * PRINTED)


def test_a_skeleton_needs_every_joint_seen(script, tmp_path):
    _, maya = script
    take = _synthetic_take()
    take.states[:, 7] = TrackingState.NOT_TRACKED
    path = tmp_path / "take.xml"
    kinect_xml.write_take(take, path)
    times, positions, states = maya.read_take(str(path))
    with pytest.raises(maya.TakeError, match="never tracked in the take: HandLeft .*as spheres"):
        maya.skeleton_keys(times, positions, states)
    assert len(maya.sphere_keys(times, positions, states, 30)) == JOINT_COUNT   # spheres still can
    (tmp_path / "take.json").write_text("{not json")
    with pytest.raises(maya.TakeError, match="take.json: the take's sidecar cannot be read"):
        maya.read_gravity(str(path))


def test_outside_maya_it_says_where_it_runs(script, tmp_path):
    path, _ = script
    for args in ([], [str(DATA / "thesis_appendix_a.xml")]):
        done = subprocess.run([sys.executable, str(path), *args], capture_output=True, text=True, timeout=60)
        assert done.returncode == 1 and "this script runs in Maya" in done.stderr and "Traceback" not in done.stderr
    done = subprocess.run([sys.executable, str(path), str(tmp_path / "missing.xml")],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "missing.xml: cannot read the file" in done.stderr
