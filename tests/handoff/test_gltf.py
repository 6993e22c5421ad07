"""glTF output: the glTF 2.0 rules checked on the file itself, Khronos's validator when it is
installed (KIOSK_MOCAP_GLTF_VALIDATOR: the gltf-validator npm package's folder; CI installs
it), and the animation's numbers against the BVH it was written from."""

import json
import os
import shutil
import struct
import subprocess

import numpy as np
import pygltflib as gl
import pytest

from kiosk_mocap.convert import convert_take
from kiosk_mocap.formats.bvh import global_transforms, read_bvh
from kiosk_mocap.handoff.gltf import write_gltf

from synthetic import rigid_take

COMPONENTS = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gltf")
    take, _ = rigid_take(frames=40, seed=3, hinges=True)
    convert_take(take, folder / "take.bvh")
    write_gltf(folder / "take.bvh", folder / "take.glb")
    write_gltf(folder / "take.bvh", folder / "take.gltf")
    return folder


def accessor_data(doc: gl.GLTF2, blob: bytes, index: int) -> np.ndarray:
    accessor = doc.accessors[index]
    view = doc.bufferViews[accessor.bufferView]
    width = COMPONENTS[accessor.type]
    start = (view.byteOffset or 0) + (accessor.byteOffset or 0)
    assert accessor.componentType == gl.FLOAT
    assert start % 4 == 0, "accessors must be aligned to their component size"
    assert (accessor.byteOffset or 0) + accessor.count * width * 4 <= view.byteLength
    return np.frombuffer(blob, dtype="<f4", count=accessor.count * width, offset=start).reshape(accessor.count, width)


@pytest.mark.parametrize("name", ["take.glb", "take.gltf"])
def test_the_file_keeps_the_gltf_rules(files, name):
    doc = gl.GLTF2().load(str(files / name))
    blob = doc.binary_blob() if name.endswith(".glb") else doc.get_data_from_buffer_uri(doc.buffers[0].uri)
    assert doc.asset.version == "2.0"
    assert len(doc.buffers) == 1 and doc.buffers[0].byteLength == len(blob)
    for view in doc.bufferViews:
        assert view.buffer == 0 and view.byteLength > 0
        assert (view.byteOffset or 0) + view.byteLength <= doc.buffers[0].byteLength
    for index, accessor in enumerate(doc.accessors):
        data = accessor_data(doc, blob, index)
        assert accessor.min == list(map(float, data.min(axis=0))) and accessor.max == list(map(float, data.max(axis=0)))
        assert np.isfinite(data).all()
    # Each node has at most one parent and the scene's roots reach every node.
    parents = {}
    for i, node in enumerate(doc.nodes):
        for child in node.children or []:
            assert child not in parents and child != i
            parents[child] = i
    roots = [i for i in range(len(doc.nodes)) if i not in parents]
    assert doc.scenes[doc.scene].nodes == roots
    skin = doc.skins[0]
    assert sorted(skin.joints) == list(range(len(doc.nodes))) and skin.skeleton in roots
    assert doc.accessors[skin.inverseBindMatrices].count == len(skin.joints)
    animation = doc.animations[0]
    targets = set()
    for channel in animation.channels:
        sampler = animation.samplers[channel.sampler]
        times = accessor_data(doc, blob, sampler.input)[:, 0]
        values = accessor_data(doc, blob, sampler.output)
        assert np.all(np.diff(times) > 0) and times[0] >= 0
        assert len(values) == len(times) and sampler.interpolation == "LINEAR"
        if channel.target.path == "rotation":
            np.testing.assert_allclose(np.linalg.norm(values, axis=1), 1.0, atol=1e-6)
        assert (channel.target.node, channel.target.path) not in targets
        targets.add((channel.target.node, channel.target.path))
    joints = [i for i, n in enumerate(doc.nodes) if not n.name.endswith("_end")]
    assert targets == {(i, "rotation") for i in joints} | {(roots[0], "translation")}


def test_the_animation_is_the_bvh_in_metres(files):
    """Forward kinematics of the glTF's own keys (written here from the spec's T·R) against
    the BVH reader's forward kinematics of the BVH."""
    doc = gl.GLTF2().load(str(files / "take.glb"))
    blob = doc.binary_blob()
    clip = read_bvh(files / "take.bvh")
    ours, _ = global_transforms(clip.skeleton, clip.values)
    index = {node.name: i for i, node in enumerate(doc.nodes)}
    keys = {(c.target.node, c.target.path): accessor_data(doc, blob, doc.animations[0].samplers[c.sampler].output)
            for c in doc.animations[0].channels}
    times = accessor_data(doc, blob, doc.animations[0].samplers[0].input)[:, 0]
    np.testing.assert_allclose(times, np.arange(clip.frame_count) / clip.fps, atol=1e-6)

    def world(i, frame):
        node = doc.nodes[i]
        x, y, z, w = keys[(i, "rotation")][frame] if (i, "rotation") in keys else (0, 0, 0, 1)
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        m = np.eye(4)
        m[:3, :3] = r
        m[:3, 3] = keys.get((i, "translation"), np.array([node.translation]))[frame if (i, "translation") in keys else 0]
        parent = next((p for p, n in enumerate(doc.nodes) if i in (n.children or [])), None)
        return m if parent is None else world(parent, frame) @ m

    for frame in (0, 13, clip.frame_count - 1):
        for j, name in enumerate(clip.skeleton.names):
            np.testing.assert_allclose(world(index[name], frame)[:3, 3], ours[frame, j] / 100.0, atol=2e-6)


VALIDATOR = os.environ.get("KIOSK_MOCAP_GLTF_VALIDATOR")


@pytest.mark.skipif(not (VALIDATOR and shutil.which("node")),
                    reason="Khronos's gltf-validator is not installed (npm install gltf-validator; "
                           "KIOSK_MOCAP_GLTF_VALIDATOR=its folder)")
@pytest.mark.parametrize("name", ["take.glb", "take.gltf"])
def test_khronos_validator_finds_no_error_or_warning(files, name):
    script = ("const v = require(process.argv[1]); const fs = require('fs');"
              "v.validateBytes(new Uint8Array(fs.readFileSync(process.argv[2])), {maxIssues: 100})"
              ".then(r => console.log(JSON.stringify(r.issues))).catch(e => { console.error(e); process.exit(3); });")
    run = subprocess.run(["node", "-e", script, VALIDATOR, str(files / name)],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    issues = json.loads(run.stdout)
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"]
    # The one note: the skin has no mesh bound to it yet (a rig to retarget, not a character).
    assert {m["code"] for m in issues["messages"]} <= {"UNUSED_OBJECT"}


def test_glb_chunks_are_padded_as_the_container_requires(files):
    data = (files / "take.glb").read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data)
    assert magic == b"glTF" and version == 2 and length == len(data)
    json_length, json_type = struct.unpack_from("<I4s", data, 12)
    assert json_type == b"JSON" and json_length % 4 == 0
    bin_length, bin_type = struct.unpack_from("<I4s", data, 20 + json_length)
    assert bin_type == b"BIN\0" and bin_length % 4 == 0
