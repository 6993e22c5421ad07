"""Maya ASCII output parsed back: the Maya ASCII rules we can check without Maya (statements end
with ';', every node type is a real Maya type, every connectAttr names nodes and attributes
that exist, the units and playback range are set), the key values equal to the BVH's, and
forward kinematics of the scene (written here from Maya's documented joint transform and
rotate orders, with scipy's rotations) on the BVH reader's."""

import shlex

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kiosk_mocap.convert import convert_take
from kiosk_mocap.errors import InputError
from kiosk_mocap.formats.bvh import global_transforms, read_bvh
from kiosk_mocap.handoff.maya_ascii import time_unit, write_maya_ascii

from synthetic import rigid_take

# Real Maya node types, and the attributes of them the scene may connect to.
NODE_TYPES = {"joint", "animCurveTL", "animCurveTA", "script", "transform"}
INPUTS = {"joint": {"tx", "ty", "tz", "rx", "ry", "rz"}}
OUTPUTS = {"animCurveTL": {"o"}, "animCurveTA": {"o"}}
MAYA_ORDERS = ["xyz", "yzx", "zxy", "xzy", "yxz", "zyx"]


def statements(text: str) -> list[list[str]]:
    """The file's MEL statements as word lists (quotes removed), comments dropped."""
    body = "\n".join(line for line in text.splitlines() if not line.startswith("//"))
    out, current, quoted = [], [], False
    for char in body:
        if char == '"':
            quoted = not quoted
        if char == ";" and not quoted:
            out.append(shlex.split("".join(current)))
            current = []
        else:
            current.append(char)
    assert not "".join(current).strip(), "text after the last ';'"
    return out


def parse_scene(text: str) -> dict:
    nodes, order, keys, connections, units, playback = {}, [], {}, [], None, None
    current = None
    for words in statements(text):
        command = words[0]
        if command == "createNode":
            node_type, name = words[1], words[words.index("-n") + 1]
            parent = words[words.index("-p") + 1] if "-p" in words else None
            assert name not in nodes, f"{name} created twice"
            assert parent is None or parent in nodes, f"{name}'s parent {parent} is created later or never"
            nodes[name] = {"type": node_type, "parent": parent, "attrs": {}}
            order.append(name)
            current = name
        elif command == "setAttr":
            attr = next(w for w in words[1:] if w.startswith("."))
            values = words[words.index(attr) + 1:]
            if attr.startswith(".ktv"):
                count = int(words[words.index("-s") + 1])
                numbers = np.array(values, dtype=float).reshape(-1, 2)
                assert len(numbers) == count
                keys[current] = numbers
            else:
                nodes[current]["attrs"][attr] = values
        elif command == "connectAttr":
            connections.append((words[1], words[2]))
        elif command == "currentUnit":
            units = dict(zip(words[1::2], words[2::2]))
        elif command not in ("requires", "fileInfo"):
            raise AssertionError(f"unexpected statement {command}")
    script = [n for n in nodes.values() if n["type"] == "script"]
    if script:
        playback = script[0]["attrs"][".b"][-1]
    return {"nodes": nodes, "order": order, "keys": keys, "connections": connections,
            "units": units, "playback": playback}


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    folder = tmp_path_factory.mktemp("maya")
    take, _ = rigid_take(frames=40, seed=5, hinges=True)
    convert_take(take, folder / "take.bvh")
    write_maya_ascii(folder / "take.bvh", folder / "take.ma")
    text = (folder / "take.ma").read_text()
    return text, parse_scene(text), read_bvh(folder / "take.bvh")


def test_the_header_units_and_range(scene):
    text, parsed, clip = scene
    assert text.startswith("//Maya ASCII ") and 'requires maya "' in text
    assert parsed["units"] == {"-l": "centimeter", "-a": "degree", "-t": "ntsc"}
    assert parsed["playback"].split() == ["playbackOptions", "-min", "1", "-max", str(clip.frame_count),
                                          "-ast", "1", "-aet", str(clip.frame_count)]


