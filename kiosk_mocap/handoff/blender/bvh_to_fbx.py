"""Run inside Blender (headless): our BVH in, a binary FBX out. Uses only Blender's Python.

    blender -b --factory-startup --python-exit-code 1 --python bvh_to_fbx.py -- IN.bvh OUT.fbx CM_PER_UNIT NAME

The settings, and why each (docs/handoff.md has the long form):
- BVH import: Blender's axis conversion from the BVH's Y up / faces +Z, the file's lengths
  scaled to metres (Blender's unit), Euler angles kept in the BVH's own order (NATIVE), one
  Blender frame per BVH frame at the BVH's rate, so nothing is resampled.
- FBX export: Y up, -Z forward (the same conversion undone, so FBX coordinates are the BVH's),
  "apply unit" with FBX_SCALE_NONE: lengths written in centimetres and UnitScaleFactor 1, what
  Maya and MotionBuilder expect, with no scale on any node; the armature only; no leaf bones
  (HumanIK characterises the named joints; `_end` bones would only be extra joints); every frame
  baked and no key reduction (simplify 0), so every frame holds the BVH's pose.

Debian's Blender 3.4 opens BVH files with mode 'rU', which Python 3.11 removed; the shim drops
the 'U' for that call.
"""

import builtins
import sys

_real_open = builtins.open


def _open_without_universal_newlines(file, mode="r", *args, **kwargs):
    if isinstance(mode, str) and "U" in mode:
        mode = mode.replace("U", "")
    return _real_open(file, mode, *args, **kwargs)


builtins.open = _open_without_universal_newlines

import bpy  # noqa: E402  (Blender's module, only inside Blender)

bvh_path, fbx_path, cm_per_unit, name = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.unit_settings.system = "METRIC"
# One Blender unit is one centimetre, so the exporter's unit factor (100 x scale_length) is 1:
# lengths go to the file as they are, no node is scaled, and UnitScaleFactor is 1 (cm).
scene.unit_settings.scale_length = 0.01
result = bpy.ops.import_anim.bvh(filepath=bvh_path, global_scale=float(cm_per_unit),
                                 frame_start=1, use_fps_scale=False, update_scene_fps=True,
                                 update_scene_duration=True, rotate_mode="NATIVE",
                                 axis_forward="-Z", axis_up="Y")
if "FINISHED" not in result:
    raise SystemExit(f"Blender could not import {bvh_path}: {result}")
armature = next(o for o in scene.objects if o.type == "ARMATURE")
armature.name = name
armature.data.name = name
armature.animation_data.action.name = name
result = bpy.ops.export_scene.fbx(
    filepath=fbx_path, use_selection=False, object_types={"ARMATURE"},
    apply_unit_scale=True, apply_scale_options="FBX_SCALE_NONE", global_scale=1.0,
    axis_forward="-Z", axis_up="Y", bake_space_transform=True,
    add_leaf_bones=False, primary_bone_axis="Y", secondary_bone_axis="X",
    armature_nodetype="NULL", use_armature_deform_only=False,
    bake_anim=True, bake_anim_use_all_bones=True, bake_anim_use_nla_strips=False,
    bake_anim_use_all_actions=False, bake_anim_force_startend_keying=True,
    bake_anim_step=1.0, bake_anim_simplify_factor=0.0, use_metadata=True)
if "FINISHED" not in result:
    raise SystemExit(f"Blender could not export {fbx_path}: {result}")
