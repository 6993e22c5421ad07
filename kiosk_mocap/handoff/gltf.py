"""glTF 2.0 (.glb binary or .gltf with the buffer embedded): joints as nodes, a skin, and an
animation with the root's translation and every joint's rotation, written with pygltflib.

glTF's conventions are ours: metres, Y up, the asset's front facing +Z, right-handed, a node's
local transform T·R·S. The rest pose (the nodes' own translation and rotation) is the T-pose;
the inverse bind matrices are those of the T-pose, so a mesh bound later deforms from it. End
Sites become leaf nodes `<joint>_end` (joints of the skin too), so importers draw bones with
the right length at the chain ends.

Rules of the specification the writer keeps (tests/handoff/test_gltf.py checks them on the
file): every accessor has min and max equal to its float32 data; accessors start 4-byte aligned
inside their buffer view; every buffer view lies inside the buffer; animation inputs are
strictly increasing; rotation outputs are unit quaternions; a node is the child of at most one
node; the skin's joints are nodes of the scene.
"""

from __future__ import annotations

import os

import numpy as np
import pygltflib as gl

from ..formats.atomic import atomic_output
from ..motion.rotations import continuous_quats, matrix_to_quat
from .rig import Rig, rig_from

GENERATOR = "kiosk-mocap"


def end_site_name(joint: str) -> str:
    return joint + "_end"


class _Packer:
    """One binary buffer of 4-byte-aligned float accessors."""

    def __init__(self, gltf: gl.GLTF2):
        self.gltf = gltf
        self.data = bytearray()

    def add(self, array: np.ndarray, kind: str) -> int:
        array = np.ascontiguousarray(array, dtype="<f4")
        flat = array.reshape(len(array), -1)
        blob = array.tobytes()
        offset = len(self.data)
        self.data += blob + b"\0" * (-len(blob) % 4)
        self.gltf.bufferViews.append(gl.BufferView(buffer=0, byteOffset=offset, byteLength=len(blob)))
        self.gltf.accessors.append(gl.Accessor(
            bufferView=len(self.gltf.bufferViews) - 1, byteOffset=0, componentType=gl.FLOAT,
            count=len(array), type=kind,
            min=[float(v) for v in flat.min(axis=0)], max=[float(v) for v in flat.max(axis=0)]))
        return len(self.gltf.accessors) - 1


def gltf_document(rig: Rig, name: str = "take") -> tuple[gl.GLTF2, bytes]:
    """The glTF document (lengths in metres) and its binary buffer."""
    rig = rig.scaled_to("m")
    gltf = gl.GLTF2(asset=gl.Asset(version="2.0", generator=GENERATOR))
    packer = _Packer(gltf)
    joint_count = len(rig.names)
    children: list[list[int]] = [[] for _ in range(joint_count)]
    for joint, parent in enumerate(rig.parents):
        if parent >= 0:
            children[parent].append(joint)
    nodes = [gl.Node(name=rig.names[j], translation=[float(v) for v in rig.offsets[j]],
                     children=children[j]) for j in range(joint_count)]
    ends = [j for j in range(joint_count) if rig.end_sites[j] is not None]
    for j in ends:
        nodes[j].children.append(len(nodes))
        nodes.append(gl.Node(name=end_site_name(rig.names[j]), translation=[float(v) for v in rig.end_sites[j]]))
    for node in nodes:
        node.children = node.children or None
    gltf.nodes = nodes

    # Inverse bind matrices of the T-pose: pure translations to each node's rest position.
    rest = rig.rest_positions()
    rest_all = np.concatenate([rest, [rest[j] + rig.end_sites[j] for j in ends]]) if ends else rest
    inverse_bind = np.tile(np.eye(4), (len(nodes), 1, 1))
    inverse_bind[:, :3, 3] = -rest_all
    # glTF matrices are column-major: the transpose's rows in memory order.
    ibm = packer.add(np.transpose(inverse_bind, (0, 2, 1)).reshape(len(nodes), 16), gl.MAT4)
    root = int(np.flatnonzero(rig.parents < 0)[0])
    gltf.skins = [gl.Skin(name=name, joints=list(range(len(nodes))), skeleton=root, inverseBindMatrices=ibm)]
    gltf.scenes = [gl.Scene(name=name, nodes=[root])]
    gltf.scene = 0

    times = packer.add(np.arange(rig.frame_count) / rig.fps, gl.SCALAR)
    samplers, channels = [], []

    def animate(node: int, path: str, values: np.ndarray, kind: str) -> None:
        samplers.append(gl.AnimationSampler(input=times, output=packer.add(values, kind),
                                            interpolation=gl.ANIM_LINEAR))
        channels.append(gl.AnimationChannel(sampler=len(samplers) - 1,
                                            target=gl.AnimationChannelTarget(node=node, path=path)))

    animate(root, gl.TRANSLATION, rig.root + rig.offsets[root], gl.VEC3)
    # (w, x, y, z) -> glTF's (x, y, z, w); neighbouring keys in one hemisphere, so LINEAR
    # interpolation (a slerp in glTF) takes the short way.
    quats = matrix_to_quat(rig.rotations)
    if len(quats) > 1:   # (continuous_quats needs two frames)
        quats = continuous_quats(quats)
    for joint in range(joint_count):
        q = quats[:, joint]
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
        animate(joint, gl.ROTATION, q[:, [1, 2, 3, 0]], gl.VEC4)
    gltf.animations = [gl.Animation(name=name, samplers=samplers, channels=channels)]
    gltf.buffers = [gl.Buffer(byteLength=len(packer.data))]
    return gltf, bytes(packer.data)


def write_gltf(motion, path: str | os.PathLike, *, binary: bool | None = None,
               name: str | None = None, units: str = "cm", **convert_options):
    """Write `motion` (a take, a BVH of ours or a rig; see rig.rig_from) as binary glTF (.glb)
    or as JSON with the buffer embedded as a data URI (.gltf); `binary` None: by the extension.
    Lengths are in metres whatever `units` (glTF's unit). The scene, skin and animation are
    named `name`, by default after the take's file (`source`), else after this file, so that a
    take gives the same bytes whatever its output is called. Returns convert's report when
    `motion` was a take."""
    rig, report = rig_from(motion, units, **convert_options)
    path = os.fspath(path)
    named_after = convert_options.get("source") or path
    gltf, data = gltf_document(rig, name or os.path.splitext(os.path.basename(named_after))[0])
    if binary is None:
        binary = not path.lower().endswith(".gltf")
    gltf.set_binary_blob(data)
    if not binary:
        gltf.convert_buffers(gl.BufferFormat.DATAURI)
    with atomic_output(path, "wb") as stream:
        stream.write(b"".join(gltf.save_to_bytes()) if binary else gltf.gltf_to_json().encode("utf-8"))
    return report
