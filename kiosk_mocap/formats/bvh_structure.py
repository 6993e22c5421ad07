"""A humanoid BVH hierarchy by its structure: the chain from the root to the head, the two arm
chains that leave the upper spine, the two leg chains that leave the hips, and which of each
pair is the character's left, told by the rest pose (not by names).

All of it is read from the rest pose (every rotation zero), in file units:

- The **head** is the highest point of the rest skeleton (a joint or an End Site); the
  **spine chain** is the path from the root to it.
- Every other child of a spine-chain joint starts a **branch**. Branches that reach down to
  the floor (below the lowest spine joint by a quarter of the skeleton's height) are the
  **legs**; of the rest, those reaching out at least a quarter of the height are the **arms**
  (eyes, a jaw, a prop or a tail are shorter and are ignored). There must be exactly two of
  each, the legs leaving the spine chain below the arms.
- **Forward** is the way the feet point (each leg's far end from its lowest knee-to-ankle
  stretch, horizontally); **left** is up × forward (Y up). A limb's side is the side of its
  points' average. When the feet give no direction (straight down) or both limbs fall on one
  side, names decide ("Left", "_L", "L" prefixes), and failing that +X is left, the BVH
  habit for a character facing +Z.
- Down each limb the **main chain** follows the child whose subtree reaches farthest (the
  middle finger, the longest toe); joints named as twist or roll bones are skipped, and
  points that coincide are one. In a leg the two consecutive bones with the largest total
  length are the thigh and shin: the hip, knee and ankle are their joints. In an arm the wrist
  is the first point from which the rest of the chain (hand and fingers) is shorter than 14%
  of the height (a clavicle can be longer than a forearm, so the longest pair would not do);
  the elbow and shoulder are the two points before it. The hand or foot is the next point
  along the chain at least 2% of the height away (the finger base, the ball of the foot),
  else the wrist's or ankle's End Site.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .bvh import BvhSkeleton

LEG_DROP = 0.25        # of the height: how far below the spine a leg must reach
ARM_REACH = 0.25       # of the height: how far from the spine an arm must reach
HAND_LENGTH = 0.14     # of the height: a hand with its fingers is shorter, a forearm and hand longer
TIP_DISTANCE = 0.02    # of the height: a hand or foot point this far beyond the wrist or ankle
SAME_POINT = 0.005     # of the height: points closer than this are one point
_TWIST = re.compile(r"twist|roll", re.IGNORECASE)
# A side in a name: the word, a lone letter between separators ("Bip01 L Thigh", "UpperArm_L"),
# or a prefix letter ("LThumb", CMU's lowercase "lhand").
_SIDE_WORD = {"Left": re.compile(r"left", re.IGNORECASE), "Right": re.compile(r"right", re.IGNORECASE)}
_SIDE_LETTER = {"Left": re.compile(r"(^|[_\s.:|-])[lL]([_\s.|-]|$)|^L[A-Z]|^l[a-z]"),
                "Right": re.compile(r"(^|[_\s.:|-])[rR]([_\s.|-]|$)|^R[A-Z]|^r[a-z]")}


class NotHumanoid(ValueError):
    """The hierarchy lacks a chain a humanoid has; the message says which."""


@dataclass(frozen=True)
class Limb:
    """One arm or leg. `chain` is the main chain from the branch joint to its far end;
    `subtree` every joint of the branch. Points are joint indices; -1 after a joint in `tip`
    means that joint's End Site."""

    chain: tuple[int, ...]
    subtree: frozenset[int]
    root: int           # shoulder or hip
    middle: int         # elbow or knee
    end: int            # wrist or ankle
    tip: tuple[int, bool]   # (joint, at its End Site): hand or foot


@dataclass(frozen=True)
class Humanoid:
    spine: tuple[int, ...]    # root ... the joint the head point belongs to
    head_is_end_site: bool    # the highest point is the last spine joint's End Site
    pelvis: int               # where the legs leave the spine chain
    arms_base: int            # where the arms leave it
    arms: dict[str, Limb]     # "Left", "Right"
    legs: dict[str, Limb]
    height: float             # of the rest skeleton, file units
    sides_from: str           # "feet", "names" or "convention"


