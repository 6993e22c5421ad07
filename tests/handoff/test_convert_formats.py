"""`kiosk-mocap convert` picks the format by the output's extension or --format, refuses an
extension it does not write, and without Blender refuses FBX alone."""

import os
import subprocess
import sys
from pathlib import Path

import pygltflib as gl
import pytest

from kiosk_mocap.formats import kinect_xml, msrc12

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


def run(*args, env=None):
    return subprocess.run([sys.executable, "-m", "kiosk_mocap.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=300, env=env)


@pytest.fixture(scope="module")
def take_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("take") / "gesture.xml"
    take = msrc12.read_msrc12(DATA / "msrc12" / "P1_2_5A_p08.csv")
    take.times, take.positions, take.states = take.times[:120], take.positions[:120], take.states[:120]
    kinect_xml.write_take(take, path)
    return path


def test_the_extension_chooses_the_format(take_path, tmp_path):
    done = run("convert", take_path, "-o", tmp_path / "out.glb")
    assert done.returncode == 0, done.stderr
    assert "(glb)" in done.stdout and "largest error" in done.stdout
    assert (tmp_path / "out.glb").read_bytes()[:4] == b"glTF"
    done = run("convert", take_path, "-o", tmp_path / "out.gltf")
    assert done.returncode == 0, done.stderr
    assert gl.GLTF2().load(str(tmp_path / "out.gltf")).asset.version == "2.0"


def test_format_option_names_the_default_output(take_path, tmp_path):
    copy = tmp_path / "t.xml"
    copy.write_bytes(take_path.read_bytes())
    done = run("convert", copy, "--format", "glb")
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "t.glb").is_file() and not (tmp_path / "t.bvh").exists()


@pytest.mark.parametrize("name", ["out.txt", "out", "out.obj"])
def test_an_extension_convert_does_not_write_is_refused(take_path, tmp_path, name):
    done = run("convert", take_path, "-o", tmp_path / name)
    assert done.returncode == 2
    assert "convert does not write" in done.stderr and ".glb" in done.stderr and "--format" in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_without_blender_fbx_says_how_to_install_it_and_the_rest_works(take_path, tmp_path):
    env = dict(os.environ, PATH=os.path.dirname(sys.executable))
    env.pop("KIOSK_MOCAP_BLENDER", None)
    done = run("convert", take_path, "-o", tmp_path / "out.fbx", env=env)
    assert done.returncode == 1
    assert "Blender is not installed" in done.stderr and "apt-get install blender" in done.stderr
    assert "Traceback" not in done.stderr and list(tmp_path.iterdir()) == []
    for name in ("out.bvh", "out.glb"):
        done = run("convert", take_path, "-o", tmp_path / name, env=env)
        assert done.returncode == 0, done.stderr
