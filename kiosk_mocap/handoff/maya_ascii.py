"""Maya ASCII (.ma): the joint skeleton with its animation curves, for users who would rather
open a file than run a script in Maya.

The scene holds one `joint` node per BVH joint (parented as in the BVH, named by the profile),
its translate the T-pose offset and its rotate order the BVH's (so the curves are the BVH's
numbers as they are); an `animCurveTL` per root translation axis and an `animCurveTA` per
rotation axis of every joint, keyed at every frame from frame 1 with linear tangents; the
scene's units (centimetres by default, degrees, the take's frame rate) and playback range.
Maya's joints compose as translate · jointOrient · rotate, with jointOrient left at zero, so
a joint's local transform is the BVH's translate(OFFSET) · R.
"""

from __future__ import annotations

import os
import re

import numpy as np

from ..errors import InputError
from ..formats.atomic import atomic_output
from .rig import Rig, rig_from

MAYA_VERSION = "2018"   # the oldest Maya whose .ma reader takes every statement written here
LINEAR_UNITS = {"cm": "centimeter", "m": "meter", "mm": "millimeter"}
# Maya's rotateOrder enum, each naming the axes in the order they are applied.
ROTATE_ORDERS = ("xyz", "yzx", "zxy", "xzy", "yxz", "zyx")
# Frame rates Maya has a time unit for (currentUnit -time).
NAMED_RATES = {15: "game", 24: "film", 25: "pal", 30: "ntsc", 48: "show", 50: "palf", 60: "ntscf"}
NUMBERED_RATES = (2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 40, 75, 80, 100, 120, 125, 150, 200, 240, 250,
                  300, 375, 400, 500, 600, 750, 1200, 1500, 2000, 3000, 6000)
FIRST_FRAME = 1          # Maya's default start frame
KEYS_PER_LINE = 8


def time_unit(fps: float) -> str:
    """Maya's time unit for a frame rate; InputError when Maya has none."""
    rate = round(fps)
    if abs(fps - rate) < 1e-4 * fps:   # the BVH prints the frame time to 0.1 µs
        if rate in NAMED_RATES:
            return NAMED_RATES[rate]
        if rate in NUMBERED_RATES:
            return f"{rate}fps"
    choices = sorted(set(NAMED_RATES) | set(NUMBERED_RATES[:12]))
    raise InputError(f"Maya has no time unit for {fps:g} frames per second",
                     hint="convert with --fps set to one of " + ", ".join(map(str, choices)))


def rotate_order(bvh_order: str) -> int:
    """Maya's rotateOrder for BVH channels like ZXY (R = Rz·Rx·Ry: Y is applied first)."""
    return ROTATE_ORDERS.index(bvh_order[::-1].lower())


def maya_name(name: str) -> str:
    """A node name Maya accepts: letters, digits and underscores, not starting with a digit."""
    clean = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return clean if clean and not clean[0].isdigit() else "_" + clean


def _number(value: float) -> str:
    text = f"{value:.10g}"
    return "0" if text == "-0" else text


def _vector(values) -> str:
    return " ".join(_number(float(v)) for v in values)


def curves(rig: Rig) -> list[tuple[str, str, str, np.ndarray]]:
    """(curve node, node type, target "joint.attr", values per frame) of every animated channel:
    the root's translation in the rig's units, each joint's rotation in degrees as in the BVH."""
    names = [maya_name(n) for n in rig.names]
    root = int(np.flatnonzero(rig.parents < 0)[0])
    out = []
    for axis, column in zip("XYZ", range(3)):
        out.append((f"{names[root]}_translate{axis}", "animCurveTL", f"{names[root]}.t{axis.lower()}",
                    rig.root[:, column] + rig.offsets[root, column]))
    for joint, name in enumerate(names):
        for column, axis in enumerate(rig.rotation_order):
            out.append((f"{name}_rotate{axis}", "animCurveTA", f"{name}.r{axis.lower()}",
                        rig.euler[:, joint, column]))
    return out


def maya_ascii_text(rig: Rig, scene_name: str = "take") -> str:
    """The whole .ma file."""
    if rig.units not in LINEAR_UNITS:
        raise InputError(f"unknown units {rig.units!r}", hint=f"choose one of {', '.join(LINEAR_UNITS)}")
    unit = time_unit(rig.fps)
    names = [maya_name(n) for n in rig.names]
    if len(set(names)) != len(names):
        raise InputError("two joints would have the same Maya name: " + ", ".join(sorted(
            {n for n in names if names.count(n) > 1})))
    last = FIRST_FRAME + rig.frame_count - 1
    lines = [f"//Maya ASCII {MAYA_VERSION} scene", f"//Name: {scene_name}.ma", "//Codeset: UTF-8",
             f'requires maya "{MAYA_VERSION}";',
             f"currentUnit -l {LINEAR_UNITS[rig.units]} -a degree -t {unit};",
             'fileInfo "application" "kiosk-mocap";']
    order = rotate_order(rig.rotation_order)
    for joint, name in enumerate(names):
        parent = rig.parents[joint]
        lines.append(f'createNode joint -n "{name}"' + (f' -p "{names[parent]}"' if parent >= 0 else "") + ";")
        lines.append(f'\tsetAttr ".t" -type "double3" {_vector(rig.offsets[joint])} ;')
        lines.append(f'\tsetAttr ".ro" {order};')
    for curve, node_type, _, values in curves(rig):
        lines.append(f'createNode {node_type} -n "{curve}";')
        lines.append('\tsetAttr ".tan" 2;')    # linear in and out: the pose between frames is
        lines.append('\tsetAttr ".wgt" no;')   # what a BVH player would interpolate
        frames = np.arange(FIRST_FRAME, last + 1)
        pairs = [f"{f} {_number(float(v))}" for f, v in zip(frames, values)]
        rows = [" ".join(pairs[i:i + KEYS_PER_LINE]) for i in range(0, len(pairs), KEYS_PER_LINE)]
        lines.append(f'\tsetAttr -s {len(pairs)} ".ktv[0:{len(pairs) - 1}]" ' + "\n\t\t".join(rows) + ";")
    lines.append('createNode script -n "sceneConfigurationScriptNode";')
    lines.append(f'\tsetAttr ".b" -type "string" "playbackOptions -min {FIRST_FRAME} -max {last} '
                 f'-ast {FIRST_FRAME} -aet {last} ";')
    lines.append('\tsetAttr ".st" 6;')
    for curve, _, target, _ in curves(rig):
        lines.append(f'connectAttr "{curve}.o" "{target}";')
    lines.append(f"// End of {scene_name}.ma")
    return "\n".join(lines) + "\n"


def write_maya_ascii(motion, path: str | os.PathLike, *, units: str = "cm", name: str | None = None,
                     **convert_options):
    """Write `motion` (a take, a BVH of ours in `units`, or a rig) as a Maya ASCII scene in
    `units`. Returns convert's report when `motion` was a take."""
    rig, report = rig_from(motion, units, **convert_options)
    path = os.fspath(path)
    text = maya_ascii_text(rig, name or os.path.splitext(os.path.basename(path))[0])
    with atomic_output(path, "w") as stream:
        stream.write(text)
    return report
