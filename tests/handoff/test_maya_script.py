"""The Maya script (kiosk-mocap maya-script): only the standard library and Maya, and its
Maya-free functions give the same numbers as our own reader and converter. Its maya.cmds layer
is not tested here (no Maya)."""

import ast
import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kiosk_mocap.convert import convert_take
from kiosk_mocap.formats import kinect_xml, msrc12
from kiosk_mocap.skeleton import JOINT_COUNT

from bvh_check import expected_joints

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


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
    path = tmp_path / "take.xml"
    kinect_xml.write_take(take, path)
    take = kinect_xml.read_take(path)
    times, positions, states = maya.read_take(str(path))
    keys = maya.sphere_keys(times, positions, states, fps=30.0)
    report = convert_take(take, tmp_path / "take.bvh")    # fills take.positions in place
    expected = expected_joints(take, report)
    for j, name in enumerate(maya.JOINT_NAMES):
        got = np.array([[v for _, v in keys[name][axis]] for axis in ("translateX", "translateY", "translateZ")]).T
        np.testing.assert_allclose(got, expected[:, j], atol=1e-9)
    frames = np.array([f for f, _ in keys["Head"]["translateY"]])
    np.testing.assert_allclose(frames, 1 + take.times * 30.0)
    assert len(keys) == JOINT_COUNT and maya.frame_rate(times) == 30.0
