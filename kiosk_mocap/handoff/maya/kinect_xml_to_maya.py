"""KinectXMLToMaya for kiosk-mocap takes: import a take (thesis XML) into Maya as blue spheres,
one per Kinect joint, keyed at every frame of the take.

Run it from Maya's Script Editor (Python tab: File > Source Script, or paste it): a window asks
for the take (Browse shows XML files only) and Import brings it in. Or without the interface:

    mayapy kinect_xml_to_maya.py TAKE.xml [OUT.ma]

which imports the take into an empty scene and saves it (default: TAKE_spheres.ma beside it).

It needs only Maya's own Python and the standard library. The take is read with the standard
library's XML parser after refusing any DOCTYPE or entity declaration, so a hostile file can
neither expand entities nor reach the network; a bad file is reported in a dialog (or on
stderr under mayapy) with the line and what is wrong. Each sphere's translate X, Y and Z curves
are keyed whole, in one call per curve (OpenMayaAnim's MFnAnimCurve.addKeys), not one
setKeyframe a frame.

The positions are the converter's character space: Y up, the performer facing +Z with the left
on +X (camera space turned 180 degrees about Y, a rotation, never a mirror), the floor at 0 (the
5th percentile of the lower foot's height over the Tracked frames, as kiosk-mocap convert
finds it), centimetres; NotTracked joints are filled from their neighbours in time, held at
the ends. A take's gravity vector lives in its JSON sidecar, which this script does not read:
takes from a tilted sensor come in untilted (kiosk-mocap convert levels them).

For a keyed joint skeleton with HumanIK names (the BVH's rest pose and rotations), convert the
take with `kiosk-mocap convert TAKE.xml -o TAKE.ma` and open or import that scene.

Everything above the line "Maya" below is plain Python, tested by kiosk-mocap's test suite
against its own reader and converter; the functions below it call maya.cmds and OpenMaya and
are not tested outside Maya.
"""

import os
import re
import struct
import sys
import xml.etree.ElementTree as ElementTree

