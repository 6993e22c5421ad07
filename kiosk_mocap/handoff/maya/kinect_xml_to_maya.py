"""KinectXMLToMaya for kiosk-mocap takes: import a take (thesis XML) into Maya as a keyed joint
skeleton with HumanIK names (the default) or as the thesis's blue spheres, one per Kinect
joint, keyed at every frame.

Run it from Maya's Script Editor (Python tab: File > Source Script, or paste it): a window asks
for the take (Browse shows XML files only) and how to bring it in, and Import does it. Or
without the interface:

    mayapy kinect_xml_to_maya.py [--spheres] TAKE.xml [OUT.ma]

which imports the take into an empty scene and saves it (default: TAKE_skeleton.ma or
TAKE_spheres.ma beside it).

The skeleton is the one `kiosk-mocap convert TAKE.xml -o TAKE.bvh` writes with its default
humanik profile, solved the same way here in plain Python: the same joints and names (Hips,
Spine, ..., LeftArm, LeftForeArm, ...), the same T-pose rest offsets (each joint's translate;
jointOrient and rotations zero at rest, so characterising it for HumanIK finds the T-pose),
the same rotations (rotate order yxz, Maya's name for the BVH's Zrotation Xrotation
Yrotation) and root positions at the same output frames (the take resampled to the common
frame rate nearest its own), in centimetres, Y up, the performer facing +Z. Keys start at
frame 1; the scene's time unit is set to that rate and the playback range to the take.

It needs only Maya's own Python and the standard library. The take is read with the standard
library's XML parser after refusing any DOCTYPE or entity declaration, so a hostile file can
neither expand entities nor reach the network; a bad file is reported in a dialog (or on
stderr under mayapy) with the line and what is wrong. Every curve is keyed whole, in one call
(OpenMayaAnim's MFnAnimCurve.addKeys), not one setKeyframe a frame. A take's gravity vector,
from its JSON sidecar (TAKE.json) when there is one, levels a tilted sensor's take as
kiosk-mocap convert does.

The spheres are in the same character space (floor at 0, cm), keyed at each take frame's own
time; NotTracked joints are filled from their neighbours in time, held at the ends.

Everything above the line "Maya" below is plain Python, tested by kiosk-mocap's test suite
against its own reader and BVH converter; the functions below it call maya.cmds and OpenMaya
and are not tested outside Maya. It is one file so that Maya can source it as it is.
"""

import bisect
import json
import math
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
J = dict((name, index) for index, name in enumerate(JOINT_NAMES))
JOINT_COUNT = len(JOINT_NAMES)
PARENTS = (-1, 0, 1, 2, 2, 4, 5, 6, 2, 8, 9, 10, 0, 12, 13, 14, 0, 16, 17, 18)
MIRROR = tuple(J[n.replace("Left", "\0").replace("Right", "Left").replace("\0", "Right")]
               for n in JOINT_NAMES)
