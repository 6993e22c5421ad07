"""Joining takes: one after another, with made-up frames that carry the body from the last pose
of one to the first pose of the next.

Methods (the thesis, chapter 3.2, and what motion graphs do since Kovar, Gleicher and Pighin,
SIGGRAPH 2002):

- thesis: the thesis's playback interpolation, as the baseline. Each frame, every joint moves
  from where it is toward the next take's first position by Vector3.Lerp with a fixed `step`
  (the fraction of the remaining way, default THESIS_STEP), and the result is the new position;
  this repeats until every joint is within `tolerance` (default THESIS_TOLERANCE metres) of
  its target, at most THESIS_MAX_FRAMES frames. The next take is played where it was recorded.
- linear: joint positions blended from one pose to the other with the ease weight 3s^2 - 2s^3
  over the transition; bones shorten in between (a chord is shorter than its arc).
- slerp (default): both sides fixed to one skeleton and solved to joint rotations
  (motion/skeletal.py); the root moves along the straight line and every joint rotation is
  slerped with the ease weight; positions come from forward kinematics, then meet the real
  frames (`meet_the_seams`): the transition starts and ends exactly on them, each bone's length
  moving between its lengths at the two seams, at the velocity the real frames have there.
- spline: as slerp, but the root follows a Hermite curve and every rotation a Hermite rotation
  curve (motion/hermite.py) with the velocities the motion had at both ends, so the transition
  leaves the first take and enters the next at the speed they were moving. The curves are
  quintic with zero acceleration at both ends: measured on the MSRC-12 pairs, cubic ones curve
  so fast next to the seams that their frame-to-frame velocity jumps there were larger than
  linear's on 3 of 12 pairs (see docs/interpolation.md).

Lost track at the seams: where a Kinect loses the person (walking out, turning away) its last
or first frames of a take show a collapsed or stretched skeleton, or nobody at all. A
transition anchored on such a pose swings the body through it. So frames at the end of a take
before a seam, and at the start of one after a seam, are left out while no joint is seen or a
torso bone (spine, neck, shoulders, hips) is more than LOST_TRACK_TOLERANCE off its median
length in that take (at least one frame always stays). keep_ends=True, and the thesis
method, keep them; the ranges say which frames were used and how many were left out.

Alignment (every method but thesis, unless align=False): the next take is turned about the
vertical and moved along the floor as a rigid whole so its first pose lies as close as possible
to the previous take's last pose (least squares over the joints seen in both; a closed form, the
2-D Kabsch solution), and raised or lowered so the floors (measured from the feet, as the BVH
converter does) meet. The first take stays exactly where it was; the joined take is in its
camera space.

Transition length: a number of seconds, or "auto": the largest joint distance between the two
poses over the speed the body moves near the seam (the 90th percentile of joint speeds in the
AUTO_SPEED_WINDOW seconds each side, at least AUTO_MIN_SPEED), bounded to AUTO_MIN..AUTO_MAX
seconds. Made-up frames come at the finer of the two takes' frame intervals.

Made-up frames are Inferred (nobody saw them; joints no take ever tracked stay NotTracked). The
take's meta["ranges"] lists every run of frames in order: real ones with the take they came
from (its name, its frames, the time shift and the alignment applied), synthetic ones with the
method, duration and the pose distance they bridge.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..skeleton import BONE_CHILD, JOINT_COUNT, JOINT_INDEX, JOINT_NAMES, PARENTS, Take, TrackingState
from .hermite import (ease, hermite_basis, hermite_points, hermite_rotations, quat_exp, quat_log,
                      quintic_basis, relative_rotvec)
from .rest_pose import NotEnoughData, check_take, estimate_rest_skeleton, fill_untracked
from .rotations import matrix_to_quat, normalize, quat_to_matrix, shortest_arc, slerp
from .skeletal import level, rebuild, solve_motion, unlevel
from .space import camera_to_character_rotation, floor_height

METHODS = ("thesis", "linear", "slerp", "spline")
DEFAULT_METHOD = "slerp"
THESIS_STEP = 0.1            # fraction of the remaining way per frame
THESIS_TOLERANCE = 0.01      # metres: every joint this close ends the thesis transition
THESIS_MAX_FRAMES = 1000
AUTO_MIN, AUTO_MAX = 0.2, 2.0     # seconds
AUTO_MIN_SPEED = 0.5              # m/s
AUTO_SPEED_WINDOW = 0.5           # seconds each side of a seam
SKELETON_WINDOW = 3.0             # seconds each side whose median bones the transition uses
VELOCITY_WINDOW = 0.1             # seconds each side over which end velocities are measured
LOST_TRACK_TOLERANCE = 0.3        # share of its median length a torso bone may be off
TORSO = [JOINT_INDEX[n] for n in ("Spine", "ShoulderCenter", "ShoulderLeft", "ShoulderRight",
                                  "HipLeft", "HipRight")]   # the bones ending at these joints
DEFAULT_FRAME_INTERVAL = 1.0 / 30.0
FEET = [JOINT_INDEX["FootLeft"], JOINT_INDEX["FootRight"]]


@dataclass
class Alignment:
    """Levelled space: turn by yaw about +Y, then shift; as a camera-space rigid motion
    p -> p @ matrix.T + offset."""

    yaw_deg: float = 0.0
    shift: np.ndarray = field(default_factory=lambda: np.zeros(3))
    matrix: np.ndarray = field(default_factory=lambda: np.eye(3))
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def record(self) -> dict:
        return {"yaw_deg": float(self.yaw_deg), "translation_m": [float(v) for v in self.shift]}


@dataclass
class Transition:
    method: str
    frames: int
    duration: float          # seconds from the last real frame before to the first after
    pose_distance_max: float  # metres: largest joint distance between the two poses joined
    pose_distance_mean: float
    alignment: Alignment


@dataclass
class JoinResult:
    take: Take
    transitions: list[Transition]


def yaw_matrix(radians: float) -> np.ndarray:
    c, s = np.cos(radians), np.sin(radians)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def best_yaw_and_shift(target: np.ndarray, moving: np.ndarray) -> tuple[float, np.ndarray]:
    """The turn about +Y (radians) and horizontal shift (x, z) that bring `moving` (k, 3) as
    close as possible to `target` (k, 3) in least squares. In the plane (z + i x) a turn about
    +Y multiplies by exp(i yaw), so the best one has the angle of sum(conj(m) t)."""
    ct, cm = target.mean(axis=0), moving.mean(axis=0)
    wt = (target[:, 2] - ct[2]) + 1j * (target[:, 0] - ct[0])
    wm = (moving[:, 2] - cm[2]) + 1j * (moving[:, 0] - cm[0])
    yaw = float(np.angle(np.sum(np.conj(wm) * wt))) if np.abs(np.sum(np.conj(wm) * wt)) > 0 else 0.0
    shift = ct - yaw_matrix(yaw) @ cm
    shift[1] = 0.0
    return yaw, shift


def _frame_interval(times: np.ndarray) -> float | None:
    steps = np.diff(times)
    steps = steps[steps > 0]
    return float(np.median(steps)) if steps.size else None


def _take_floor(levelled: np.ndarray, states: np.ndarray) -> float:
    return floor_height(levelled[:, FEET, 1], states[:, FEET] == TrackingState.TRACKED)


def _check(takes: list[Take], names: list[str], method: str) -> np.ndarray:
    """Input checks; returns the layout: which joints the takes track."""
    if len(takes) < 2:
        raise InputError("joining needs at least two takes")
    layouts = []
    for take, name in zip(takes, names):
        layouts.append(check_take(take, name, every_joint=False))
    for layout, name in zip(layouts[1:], names[1:]):
        if not np.array_equal(layout, layouts[0]):
            only_first = [JOINT_NAMES[j] for j in np.flatnonzero(layouts[0] & ~layout)]
            only_this = [JOINT_NAMES[j] for j in np.flatnonzero(layout & ~layouts[0])]
            parts = []
            if only_first:
                parts.append(f"{names[0]} tracks {', '.join(only_first)}, which this take never does")
            if only_this:
                parts.append(f"this take tracks {', '.join(only_this)}, which {names[0]} never does")
            raise InputError(f"the takes have different skeleton layouts ({int(layouts[0].sum())} "
                             f"and {int(layout.sum())} joints): " + "; ".join(parts), path=name,
                             hint="join takes recorded with the same skeleton (e.g. not seated "
                                  "mode with standing)")
    if method in ("slerp", "spline") and not layouts[0].all():
        missing = ", ".join(JOINT_NAMES[j] for j in np.flatnonzero(~layouts[0]))
        raise InputError(f"the {method} method solves joint rotations, which needs all 20 joints; "
                         f"these are never tracked: {missing}", path=names[0],
                         hint="use --method linear or thesis for these takes")
    return layouts[0]


def lost_track_ends(take: Take) -> tuple[int, int]:
    """How many frames at the start and at the end of `take` show a lost track (see the module
    notes): (head, tail), leaving at least one frame between them."""
    seen = take.states != TrackingState.NOT_TRACKED
    both = seen[:, TORSO] & seen[:, PARENTS[TORSO]]
    lengths = np.linalg.norm(take.positions[:, TORSO] - take.positions[:, PARENTS[TORSO]], axis=-1)
    usable = seen.any(axis=1)
    for bone in range(len(TORSO)):
        measured = lengths[both[:, bone], bone]
        if measured.size == 0:           # a layout without this bone (e.g. seated mode)
            continue
        median = np.median(measured)
        usable &= both[:, bone] & (np.abs(lengths[:, bone] - median) <= LOST_TRACK_TOLERANCE * median)
    good = np.flatnonzero(usable)
    if good.size == 0:
        return 0, 0
    return int(good[0]), int(len(take) - 1 - good[-1])


def _frames(take: Take, start: int, stop: int) -> Take:
    return Take(take.times[start:stop], take.positions[start:stop], take.states[start:stop],
                take.meta)


def thesis_path(start: np.ndarray, target: np.ndarray, step: float = THESIS_STEP,
                tolerance: float = THESIS_TOLERANCE,
                max_frames: int = THESIS_MAX_FRAMES) -> np.ndarray:
    """The thesis transition (k, J, 3): repeat p = Vector3.Lerp(p, target, step) per joint,
    keeping each result as a frame, until every joint is within `tolerance` of its target or
    `max_frames` frames were made. Poses already that close make no frames."""
    if not (0 < step <= 1):
        raise InputError(f"the thesis step {step} must be in (0, 1]", hint="it is the fraction of "
                         "the remaining way each frame moves, e.g. 0.1")
    if not (tolerance > 0):
        raise InputError(f"the thesis tolerance {tolerance} must be > 0 metres")
    current = np.array(start, dtype=np.float64)
    frames = []
    while len(frames) < max_frames:
        if np.all(np.linalg.norm(target - current, axis=-1) < tolerance):
            break
        current = current + (target - current) * step      # Vector3.Lerp(a, b, t) = a + (b - a) t
        frames.append(current)
    return np.array(frames).reshape(len(frames), *np.shape(start))


def auto_length(a_window: np.ndarray, a_times: np.ndarray, b_window: np.ndarray,
                b_times: np.ndarray) -> float:
    """Seconds for a transition from a_window[-1] to b_window[0] (levelled positions)."""
    distance = float(np.linalg.norm(b_window[0] - a_window[-1], axis=-1).max())
    speeds = []
    for window, times in ((a_window, a_times), (b_window, b_times)):
        dt = np.diff(times)
        if len(window) > 1 and np.any(dt > 0):
            step = np.linalg.norm(np.diff(window, axis=0), axis=-1)[dt > 0] / dt[dt > 0, None]
            speeds.append(float(np.percentile(step, 90)))
    speed = max(float(np.mean(speeds)) if speeds else 0.0, AUTO_MIN_SPEED)
    return float(np.clip(distance / speed, AUTO_MIN, AUTO_MAX))


def _end_velocities(times: np.ndarray, root: np.ndarray, quats: np.ndarray, at_end: bool):
    """Root velocity and body-frame angular velocities at the last (at_end) or first frame:
    least-squares slopes over the frames within VELOCITY_WINDOW seconds of it (rotations as
    rotation vectors relative to that frame's), so one jittery frame does not set them."""
    n = len(times)
    interval = _frame_interval(times) or DEFAULT_FRAME_INTERVAL
    k = int(min(max(1, round(VELOCITY_WINDOW / interval)), n - 1))
    if k < 1:
        return np.zeros(3), np.zeros(quats.shape[1:-1] + (3,))
    rows = np.arange(n - 1 - k, n) if at_end else np.arange(0, k + 1)
    edge = n - 1 if at_end else 0
    x = times[rows] - times[edge]
    x = x - x.mean()
    sxx = float(np.sum(x * x))
    if sxx <= 0:
        return np.zeros(3), np.zeros(quats.shape[1:-1] + (3,))
    turns = relative_rotvec(quats[edge][None], quats[rows])          # (k+1, 24, 3)
    w = np.einsum("k,k...->...", x, turns - turns.mean(axis=0)) / sxx
    v = np.einsum("k,k...->...", x, root[rows] - root[rows].mean(axis=0)) / sxx
    return v, w


def _window(take_times: np.ndarray, at_end: bool, seconds: float) -> slice:
    if at_end:
        start = int(np.searchsorted(take_times, take_times[-1] - seconds, side="left"))
        return slice(start, len(take_times))
    stop = int(np.searchsorted(take_times, take_times[0] + seconds, side="right"))
    return slice(0, max(stop, 1))


def rotation_transition(method, a_times, a_pos, a_states, b_times, b_pos, b_states, s, duration,
                        whole=None) -> np.ndarray:
    """slerp or spline frames (len(s), 20, 3) in levelled space between a_pos[-1] and b_pos[0]
    (windows of levelled, filled positions), on the skeleton measured in both windows."""
    try:
        rest = estimate_rest_skeleton(np.concatenate([a_pos, b_pos]), np.concatenate([a_states, b_states]))
    except NotEnoughData:
        if whole is None:
            raise
        rest = estimate_rest_skeleton(*whole)
    ma = solve_motion(a_times, a_pos, rest)
    mb = solve_motion(b_times, b_pos, rest)
    qa, qb = ma.quats[-1], mb.quats[0]
    ra, rb = ma.root[-1], mb.root[0]
    k = len(s)
    if method == "slerp":
        w = ease(s)
        root = ra + w[:, None] * (rb - ra)
        quats = slerp(np.broadcast_to(qa, (k,) + qa.shape), np.broadcast_to(qb, (k,) + qb.shape),
                      np.broadcast_to(w[:, None], (k, qa.shape[0])))
    else:
        va, wa = _end_velocities(a_times, ma.root, ma.quats, at_end=True)
        vb, wb = _end_velocities(b_times, mb.root, mb.quats, at_end=False)
        root = hermite_points(ra, va, rb, vb, s, duration, quintic_basis)
        quats = hermite_rotations(qa[None], wa[None], qb[None], wb[None], s[:, None], duration,
                                  quintic_basis)
    interval = duration / (k + 1)
    seams = (a_pos[-2] if len(a_pos) > 1 else a_pos[-1], a_pos[-1], b_pos[0],
             b_pos[1] if len(b_pos) > 1 else b_pos[0],
             _frame_interval(a_times[-2:]) or interval, _frame_interval(b_times[:2]) or interval)
    return meet_the_seams(rebuild(root, quats, rest), rebuild(ra[None], qa[None], rest)[0],
                          rebuild(rb[None], qb[None], rest)[0], seams, s, duration)


def _bone_vectors(pose: np.ndarray) -> np.ndarray:
    return pose[..., BONE_CHILD, :] - pose[..., PARENTS[BONE_CHILD], :]


def _turn(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotation vectors of the shortest arcs from directions u to v (..., 3)."""
    return quat_log(matrix_to_quat(shortest_arc(u, v)))


def meet_the_seams(posed: np.ndarray, posed_start: np.ndarray, posed_end: np.ndarray,
                   seams: tuple, s: np.ndarray, duration: float) -> np.ndarray:
    """Frames (k, 20, 3) of a rotation transition on the fixed skeleton turned into frames that
    leave the last real pose and reach the next one exactly as they are, at the speed the
    real frames move there.

    `posed` holds the transition's frames at `s` (k,) in (0, 1), `posed_start` and `posed_end`
    its curve at s = 0 and s = 1 (the fixed skeleton in the two seam poses), `seams` the real
    frames (before, last) of one take and (first, after) of the next and the two takes' frame
    intervals there, `duration` the seconds
    from s = 0 to s = 1. The Kinect's bone lengths change from frame to frame and the solved
    rotations cannot put three children of one joint exactly where it saw them, so each bone
    keeps the direction the interpolated rotations give it, turned by a rotation that is the
    shortest arc onto the seen direction at each seam and, in between, a Hermite curve (of
    rotation vectors) that also gives the bone the turning rate it had in the real frames
    next to the seam; the root is shifted the same way for its velocity. Each bone's length
    moves from its length at one seam to the other's by the ease weight (never outside them).
    """
    before, last, first, after, dt_a, dt_b = seams
    h00, h10, h01, h11 = hermite_basis(s)
    step = s[0] * duration                        # seconds from s = 0 to the first frame
    interval = duration - s[-1] * duration        # from the last frame to s = 1
    curve = normalize(_bone_vectors(posed))
    start, end = normalize(_bone_vectors(posed_start)), normalize(_bone_vectors(posed_end))
    real_start, real_end = normalize(_bone_vectors(last)), normalize(_bone_vectors(first))
    # the correction at each seam, and its rate: the real turning rate less the curve's
    offset_start, offset_end = _turn(start, real_start), _turn(end, real_end)
    rate_start = _turn(normalize(_bone_vectors(before)), real_start) / dt_a - \
        _turn(start, curve[0]) / step
    rate_end = _turn(real_end, normalize(_bone_vectors(after))) / dt_b - \
        _turn(curve[-1], end) / interval
    correction = (h00[:, None, None] * offset_start + h10[:, None, None] * duration * rate_start
                  + h01[:, None, None] * offset_end + h11[:, None, None] * duration * rate_end)
    turns = quat_to_matrix(quat_exp(correction))
    weight = ease(s)[:, None]
    lengths = (1.0 - weight) * np.linalg.norm(_bone_vectors(last), axis=-1) + \
        weight * np.linalg.norm(_bone_vectors(first), axis=-1)
    bones = np.einsum("kbij,kbj->kbi", turns, curve) * lengths[..., None]
    root_rate_start = (last[0] - before[0]) / dt_a - (posed[0, 0] - posed_start[0]) / step
    root_rate_end = (after[0] - first[0]) / dt_b - (posed_end[0] - posed[-1, 0]) / interval
    out = np.empty_like(posed)
    out[:, 0] = posed[:, 0] + duration * (h10[:, None] * root_rate_start +
                                          h11[:, None] * root_rate_end)
    for bone, joint in enumerate(BONE_CHILD):       # parents come before their children
        out[:, joint] = out[:, PARENTS[joint]] + bones[:, bone]
    return out


def join_takes(takes: list[Take], names: list[str] | None = None, method: str = DEFAULT_METHOD,
               transition: float | str = "auto", align: bool = True, step: float = THESIS_STEP,
               tolerance: float = THESIS_TOLERANCE, keep_ends: bool = False) -> JoinResult:
    """One take of `takes` in order with transitions between them (see the module notes).
    Inputs are not changed. InputError for takes that cannot be joined.

    The steps: check the options and the takes, leave out lost-track ends at the seams, place
    every take in the output's levelled space, then lay the takes end to end with a transition
    made at each seam."""
    transition = _check_options(method, transition)
    names = list(names) if names is not None else [f"take {i + 1}" for i in range(len(takes))]
    layout = _check(takes, names, method)
    align = align and method != "thesis"
    keep_ends = keep_ends or method == "thesis"      # the thesis played its takes as they were
    used = used_frames(takes, keep_ends)
    originals, takes = takes, [_frames(take, first, stop) for take, (first, stop) in zip(takes, used)]
    out_rotation = camera_to_character_rotation(takes[0].gravity())
    placed, alignments = place_takes(takes, layout, align, out_rotation)

    piece_times, piece_positions, piece_states, ranges, transitions = [], [], [], [], []
    frame = 0
    clock = 0.0
    for index, take in enumerate(takes):
        if index > 0:
            seam = seam_transition(method, transition, takes[index - 1], placed[index - 1], take,
                                   placed[index], layout, step, tolerance)
            count, interval = len(seam.levelled), seam.frame_interval
            if count:
                states = np.where(layout, TrackingState.INFERRED, TrackingState.NOT_TRACKED)
                positions = unlevel(seam.levelled, out_rotation)
                positions[:, ~layout] = 0.0
                piece_times.append(clock + interval * np.arange(1, count + 1))
                piece_positions.append(positions)
                piece_states.append(np.broadcast_to(states.astype(np.uint8), (count, JOINT_COUNT)))
                ranges.append({"kind": "synthetic", "first": frame, "last": frame + count - 1,
                               "method": method, "duration_s": (count + 1) * interval,
                               "between": [index - 1, index],
                               "pose_distance_m": float(seam.pose_distances.max())})
                frame += count
            transitions.append(Transition(method, count, (count + 1) * interval,
                                          float(seam.pose_distances.max()),
                                          float(seam.pose_distances.mean()), alignments[index]))
            clock += (count + 1) * interval
        time_shift = clock - take.times[0]
        piece_times.append(take.times + time_shift)
        alignment = alignments[index]
        piece_positions.append(take.positions if index == 0 or not align
                               else take.positions @ alignment.matrix.T + alignment.offset)
        piece_states.append(take.states)
        first, stop = used[index]
        entry = {"kind": "real", "first": frame, "last": frame + len(take) - 1,
                 "source": names[index], "source_frames": [first, stop - 1],
                 "time_shift_s": float(time_shift)}
        if first or stop < len(originals[index]):
            entry["lost_track_frames_left_out"] = [first, len(originals[index]) - stop]
        if align and index > 0:
            entry["alignment"] = alignment.record()
        ranges.append(entry)
        frame += len(take)
        clock = float(take.times[-1] + time_shift)

    meta = joined_meta(takes[0], names, method, align, transition, step, tolerance, ranges)
    joined = Take(np.concatenate(piece_times), np.concatenate(piece_positions),
                  np.concatenate(piece_states), meta)
    return JoinResult(joined, transitions)


def _check_options(method: str, transition: float | str) -> float | str:
    """The transition length as join_takes uses it ("auto" or seconds); InputError for an
    unknown method or a length that cannot be."""
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}", hint=f"choose one of {', '.join(METHODS)}")
    if transition == "auto":
        return transition
    transition = float(transition)
    if not (np.isfinite(transition) and transition >= 0):
        raise InputError(f"the transition length {transition} must be >= 0 seconds (or auto)")
    if method == "thesis":
        raise InputError("the thesis method's length comes from its step and tolerance",
                         hint="leave --transition out, or set --step and --tolerance")
    return transition


def used_frames(takes: list[Take], keep_ends: bool) -> list[tuple[int, int]]:
    """(first, stop) of the frames of each take that are joined: lost-track ends at the seams
    left out unless `keep_ends` (the first take's start and the last take's end always stay)."""
    used = []
    for index, take in enumerate(takes):
        head, tail = (0, 0) if keep_ends else lost_track_ends(take)
        used.append((head if index > 0 else 0, len(take) - (tail if index < len(takes) - 1 else 0)))
    return used


def place_takes(takes: list[Take], layout: np.ndarray, align: bool,
                out_rotation: np.ndarray) -> tuple[list[np.ndarray], list[Alignment]]:
    """Each take filled (NotTracked joints from their neighbours) and placed in the output's
    levelled space, with the rigid motion applied to its camera positions: the first take as it
    is, each next one turned and shifted onto the end of the one before (when `align`)."""
    placed, alignments = [], []
    first_floor = None
    for index, take in enumerate(takes):
        filled = take.positions.copy()
        fill_untracked(take.times, filled, take.states)
        own_rotation = camera_to_character_rotation(take.gravity())
        own = level(filled, own_rotation)
        if index == 0:
            first_floor = _take_floor(own, take.states)
            placed.append(own)
            alignments.append(Alignment())
            continue
        if not align:
            placed.append(level(filled, out_rotation))
            alignments.append(Alignment())
            continue
        previous_end = placed[-1][-1]
        seen = ((takes[index - 1].states[-1] != TrackingState.NOT_TRACKED)
                & (take.states[0] != TrackingState.NOT_TRACKED))
        use = seen if seen.sum() >= 3 else layout
        yaw, shift = best_yaw_and_shift(previous_end[use], own[0][use])
        floor = _take_floor(own, take.states)
        if np.isfinite(floor) and np.isfinite(first_floor):
            shift[1] = first_floor - floor
        turn = yaw_matrix(yaw)
        placed.append(own @ turn.T + shift)
        # camera p -> levelled (own) -> turned and shifted -> camera of the first take.
        matrix = out_rotation.T @ turn @ own_rotation
        alignments.append(Alignment(np.degrees(yaw), shift, matrix, out_rotation.T @ shift))
    return placed, alignments


@dataclass
class Seam:
    """The made-up frames between two takes."""

    levelled: np.ndarray        # (k, 20, 3) positions in the output's levelled space
    frame_interval: float       # seconds between them (and from the real frames either side)
    pose_distances: np.ndarray  # metres: each tracked joint's distance between the two poses


def seam_transition(method: str, transition: float | str, previous_take: Take,
                    previous_placed: np.ndarray, take: Take, placed: np.ndarray,
                    layout: np.ndarray, step: float, tolerance: float) -> Seam:
    """The transition from the last frame of `previous_take` to the first of `take` (their
    placed positions given): at the finer of their frame intervals, as long as `transition`
    says (or the thesis's step and tolerance)."""
    intervals = [d for d in (_frame_interval(previous_take.times), _frame_interval(take.times)) if d]
    interval = min(intervals) if intervals else DEFAULT_FRAME_INTERVAL
    last_pose, first_pose = previous_placed[-1], placed[0]
    distances = np.linalg.norm(first_pose - last_pose, axis=-1)[layout]
    if method == "thesis":
        return Seam(thesis_path(last_pose, first_pose, step, tolerance), interval, distances)
    if transition == "auto":
        previous_window = _window(previous_take.times, True, AUTO_SPEED_WINDOW)
        next_window = _window(take.times, False, AUTO_SPEED_WINDOW)
        length = auto_length(previous_placed[previous_window], previous_take.times[previous_window],
                             placed[next_window], take.times[next_window])
    else:
        length = transition
    count = max(0, int(round(length / interval)) - 1)
    share = np.arange(1, count + 1) / (count + 1)
    duration = (count + 1) * interval
    if count == 0:
        synthetic = np.zeros((0, JOINT_COUNT, 3))
    elif method == "linear":
        synthetic = last_pose + ease(share)[:, None, None] * (first_pose - last_pose)
    else:
        previous_window = _window(previous_take.times, True, SKELETON_WINDOW)
        next_window = _window(take.times, False, SKELETON_WINDOW)
        whole = (np.concatenate([previous_placed, placed]),
                 np.concatenate([previous_take.states, take.states]))
        synthetic = rotation_transition(
            method, previous_take.times[previous_window], previous_placed[previous_window],
            previous_take.states[previous_window], take.times[next_window], placed[next_window],
            take.states[next_window], share, duration, whole)
    return Seam(synthetic, interval, distances)


def joined_meta(first_take: Take, names: list[str], method: str, align: bool,
                transition: float | str, step: float, tolerance: float, ranges: list[dict]) -> dict:
    """The joined take's meta: the first take's sensor, gravity and start, how it was joined
    and its ranges."""
    meta: dict = {}
    for key in ("gravity", "sensor", "start_offset"):
        if first_take.meta.get(key) is not None:
            meta[key] = first_take.meta[key]
    meta["joined"] = {"method": method, "align": bool(align),
                      "transition": transition if transition == "auto" else float(transition),
                      "sources": list(names)}
    if method == "thesis":
        meta["joined"].update(step=float(step), tolerance_m=float(tolerance),
                              max_frames=THESIS_MAX_FRAMES)
    meta["ranges"] = ranges
    return meta
