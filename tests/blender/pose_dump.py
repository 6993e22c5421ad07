"""Run inside Blender: read files with Blender's own importers and dump joint positions.

    blender -b --factory-startup --python-exit-code 1 --python pose_dump.py -- JOBS.json

JOBS.json is a list of {"path", "out", "fps", "times"}; the importer is chosen by the
extension (.fbx, .glb, .gltf). For each file, the armature's bone heads at each of
`times` (seconds from the first key) are written to `out` in metres, Y up (the importers'
Y-up to Z-up conversion undone), as {"heads": {bone: [[x, y, z] per time]}}. One Blender run
reads every file, since Blender takes seconds to start.
"""

import json
import sys

import bpy  # (Blender's module, only inside Blender)

jobs = json.load(open(sys.argv[sys.argv.index("--") + 1]))
for job in jobs:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = round(job["fps"])
    scene.render.fps_base = round(job["fps"]) / job["fps"]
    path = job["path"]
    kind = path.rsplit(".", 1)[-1].lower()
    if kind == "fbx":
        result = bpy.ops.import_scene.fbx(filepath=path)
    elif kind in ("glb", "gltf"):
        result = bpy.ops.import_scene.gltf(filepath=path)
    else:
        raise SystemExit(f"no importer for {path}")
    if "FINISHED" not in result:
        raise SystemExit(f"Blender could not import {path}: {result}")
    armature = next(o for o in scene.objects if o.type == "ARMATURE")
    action = armature.animation_data.action
    first = action.frame_range[0]
    heads = {bone.name: [] for bone in armature.pose.bones}
    for t in job["times"]:
        frame = first + t * job["fps"]
        scene.frame_set(int(frame // 1), subframe=frame % 1)
        for bone in armature.pose.bones:
            world = armature.matrix_world @ bone.head
            heads[bone.name].append([world.x, world.z, -world.y])
    with open(job["out"], "w") as stream:
        json.dump({"heads": heads, "first_frame": first, "fps": scene.render.fps / scene.render.fps_base},
                  stream)