NOT_TRACKED, INFERRED, TRACKED = 0, 1, 2
FEET = (J["FootLeft"], J["FootRight"])
CM_PER_M = 100.0
SPHERE_RADIUS_CM = 3.0
SPHERE_COLOUR = (0.1, 0.25, 1.0)
_DECLARATION = re.compile(rb"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)
_TIMESPAN = re.compile(r"\s*(-)?(?:(\d+)\.)?(\d{1,2}):(\d{1,2}):(\d{1,2})(?:\.(\d+))?\s*$")

# The rig (kiosk-mocap's motion/solve.py): the 20 Kinect joints, then a neck and two clavicles
# at ShoulderCenter and a lower back at HipCenter; head, shoulders and spine hang from those.
NECK, CLAVICLE_LEFT, CLAVICLE_RIGHT, LOWER_BACK = 20, 21, 22, 23
RIG_PARENTS = list(PARENTS) + [J["ShoulderCenter"]] * 3 + [J["HipCenter"]]
RIG_PARENTS[J["Head"]], RIG_PARENTS[J["ShoulderLeft"]] = NECK, CLAVICLE_LEFT
RIG_PARENTS[J["ShoulderRight"]], RIG_PARENTS[J["Spine"]] = CLAVICLE_RIGHT, LOWER_BACK
RIG_PARENTS = tuple(RIG_PARENTS)
# The humanik profile's names (formats/bvh_write.py), by rig node.
HUMANIK_NAMES = (
    "Hips", "Spine", "Spine1", "Head",
    "LeftArm", "LeftForeArm", "LeftHand", "LeftFingerBase",
    "RightArm", "RightForeArm", "RightHand", "RightFingerBase",
    "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase",
    "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase",
    "Neck", "LeftShoulder", "RightShoulder", "LowerBack",
)
ROTATION_ORDER = "ZXY"            # the BVH's channels: R = Rz Rx Ry
MAYA_ROTATE_ORDER = 4             # Maya's rotateOrder "yxz": Y applied first, as R = Rz Rx Ry
FIRST_FRAME = 1                   # Maya's default start frame
X_AXIS, Y_AXIS, Z_AXIS = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
NEGATIVE_X, NEGATIVE_Y = (-1.0, 0.0, 0.0), (0.0, -1.0, 0.0)
# Single bones' directions in the T-pose (character space: Y up, facing +Z, left +X); the
# pelvis and shoulder triangles are measured per take.
TPOSE_DIRECTIONS = {
    J["ShoulderCenter"]: Y_AXIS,
    J["ElbowLeft"]: X_AXIS, J["WristLeft"]: X_AXIS, J["HandLeft"]: X_AXIS,
    J["ElbowRight"]: NEGATIVE_X, J["WristRight"]: NEGATIVE_X, J["HandRight"]: NEGATIVE_X,
    J["KneeLeft"]: NEGATIVE_Y, J["AnkleLeft"]: NEGATIVE_Y, J["FootLeft"]: Z_AXIS,
    J["KneeRight"]: NEGATIVE_Y, J["AnkleRight"]: NEGATIVE_Y, J["FootRight"]: Z_AXIS,
}
# Limbs: (root, middle, end, tip, the torso joint they hang from, T-pose hinge axis, is a leg).
LIMBS = (
    (J["ShoulderLeft"], J["ElbowLeft"], J["WristLeft"], J["HandLeft"], J["ShoulderCenter"], NEGATIVE_Y, False),
    (J["ShoulderRight"], J["ElbowRight"], J["WristRight"], J["HandRight"], J["ShoulderCenter"], Y_AXIS, False),
    (J["HipLeft"], J["KneeLeft"], J["AnkleLeft"], J["FootLeft"], J["HipCenter"], X_AXIS, True),
    (J["HipRight"], J["KneeRight"], J["AnkleRight"], J["FootRight"], J["HipCenter"], X_AXIS, True),
)
KNEE_DEFAULT_WEIGHT = 0.25
ELBOW_DEFAULT_WEIGHT = 1e-3
ELBOW_HINGE_TIME = 0.25           # seconds
# Rates convert chooses from, and those Maya has a time unit for (currentUnit -time).
COMMON_RATES = (12, 15, 24, 25, 30, 48, 50, 60, 72, 90, 100, 120, 144, 180, 200, 240, 250, 300,
                360, 480, 500, 960, 1000)
MAYA_TIME_UNITS = {15: "game", 24: "film", 25: "pal", 30: "ntsc", 48: "show", 50: "palf", 60: "ntscf"}
MAYA_TIME_UNITS.update((rate, "%dfps" % rate) for rate in (12, 100, 120, 200, 240, 250, 300, 500))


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


def read_gravity(path):
    """The gravity vector (camera space) from the take's sidecar TAKE.json, or None when it has
    no sidecar or the sidecar does not know it; TakeError for a sidecar that is not JSON."""
    sidecar = os.path.splitext(path)[0] + ".json"
    if not os.path.exists(sidecar):
        return None
    try:
        with open(sidecar, "rb") as stream:
            gravity = json.loads(stream.read().decode("utf-8")).get("gravity")
    except (IOError, OSError, ValueError, AttributeError) as exc:
        raise TakeError("%s: the take's sidecar cannot be read: %s" % (sidecar, exc))
    if gravity is None:
        return None
    try:
        gravity = [float(v) for v in gravity]
    except (TypeError, ValueError):
        gravity = []
    if len(gravity) != 3 or not all(math.isfinite(v) for v in gravity) or not any(gravity):
        raise TakeError("%s: the gravity vector is not three finite numbers" % sidecar)
    return gravity


def check_take(times, states):
    """What a fixed skeleton needs of a take: some joint seen, every joint seen at least once."""
    seen = [any(frame[j] != NOT_TRACKED for frame in states) for j in range(JOINT_COUNT)]
    if not any(seen):
        raise TakeError("no joint is tracked in any frame: there is no motion")
    if not all(seen):
        raise TakeError("these joints are never tracked in the take: %s (a joint skeleton needs "
                        "every joint seen at least once; import it as spheres instead)"
                        % ", ".join(n for n, s in zip(JOINT_NAMES, seen) if not s))


# --------------------------------------------------------------------------- vectors and rotations
# Vectors are 3-lists, matrices lists of rows acting on column vectors (v' = R v), quaternions
# (w, x, y, z): kiosk-mocap's motion/rotations.py without numpy.


def _add(a, b):
    return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]


def _sub(a, b):
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def _scaled(v, s):
    return [v[0] * s, v[1] * s, v[2] * s]


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _length(v):
    return math.sqrt(_dot(v, v))