JOINT_NAMES = (
    "HipCenter", "Spine", "ShoulderCenter", "Head",
    "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight",
    "HipLeft", "KneeLeft", "AnkleLeft", "FootLeft",
    "HipRight", "KneeRight", "AnkleRight", "FootRight",
)
NOT_TRACKED, INFERRED, TRACKED = 0, 1, 2
FEET = (JOINT_NAMES.index("FootLeft"), JOINT_NAMES.index("FootRight"))
CM_PER_M = 100.0
SPHERE_RADIUS_CM = 3.0
SPHERE_COLOUR = (0.1, 0.25, 1.0)
_DECLARATION = re.compile(rb"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)
_TIMESPAN = re.compile(r"\s*(-)?(?:(\d+)\.)?(\d{1,2}):(\d{1,2}):(\d{1,2})(?:\.(\d+))?\s*$")


class TakeError(Exception):
    """A take that cannot be imported; the message says where and why."""


# --------------------------------------------------------------------------- reading the take


def parse_key_time(text):
    """Seconds of a .NET TimeSpan string ([-][d.]hh:mm:ss[.fffffff]), to the 100 ns tick."""
    match = _TIMESPAN.match(text or "")
    if match is None:
        raise ValueError("not a time of the form hh:mm:ss.fffffff: %r" % (text,))
    sign, days, hours, minutes, seconds, fraction = match.groups()
    ticks = (((int(days or 0) * 24 + int(hours)) * 60 + int(minutes)) * 60 + int(seconds)) * 10000000
    ticks += int(((fraction or "") + "0000000")[:7])
    return (-ticks if sign else ticks) / 1e7


def _single(value):
    """The float32 a coordinate stands for (the take's type is System.Single), as a float; a
    value too large for it becomes infinite, which read_take refuses."""
    try:
        return struct.unpack("<f", struct.pack("<f", value))[0]
    except OverflowError:
        return float("inf")


def _state(text):
    word = re.sub(r"[\s_-]", "", text or "").lower()
    states = {"tracked": TRACKED, "inferred": INFERRED, "nottracked": NOT_TRACKED}
    if word not in states:
        raise ValueError("unknown tracking state %r" % (text,))
    return states[word]


def read_take(path):
    """(times in seconds from the first frame, positions [frame][joint] = [x, y, z] metres in
    camera space, states [frame][joint]) of a take; TakeError saying what is wrong."""
    try:
        with open(path, "rb") as stream:
            data = stream.read()
    except (IOError, OSError) as exc:
        raise TakeError("%s: cannot read the file: %s" % (path, exc.strerror or exc))
    declaration = _DECLARATION.search(data)
    if declaration:
        line = data.count(b"\n", 0, declaration.start()) + 1
        raise TakeError("%s:%d: the file declares a %s; takes never do, and it is refused so that "
                        "no entity is expanded" % (path, line, declaration.group(1).decode().upper()))
    try:
        root = ElementTree.fromstring(data)
    except ElementTree.ParseError as exc:
        raise TakeError("%s:%d: not well-formed XML: %s" % (path, exc.position[0], exc))
    if root.tag != "ArrayOfSkeletonFrameHistory":
        raise TakeError("%s: not a Kinect take: the root element is <%s>, not "
                        "<ArrayOfSkeletonFrameHistory>" % (path, root.tag))
    times, positions, states = [], [], []
    for number, frame in enumerate(root.findall("SkeletonFrameHistory"), 1):
        where = "%s: frame %d" % (path, number)
        try:
            times.append(parse_key_time(frame.findtext("KeyTime")))
        except ValueError as exc:
            raise TakeError("%s: bad KeyTime: %s" % (where, exc))
        found = {}
        for joint in frame.findall("Joints/SerializableJoint"):
            name = (joint.findtext("JointID") or "").strip()
            if name not in JOINT_NAMES:
                raise TakeError("%s: unknown joint %r" % (where, name))
            if name in found:
                raise TakeError("%s: joint %s appears twice" % (where, name))
            try:
                state = _state(joint.findtext("TrackingState"))
                xyz = [_single(float(joint.findtext("Position/" + axis))) for axis in "XYZ"]
            except (TypeError, ValueError) as exc:
                raise TakeError("%s, joint %s: %s" % (where, name, exc or "a coordinate is missing"))
            if any(v != v or v in (float("inf"), float("-inf")) for v in xyz):
                raise TakeError("%s, joint %s: a coordinate is not a finite number" % (where, name))
            found[name] = (xyz, state)
        missing = [n for n in JOINT_NAMES if n not in found]
        if missing:
            raise TakeError("%s: no %s" % (where, ", ".join(missing)))
        positions.append([found[n][0] for n in JOINT_NAMES])
        states.append([found[n][1] for n in JOINT_NAMES])
        if len(times) > 1 and times[-1] < times[-2]:
            raise TakeError("%s: KeyTime goes backwards" % where)
    if not times:
        raise TakeError("%s: the take has no frames" % path)
    return [t - times[0] for t in times], positions, states


# --------------------------------------------------------------------------- the key arrays


def fill_untracked(times, positions, states):
    """NotTracked joints (in place) interpolated in time between the nearest frames where they
    were seen, held at the ends; joints never seen stay as they are."""
    for joint in range(len(JOINT_NAMES)):
        seen = [f for f in range(len(times)) if states[f][joint] != NOT_TRACKED]
        if not seen or len(seen) == len(times):
            continue
        for f in range(len(times)):
            if states[f][joint] != NOT_TRACKED:
                continue
            after = next((s for s in seen if s > f), None)
            before = next((s for s in reversed(seen) if s < f), None)
            if before is None or after is None:
                positions[f][joint] = list(positions[after if before is None else before][joint])
                continue
            share = (times[f] - times[before]) / (times[after] - times[before]) if times[after] > times[before] else 0.0
            positions[f][joint] = [a + (b - a) * share for a, b in
                                   zip(positions[before][joint], positions[after][joint])]
    return positions


def percentile(values, share):
    """numpy's default (linear) percentile of a non-empty list."""
    ordered = sorted(values)
    position = (len(ordered) - 1) * share / 100.0
    low = int(position)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def floor_height(positions, states):
    """The floor's height (metres, camera space): the 5th percentile over frames of the lower
    Tracked foot; None when no foot is ever Tracked."""
    lowest = []
    for frame, frame_states in zip(positions, states):
        heights = [frame[j][1] for j in FEET if frame_states[j] == TRACKED]
        if heights:
            lowest.append(min(heights))
    return percentile(lowest, 5) if lowest else None


def sphere_keys(times, positions, states, fps):
    """{joint: {"translateX": [(frame, cm), ...], "translateY": ..., "translateZ": ...}}: every
    take frame keyed at its own time (frame 1 + seconds x fps), in character space."""
    positions = fill_untracked(times, [[list(p) for p in frame] for frame in positions], states)
    floor = floor_height(positions, states)
    if floor is None:   # feet never tracked: the lowest joint seen stands on the floor
        floor = min(p[1] for frame in positions for p in frame)
    frames = [1.0 + t * fps for t in times]
    keys = {}
    for j, name in enumerate(JOINT_NAMES):
        keys[name] = {
            "translateX": [(f, -p[j][0] * CM_PER_M) for f, p in zip(frames, positions)],
            "translateY": [(f, (p[j][1] - floor) * CM_PER_M) for f, p in zip(frames, positions)],
            "translateZ": [(f, -p[j][2] * CM_PER_M) for f, p in zip(frames, positions)],
        }
    return keys


def frame_rate(times):
    """The take's rate rounded to Maya's common rates (the median frame interval)."""
    steps = sorted(b - a for a, b in zip(times, times[1:]) if b > a)
    if not steps:
        return 30.0
    measured = 1.0 / steps[len(steps) // 2]
    return min((24.0, 25.0, 30.0, 48.0, 50.0, 60.0, 120.0), key=lambda r: abs(r - measured))


# --------------------------------------------------------------------------- Maya (not tested outside Maya)

MAYA_TIME_UNITS = {24.0: "film", 25.0: "pal", 30.0: "ntsc", 48.0: "show", 50.0: "palf",
                   60.0: "ntscf", 120.0: "120fps"}


def import_take(path):
    """Build the spheres of a take in the open scene and key them; returns the group's name."""
    import maya.api.OpenMaya as om
    import maya.api.OpenMayaAnim as oma
    from maya import cmds

    times, positions, states = read_take(path)
    fps = frame_rate(times)
    cmds.currentUnit(linear="centimeter", angle="degree", time=MAYA_TIME_UNITS[fps])
    keys = sphere_keys(times, positions, states, fps)
    name = re.sub(r"\W", "_", os.path.splitext(os.path.basename(path))[0]) or "take"
    group = cmds.group(empty=True, name=name)
    shader = cmds.shadingNode("lambert", asShader=True, name=name + "_blue")
    cmds.setAttr(shader + ".color", *SPHERE_COLOUR, type="double3")
    shading = cmds.sets(renderable=True, noSurfaceShader=True, empty=True, name=shader + "SG")
    cmds.connectAttr(shader + ".outColor", shading + ".surfaceShader")
    unit = om.MTime.uiUnit()
    for joint, curves in keys.items():
        sphere = cmds.polySphere(radius=SPHERE_RADIUS_CM, name=joint)[0]
        cmds.parent(sphere, group)
        cmds.sets(sphere, edit=True, forceElement=shading)
        node = om.MSelectionList().add(sphere).getDependNode(0)
        for attribute, pairs in curves.items():
            plug = om.MFnDependencyNode(node).findPlug(attribute, False)
            curve = oma.MFnAnimCurve()
            curve.create(plug, oma.MFnAnimCurve.kAnimCurveTL)
            curve.addKeys([om.MTime(f, unit) for f, _ in pairs], [v for _, v in pairs],
                          oma.MFnAnimCurve.kTangentLinear, oma.MFnAnimCurve.kTangentLinear)
    first, last = keys[JOINT_NAMES[0]]["translateX"][0][0], keys[JOINT_NAMES[0]]["translateX"][-1][0]
    cmds.playbackOptions(minTime=first, maxTime=last, animationStartTime=first, animationEndTime=last)
    return group


def show_window():
    """The KinectXMLToMaya window: a file field, Browse (XML files only) and Import."""
    from maya import cmds

    title = "KinectXMLToMaya"
    if cmds.window(title, exists=True):
        cmds.deleteUI(title)
    window = cmds.window(title, title="Kinect XML to Maya", widthHeight=(460, 90))
    cmds.columnLayout(adjustableColumn=True, rowSpacing=6)

    def browse(*_):
        chosen = cmds.fileDialog2(fileMode=1, fileFilter="Kinect takes (*.xml)", caption="Choose a take")
        if chosen:
            cmds.textFieldButtonGrp(field, edit=True, text=chosen[0])

    def run(*_):
        path = cmds.textFieldButtonGrp(field, query=True, text=True)
        try:
            group = import_take(path)
        except TakeError as exc:
            cmds.confirmDialog(title="Cannot import the take", message=str(exc), button=["OK"])
            return
        cmds.select(group)

    field = cmds.textFieldButtonGrp(label="Take", buttonLabel="Browse", buttonCommand=browse,
                                    adjustableColumn=2)
    cmds.button(label="Import", command=run)
    cmds.showWindow(window)


def main(argv):
    """mayapy kinect_xml_to_maya.py TAKE.xml [OUT.ma]"""
    if len(argv) not in (2, 3):
        sys.stderr.write("usage: mayapy kinect_xml_to_maya.py TAKE.xml [OUT.ma]\n")
        return 2
    import maya.standalone
    maya.standalone.initialize(name="python")
    from maya import cmds
    take = argv[1]
    out = argv[2] if len(argv) == 3 else os.path.splitext(take)[0] + "_spheres.ma"
    try:
        import_take(take)
    except TakeError as exc:
        sys.stderr.write(str(exc) + "\n")
        return 2
    cmds.file(rename=out)
    cmds.file(save=True, type="mayaAscii")
    print("wrote " + out)
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1:
        sys.exit(main(sys.argv))
    show_window()