def rest_positions(skeleton: BvhSkeleton) -> tuple[np.ndarray, np.ndarray]:
    """(J, 3) joint positions and (J, 3) End Site positions (NaN where none) at rest."""
    joints = np.zeros((len(skeleton), 3))
    for j, parent in enumerate(skeleton.parents):
        joints[j] = skeleton.offsets[j] + (joints[parent] if parent >= 0 else 0.0)
    ends = np.full_like(joints, np.nan)
    for j, end in enumerate(skeleton.end_sites):
        if end is not None:
            ends[j] = joints[j] + end
    return joints, ends


def analyse(skeleton: BvhSkeleton) -> Humanoid:
    """The humanoid chains of `skeleton`, or NotHumanoid saying which is missing."""
    joints, ends = rest_positions(skeleton)
    children = [[] for _ in range(len(skeleton))]
    for j, parent in enumerate(skeleton.parents):
        if parent >= 0:
            children[parent].append(j)
    points = np.concatenate([joints, ends[np.isfinite(ends[:, 0])]])
    height = float(points[:, 1].max() - points[:, 1].min())
    if not height > 0:
        raise NotHumanoid("the rest skeleton has no height")

    def subtree(j: int) -> list[int]:
        out, stack = [], [j]
        while stack:
            n = stack.pop()
            out.append(n)
            stack.extend(children[n])
        return out

    def subtree_points(j: int) -> np.ndarray:
        nodes = subtree(j)
        end = ends[nodes]
        return np.concatenate([joints[nodes], end[np.isfinite(end[:, 0])]])

    # The head: the highest point; the spine chain: root to it.
    highest_joint = int(np.argmax(joints[:, 1]))
    finite_ends = np.where(np.isfinite(ends[:, 1]), ends[:, 1], -np.inf)
    highest_end = int(np.argmax(finite_ends))
    head_is_end = finite_ends[highest_end] > joints[highest_joint, 1]
    head = highest_end if head_is_end else highest_joint
    spine = [head]
    while skeleton.parents[spine[-1]] >= 0:
        spine.append(int(skeleton.parents[spine[-1]]))
    spine.reverse()
    on_spine = set(spine)
    lowest_spine = joints[spine, 1].min()

    legs, arms = [], []
    for s in spine:
        for child in children[s]:
            if child in on_spine:
                continue
            branch = subtree_points(child)
            if branch[:, 1].min() < lowest_spine - LEG_DROP * height:
                legs.append((s, child))
            elif np.linalg.norm(branch - joints[s], axis=1).max() >= ARM_REACH * height:
                arms.append((s, child))
    if len(legs) != 2:
        found = "no leg chain" if not legs else f"{len(legs)} leg chains"
        raise NotHumanoid(f"{found} reaching down from the hips (a humanoid has two)")
    if len(arms) < 2:
        found = "no arm chain" if not arms else "one arm chain"
        raise NotHumanoid(f"{found} leaving the upper spine (a humanoid has two)")
    if len(arms) > 2:   # props or wings: the two that reach farthest are the arms
        arms.sort(key=lambda a: -np.linalg.norm(subtree_points(a[1]) - joints[a[0]], axis=1).max())
        arms = arms[:2]
    pelvis = min((spine.index(s) for s, _ in legs))
    arms_base = max((spine.index(s) for s, _ in arms))
    if arms_base <= pelvis:
        raise NotHumanoid("the arm chains leave the spine at or below the legs")

    def main_chain(start: int, base: np.ndarray) -> list[int]:
        chain = [start]
        while children[chain[-1]]:
            chain.append(max(children[chain[-1]],
                             key=lambda c: np.linalg.norm(subtree_points(c) - base, axis=1).max()))
        return [j for j in chain if not _TWIST.search(skeleton.names[j])]

    def limb(s: int, child: int, is_arm: bool) -> Limb:
        chain = main_chain(child, joints[s])
        # The point sequence: the joints, then the last joint's End Site.
        seq = [(j, False) for j in chain]
        if np.isfinite(ends[chain[-1], 0]):
            seq.append((chain[-1], True))
        pos = lambda p: ends[p[0]] if p[1] else joints[p[0]]
        # Merge points that coincide (zero-length joints), keeping the first of each.
        merged = [seq[0]]
        for p in seq[1:]:
            if np.linalg.norm(pos(p) - pos(merged[-1])) > SAME_POINT * height:
                merged.append(p)
        if len(merged) < 3:
            raise NotHumanoid(f"the limb at {skeleton.names[child]} has fewer than two bones")
        lengths = [np.linalg.norm(pos(b) - pos(a)) for a, b in zip(merged, merged[1:])]
        if is_arm:
            # The wrist: the first point from which the rest of the chain (hand and fingers) is
            # shorter than HAND_LENGTH; a clavicle may be longer than a forearm, so the longest
            # pair of bones would not do.
            remaining = np.cumsum(lengths[::-1])[::-1]
            wrist = next((i for i, r in enumerate(remaining) if r < HAND_LENGTH * height), len(merged) - 1)
            pair = wrist - 2
            if pair < 0:
                raise NotHumanoid(f"the arm at {skeleton.names[child]} has no elbow")
        else:
            pair = int(np.argmax([a + b for a, b in zip(lengths, lengths[1:])]))
        root, middle, end = merged[pair], merged[pair + 1], merged[pair + 2]
        if end[1]:
            raise NotHumanoid(f"the limb at {skeleton.names[child]} has no wrist or ankle joint")
        tip = next((p for p in merged[pair + 3:]
                    if np.linalg.norm(pos(p) - pos(end)) >= TIP_DISTANCE * height), None)
        if tip is None:
            tip = (end[0], True) if np.isfinite(ends[end[0], 0]) else end
        return Limb(tuple(chain), frozenset(subtree(child)), root[0], middle[0], end[0], tip)

    leg_limbs = [limb(s, c, False) for s, c in legs]
    arm_limbs = [limb(s, c, True) for s, c in arms]
    forward = np.zeros(3)
    for leg in leg_limbs:
        tip_point = ends[leg.tip[0]] if leg.tip[1] else joints[leg.tip[0]]
        forward += tip_point - joints[leg.end]
    forward[1] = 0.0
    left_axis, sides_from = None, "feet"
    if np.linalg.norm(forward) > TIP_DISTANCE * height:
        left_axis = np.cross([0.0, 1.0, 0.0], forward / np.linalg.norm(forward))
    centre = joints[spine[pelvis]]

    def assign(pair: list[Limb], what: str) -> dict[str, Limb]:
        nonlocal sides_from
        if left_axis is not None:
            side = [float(np.mean(subtree_points(l.chain[0]) - centre, axis=0) @ left_axis) for l in pair]
            if side[0] * side[1] < 0:
                return {"Left": pair[0], "Right": pair[1]} if side[0] > 0 else {"Left": pair[1], "Right": pair[0]}
        named = [_side_by_name([skeleton.names[j] for j in l.chain]) for l in pair]
        if sorted(named) == ["Left", "Right"]:
            sides_from = "names"
            return {named[0]: pair[0], named[1]: pair[1]}
        sides_from = "convention"
        side = [float(np.mean(subtree_points(l.chain[0]) - centre, axis=0)[0]) for l in pair]
        if side[0] == side[1]:
            raise NotHumanoid(f"cannot tell the left {what} from the right")
        return {"Left": pair[0], "Right": pair[1]} if side[0] > side[1] else {"Left": pair[1], "Right": pair[0]}

    return Humanoid(tuple(spine), bool(head_is_end), spine[pelvis], spine[arms_base],
                    assign(arm_limbs, "arm"), assign(leg_limbs, "leg"), height, sides_from)


def side_by_name(name: str) -> str | None:
    """"Left", "Right" or None, as the joint's name says."""
    name = name.rsplit(":", 1)[-1]
    for side, word in _SIDE_WORD.items():
        if word.search(name):
            return side
    for side, letter in _SIDE_LETTER.items():
        if letter.search(name):
            return side
    return None


def _side_by_name(names: list[str]) -> str | None:
    votes = [side_by_name(n) for n in names]
    left, right = votes.count("Left"), votes.count("Right")
    return "Left" if left > right else "Right" if right > left else None