def _normalized(v, eps=1e-12):
    return _scaled(v, 1.0 / max(_length(v), eps))


def _mat_mul(a, b):
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = b
    return [[x * b00 + y * b10 + z * b20, x * b01 + y * b11 + z * b21, x * b02 + y * b12 + z * b22]
            for x, y, z in a]


def _transposed(m):
    return [[m[0][i], m[1][i], m[2][i]] for i in range(3)]


def _apply(m, v):
    return [_dot(m[0], v), _dot(m[1], v), _dot(m[2], v)]


def _apply_transposed(m, v):
    """m^T v: a vector given in the world expressed in the frame m."""
    return [m[0][i] * v[0] + m[1][i] * v[1] + m[2][i] * v[2] for i in range(3)]


def frame_from(primary, secondary):
    """The orthonormal frame whose first column is along `primary` and whose second lies in the
    plane of both, on the side of `secondary`."""
    e1 = _normalized(primary)
    e2 = _normalized(_sub(secondary, _scaled(e1, _dot(secondary, e1))))
    e3 = _cross(e1, e2)
    return [[e1[i], e2[i], e3[i]] for i in range(3)]


def shortest_arc(u, v):
    """The smallest rotation turning direction u onto direction v: I + K + K^2 / (1 + cos)."""
    u, v = _normalized(u), _normalized(v)
    x, y, z = _cross(u, v)
    k = [[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]]
    k2 = _mat_mul(k, k)
    share = 1.0 / max(1.0 + _dot(u, v), 1e-12)
    return [[(1.0 if i == j else 0.0) + k[i][j] + k2[i][j] * share for j in range(3)] for i in range(3)]


def matrix_to_quat(m):
    """A unit quaternion of a rotation matrix, w >= 0 (sizes from the diagonal, signs from the
    off-diagonal differences)."""
    m00, m11, m22 = m[0][0], m[1][1], m[2][2]
    q = [0.5 * math.sqrt(max(value, 0.0)) for value in
         (1.0 + m00 + m11 + m22, 1.0 + m00 - m11 - m22, 1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22)]
    q[1] = math.copysign(q[1], m[2][1] - m[1][2])
    q[2] = math.copysign(q[2], m[0][2] - m[2][0])
    q[3] = math.copysign(q[3], m[1][0] - m[0][1])
    size = max(math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]), 1e-12)
    return [c / size for c in q]


def quat_to_matrix(q):
    w, x, y, z = q
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]


def slerp(q0, q1, t):
    """Spherical interpolation the short way round."""
    dot = q0[0] * q1[0] + q0[1] * q1[1] + q0[2] * q1[2] + q0[3] * q1[3]
    if dot < 0.0:
        q1, dot = [-c for c in q1], -dot
    angle = math.acos(min(max(dot, -1.0), 1.0))
    sin = math.sin(angle)
    if sin < 1e-6:
        w0, w1 = 1.0 - t, t
    else:
        w0, w1 = math.sin((1.0 - t) * angle) / sin, math.sin(t * angle) / sin
    q = [w0 * a + w1 * b for a, b in zip(q0, q1)]
    size = max(math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]), 1e-12)
    return [c / size for c in q]


def matrix_to_euler(m):
    """Degrees (z, x, y) with R = Rz Rx Ry, the middle angle in [-90, 90]; near gimbal lock the
    shared degree of freedom goes on the first angle."""
    middle = math.asin(min(max(m[2][1], -1.0), 1.0))
    if abs(m[2][1]) > 1.0 - 1e-9:
        first, last = math.atan2(m[1][0], m[0][0]), 0.0
    else:
        first, last = math.atan2(-m[0][1], m[1][1]), math.atan2(-m[2][0], m[2][2])
    return [math.degrees(first), math.degrees(middle), math.degrees(last)]


def euler_to_matrix(angles):
    """R = Rz Rx Ry from degrees (z, x, y)."""
    cz, sz = math.cos(math.radians(angles[0])), math.sin(math.radians(angles[0]))
    cx, sx = math.cos(math.radians(angles[1])), math.sin(math.radians(angles[1]))
    cy, sy = math.cos(math.radians(angles[2])), math.sin(math.radians(angles[2]))
    rz = [[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]]
    rx = [[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]]
    ry = [[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]]
    return _mat_mul(_mat_mul(rz, rx), ry)


def _angular_distance(a, b):
    x = (a[0] - b[0] + 180.0) % 360.0 - 180.0
    y = (a[1] - b[1] + 180.0) % 360.0 - 180.0
    z = (a[2] - b[2] + 180.0) % 360.0 - 180.0
    return x * x + y * y + z * z


