"""Independent readers of our handoff files, for the tests: Blender's importers (run headless,
tests/blender/pose_dump.py) and the Open Asset Import Library's `assimp dump`.

Each gives joint positions in metres, Y up, at instants in seconds from the first key, by joint
name; `bvh_joints` gives the same from our own forward kinematics of the BVH the files were
written from, the reference every reader is held to.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
from lxml import etree

from kiosk_mocap.formats.bvh import global_transforms, read_bvh

BLENDER = os.environ.get("KIOSK_MOCAP_BLENDER") or shutil.which("blender")
ASSIMP = shutil.which("assimp")
POSE_DUMP = Path(__file__).resolve().parents[1] / "blender" / "pose_dump.py"


def bvh_joints(bvh_path, times, metres_per_unit=0.01) -> dict[str, np.ndarray]:
    """{joint: (len(times), 3)} from our FK of the BVH, at frames times * fps (whole frames)."""
    clip = read_bvh(bvh_path)
    frames = np.rint(np.asarray(times) * clip.fps).astype(int)
    positions, _ = global_transforms(clip.skeleton, clip.values[frames])
    return {name: positions[:, j] * metres_per_unit for j, name in enumerate(clip.skeleton.names)}


def blender_joints(files, work: Path) -> list[dict[str, np.ndarray]]:
    """For each (path, fps, times) of `files`, {bone: (len(times), 3)} as Blender's importer
    poses it; one Blender run reads them all."""
    jobs = [{"path": os.fspath(path), "out": os.fspath(work / f"{i}.pose.json"), "fps": fps,
             "times": [float(t) for t in times]} for i, (path, fps, times) in enumerate(files)]
    job_file = work / "jobs.json"
    job_file.write_text(json.dumps(jobs))
    run = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1",
                          "--python", os.fspath(POSE_DUMP), "--", os.fspath(job_file)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return [{name: np.array(v) for name, v in json.loads(Path(job["out"]).read_text())["heads"].items()}
            for job in jobs]


def _matrix(node) -> np.ndarray:
    return np.array(node.find("Matrix4").text.split(), dtype=float).reshape(4, 4)


def _quat_matrix(x, y, z, w) -> np.ndarray:
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _key_at(keys, tick: float) -> np.ndarray:
    times = np.array([float(k.get("time")) for k in keys])
    i = int(np.argmin(np.abs(times - tick)))
    return np.array(keys[i].text.split(), dtype=float)


def assimp_joints(path: Path, times, work: Path, metres_per_unit: float = 1.0) -> dict[str, np.ndarray]:
    """{node: (len(times), 3)} world positions of every node of the file as `assimp dump`
    reads it: the node tree's transforms, each animated node's local transform replaced by its
    keys (translation, rotation, scale) at the key nearest each instant."""
    dump = work / (path.name + ".assxml")
    run = subprocess.run([ASSIMP, "dump", os.fspath(path), os.fspath(dump)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and dump.is_file(), run.stdout[-2000:] + run.stderr[-2000:]
    root = etree.parse(os.fspath(dump)).getroot()
    scene = root.find("Scene")
    animation = scene.find("AnimationList/Animation")
    ticks_per_second = float(animation.get("tick_cnt")) or 25.0
    channels = {a.get("node"): a for a in animation.iter("NodeAnim")}
    first_tick = min(float(k.get("time")) for a in channels.values() for k in a.iter("RotationKey"))
    out: dict[str, list] = {}
    for t in times:
        tick = first_tick + t * ticks_per_second

        def visit(node, parent: np.ndarray) -> None:
            name = node.get("name")
            local = _matrix(node)
            anim = channels.get(name)
            if anim is not None:
                local = np.eye(4)
                if (keys := anim.findall("PositionKeyList/PositionKey")):
                    local[:3, 3] = _key_at(keys, tick)
                if (keys := anim.findall("RotationKeyList/RotationKey")):
                    local[:3, :3] = _quat_matrix(*_key_at(keys, tick))
                if (keys := anim.findall("ScalingKeyList/ScalingKey")):
                    local[:3, :3] = local[:3, :3] * _key_at(keys, tick)[None, :]
            world = parent @ local
            out.setdefault(name, []).append(world[:3, 3] * metres_per_unit)
            for child in node.findall("NodeList/Node"):
                visit(child, world)

        visit(scene.find("Node"), np.eye(4))
    return {name: np.array(v) for name, v in out.items()}


def largest_error_mm(theirs: dict[str, np.ndarray], ours: dict[str, np.ndarray]) -> float:
    """The largest distance between a joint as a reader poses it and as our FK does; every
    joint of ours must be there."""
    missing = sorted(set(ours) - set(theirs))
    assert not missing, f"the reader has no joint {missing}; it has {sorted(theirs)}"
    return max(float(np.linalg.norm(theirs[n] - ours[n], axis=-1).max()) * 1000 for n in ours)
