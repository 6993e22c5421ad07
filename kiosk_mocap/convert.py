"""Take -> BVH: fix the skeleton, solve rotations, resample to a fixed rate, write, and measure.

The take's frames are processed in chunks, so memory beyond the take itself stays flat however
long it is. The accuracy figures come from forward kinematics of exactly the numbers written to
the file (rounded as printed), compared with the take's Tracked joints at the same instants.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .formats.atomic import atomic_output
from .formats.bvh_write import PROFILES, BvhProfile, BvhWriter
from .motion.rest_pose import NotEnoughData, RestSkeleton, check_take, estimate_rest_skeleton, fill_untracked
from .motion.rotations import euler_to_matrix, matrix_to_euler, matrix_to_quat, quat_to_matrix, slerp, continuous_euler
from .motion.solve import (forward_kinematics, global_rotations, hinge_references, local_rotations,
                           rig_offsets, smooth_hinges)
from .motion.space import camera_to_character_rotation, floor_height, to_character
from .motion.timing import dropped_frames, measured_frame_rate, nearest_common_rate
from .skeleton import JOINT_COUNT, JOINT_INDEX, JOINT_NAMES, PARENTS, Take, TrackingState

UNITS = {"cm": (100.0, 4), "m": (1.0, 6), "mm": (1000.0, 3)}  # scale from metres, decimals
FEET = [JOINT_INDEX["FootLeft"], JOINT_INDEX["FootRight"]]
CHUNK_FRAMES = 1024


@dataclass
class ConversionReport:
    frames_in: int
    frames_out: int
    fps: float
    duration: float
    dropped_frames: int
    units: str
    profile: str
    rest: RestSkeleton
    floor_height: float               # metres, in levelled camera space
    filled_joint_frames: int          # NotTracked joint samples filled from their neighbours
    errors_mm: np.ndarray = field(repr=False)    # (frames_out, 20) float32, NaN where not measured
    gap_fill: dict | None = None      # what `fill` did first (motion/fill.py FillResult.summary)

    def joint_error_table(self) -> list[tuple[str, int, float, float, float]]:
        """(joint, samples, mean, 95th percentile, max) position error in mm per joint."""
        rows = []
        for j, name in enumerate(JOINT_NAMES):
            e = self.errors_mm[:, j]
            e = e[np.isfinite(e)]
            if e.size:
                rows.append((name, e.size, float(e.mean()), float(np.percentile(e, 95)), float(e.max())))
            else:
                rows.append((name, 0, float("nan"), float("nan"), float("nan")))
        return rows

    @property
    def max_error_mm(self) -> float:
        e = self.errors_mm[np.isfinite(self.errors_mm)]
        return float(e.max()) if e.size else float("nan")


def output_grid(times: np.ndarray, fps: float) -> np.ndarray:
    """Instants of a fixed-rate output spanning the take: first frame at the take's first.

    A take recorded at nearly this rate (CMU's 120.0005 fps written as 120) keeps its last
    frame: an instant up to 1% of a frame past the end still counts (it holds the last pose)."""
    count = int(np.floor((times[-1] - times[0]) * fps + 0.01)) + 1
    return times[0] + np.arange(count) / fps


def _brackets(times: np.ndarray, instants: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each instant, the source frame before it and the fraction of the way to the next."""
    if len(times) == 1:
        return np.zeros(len(instants), dtype=np.int64), np.zeros(len(instants))
    before = np.clip(np.searchsorted(times, instants, side="right") - 1, 0, len(times) - 2)
    span = times[before + 1] - times[before]
    fraction = np.clip((instants - times[before]) / np.where(span > 0, span, 1.0), 0.0, 1.0)
    return before, fraction


def convert_take(take: Take, out_path: str | os.PathLike, profile: str = "humanik",
                 units: str = "cm", fps: float | None = None, symmetric: bool = True,
                 source: str | None = None, fill: str | None = None,
                 max_gap: float = 0.5) -> ConversionReport:
    """Write `take` as BVH to `out_path` (atomically) and report how faithful the file is.

    With `fill` (a motion/fill.py method), gaps up to `max_gap` seconds are filled first by that
    method (the take's positions and states are replaced, filled samples becoming Inferred).
    The take's positions array is then filled in place where joints are still NotTracked.

    The steps: check the options and the take, fill gaps, fix the skeleton, find the floor and
    the output rate, then solve, resample, write and measure chunk by chunk.
    """
    chosen = check_options(profile, units)
    check_take(take, source, every_joint=False)
    gap_fill = fill_gaps_first(take, fill, max_gap)
    check_take(take, source)
    filled = int((take.states == TrackingState.NOT_TRACKED).sum())
    fill_untracked(take.times, take.positions, take.states)
    try:
        rest = estimate_rest_skeleton(take.positions, take.states, symmetric=symmetric)
    except NotEnoughData as exc:
        raise InputError(str(exc), path=source) from exc
    rotation = camera_to_character_rotation(take.gravity())
    floor = take_floor(take, rest, rotation)
    rate = output_rate(take.times, fps)
    scale, decimals = UNITS[units]
    grid = output_grid(take.times, rate)
    offsets = rig_offsets(rest.offsets) * scale
    hinges = limb_hinges(take.positions, take.times, rest.offsets)

    errors = np.full((len(grid), JOINT_COUNT), np.nan, dtype=np.float32)
    with atomic_output(out_path, "wb") as stream:
        writer = BvhWriter(stream, chosen, offsets, len(grid), 1.0 / rate, decimals)
        previous_euler = None
        for start in range(0, len(grid), CHUNK_FRAMES):
            chunk = solve_chunk(take, grid[start:start + CHUNK_FRAMES], rotation, floor, scale,
                                offsets, hinges, chosen, previous_euler)
            previous_euler = chunk.euler[-1]
            # Measure what the file will say: the numbers as printed.
            root, euler = np.round(chunk.root, decimals), np.round(chunk.euler, decimals)
            writer.write(root, euler)
            errors[start:start + len(root)] = chunk_errors(take.states, chunk, root, euler, offsets,
                                                           chosen, scale)
        writer.close()

    return ConversionReport(
        frames_in=len(take.times), frames_out=len(grid), fps=rate, duration=take.duration,
        dropped_frames=dropped_frames(take.times) if len(take.times) > 2 else 0, units=units,
        profile=profile, rest=rest, floor_height=floor, filled_joint_frames=filled,
        errors_mm=errors, gap_fill=gap_fill)


def check_options(profile: str, units: str) -> BvhProfile:
    """The naming profile; InputError for a profile or units convert does not know."""
    if profile not in PROFILES:
        raise InputError(f"unknown profile {profile!r}", hint=f"choose one of {', '.join(PROFILES)}")
    if units not in UNITS:
        raise InputError(f"unknown units {units!r}", hint=f"choose one of {', '.join(UNITS)}")
    return PROFILES[profile]


def fill_gaps_first(take: Take, fill: str | None, max_gap: float) -> dict | None:
    """Fill the take's gaps up to `max_gap` seconds by a motion/fill.py method (the take's
    positions and states replaced); what was done, or None without a method."""
    if fill is None:
        return None
    from .motion.fill import METHODS as FILL_METHODS, fill_gaps
    if fill not in FILL_METHODS:
        raise InputError(f"unknown fill method {fill!r}", hint=f"choose one of {', '.join(FILL_METHODS)}")
    if not (max_gap >= 0):
        raise InputError(f"the longest gap to fill ({max_gap}) must be >= 0 seconds")
    filled_gaps = fill_gaps(take.times, take.positions, take.states, fill, max_gap)
    take.positions, take.states = filled_gaps.positions, filled_gaps.states
    return filled_gaps.summary()


def take_floor(take: Take, rest: RestSkeleton, rotation: np.ndarray) -> float:
    """The floor's height in levelled camera space (metres), from the Tracked feet; with feet
    never tracked, the T-pose's feet stand on it under the median hip height."""
    feet_levelled = (take.positions[:, FEET] @ rotation.T)[..., 1]
    floor = floor_height(feet_levelled, take.states[:, FEET] == TrackingState.TRACKED)
    if np.isfinite(floor):
        return floor
    rest_heights = np.zeros(JOINT_COUNT)
    for joint in range(1, JOINT_COUNT):
        rest_heights[joint] = rest_heights[PARENTS[joint]] + rest.offsets[joint, 1]
    hips = (take.positions[:, 0] @ rotation.T)[:, 1]
    return float(np.median(hips) + rest_heights[FEET].min())


def output_rate(times: np.ndarray, fps: float | None) -> float:
    """The output's frames per second: `fps`, or the common rate nearest the take's own."""
    rate = fps or (nearest_common_rate(measured_frame_rate(times)) if len(times) > 1 else 30.0)
    if not (0 < rate <= 1000):
        raise InputError(f"frame rate {rate} is out of range", hint="use --fps between 1 and 1000")
    return rate


def limb_hinges(positions: np.ndarray, times: np.ndarray, rest_offsets: np.ndarray) -> np.ndarray:
    """(N, 4, 3) the limbs' hinge references for the whole take. They look at neighbouring
    frames, so they are found before the chunks are solved; they do not depend on the turn into
    character space (they live in the torso's own frames)."""
    hinges = np.concatenate([hinge_references(positions[i:i + CHUNK_FRAMES], rest_offsets)
                             for i in range(0, len(times), CHUNK_FRAMES)])
    return smooth_hinges(hinges, times)


@dataclass
class SolvedChunk:
    """Output frames solved from the take's frames around them."""

    root: np.ndarray            # (n, 3) root position, output units, unrounded
    euler: np.ndarray           # (n, 24, 3) degrees in the profile's order, continuous
    source_before: np.ndarray   # (n,) take frame at or before each output instant
    source_after: np.ndarray    # (n,) the take frame after it (the last frame at the end)
    fraction: np.ndarray        # (n,) how far between the two the instant lies
    character: np.ndarray       # (n, 20, 3) the take's joints at the instants, blended linearly


def solve_chunk(take: Take, instants: np.ndarray, rotation: np.ndarray, floor: float, scale: float,
                offsets: np.ndarray, hinges: np.ndarray, profile: BvhProfile,
                previous_euler: np.ndarray | None) -> SolvedChunk:
    """Root positions and Euler angles at `instants`: the take's frames around them turned into
    character space, solved to rotations, slerped to each instant and written as angles that
    continue from `previous_euler` (the last frame of the chunk before)."""
    times = take.times
    before, fraction = _brackets(times, instants)
    first, last = before[0], min(before[-1] + 1, len(times) - 1)
    character = to_character(take.positions[first:last + 1], rotation, floor, scale)
    local = local_rotations(global_rotations(character, offsets[:JOINT_COUNT], hinges[first:last + 1]),
                            profile.parents)
    quats = matrix_to_quat(local)
    at_before, at_after = before - first, np.minimum(before + 1, len(times) - 1) - first
    blended = slerp(quats[at_before], quats[at_after], fraction[:, None])
    root = character[at_before, 0] + (character[at_after, 0] - character[at_before, 0]) * fraction[:, None]
    euler = continuous_euler(matrix_to_euler(quat_to_matrix(blended), profile.rotation_order), previous_euler)
    joints = character[at_before] + (character[at_after] - character[at_before]) * fraction[:, None, None]
    return SolvedChunk(root, euler, first + at_before, first + at_after, fraction, joints)


def chunk_errors(states: np.ndarray, chunk: SolvedChunk, root: np.ndarray, euler: np.ndarray,
                 offsets: np.ndarray, profile: BvhProfile, scale: float) -> np.ndarray:
    """(n, 20) millimetres between forward kinematics of the numbers written and the take's
    joints at the same instants, NaN where either frame around an instant was not Tracked."""
    order = profile.rotation_order
    rebuilt = forward_kinematics(root, euler_to_matrix(euler, order), offsets, profile.parents)[:, :JOINT_COUNT]
    measured = ((states[chunk.source_before] == TrackingState.TRACKED)
                & (states[chunk.source_after] == TrackingState.TRACKED))
    error = np.linalg.norm(rebuilt - chunk.character, axis=-1) * (1000.0 / scale)
    return np.where(measured, error, np.nan)