def continuous_euler(curve):
    """One joint's angles per frame made continuous: the other Euler solution of a rotation,
    (a + 180, 180 - b, c + 180), where it stays nearer the frame before, then 360-degree wraps
    removed (numpy's unwrap with period 360)."""
    if not curve:
        return []
    chosen, alternative = [], False
    for index, angles in enumerate(curve):
        if index:
            before = curve[index - 1]
            other = [before[0] + 180.0, 180.0 - before[1], before[2] + 180.0]
            if _angular_distance(angles, other) < _angular_distance(angles, before):
                alternative = not alternative
        chosen.append([angles[0] + 180.0, 180.0 - angles[1], angles[2] + 180.0] if alternative
                      else list(angles))
    out, correction = [chosen[0]], [0.0, 0.0, 0.0]
    for before, angles in zip(chosen, chosen[1:]):
        for axis in range(3):
            step = angles[axis] - before[axis]
            wrapped = (step + 180.0) % 360.0 - 180.0
            if wrapped == -180.0 and step > 0:
                wrapped = 180.0
            if abs(step) >= 180.0:
                correction[axis] += wrapped - step
        out.append([a + c for a, c in zip(angles, correction)])
    return out


# --------------------------------------------------------------------------- the fixed skeleton
# kiosk-mocap's motion/rest_pose.py, motion/space.py and motion/timing.py without numpy.


def fill_untracked(times, positions, states):
    """NotTracked joints (in place) interpolated in time between the nearest frames where they
    were seen, held at the ends; joints never seen stay as they are."""
    for joint in range(JOINT_COUNT):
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


def median(values):
    ordered = sorted(values)
    middle = len(ordered) // 2
    return ordered[middle] if len(ordered) % 2 else (ordered[middle - 1] + ordered[middle]) / 2.0


def _usable(states, joints):
    """Frames where all `joints` were Tracked; if there are none, where all were seen."""
    tracked = [f for f, s in enumerate(states) if all(s[j] == TRACKED for j in joints)]
    return tracked or [f for f, s in enumerate(states) if all(s[j] != NOT_TRACKED for j in joints)]


def pelvis_frame(p):
    """Hip line (right to left) first, from between the hips up to HipCenter second."""
    left, right, centre = p[J["HipLeft"]], p[J["HipRight"]], p[J["HipCenter"]]
    up = _sub(centre, _scaled(_add(left, right), 0.5))
    return frame_from(_sub(left, right), _add(up, _scaled(_sub(p[J["Spine"]], centre), 1e-4)))


def shoulder_frame(p):
    """Shoulder line (right to left) first, the neck (to the head) second."""
    return frame_from(_sub(p[J["ShoulderLeft"]], p[J["ShoulderRight"]]),
                      _sub(p[J["Head"]], p[J["ShoulderCenter"]]))


TRIANGLES = ((pelvis_frame, J["HipCenter"], (J["Spine"], J["HipLeft"], J["HipRight"])),
             (shoulder_frame, J["ShoulderCenter"], (J["Head"], J["ShoulderLeft"], J["ShoulderRight"])))


def rest_offsets(positions, states):
    """(20 joints) T-pose offsets from each joint's parent (the take's units), as kiosk-mocap
    convert fixes them: each bone the median of its lengths over the frames where both ends
    were Tracked, left and right pooled; the pelvis and shoulder triangles their median shape,
    made symmetric; every other bone along its T-pose direction."""
    lengths = [0.0] * JOINT_COUNT
    for child in range(1, JOINT_COUNT):
        pooled = []
        for joint in sorted({child, MIRROR[child]}):
            parent = PARENTS[joint]
            pooled += [_length(_sub(positions[f][joint], positions[f][parent]))
                       for f in _usable(states, (parent, joint))]
        if not pooled:
            raise TakeError("the bone %s-%s is never seen in this take"
                            % (JOINT_NAMES[PARENTS[child]], JOINT_NAMES[child]))
        lengths[child] = median(pooled)
    offsets = [[0.0, 0.0, 0.0] for _ in range(JOINT_COUNT)]
    for joint, direction in TPOSE_DIRECTIONS.items():
        offsets[joint] = _scaled(direction, lengths[joint])
    for frame_of, centre, children in TRIANGLES:
        use = _usable(states, (centre,) + children)
        if not use:
            raise TakeError("the joints around %s are never seen together" % JOINT_NAMES[centre])
        shapes = []
        for f in use:
            frame = frame_of(positions[f])
            shapes.append([_apply_transposed(frame, _sub(positions[f][c], positions[f][centre]))
                           for c in children])
        mid, left, right = [[median([s[k][i] for s in shapes]) for i in range(3)] for k in range(3)]
        left = [(left[0] - right[0]) / 2, (left[1] + right[1]) / 2, (left[2] + right[2]) / 2]
        for child, vector in zip(children, ([0.0, mid[1], mid[2]], left, [-left[0], left[1], left[2]])):
            offsets[child] = _scaled(_normalized(vector), lengths[child])
    return offsets


