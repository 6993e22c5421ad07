"""How good a take is as motion: bone lengths, seams, jerk, foot skate.

Only samples where a joint was seen (Tracked or Inferred; made-up frames are Inferred) are
measured; NotTracked positions are never read. Definitions:

- bone length: per bone, over the frames where both its ends were seen: median, standard
  deviation, 5th-95th percentile range, min and max.
- inside a transition (a "synthetic" range of meta["ranges"], see motion/transition.py): per
  bone, the largest minus the smallest length over the made-up frames; the worst bone counts.
- seam: where one range ends and the next begins, between frames k-1 and k.
  pose step: how far each joint jumps from frame k-1 to k (mean and max over the joints).
  velocity change at a frame j: |(p[j+1] - p[j]) - (p[j] - p[j-1])| / dt, the change of the
  frame-to-frame velocity (m/s); at a seam, the larger of frames k-1 and k, the two whose
  change holds the step across it (so a pop cannot hide): mean over the joints seen in the
  three frames (the larger of the two frames' means), the largest joint's, and the root's
  (HipCenter). Measured against the same figure over the real frames: its 95th percentile
  over every real frame whose neighbours are real frames of the same range. dt is the median
  frame interval of the take.
- jerk: the third difference of positions over dt^3 wherever a joint was seen in four frames in
  a row; the root mean square over those samples (m/s^3), for the real and the made-up frames.
- foot skate: a foot is on the floor while it is seen and within CONTACT_HEIGHT of the floor
  (the floor measured from the feet as the BVH converter does, in levelled space), for at least
  MIN_CONTACT_FRAMES frames; skate is the horizontal distance it travels during a contact, in
  centimetres per contact, measured on the foot's track averaged over SKATE_SMOOTH frames so
  Kinect jitter (a centimetre or so each frame) does not add up as travel.
"""

from __future__ import annotations

import numpy as np

from ..skeleton import BONE_CHILD, JOINT_INDEX, JOINT_NAMES, PARENTS, Take, TrackingState
from .rest_pose import bone_length_samples
from .space import camera_to_character_rotation, floor_height

CONTACT_HEIGHT = 0.05      # metres above the floor
MIN_CONTACT_FRAMES = 3
SKATE_SMOOTH = 5           # frames (centred moving average)
FEET = (JOINT_INDEX["FootLeft"], JOINT_INDEX["FootRight"])
BONE_NAMES = tuple(f"{JOINT_NAMES[PARENTS[c]]}-{JOINT_NAMES[c]}" for c in BONE_CHILD)


def frame_interval(times: np.ndarray) -> float:
    steps = np.diff(times)
    steps = steps[steps > 0]
    return float(np.median(steps)) if steps.size else 1.0 / 30.0


def ranges_of(take: Take) -> list[dict]:
    """The take's ranges (meta["ranges"]), or one real range for a take that was not joined."""
    ranges = take.meta.get("ranges")
    if ranges:
        return list(ranges)
    return [{"kind": "real", "first": 0, "last": len(take) - 1, "source": take.meta.get("source")}]


def synthetic_mask(take: Take) -> np.ndarray:
    mask = np.zeros(len(take), dtype=bool)
    for r in ranges_of(take):
        if r.get("kind") == "synthetic":
            mask[r["first"]:r["last"] + 1] = True
    return mask


def bone_seen(states: np.ndarray) -> np.ndarray:
    """(N, 19) whether both ends of each bone were seen."""
    seen = states != TrackingState.NOT_TRACKED
    return seen[:, BONE_CHILD] & seen[:, PARENTS[BONE_CHILD]]


def bone_stats(lengths: np.ndarray, seen: np.ndarray) -> list[dict]:
    rows = []
    for bone, name in enumerate(BONE_NAMES):
        v = lengths[seen[:, bone], bone]
        if v.size == 0:
            rows.append({"bone": name, "samples": 0})
            continue
        p5, p95 = np.percentile(v, [5, 95])
        rows.append({"bone": name, "samples": int(v.size), "median_m": float(np.median(v)),
                     "std_m": float(v.std()), "p5_p95_m": float(p95 - p5),
                     "min_m": float(v.min()), "max_m": float(v.max())})
    return rows


