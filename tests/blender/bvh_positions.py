"""Run inside Blender: import a BVH with Blender's own importer and dump joint positions.

    blender -b --factory-startup --python-exit-code 1 --python bvh_positions.py -- IN.bvh OUT.json

Debian's Blender 3.4 opens BVH files with mode 'rU', which Python 3.11 removed; the shim below
drops the 'U' for that call only, without touching Blender's files. Positions are written in
BVH axes (Y up), undoing the importer's Y-up to Z-up conversion, with bone heads for joints and
tails for bones that end in an End Site.
"""

import builtins
import json
import sys

_real_open = builtins.open


def _open_without_universal_newlines(file, mode="r", *args, **kwargs):
    if isinstance(mode, str) and "U" in mode:
        mode = mode.replace("U", "")
    return _real_open(file, mode, *args, **kwargs)


builtins.open = _open_without_universal_newlines

import bpy  # noqa: E402  (Blender's module, only inside Blender)

bvh_path, out_path = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_factory_settings(use_empty=True)
result = bpy.ops.import_anim.bvh(filepath=bvh_path, global_scale=1.0, frame_start=1,
                                 use_fps_scale=False, rotate_mode="NATIVE",
                                 axis_forward="-Z", axis_up="Y")
if "FINISHED" not in result:
    raise SystemExit(f"Blender could not import {bvh_path}: {result}")
armature = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
scene = bpy.context.scene
action = armature.animation_data.action
first, last = (int(round(f)) for f in action.frame_range)


def bvh_axes(v):
    world = armature.matrix_world @ v
    return [world.x, world.z, -world.y]


heads = {bone.name: [] for bone in armature.pose.bones}
tails = {bone.name: [] for bone in armature.pose.bones}
for frame in range(first, last + 1):
    scene.frame_set(frame)
    for bone in armature.pose.bones:
        heads[bone.name].append(bvh_axes(bone.head))
        tails[bone.name].append(bvh_axes(bone.tail))
with _real_open(out_path, "w") as stream:
    json.dump({"first": first, "last": last, "fps": scene.render.fps, "heads": heads, "tails": tails,
               "parents": {b.name: (b.parent.name if b.parent else None) for b in armature.pose.bones}},
              stream)