def character_rotation(gravity):
    """The matrix taking camera space into character space: levelled by `gravity` (None: the
    sensor was level), then turned 180 degrees about Y."""
    level = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    if gravity is not None:
        down = _normalized(gravity)
        if down[1] > 0.999999:
            raise TakeError("the gravity vector points up: the sensor would be upside down")
        level = shortest_arc(down, [0.0, -1.0, 0.0])
    return [[-v for v in level[0]], list(level[1]), [-v for v in level[2]]]


def floor_height(levelled, states, offsets=None):
    """The floor's height (levelled, the take's units): the 5th percentile over frames of the
    lower Tracked foot. With feet never tracked: the T-pose's feet (`offsets`) stand on it
    under the median hip height (as convert), or without offsets the lowest joint seen does."""
    lowest = []
    for frame, frame_states in zip(levelled, states):
        heights = [frame[j][1] for j in FEET if frame_states[j] == TRACKED]
        if heights:
            lowest.append(min(heights))
    if lowest:
        return percentile(lowest, 5)
    if offsets is None:
        return min(p[1] for frame in levelled for p in frame)
    heights = [0.0] * JOINT_COUNT
    for joint in range(1, JOINT_COUNT):
        heights[joint] = heights[PARENTS[joint]] + offsets[joint][1]
    return median([frame[0][1] for frame in levelled]) + min(heights[j] for j in FEET)


def frame_rate(times):
    """The output rate, as convert chooses it: the common rate nearest (by ratio) to the one the
    median positive frame interval gives; 30 for a single frame."""
    steps = [b - a for a, b in zip(times, times[1:]) if b > a]
    if not steps:
        return 30
    measured = 1.0 / median(steps)
    return min(COMMON_RATES, key=lambda rate: abs(math.log(rate / measured)))


def maya_time_unit(fps):
    if fps not in MAYA_TIME_UNITS:
        raise TakeError("Maya has no time unit for %s frames per second" % fps)
    return MAYA_TIME_UNITS[fps]


def output_brackets(times, fps):
    """Per output frame (k / fps from the take's start, spanning it), the take frame at or
    before it and how far it lies towards the next."""
    count = int(math.floor((times[-1] - times[0]) * fps + 0.01)) + 1
    out = []
    for k in range(count):
        instant = times[0] + k / float(fps)
        if len(times) == 1:
            out.append((0, 0, 0.0))
            continue
        before = min(max(bisect.bisect_right(times, instant) - 1, 0), len(times) - 2)
        span = times[before + 1] - times[before]
        fraction = min(max((instant - times[before]) / (span if span > 0 else 1.0), 0.0), 1.0)
        out.append((before, before + 1, fraction))
    return out


# --------------------------------------------------------------------------- joint rotations
# kiosk-mocap's motion/solve.py without numpy: each joint's rotation turns its bone(s) from the
# T-pose onto the measured ones, the twist about a bone coming from its neighbours (see there).


def _rest_frames(offsets):
    rest = [[0.0, 0.0, 0.0] for _ in range(JOINT_COUNT)]
    for joint in range(1, JOINT_COUNT):
        rest[joint] = _add(rest[PARENTS[joint]], offsets[joint])
    return _transposed(pelvis_frame(rest)), _transposed(shoulder_frame(rest))


def _base_frames(p, rest_frames):
    """The pelvis's and the chest's rotations from the T-pose in frame p."""
    return {J["HipCenter"]: _mat_mul(pelvis_frame(p), rest_frames[0]),
            J["ShoulderCenter"]: _mat_mul(shoulder_frame(p), rest_frames[1])}


def hinge_references(positions, offsets):
    """Per frame, each limb's evidence for its hinge axis, in the frame of the torso joint it
    hangs from: knees lean on the axis a twist-free swing gives, elbows on clearly bent frames."""
    rest_frames = _rest_frames(offsets)
    out = []
    for p in positions:
        bases = _base_frames(p, rest_frames)
        refs = []
        for root, middle, end, _, base, hinge, is_leg in LIMBS:
            upper = _apply_transposed(bases[base], _sub(p[middle], p[root]))
            lower = _apply_transposed(bases[base], _sub(p[end], p[middle]))
            default = _apply(shortest_arc(offsets[middle], upper), hinge)
            measured = _cross(_normalized(upper), _normalized(lower))
            if is_leg:
                agreement = max(_dot(measured, default), 0.0)
                refs.append(_add(_scaled(_normalized(measured), agreement),
                                 _scaled(default, KNEE_DEFAULT_WEIGHT)))
            else:
                refs.append(_add(_scaled(measured, _dot(measured, measured)),
                                 _scaled(default, ELBOW_DEFAULT_WEIGHT)))
        out.append(refs)
    return out