def test_every_node_is_a_maya_type_and_every_connection_exists(scene):
    _, parsed, clip = scene
    nodes = parsed["nodes"]
    assert {n["type"] for n in nodes.values()} <= NODE_TYPES
    for source, target in parsed["connections"]:
        (src, src_attr), (dst, dst_attr) = source.split("."), target.split(".")
        assert src in nodes and dst in nodes, (source, target)
        assert src_attr in OUTPUTS[nodes[src]["type"]] and dst_attr in INPUTS[nodes[dst]["type"]]
    targets = [t for _, t in parsed["connections"]]
    assert len(targets) == len(set(targets)), "an attribute driven twice"
    assert set(parsed["keys"]) == {s.split(".")[0] for s, _ in parsed["connections"]}


def test_joints_and_keys_are_the_bvh(scene):
    _, parsed, clip = scene
    skeleton = clip.skeleton
    joints = [n for n in parsed["order"] if parsed["nodes"][n]["type"] == "joint"]
    assert joints == list(skeleton.names)
    for j, name in enumerate(skeleton.names):
        node = parsed["nodes"][name]
        parent = skeleton.parents[j]
        assert node["parent"] == (skeleton.names[parent] if parent >= 0 else None)
        np.testing.assert_array_equal(np.array(node["attrs"][".t"][2:], dtype=float), skeleton.offsets[j])
        assert MAYA_ORDERS[int(node["attrs"][".ro"][0])] == "yxz"   # BVH Zrotation Xrotation Yrotation
    driven = {t: s.split(".")[0] for s, t in parsed["connections"]}
    for j, name in enumerate(skeleton.names):
        start = skeleton.channel_starts[j]
        for column, channel in enumerate(skeleton.channels[j], int(start)):
            attr = ("t" if channel.endswith("position") else "r") + channel[0].lower()
            frames_values = parsed["keys"][driven[f"{name}.{attr}"]]
            np.testing.assert_array_equal(frames_values[:, 0], np.arange(1, clip.frame_count + 1))
            np.testing.assert_array_equal(frames_values[:, 1], clip.values[:, column])


def test_maya_forward_kinematics_of_the_scene_is_the_bvh_reader_s(scene):
    _, parsed, clip = scene
    driven = {t: s.split(".")[0] for s, t in parsed["connections"]}
    ours, _ = global_transforms(clip.skeleton, clip.values)
    for frame in (0, 17, clip.frame_count - 1):
        world = {}
        for j, name in enumerate(clip.skeleton.names):
            node = parsed["nodes"][name]
            value = lambda attr, rest: (parsed["keys"][driven[f"{name}.{attr}"]][frame, 1]
                                        if f"{name}.{attr}" in driven else rest)
            rest_t = np.array(node["attrs"][".t"][2:], dtype=float)
            t = np.array([value("tx", rest_t[0]), value("ty", rest_t[1]), value("tz", rest_t[2])])
            order = MAYA_ORDERS[int(node["attrs"][".ro"][0])]
            angles = {a: value("r" + a, 0.0) for a in "xyz"}
            # Maya's rotate order names the axes in the order applied (fixed axes: extrinsic).
            r = Rotation.from_euler(order, [angles[a] for a in order], degrees=True).as_matrix()
            local = np.eye(4)
            local[:3, :3], local[:3, 3] = r, t
            parent = node["parent"]
            world[name] = local if parent is None else world[parent] @ local
            np.testing.assert_allclose(world[name][:3, 3], ours[frame, j], atol=1e-6)


def test_a_rate_maya_has_no_unit_for_is_refused():
    assert time_unit(30.00003) == "ntsc" and time_unit(120) == "120fps"
    with pytest.raises(InputError, match="no time unit for 33"):
        time_unit(33)