def transition_bone_change(lengths: np.ndarray, seen: np.ndarray, ranges: list[dict]) -> list[dict]:
    """Per synthetic range: the worst bone's length change (max - min) inside it, metres."""
    out = []
    for r in ranges:
        if r.get("kind") != "synthetic":
            continue
        rows = slice(r["first"], r["last"] + 1)
        block, ok = lengths[rows], seen[rows]
        hi = np.where(ok, block, -np.inf).max(axis=0)
        lo = np.where(ok, block, np.inf).min(axis=0)
        change = np.where(np.isfinite(hi) & np.isfinite(lo), hi - lo, 0.0)
        worst = int(np.argmax(change))
        out.append({"first": r["first"], "last": r["last"], "method": r.get("method"),
                    "max_change_m": float(change[worst]), "bone": BONE_NAMES[worst]})
    return out


def velocity_changes(positions: np.ndarray, states: np.ndarray, dt: float) -> np.ndarray:
    """(N, 20) the change of velocity at each frame, |(p[k+1] - p[k]) - (p[k] - p[k-1])| / dt
    (m/s), NaN where the joint was not seen in all three frames (and at the first and last)."""
    change = np.full(positions.shape[:2], np.nan)
    if len(positions) < 3:
        return change
    seen = states != TrackingState.NOT_TRACKED
    ok = seen[:-2] & seen[1:-1] & seen[2:]
    second = np.linalg.norm(positions[2:] - 2 * positions[1:-1] + positions[:-2], axis=-1) / dt
    change[1:-1] = np.where(ok, second, np.nan)
    return change


def seam_metrics(positions: np.ndarray, states: np.ndarray, times: np.ndarray,
                 ranges: list[dict]) -> list[dict]:
    """Pose step and velocity change at each boundary between ranges (see the module notes)."""
    dt = frame_interval(times)
    seen = states != TrackingState.NOT_TRACKED
    change = velocity_changes(positions, states, dt)
    out = []
    for before, after in zip(ranges[:-1], ranges[1:]):
        k = after["first"]
        entry = {"frame": int(k), "from": before.get("kind"), "to": after.get("kind")}
        step_ok = seen[k - 1] & seen[k]
        step = np.linalg.norm(positions[k] - positions[k - 1], axis=-1)[step_ok]
        entry["pose_step_mean_m"] = float(step.mean()) if step.size else None
        entry["pose_step_max_m"] = float(step.max()) if step.size else None
        # the two frames whose velocity change holds the step across the seam
        around = change[k - 1:k + 1]
        counted = ~np.isnan(around)
        if counted.any(axis=1).all():
            means = np.nanmean(around, axis=1)
            entry["velocity_change_mean_ms"] = float(means.max())
            entry["velocity_change_max_ms"] = float(np.nanmax(around))
            entry["root_velocity_change_ms"] = float(np.nanmax(around[:, 0])) \
                if counted[:, 0].any() else None
        else:
            entry["velocity_change_mean_ms"] = entry["velocity_change_max_ms"] = None
            entry["root_velocity_change_ms"] = None
        out.append(entry)
    return out


def real_velocity_change(positions: np.ndarray, states: np.ndarray, times: np.ndarray,
                         ranges: list[dict], percentile: float = 95.0) -> float | None:
    """The `percentile` of the velocity change (mean over the joints seen, m/s) over the real
    frames whose neighbours are real frames of the same range: what a seam is measured
    against."""
    change = velocity_changes(positions, states, frame_interval(times))
    inside = np.zeros(len(positions), dtype=bool)
    for r in ranges:
        if r.get("kind") != "synthetic":
            inside[r["first"] + 1:r["last"]] = True
    rows = inside & ~np.isnan(change).all(axis=1)
    if not rows.any():
        return None
    return float(np.percentile(np.nanmean(change[rows], axis=1), percentile))