def smooth_hinges(refs, times):
    """Each elbow's hinge evidence spread over the frames around it (a two-sided exponential
    window of ELBOW_HINGE_TIME, cut at eight time constants); knees as they are."""
    if len(refs) < 2:
        return refs
    step = median([b - a for a, b in zip(times, times[1:])])
    if step <= 0:
        return refs
    reach = max(1, int(math.ceil(8 * ELBOW_HINGE_TIME / step)))
    window = [math.exp(-abs(k) * step / ELBOW_HINGE_TIME) for k in range(reach + 1)]
    out = [[list(limb) for limb in frame] for frame in refs]
    for limb, (_, _, _, _, _, _, is_leg) in enumerate(LIMBS):
        if is_leg:
            continue
        for f in range(len(refs)):
            x = y = z = 0.0
            for g in range(max(0, f - reach), min(len(refs), f + reach + 1)):
                weight, ref = window[abs(f - g)], refs[g][limb]
                x, y, z = x + ref[0] * weight, y + ref[1] * weight, z + ref[2] * weight
            out[f][limb] = [x, y, z]
    return out


def global_rotations(p, offsets, hinges, rest_frames):
    """The rotation from the T-pose of every rig node (24) for one frame's positions p."""
    g = [None] * len(RIG_PARENTS)
    bases = _base_frames(p, rest_frames)
    hips, spine, chest = J["HipCenter"], J["Spine"], J["ShoulderCenter"]
    g[hips] = bases[hips]
    g[LOWER_BACK] = _mat_mul(bases[hips], shortest_arc(
        offsets[spine], _apply_transposed(bases[hips], _sub(p[spine], p[hips]))))
    shoulder_line = _normalized(_sub(p[J["ShoulderLeft"]], p[J["ShoulderRight"]]))
    twist = _add(shoulder_line, _scaled([row[0] for row in bases[hips]], 0.05))
    g[spine] = _mat_mul(frame_from(_sub(p[chest], p[spine]), twist),
                        _transposed(frame_from(offsets[chest], X_AXIS)))
    g[chest] = bases[chest]
    for node, joint in ((NECK, J["Head"]), (CLAVICLE_LEFT, J["ShoulderLeft"]),
                        (CLAVICLE_RIGHT, J["ShoulderRight"])):
        bone = _apply_transposed(bases[chest], _sub(p[joint], p[chest]))
        g[node] = _mat_mul(bases[chest], shortest_arc(offsets[joint], bone))
    g[J["Head"]] = g[NECK]
    for limb, (root, middle, end, tip, base, rest_hinge, _) in enumerate(LIMBS):
        hinge = _apply(bases[base], hinges[limb])
        g[root] = _mat_mul(frame_from(_sub(p[middle], p[root]), hinge),
                           _transposed(frame_from(offsets[middle], rest_hinge)))
        g[middle] = _mat_mul(frame_from(_sub(p[end], p[middle]), hinge),
                             _transposed(frame_from(offsets[end], rest_hinge)))
        tip_bone = _apply_transposed(g[middle], _sub(p[tip], p[end]))
        g[end] = g[tip] = _mat_mul(g[middle], shortest_arc(offsets[tip], tip_bone))
    return g


def local_rotations(g):
    """Each rig node's rotation relative to its parent (the root's is its own)."""
    return [g[node] if parent < 0 else _mat_mul(_transposed(g[parent]), g[node])
            for node, parent in enumerate(RIG_PARENTS)]


def rig_order():
    """The rig's nodes depth-first from the root, children in index order: the BVH's order."""
    order = []

    def visit(node):
        order.append(node)
        for child, parent in enumerate(RIG_PARENTS):
            if parent == node:
                visit(child)

    visit(0)
    return order


# --------------------------------------------------------------------------- the key arrays


