"""A body of simple solids around a 20-joint Kinect pose, with shape parameters.

Every solid is one primitive: a capsule of radius 1 along the local z axis from 0 to L, seen
through an affine map `world = origin + axes @ (scale * local)`. With L = 0 it is an ellipsoid;
with equal scales a round capsule (limbs); with unequal cross-section scales a rounded
elliptic cylinder (chest, abdomen). One intersection routine then serves them all.

Solids (19): head (ellipsoid), neck, chest, abdomen, pelvis (ellipsoid), two shoulder
spheres, upper and lower arms, hands, thighs, shins, feet. Each carries body-part labels
(`parts.PART_NAMES`): a solid is cut along its axis (limbs: shoulder | upper arm | elbow ...)
and, for the head and torso, into the performer's left and right (the local x axis points to
the performer's left, from the shoulder or hip line).

Sizes are fractions of the body's height (anthropometric proportions after Drillis and
Contini, 1966, as tabulated by Winter, "Biomechanics and Motor Control of Human Movement"),
scaled by `girth` (torso, neck, thighs) and `limb` (limb thickness). The skeleton itself comes
from the pose; `fit_height` scales a motion so that the body stands `height` tall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..skeleton import JOINT_COUNT, JOINT_INDEX as J
from .parts import PART

REFERENCE_HEIGHT = 1.70
HEIGHT_RANGE = (1.45, 1.95)      # the range random bodies are drawn from
GIRTH_RANGE = (0.8, 1.35)
LIMB_RANGE = (0.8, 1.25)
# Limits a caller may ask for (a child or a giant still renders; outside is an input error).
HEIGHT_LIMITS = (1.0, 2.3)
GIRTH_LIMITS = (0.5, 2.0)
LIMB_LIMITS = (0.5, 2.0)

# Heights of the body above the sole and above the Head joint, as fractions of stature, used to
# turn a skeleton's ankle-to-head length into a standing height (see `skeleton_stature`).
ANKLE_HEIGHT = 0.042             # ankle joint above the sole: the foot solid's drop + radius
HEAD_CENTRE_ABOVE_JOINT = 0.035  # head centre above the Head joint, along the neck
HEAD_HALF_HEIGHT = 0.065         # vertex above the head centre (head height 0.13 H)


@dataclass(frozen=True)
class BodyShape:
    """height in metres; girth and limb are thickness factors (1 = average)."""
    height: float = REFERENCE_HEIGHT
    girth: float = 1.0
    limb: float = 1.0

    def __post_init__(self) -> None:
        for name, (lo, hi) in (("height", HEIGHT_LIMITS), ("girth", GIRTH_LIMITS),
                               ("limb", LIMB_LIMITS)):
            value = getattr(self, name)
            if not (math.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"body {name} must be within {lo}..{hi}, not {value}")

    @classmethod
    def average(cls) -> "BodyShape":
        return cls()

    @classmethod
    def random(cls, seed: int | np.random.Generator) -> "BodyShape":
        """A body drawn uniformly from HEIGHT_RANGE x GIRTH_RANGE x LIMB_RANGE."""
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        h, g, l = rng.uniform((HEIGHT_RANGE[0], GIRTH_RANGE[0], LIMB_RANGE[0]),
                              (HEIGHT_RANGE[1], GIRTH_RANGE[1], LIMB_RANGE[1]))
        return cls(round(float(h), 3), round(float(g), 3), round(float(l), 3))

    def as_dict(self) -> dict:
        return {"height_m": self.height, "girth": self.girth, "limb": self.limb}


@dataclass
class Solids:
    """n solids as arrays (one row each); see the module docstring for the primitive."""
    origin: np.ndarray       # (n, 3) local origin (segment start), camera frame
    inverse: np.ndarray      # (n, 3, 3) world -> local linear map: diag(1/scale) @ axes.T
    length: np.ndarray       # (n,) segment length in local units
    ends: np.ndarray         # (n, 2, 3) segment ends in the world, for bounds
    bound: np.ndarray        # (n,) world radius around each end that holds the solid
    breaks: np.ndarray       # (n, 2) local-z cuts between part bins (inf: unused)
    labels: np.ndarray       # (n, 3, 2) part label per [bin, side]; side 1 = performer's left
    person: np.ndarray       # (n,) which person (0-based) the solid belongs to

    def __len__(self) -> int:
        return len(self.length)

    @staticmethod
    def concatenate(items: list["Solids"]) -> "Solids":
        if not items:
            return empty_solids()
        return Solids(*(np.concatenate([getattr(s, f) for s in items]) for f in
                        ("origin", "inverse", "length", "ends", "bound", "breaks", "labels",
                         "person")))


def empty_solids() -> Solids:
    return Solids(np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros(0), np.zeros((0, 2, 3)),
                  np.zeros(0), np.zeros((0, 2)), np.zeros((0, 3, 2), np.uint8),
                  np.zeros(0, np.int32))


SOLID_NAMES = ("head", "neck", "chest", "abdomen", "pelvis", "shoulder_left", "shoulder_right",
               "upper_arm_left", "upper_arm_right", "forearm_left", "forearm_right",
               "hand_left", "hand_right", "thigh_left", "thigh_right", "shin_left", "shin_right",
               "foot_left", "foot_right")


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 1e-9 else fallback


def _frame(z: np.ndarray, hint: np.ndarray) -> np.ndarray:
    """Orthonormal axes (columns x, y, z) with z given and x as close to `hint` as possible."""
    x = hint - np.dot(hint, z) * z
    nx = np.linalg.norm(x)
    if nx < 1e-6:
        other = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = other - np.dot(other, z) * z
        nx = np.linalg.norm(x)
    x = x / nx
    return np.stack([x, np.cross(z, x), z], axis=1)


def _sided(left: str, right: str) -> list[tuple[int, int]]:
    return [(PART[right], PART[left])]


class _Builder:
    def __init__(self):
        self.rows = []

    def add(self, a, b, scale, hint, bins: list[tuple[int, int]], cuts=(), up=None) -> None:
        """A solid from a to b (b = a: an ellipsoid at a whose z axis is `up`), cross-section
        semi-axes scale[0:2], caps (or the ellipsoid's z semi-axis) scale[2]; part bins split
        at `cuts` metres along the axis from a."""
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        seg = b - a
        length = float(np.linalg.norm(seg))
        fallback = np.array([0.0, 1.0, 0.0]) if up is None else _unit(up, np.array([0.0, 1, 0]))
        z = seg / length if length > 1e-6 else fallback
        if length <= 1e-6:
            length = 0.0
        axes = _frame(z, np.asarray(hint, dtype=np.float64))
        scale = np.asarray(scale, dtype=np.float64)
        inverse = (axes / scale).T          # diag(1/scale) @ axes.T
        breaks = np.full(2, np.inf)
        breaks[:len(cuts)] = np.asarray(cuts, dtype=np.float64) / scale[2]
        labels = np.zeros((3, 2), dtype=np.uint8)
        for i, bin_labels in enumerate(bins):
            labels[i] = bin_labels
        self.rows.append((a, inverse, length / scale[2], np.stack([a, b]), float(scale.max()),
                          breaks, labels))

    def solids(self, person: int) -> Solids:
        cols = list(zip(*self.rows))
        return Solids(np.array(cols[0]), np.array(cols[1]), np.array(cols[2]),
                      np.array(cols[3]), np.array(cols[4]), np.array(cols[5]),
                      np.array(cols[6]), np.full(len(self.rows), person, dtype=np.int32))


def body_axes(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(left, up, forward) unit vectors of the body in a pose, from the hips and spine."""
    p = joints
    up = _unit(p[J["ShoulderCenter"]] - p[J["HipCenter"]], np.array([0.0, 1.0, 0.0]))
    left = p[J["HipLeft"]] - p[J["HipRight"]] + 0.5 * (p[J["ShoulderLeft"]] - p[J["ShoulderRight"]])
    left = left - np.dot(left, up) * up
    left = _unit(left, _frame(up, np.array([1.0, 0.0, 0.0]))[:, 0])
    forward = np.cross(left, up)
    return left, up, forward


def build_body(joints: np.ndarray, shape: BodyShape = BodyShape(), person: int = 0) -> Solids:
    """The solids of one body in the pose `joints` (20, 3), in the joints' frame (metres)."""
    p = np.asarray(joints, dtype=np.float64)
    if p.shape != (JOINT_COUNT, 3) or not np.isfinite(p).all():
        raise ValueError(f"a pose is ({JOINT_COUNT}, 3) finite positions, got {p.shape}")
    s = shape.height / REFERENCE_HEIGHT
    g, lt = shape.girth, shape.limb
    left, up, forward = body_axes(p)
    shoulder_left = _unit(p[J["ShoulderLeft"]] - p[J["ShoulderRight"]], left)
    hip_left = _unit(p[J["HipLeft"]] - p[J["HipRight"]], left)
    b = _Builder()

    # head: an ellipsoid above the Head joint along the neck
    neck_dir = _unit(p[J["Head"]] - p[J["ShoulderCenter"]], up)
    head_half = HEAD_HALF_HEIGHT * shape.height
    head_centre = p[J["Head"]] + neck_dir * HEAD_CENTRE_ABOVE_JOINT * shape.height
    b.add(head_centre, head_centre, (0.078 * s, 0.098 * s, head_half), shoulder_left,
          [(PART["head_right_lower"], PART["head_left_lower"]),
           (PART["head_right_upper"], PART["head_left_upper"])], cuts=(0.0,), up=neck_dir)
    # neck: from the shoulder line into the head
    neck_top = head_centre - neck_dir * 0.5 * head_half
    b.add(p[J["ShoulderCenter"]], neck_top, (0.052 * s * g ** 0.5,) * 3, shoulder_left,
          [(PART["neck"],) * 2])
    # chest: Spine up to just below the shoulder line
    shoulders_mid = 0.5 * (p[J["ShoulderLeft"]] + p[J["ShoulderRight"]])
    chest_axis = _unit(shoulders_mid - p[J["Spine"]], up)
    chest_cap = 0.07 * s
    chest_len = max(float(np.dot(shoulders_mid - p[J["Spine"]], chest_axis)) - 0.05 * s, 0.01)
    b.add(p[J["Spine"]], p[J["Spine"]] + chest_axis * chest_len,
          (0.155 * s * g, 0.105 * s * g, chest_cap), shoulder_left,
          _sided("torso_left_upper", "torso_right_upper"))
    # abdomen and pelvis
    b.add(p[J["HipCenter"]], p[J["Spine"]], (0.135 * s * g, 0.095 * s * g, 0.06 * s), hip_left,
          _sided("torso_left_lower", "torso_right_lower"), up=up)
    hips_mid = 0.5 * (p[J["HipLeft"]] + p[J["HipRight"]])
    pelvis_centre = hips_mid - up * 0.01 * s
    b.add(pelvis_centre, pelvis_centre, (0.165 * s * g, 0.105 * s * g, 0.10 * s), hip_left,
          _sided("torso_left_lower", "torso_right_lower"), up=up)
    # shoulders
    for side in ("Left", "Right"):
        c = p[J["Shoulder" + side]]
        label = PART["shoulder_" + side.lower()]
        b.add(c, c, (0.056 * s * lt,) * 3, shoulder_left, [(label, label)], up=up)
    # arms and hands
    for side in ("Left", "Right"):
        low = side.lower()
        sh, el, wr, ha = (p[J[n + side]] for n in ("Shoulder", "Elbow", "Wrist", "Hand"))
        r = 0.046 * s * lt
        upper = np.linalg.norm(el - sh)
        b.add(sh, el, (r, r, r), left,
              [(PART["shoulder_" + low],) * 2, (PART[f"arm_{low}_upper"],) * 2,
               (PART["elbow_" + low],) * 2], cuts=(0.2 * upper, 0.8 * upper))
        r = 0.038 * s * lt
        fore = np.linalg.norm(wr - el)
        b.add(el, wr, (r, r, r), left,
              [(PART["elbow_" + low],) * 2, (PART[f"arm_{low}_lower"],) * 2,
               (PART["wrist_" + low],) * 2], cuts=(0.2 * fore, 0.8 * fore))
        hand_dir = _unit(ha - wr, _unit(wr - el, -up))
        r = 0.034 * s * lt
        b.add(wr + hand_dir * 0.025 * s, wr + hand_dir * 0.125 * s, (r, r, r), left,
              [(PART["hand_" + low],) * 2])
    # legs and feet
    for side in ("Left", "Right"):
        low = side.lower()
        hp, kn, an, ft = (p[J[n + side]] for n in ("Hip", "Knee", "Ankle", "Foot"))
        r = 0.074 * s * lt * (0.5 + 0.5 * g)
        thigh = np.linalg.norm(kn - hp)
        b.add(hp, kn, (r, r, r), left,
              [(PART[f"leg_{low}_upper"],) * 2, (PART["knee_" + low],) * 2],
              cuts=(0.8 * thigh,))
        r = 0.054 * s * lt
        shin = np.linalg.norm(an - kn)
        b.add(kn, an, (r, r, r), left,
              [(PART["knee_" + low],) * 2, (PART[f"leg_{low}_lower"],) * 2,
               (PART["ankle_" + low],) * 2], cuts=(0.2 * shin, 0.8 * shin))
        leg_up = _unit(kn - an, up)
        toe = ft - an
        toe = toe - np.dot(toe, leg_up) * leg_up
        foot_dir = _unit(toe, forward)
        # from the heel (below and behind the ankle) through the Foot joint (the ball of the
        # foot) to the toes; the sole is one radius below that line
        r = 0.036 * s * lt
        heel = an - leg_up * (0.035 * s) - foot_dir * (0.03 * s)
        ball = ft if np.linalg.norm(ft - an) > 0.03 * s else an + foot_dir * 0.13 * s
        toe_dir = _unit(ball - heel, foot_dir)
        tip = ball + toe_dir * (0.04 * s)
        b.add(heel, tip, (r, r, r), left, [(PART["foot_" + low],) * 2])
    return b.solids(person)


def lowest_point(solids: Solids, up: np.ndarray) -> float:
    """The lowest height (along the unit vector `up`) any solid reaches: for the affine
    capsule, min over both ends of up.end - |scale-weighted up|, i.e. the support function."""
    # local direction of `up`: the support of an affine unit capsule along u is
    # max over the segment of u.x + |M^T u|, with M^T u = (inverse^-T)... computed via M = inv^-1
    forward = np.linalg.inv(solids.inverse)           # (n, 3, 3) local -> world linear map
    reach = np.linalg.norm(np.einsum("nij,i->nj", forward, up), axis=1)
    heights = solids.ends @ up                        # (n, 2)
    return float((heights.min(axis=1) - reach).min())


def skeleton_stature(positions: np.ndarray) -> float:
    """Standing height of the performer of a motion (F, 20, 3): the median lengths of the
    bones from ankle to head (legs averaged over both sides, the hip joints' drop below
    HipCenter included) plus the body above the Head joint and below the ankle, as fractions
    of stature (`ANKLE_HEIGHT`, `HEAD_CENTRE_ABOVE_JOINT`, `HEAD_HALF_HEIGHT`)."""
    p = np.asarray(positions, dtype=np.float64)

    def bone(a: str, b: str) -> np.ndarray:
        return np.linalg.norm(p[:, J[a]] - p[:, J[b]], axis=-1)

    leg = np.median(0.5 * (bone("AnkleLeft", "KneeLeft") + bone("AnkleRight", "KneeRight")
                           + bone("KneeLeft", "HipLeft") + bone("KneeRight", "HipRight")))
    trunk_axis = p[:, J["Spine"]] - p[:, J["HipCenter"]]
    trunk_axis /= np.maximum(np.linalg.norm(trunk_axis, axis=-1, keepdims=True), 1e-9)
    hips_mid = 0.5 * (p[:, J["HipLeft"]] + p[:, J["HipRight"]])
    drop = np.median(np.einsum("fi,fi->f", p[:, J["HipCenter"]] - hips_mid, trunk_axis))
    trunk = np.median(bone("HipCenter", "Spine") + bone("Spine", "ShoulderCenter")
                      + bone("ShoulderCenter", "Head"))
    joints = leg + max(float(drop), 0.0) + trunk
    return float(joints / (1.0 - ANKLE_HEIGHT - HEAD_CENTRE_ABOVE_JOINT - HEAD_HALF_HEIGHT))