def jerk_rms(positions: np.ndarray, states: np.ndarray, times: np.ndarray,
             frames: np.ndarray | None = None) -> float | None:
    """RMS jerk (m/s^3) of the joints over runs of four frames inside `frames` (bool mask)."""
    if len(positions) < 4:
        return None
    dt = frame_interval(times)
    seen = states != TrackingState.NOT_TRACKED
    ok = seen[:-3] & seen[1:-2] & seen[2:-1] & seen[3:]
    if frames is not None:
        ok &= (frames[:-3] & frames[1:-2] & frames[2:-1] & frames[3:])[:, None]
    if not ok.any():
        return None
    third = positions[3:] - 3 * positions[2:-1] + 3 * positions[1:-2] - positions[:-3]
    jerk = np.linalg.norm(third, axis=-1)[ok] / dt ** 3
    return float(np.sqrt(np.mean(jerk * jerk)))


def foot_contacts(positions: np.ndarray, states: np.ndarray, gravity=None) -> dict:
    """Foot skate per contact (see the module notes)."""
    rotation = camera_to_character_rotation(None if gravity is None else np.asarray(gravity))
    feet = positions[:, FEET] @ rotation.T                  # (N, 2, 3) levelled
    seen = states[:, FEET] != TrackingState.NOT_TRACKED
    floor = floor_height(feet[..., 1], states[:, FEET] == TrackingState.TRACKED)
    if not np.isfinite(floor):
        floor = floor_height(feet[..., 1], seen)
    skates = []
    if np.isfinite(floor):
        for f in range(2):
            down = seen[:, f] & (feet[:, f, 1] - floor < CONTACT_HEIGHT)
            edges = np.diff(np.concatenate([[0], down.astype(np.int8), [0]]))
            for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
                if stop - start < MIN_CONTACT_FRAMES:
                    continue
                track = feet[start:stop, f][:, [0, 2]]
                k = min(SKATE_SMOOTH, len(track))
                kernel = np.ones(k) / k
                track = np.stack([np.convolve(track[:, a], kernel, mode="valid") for a in (0, 1)], axis=1)
                path = np.diff(track, axis=0)
                skates.append(float(np.linalg.norm(path, axis=-1).sum()) * 100.0)
    skates = np.array(skates)
    return {"floor_m": float(floor) if np.isfinite(floor) else None, "contacts": int(skates.size),
            "skate_cm_mean": float(skates.mean()) if skates.size else None,
            "skate_cm_median": float(np.median(skates)) if skates.size else None,
            "skate_cm_max": float(skates.max()) if skates.size else None}


def joint_speed(positions: np.ndarray, states: np.ndarray, times: np.ndarray) -> np.ndarray:
    """(N,) mean speed (m/s) of the joints seen in a frame and the one before (first: 0)."""
    speed = np.zeros(len(positions))
    if len(positions) < 2:
        return speed
    dt = np.diff(times)
    seen = states != TrackingState.NOT_TRACKED
    ok = seen[1:] & seen[:-1]
    step = np.linalg.norm(np.diff(positions, axis=0), axis=-1)
    mean = np.where(ok, step, 0.0).sum(axis=1) / np.maximum(ok.sum(axis=1), 1)
    speed[1:] = np.where(dt > 0, mean / np.where(dt > 0, dt, 1.0), 0.0)
    return speed


def measure(take: Take) -> dict:
    """Every figure of the module notes for a take, as plain JSON-ready values."""
    ranges = ranges_of(take)
    lengths = bone_length_samples(take.positions)
    seen = bone_seen(take.states)
    synthetic = synthetic_mask(take)
    transitions = transition_bone_change(lengths, seen, ranges)
    return {
        "frames": len(take), "duration_s": take.duration,
        "synthetic_frames": int(synthetic.sum()),
        "ranges": ranges,
        "bones": bone_stats(lengths, seen),
        "transitions": transitions,
        "transition_bone_change_max_m": max((t["max_change_m"] for t in transitions), default=None),
        "seams": seam_metrics(take.positions, take.states, take.times, ranges),
        "real_velocity_change_p95_ms": real_velocity_change(take.positions, take.states,
                                                            take.times, ranges),
        "jerk_rms_ms3": {"real": jerk_rms(take.positions, take.states, take.times, ~synthetic),
                         "synthetic": jerk_rms(take.positions, take.states, take.times, synthetic)
                         if synthetic.any() else None},
        "foot_skate": foot_contacts(take.positions, take.states, take.meta.get("gravity")),
    }