def skeleton_keys(times, positions, states, gravity=None):
    """The joint skeleton of a take, as kiosk-mocap convert's humanik BVH has it:

    {"fps": output rate, "frames": [1, 2, ...], "joints": [(name, parent index or -1, rest
    offset cm), ...] parents first, "curves": [(joint index, "translateX" | "rotateX" | ...,
    [value per frame]), ...]}: the root's translation (cm) and every joint's rotation (degrees,
    rotate order yxz) at every output frame."""
    check_take(times, states)
    positions = fill_untracked(times, [[list(p) for p in frame] for frame in positions], states)
    offsets = rest_offsets(positions, states)
    rotation = character_rotation(gravity)
    levelled = [[_apply(rotation, p) for p in frame] for frame in positions]
    floor = floor_height(levelled, states, offsets)
    fps = frame_rate(times)
    hinges = smooth_hinges(hinge_references(positions, offsets), times)

    # Solved in character space in centimetres, as convert solves its cm BVH.
    offsets_cm = [_scaled(v, CM_PER_M) for v in offsets]
    rest_frames = _rest_frames(offsets_cm)
    roots, quats = [], []
    for frame, frame_hinges in zip(levelled, hinges):
        character = [[p[0] * CM_PER_M, (p[1] - floor) * CM_PER_M, p[2] * CM_PER_M] for p in frame]
        roots.append(character[0])
        quats.append([matrix_to_quat(m) for m in
                      local_rotations(global_rotations(character, offsets_cm, frame_hinges, rest_frames))])
    root_keys, euler = [], []
    for before, after, share in output_brackets(times, fps):
        root_keys.append([a + (b - a) * share for a, b in zip(roots[before], roots[after])])
        euler.append([matrix_to_euler(quat_to_matrix(slerp(q0, q1, share)))
                      for q0, q1 in zip(quats[before], quats[after])])
    order = rig_order()
    euler_curves = [continuous_euler([frame[node] for frame in euler]) for node in order]
    joints = [(HUMANIK_NAMES[node], order.index(RIG_PARENTS[node]) if RIG_PARENTS[node] >= 0 else -1,
               offsets_cm[node] if node < JOINT_COUNT else [0.0, 0.0, 0.0]) for node in order]
    curves = [(0, "translate" + axis, [p[column] for p in root_keys]) for column, axis in enumerate("XYZ")]
    for index, curve in enumerate(euler_curves):
        for column, axis in enumerate(ROTATION_ORDER):
            curves.append((index, "rotate" + axis, [angles[column] for angles in curve]))
    return {"fps": fps, "frames": list(range(FIRST_FRAME, FIRST_FRAME + len(root_keys))),
            "joints": joints, "curves": curves}


def sphere_keys(times, positions, states, fps, gravity=None):
    """{joint: {"translateX": [(frame, cm), ...], "translateY": ..., "translateZ": ...}}: every
    take frame keyed at its own time (frame 1 + seconds x fps), in character space."""
    positions = fill_untracked(times, [[list(p) for p in frame] for frame in positions], states)
    rotation = character_rotation(gravity)
    levelled = [[_apply(rotation, p) for p in frame] for frame in positions]
    floor = floor_height(levelled, states)
    frames = [FIRST_FRAME + t * fps for t in times]
    keys = {}
    for j, name in enumerate(JOINT_NAMES):
        keys[name] = {
            "translateX": [(f, p[j][0] * CM_PER_M) for f, p in zip(frames, levelled)],
            "translateY": [(f, (p[j][1] - floor) * CM_PER_M) for f, p in zip(frames, levelled)],
            "translateZ": [(f, p[j][2] * CM_PER_M) for f, p in zip(frames, levelled)],
        }
    return keys


# --------------------------------------------------------------------------- Maya (not tested outside Maya)

MODES = ("skeleton", "spheres")
NOT_IN_MAYA = ("this script runs in Maya: source it from Maya's Script Editor, or run it with "
               "Maya's own Python (mayapy kinect_xml_to_maya.py TAKE.xml)\n")


def _scene_name(path):
    return re.sub(r"\W", "_", os.path.splitext(os.path.basename(path))[0]) or "take"


def _set_time(fps, first, last):
    from maya import cmds
    cmds.currentUnit(linear="centimeter", angle="degree", time=maya_time_unit(fps))
    cmds.playbackOptions(minTime=first, maxTime=last, animationStartTime=first, animationEndTime=last)


def _key(node, attribute, frames, values, angular):
    """One whole curve on node.attribute: every key in one addKeys call. The API takes values
    in Maya's internal units: centimetres and radians."""
    import maya.api.OpenMaya as om
    import maya.api.OpenMayaAnim as oma
    plug = om.MFnDependencyNode(node).findPlug(attribute, False)
    curve = oma.MFnAnimCurve()
    curve.create(plug, oma.MFnAnimCurve.kAnimCurveTA if angular else oma.MFnAnimCurve.kAnimCurveTL)
    unit = om.MTime.uiUnit()
    curve.addKeys([om.MTime(f, unit) for f in frames],
                  [math.radians(v) for v in values] if angular else list(values),
                  oma.MFnAnimCurve.kTangentLinear, oma.MFnAnimCurve.kTangentLinear)


def import_skeleton(path):
    """Build the take's keyed HumanIK joint skeleton under a group named after the file."""
    import maya.api.OpenMaya as om
    from maya import cmds
    times, positions, states = read_take(path)
    skeleton = skeleton_keys(times, positions, states, read_gravity(path))
    _set_time(skeleton["fps"], skeleton["frames"][0], skeleton["frames"][-1])
    group = cmds.group(empty=True, name=_scene_name(path))
    dag = om.MFnDagNode()
    nodes = []
    for name, parent, offset in skeleton["joints"]:
        node = dag.create("joint", name, nodes[parent] if parent >= 0 else
                          om.MSelectionList().add(group).getDependNode(0))
        joint = om.MFnDependencyNode(node)
        for axis, value in zip("XYZ", offset):
            joint.findPlug("translate" + axis, False).setDouble(value)
        joint.findPlug("rotateOrder", False).setInt(MAYA_ROTATE_ORDER)
        nodes.append(node)
    for index, attribute, values in skeleton["curves"]:
        _key(nodes[index], attribute, skeleton["frames"], values, attribute.startswith("rotate"))
    return group


def import_spheres(path):
    """Build the take's blue spheres in the open scene and key them; returns the group's name."""
    import maya.api.OpenMaya as om
    from maya import cmds
    times, positions, states = read_take(path)
    fps = frame_rate(times)
    keys = sphere_keys(times, positions, states, fps, read_gravity(path))
    _set_time(fps, FIRST_FRAME, keys[JOINT_NAMES[0]]["translateX"][-1][0])
    name = _scene_name(path)
    group = cmds.group(empty=True, name=name)
    shader = cmds.shadingNode("lambert", asShader=True, name=name + "_blue")
    cmds.setAttr(shader + ".color", *SPHERE_COLOUR, type="double3")
    shading = cmds.sets(renderable=True, noSurfaceShader=True, empty=True, name=shader + "SG")
    cmds.connectAttr(shader + ".outColor", shading + ".surfaceShader")
    for joint, curves in keys.items():
        sphere = cmds.parent(cmds.polySphere(radius=SPHERE_RADIUS_CM, name=joint)[0], group)[0]
        cmds.sets(sphere, edit=True, forceElement=shading)
        node = om.MSelectionList().add(group + "|" + sphere).getDependNode(0)
        for attribute, pairs in curves.items():
            _key(node, attribute, [f for f, _ in pairs], [v for _, v in pairs], angular=False)
    return group


def import_take(path, mode="skeleton"):
    """Import a take as a keyed joint skeleton or as spheres; returns the group's name."""
    if mode not in MODES:
        raise ValueError("mode must be one of %s" % ", ".join(MODES))
    return import_skeleton(path) if mode == "skeleton" else import_spheres(path)


def show_window():
    """The KinectXMLToMaya window: a file field, Browse (XML files only), the mode and Import."""
    from maya import cmds

    title = "KinectXMLToMaya"
    if cmds.window(title, exists=True):
        cmds.deleteUI(title)
    window = cmds.window(title, title="Kinect XML to Maya", widthHeight=(480, 120))
    cmds.columnLayout(adjustableColumn=True, rowSpacing=6)

    def browse(*_):
        chosen = cmds.fileDialog2(fileMode=1, fileFilter="Kinect takes (*.xml)", caption="Choose a take")
        if chosen:
            cmds.textFieldButtonGrp(field, edit=True, text=chosen[0])

    def run(*_):
        path = cmds.textFieldButtonGrp(field, query=True, text=True)
        mode = MODES[cmds.radioButtonGrp(modes, query=True, select=True) - 1]
        try:
            group = import_take(path, mode)
        except TakeError as exc:
            cmds.confirmDialog(title="Cannot import the take", message=str(exc), button=["OK"])
            return
        cmds.select(group)

    field = cmds.textFieldButtonGrp(label="Take", buttonLabel="Browse", buttonCommand=browse,
                                    adjustableColumn=2)
    modes = cmds.radioButtonGrp(label="Import as", numberOfRadioButtons=2, select=1,
                                labelArray2=["Joint skeleton (HumanIK names)", "Blue spheres"])
    cmds.button(label="Import", command=run)
    cmds.showWindow(window)


def main(argv):
    """mayapy kinect_xml_to_maya.py [--spheres] TAKE.xml [OUT.ma]"""
    mode = "spheres" if "--spheres" in argv[1:] else "skeleton"
    args = [a for a in argv[1:] if a != "--spheres"]
    if len(args) not in (1, 2) or args[0].startswith("-"):
        sys.stderr.write("usage: mayapy kinect_xml_to_maya.py [--spheres] TAKE.xml [OUT.ma]\n")
        return 2
    take = args[0]
    out = args[1] if len(args) == 2 else "%s_%s.ma" % (os.path.splitext(take)[0], mode)
    try:   # the take is read before Maya starts, so a bad file is told at once
        read_take(take)
    except TakeError as exc:
        sys.stderr.write(str(exc) + "\n")
        return 2
    try:
        import maya.standalone
    except ImportError:
        sys.stderr.write(NOT_IN_MAYA)
        return 1
    maya.standalone.initialize(name="python")
    from maya import cmds
    try:
        import_take(take, mode)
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
    try:
        show_window()
    except ImportError:
        sys.stderr.write(NOT_IN_MAYA)
        sys.exit(1)
