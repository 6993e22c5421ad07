"""Assembling the 20 joints from the proposals: a skeleton fit with memory.

Before the fit, `sides.resolve_sides` puts left and right of the limbs right by where they
lie across the torso (the forest's commonest mistake is a limb given the other side's
labels); see there.

`SkeletonFit.update(proposals)` walks the hierarchy from HipCenter outwards (every parent
before its children) and decides each joint:

- **Tracked** — its proposal is confident (enough supporting surface), the bone to its parent
  has about the length learned for this person (`length_ratio` times it, give or take
  `length_slack_m`), and it did not jump implausibly far from where it was Tracked in the
  previous frame (`max_step_m`).
- **Inferred** — otherwise, when there is something to go on: for a knee or ankle whose
  proposal lies off its learned bone, the densest mode of its parts that lies on it
  (`_best_fit`); another mode of its parts that does fit (at about the learned length from
  its parent, near where the joint was in the previous frame; the densest mode is sometimes
  a blob of mislabelled pixels elsewhere);
  else, while the joint was seen in the last `max_stale` frames, its offset to its parent
  from the previous frame (the previous frame as the prior), stretched to the learned bone
  length; after that, or with no previous frame, its proposal however uncertain (so a joint
  is never stuck on a stale prior); with no proposal at all (none of its parts seen, as a
  hand behind the body), its offset to its parent when it was last given.
- **NotTracked** — nothing to go on (never given yet), the joint lies outside the view
  (outside the image or nearer than 0.4 m / beyond 4.5 m), or it is a leg's and the
  silhouette ends too near below HipCenter to hold it (a desk or the bottom of the image
  cuts the person off at the waist: `FitConfig.knee_room`).

Before the walk, where the top of the view cuts the person's head or torso off, the torso
joints are kept from falling below their height in the last whole frames
(`_torso_not_below`); then HipCenter's proposal, the root's, is moved to its learned bone
length below Spine where Spine and ShoulderCenter are sure (`_pelvis_below_spine`: an arm
across the pelvis drags the lower torso's mode down; the trunk taken as upright where the
view cuts the torso off), and the hips to where they lie in the pelvis: below HipCenter
along the trunk and either side of it along the shoulders' line (`_hips_in_pelvis`).

Those are the fit's own states (they decide the priors and which bones are measured). What
it *reports* is stricter, so that a joint reported Tracked is right: a Tracked joint is
reported Tracked only with `report_confidence_m2` of supporting surface, where the two
previous frames' proposals, moving on at their speed, put it (within `report_step_m` a
sensor frame period since the last update: a service that skips frames looks farther);
HipCenter also where Spine and ShoulderCenter are; the hips (no body part of their own,
placed from HipCenter) with HipCenter. The rest are reported Inferred, at the same
positions.

Bone lengths are learned per person, one per bone and its mirror (a person is left/right
symmetric): the median of the lengths measured between two Tracked joints, on both sides,
over the first `learn_frames` measurements (tested from `test_frames` on), then followed
slowly (`follow`) by measurements within 25 % of the estimate only, so they stay stable
over a take; a thigh and shin measured out of a body's proportion (`LEG_PROPORTION`) are
not learned from; `reset()` forgets them (a new person). Left and right are kept
consistent: besides `resolve_sides`, when both sides' proposals of a pair still land on the
same spot only the side that was there before keeps it, and a side flip of a limb's
proposal is a jump away from where the joint was Tracked, so the joint keeps its place from
the previous frame instead (Inferred).
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field

import numpy as np

from ..sensor.depth import DepthIntrinsics
from ..skeleton import JOINT_COUNT, JOINT_NAMES, MIRROR, PARENTS, TrackingState

# The states as plain ints for the comparisons of every frame: numpy compares its scalars
# and arrays with an IntEnum member many times more slowly than with an int.
_TRACKED, _NOT_TRACKED = int(TrackingState.TRACKED), int(TrackingState.NOT_TRACKED)


def _length(v: np.ndarray) -> float:
    """|v| of a 3-vector, as `np.linalg.norm` works it out (sqrt of v.v), without its
    overhead."""
    return math.sqrt(v.dot(v))


# The hips have no body part of their own: they are proposed between the lower torso's and
# the thigh's parts (`proposals.BOUNDARY`), often 5-10 cm off, and placed from HipCenter
# (`HIP_DROP`, `HIP_SPREAD`), so they are reported Tracked only with HipCenter
# (`SkeletonFit._reported`).
DERIVED = np.array([JOINT_NAMES.index("HipLeft"), JOINT_NAMES.index("HipRight")])

_PAIRS = np.array([(j, int(MIRROR[j])) for j in range(JOINT_COUNT)
                   if "Left" in JOINT_NAMES[j]])          # (8, 2): left, right

_TORSO = np.array([JOINT_NAMES.index(n) for n in ("HipCenter", "Spine", "ShoulderCenter")])
_LEG_CHAINS = [tuple(JOINT_NAMES.index(f"{part}{side}") for part in ("Knee", "Ankle", "Foot"))
              for side in ("Left", "Right")]
_HIP_CENTER, _SPINE, _SHOULDER_CENTER = _TORSO
_SHOULDERS = (JOINT_NAMES.index("ShoulderLeft"), JOINT_NAMES.index("ShoulderRight"))
_FEET = np.array([n.startswith("Foot") for n in JOINT_NAMES])

# How far the hips lie below HipCenter along the trunk (the line from ShoulderCenter through
# Spine), as a share of the trunk (the bones HipCenter-Spine-ShoulderCenter): the median over
# the training motions (cmu_01) in their frames with the trunk within 20 degrees of upright,
# 0.378 left and 0.349 right (0.318 over all frames, bends included). The skeleton is scaled
# whole to a body's height, so the share does not change with the body.
HIP_DROP = 0.36
# How far the hips lie either side of HipCenter, across the trunk (the line of the
# shoulders), as a share of the trunk: the median over the training motions (cmu_01), 0.325.
# The hips are rigid in the pelvis; placing them there (`SkeletonFit._hips_in_pelvis`)
# rather than on the boundary of the lower torso's and the thighs' parts keeps them off the
# forest's left/right of the pelvis, which on real depth is no better than chance (the
# boundary hips lie on either side of HipCenter about as often).
HIP_SPREAD = 0.325

# The joints that may take another mode of their parts (`SkeletonFit._second_choice`): not
# the torso's (large parts, one mode) nor the hips (placed between parts, not on a mode)
SECOND_CHOICE = np.array([n not in ("HipCenter", "Spine", "Head", "HipLeft", "HipRight")
                          for n in JOINT_NAMES])

# The leg joints whose proposal is replaced by a mode of their parts that fits the learned
# bone where it does not (`SkeletonFit._best_fit`): on real depth the densest mode of a
# knee is often a blob on the thigh, 20-30 cm above it, while another mode lies on it (the
# same for the arms or the feet made them worse there)
REFIT = np.array([n.startswith(("Knee", "Ankle")) for n in JOINT_NAMES])
# A thigh's length over its shin's: a bone pair measured outside it is not learned from
# (`SkeletonFit._learn`). The Kinect SDK's are 1.05-1.28 for the four people of UTD-MHAD, the
# synthetic performer's about 1.
LEG_PROPORTION = (0.7, 1.6)


@dataclass
class FitConfig:
    min_confidence_m2: float = 0.001
    length_ratio: tuple[float, float] = (0.65, 1.35)
    length_slack_m: float = 0.06
    max_stale: int = 8
    max_step_m: float = 0.35        # farther from the last Tracked place: not used at all
    track_step_m: float = 0.35      # farther from the last Tracked place: not Tracked
    learn_frames: int = 15
    # a learned length tests its bone from this many measurements on (both sides pooled: a
    # few frames), the feet's from `learn_frames` (a bone of a few cm, as long as its ends'
    # noise: tested from 5, 0.62 of the feet within 10 cm on the validation walks were
    # reported Tracked, against 0.74); until then any proposal passes
    test_frames: int = 5
    follow: float = 0.02
    same_spot_m: float = 0.06
    range_m: tuple[float, float] = (0.4, 4.5)
    # what may be *reported* Tracked (besides the fit's own tests above): a proposal with
    # this much support that lies within `report_step_m` of where the two previous frames'
    # proposals say it should be by now (moving on at the same speed: a walking person's
    # joints move several cm a frame; a one-frame mislabel or side swap rarely lands where
    # the motion was heading); chosen on the development motions (docs/tracking.md,
    # "Tracked means right"); the window grows with the frame periods since the last update
    # (`update`'s frames: a busy service that tracks every third frame looks three times as
    # far; a fixed window there left 0.68 of the right joints reported Tracked, against 0.87)
    report_confidence_m2: float = 0.002
    report_step_m: float = 0.10
    # another mode of a joint's parts (`SkeletonFit._second_choice`) needs this share of the
    # densest mode's density and to lie within this of the joint's place in the last frame
    second_share: float = 0.1
    second_step_m: float = 0.2
    # how wide the top of the view crosses the person (`features.top_cut_width`) where it
    # cuts their head off, or more (a raised hand is narrower), and where it cuts their torso
    # off (shoulders and more)
    head_cut_m: float = 0.10
    torso_cut_m: float = 0.25
    # where the head or more is cut off, the torso joints are kept at most this far below
    # their median height in the last `height_frames` whole frames, unless they are more
    # than `max_raise_m` below it (crouching with a hand up)
    cut_height_slack_m: float = 0.03
    height_frames: int = 30
    max_raise_m: float = 0.4
    # where the person's silhouette ends this little below HipCenter (a desk, or the bottom
    # of the image, cuts them off at the waist) there is no room for the legs: knees,
    # ankles and feet NotTracked when it is less than `knee_room` of a thigh, ankles and
    # feet when less than `ankle_room` of thigh and shin (sitting, the feet are still seen
    # about a thigh below the hips); the lengths learned for the person, else these
    knee_room: float = 0.6
    ankle_room: float = 0.4
    thigh_m: float = 0.42
    shin_m: float = 0.42
    # the shoulders' proposals this far apart across the trunk give the pelvis its side
    # (`SkeletonFit._pelvis_side`); nearer (one on the other) they say nothing
    shoulders_apart_m: float = 0.15
    # a knee or ankle whose proposal lies further than this share of its learned bone
    # length off it (give or take `length_slack_m`) takes the densest mode that does not
    # (`SkeletonFit._best_fit`), at least `leg_apart_m` from the other leg's joint
    leg_fit: float = 0.2
    leg_apart_m: float = 0.06


@dataclass
class SkeletonFit:
    intrinsics: DepthIntrinsics | None = None
    config: FitConfig = field(default_factory=FitConfig)

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.lengths = np.full(JOINT_COUNT, np.nan)          # bone to the parent, per child
        # one list of measurements per bone and its mirror (a person is left/right
        # symmetric): a side whose joint the forest places badly in most frames (a knee's
        # mode on the thigh) cannot learn a bone of its own that fits its mistake
        self._samples: list[list[float]] = [[] for _ in range(JOINT_COUNT)]
        for j in range(JOINT_COUNT):
            self._samples[j] = self._samples[min(j, int(MIRROR[j]))]
        self._side: np.ndarray | None = None     # the shoulders' line, last frame it was seen
        self.previous: np.ndarray | None = None
        self.earlier: np.ndarray | None = None               # the frame before previous
        self.previous_states = np.zeros(JOINT_COUNT, np.uint8)
        self.stale = np.zeros(JOINT_COUNT, np.int64)     # frames since last Tracked
        self.offsets = np.full((JOINT_COUNT, 3), np.nan)    # to the parent, when last given
        self._last_proposals = np.full((2, JOINT_COUNT, 3), np.nan)   # previous, the one before
        self._gap = 1.0          # sensor frame periods between the last two updates
        self._heights: list[np.ndarray] = []     # the torso's heights, last whole frames

    def lose(self) -> None:
        """The person is gone for this frame: no prior from the previous one (lengths stay)."""
        self.previous = self.earlier = None
        self.previous_states[:] = TrackingState.NOT_TRACKED
        self._last_proposals[:] = np.nan

    def _consistent_sides(self, pos: np.ndarray, conf: np.ndarray) -> None:
        """When a left and a right proposal land on the same spot (the forest gave both
        sides' labels to one limb) only one is kept, in place: the side that was nearer in
        the previous frame, or with no previous frame the stronger."""
        c = self.config
        left, right = _PAIRS[:, 0], _PAIRS[:, 1]
        both = np.isfinite(pos[left]).all(1) & np.isfinite(pos[right]).all(1)
        close = both & (np.linalg.norm(pos[left] - pos[right], axis=1) < c.same_spot_m)
        lose_left = conf[left] < conf[right]
        prev = self.previous
        if prev is not None:
            # the side that was there in the previous frame keeps the spot
            dl = np.linalg.norm(pos[left] - prev[left], axis=1)
            dr = np.linalg.norm(pos[right] - prev[right], axis=1)
            known = np.isfinite(dl) & np.isfinite(dr)
            lose_left = np.where(known, dl > dr, lose_left)
        conf[np.where(lose_left, left, right)[close]] = 0.0

    def _in_view(self, pos: np.ndarray) -> np.ndarray:
        lo, hi = self.config.range_m
        ok = np.isfinite(pos).all(axis=1) & (pos[:, 2] >= lo) & (pos[:, 2] <= hi)
        if self.intrinsics is not None:
            i = self.intrinsics
            z = np.where(ok, pos[:, 2], 1.0)
            u = i.cx - i.fx * pos[:, 0] / z
            v = i.cy - i.fy * pos[:, 1] / z
            ok &= (u >= -0.5) & (u <= i.width - 0.5) & (v >= -0.5) & (v <= i.height - 0.5)
        return ok

    def _learn(self, pos: np.ndarray, states: np.ndarray) -> None:
        c = self.config
        bone = np.full(JOINT_COUNT, np.nan)
        for j in range(1, JOINT_COUNT):
            p = PARENTS[j]
            if states[j] == _TRACKED and states[p] == _TRACKED:
                bone[j] = _length(pos[j] - pos[p])
        # a thigh and a shin are measured together, in about a body's proportion (a
        # knee's mode on the thigh, as on real depth, gives a short thigh and a long shin)
        lo, hi = LEG_PROPORTION
        for knee, ankle, _ in _LEG_CHAINS:
            if not lo <= bone[knee] / bone[ankle] <= hi:        # nan: False
                bone[[knee, ankle]] = np.nan
        for j in range(1, JOINT_COUNT):
            d = bone[j]
            if not np.isfinite(d):
                continue
            s = self._samples[j]
            pair = [j, int(MIRROR[j])]
            if len(s) < c.learn_frames:
                s.append(d)
                self.lengths[pair] = statistics.median(s)      # as np.median
            elif abs(d - self.lengths[j]) <= 0.25 * self.lengths[j]:
                self.lengths[pair] += c.follow * (d - self.lengths[j])

    def _second_choice(self, j: int, parent: np.ndarray, last: np.ndarray,
                       candidates: np.ndarray, share: np.ndarray) -> np.ndarray | None:
        """For joint j, whose proposal does not fit: the mode of its own or its mirror's
        parts (`resolve_sides` may have given it the other side's) with at least
        `second_share` of the densest one's density, at about the learned bone length from
        its parent and within `second_step_m` of `last`, its place in the previous frame;
        of those the nearest to `last`. None when none fits."""
        c = self.config
        lo, hi = c.length_ratio
        length = self.lengths[j]
        rows = np.unique([j, MIRROR[j]])
        modes = candidates[rows].reshape(-1, 3)
        bone = np.linalg.norm(modes - parent, axis=1)
        step = np.linalg.norm(modes - last, axis=1)
        fits = (share[rows].ravel() >= c.second_share) & (step <= c.second_step_m) & \
            (bone >= lo * length - c.length_slack_m) & (bone <= hi * length + c.length_slack_m)
        if not fits.any():
            return None
        return modes[np.argmin(np.where(fits, step, np.inf))]

    def _best_fit(self, j: int, parent: np.ndarray, candidates: np.ndarray,
                  share: np.ndarray, other: np.ndarray | None) -> np.ndarray | None:
        """For leg joint j, whose proposal lies off its learned bone length from its parent:
        the densest mode of its own or its mirror's parts with at least `second_share` of the
        densest one's density that lies within `leg_fit` of that length (give or take
        `length_slack_m`) and not where `other`, the mirror joint as given, is. None when
        none does."""
        c = self.config
        length = self.lengths[j]
        rows = np.unique([j, MIRROR[j]])
        modes = candidates[rows].reshape(-1, 3)
        dens = share[rows].ravel()
        bone = np.linalg.norm(modes - parent, axis=1)
        fits = (dens >= c.second_share) & \
            (np.abs(bone - length) <= c.leg_fit * length + c.length_slack_m)
        if other is not None:
            fits &= np.linalg.norm(modes - other, axis=1) >= c.leg_apart_m
        if not fits.any():
            return None
        return modes[np.argmax(np.where(fits, dens, -1.0))]

    def _pelvis_below_spine(self, prop: np.ndarray, good: np.ndarray,
                            upright: np.ndarray | None = None) -> None:
        """HipCenter's proposal moved to its learned bone length below Spine, on the line
        from ShoulderCenter through Spine (or along `upright`, the floor's normal, where the
        top of the view cuts the torso off), where Spine and ShoulderCenter are good
        proposals a learned bone length apart.

        HipCenter's own proposal is the densest mode of the lower torso; where an arm hangs
        across the pelvis (a heading of 45 degrees or so) the arm splits that blob and the
        densest part often lies below it, 10-12 cm too low. Spine sits on the boundary of
        the lower and the upper torso, which an arm rarely splits, and the trunk between the
        two is nearly straight (on the true joints this placement is 2 cm off, median, and
        7 cm at most in the bending gestures of MSRC-12). HipCenter's own confidence still
        decides its state, and its own proposals teach the first frames' lengths. Where the
        top of the view cuts the torso off, ShoulderCenter is above it or on the chest under
        its edge and that line is off (a median 15 degrees on the development walks); the
        person is standing there (`_torso_not_below`), so the trunk is taken as upright."""
        c = self.config
        if len(self._samples[_SPINE]) < c.learn_frames or \
                not (good[_SPINE] and good[_SHOULDER_CENTER]):
            return
        trunk = prop[_SHOULDER_CENTER] - prop[_SPINE]
        n = np.linalg.norm(trunk)
        lo, hi = c.length_ratio
        chest = self.lengths[_SHOULDER_CENTER]
        if not lo * chest - c.length_slack_m <= n <= hi * chest + c.length_slack_m:
            return
        trunk = trunk / n if upright is None else upright
        prop[_HIP_CENTER] = prop[_SPINE] - self.lengths[_SPINE] * trunk

    def _hips_in_pelvis(self, prop: np.ndarray, good: np.ndarray,
                        upright: np.ndarray | None = None) -> bool:
        """The hips' proposals placed where they lie in the pelvis: `HIP_DROP` of the trunk
        below HipCenter along the trunk (the line from ShoulderCenter through Spine, or
        `upright` where the top of the view cuts the torso off) and `HIP_SPREAD` of it
        either side across it, towards the person's left as the shoulders' line
        (`_pelvis_side`). True where placed; where the trunk or that line is not known only
        their height is set (False).

        The hips have no body part of their own; placed between the lower torso's and the
        thighs' modes, on the synthetic performer they come out a median 5-6 cm too high
        along the trunk and 3-5 cm off across it, and on real depth, where the forest's left
        and right of the pelvis are no better than chance, on either side of HipCenter
        about as often. The trunk's length is the learned one, else this frame's."""
        if upright is not None:
            trunk = upright
        elif good[_SPINE] and good[_SHOULDER_CENTER]:
            trunk = prop[_SHOULDER_CENTER] - prop[_SPINE]
            trunk = trunk / _length(trunk)
        else:
            return False
        length = self.lengths[_SPINE] + self.lengths[_SHOULDER_CENTER]
        if not np.isfinite(length):
            length = _length(prop[_SHOULDER_CENTER] - prop[_SPINE]) + \
                _length(prop[_SPINE] - prop[_HIP_CENTER])
            if not np.isfinite(length):             # no HipCenter proposal
                return False
        side = self._pelvis_side(prop, good, trunk)
        if side is None:
            height = (prop[DERIVED] - prop[_HIP_CENTER]) @ trunk
            prop[DERIVED] -= (height + HIP_DROP * length)[:, None] * trunk[None, :]
            return False
        across = HIP_SPREAD * length * np.array([[1.0], [-1.0]]) * side[None, :]
        prop[DERIVED] = prop[_HIP_CENTER] - HIP_DROP * length * trunk + across
        return True

    def _pelvis_side(self, prop: np.ndarray, good: np.ndarray, trunk: np.ndarray
                     ) -> np.ndarray | None:
        """(3,) unit, towards the person's left across `trunk`: the line of the shoulders'
        proposals where both are good and `shoulders_apart_m` apart across the trunk (the
        pelvis turns with the shoulders: on real depth the line of the shoulders' proposals
        is a median 5 degrees off the Kinect SDK's hips'), else that line as last seen;
        None before it was ever seen."""
        left, right = _SHOULDERS
        if good[left] and good[right]:
            v = prop[left] - prop[right]
            v = v - (v @ trunk) * trunk
            n = _length(v)
            if n >= self.config.shoulders_apart_m:
                self._side = v / n
        if self._side is None:
            return None
        v = self._side - (self._side @ trunk) * trunk
        n = _length(v)
        return v / n if n > 0.5 else None

    def _torso_not_below(self, prop: np.ndarray, up: np.ndarray | None, head_cut: bool
                         ) -> None:
        """Where the top of the view cuts the head or more off, the torso joints' proposals
        raised to `cut_height_slack_m` below their median height (along `up`) over the last
        `height_frames` whole frames, where they were Tracked, unless that is more than
        `max_raise_m` up.

        With the head out of view the forest takes each torso part for the one above it,
        and the torso joints come out 10-12 cm low; a person whose head the top of the
        view cuts off is standing (sitting or crouching brings them back into view), so
        their torso is as high as when they were whole. A raised hand can cross the top as
        wide as a head: a torso far below its height then is a person crouching."""
        c = self.config
        if up is None or not head_cut or len(self._heights) < c.learn_frames:
            return
        heights = np.array(self._heights)
        seen = np.isfinite(heights).any(axis=0)
        lowest = np.full(len(_TORSO), np.nan)
        lowest[seen] = np.nanmedian(heights[:, seen], axis=0) - c.cut_height_slack_m
        raise_m = lowest - prop[_TORSO] @ up
        low = (raise_m > 0) & (raise_m <= c.max_raise_m)           # nan: False
        prop[_TORSO[low]] += raise_m[low, None] * up[None, :]

    def _note_heights(self, pos: np.ndarray, states: np.ndarray, up: np.ndarray | None,
                      head_cut: bool) -> None:
        """The torso joints' heights along `up` in a whole frame (nan where not Tracked)."""
        if up is None or head_cut:
            return
        tracked = states[_TORSO] == _TRACKED
        self._heights = (self._heights + [np.where(tracked, pos[_TORSO] @ up, np.nan)]
                         )[-self.config.height_frames:]

    def update(self, proposals: np.ndarray, confidence: np.ndarray,
               candidates: np.ndarray | None = None, candidate_share: np.ndarray | None = None,
               up: np.ndarray | None = None, top_cut_m: float = 0.0,
               lowest_row: int | None = None, frames: float = 1.0
               ) -> tuple[np.ndarray, np.ndarray]:
        """proposals (20, 3) (nan where none), confidence (20,) -> positions (20, 3),
        states (20,) uint8. candidates (20, K, 3) and candidate_share (20, K): every mode
        of each joint's parts and its density against the densest (`Proposals.candidates`),
        the second choices; without them a joint that does not fit goes to its prior. up
        (3,): the floor's unit normal, camera space, when known; top_cut_m: how wide the
        top of the view crosses the person in this frame (`features.top_cut_width`; see
        `head_cut_m`, `torso_cut_m`); lowest_row: the lowest image row of the person's
        silhouette (see `knee_room`); frames: sensor frame periods since the last update
        (more than 1 when the caller skipped frames, see `ahead`)."""
        c = self.config
        prop = np.array(proposals, dtype=np.float64)
        conf = np.array(confidence, dtype=np.float64)
        conf[~np.isfinite(prop).all(axis=1)] = 0.0
        self._consistent_sides(prop, conf)
        prev = self.previous
        pos = np.full((JOINT_COUNT, 3), np.nan)
        states = np.zeros(JOINT_COUNT, np.uint8)
        have = np.isfinite(prop).all(axis=1) & (conf > 0)
        good = have & (conf >= c.min_confidence_m2)
        jumped_from_tracked = np.zeros(JOINT_COUNT, bool)
        if prev is not None:
            was = self.previous_states == _TRACKED
            step = np.linalg.norm(prop - prev, axis=1)
            jumped_from_tracked = (step > c.max_step_m) & was
            good &= ~((step > c.track_step_m) & was)
        head_cut = top_cut_m >= c.head_cut_m
        self._torso_not_below(prop, up, head_cut)
        upright = up if top_cut_m >= c.torso_cut_m else None
        self._pelvis_below_spine(prop, good, upright)
        hips_placed = self._hips_in_pelvis(prop, good, upright)
        if hips_placed:
            # the hips placed in the pelvis: as sure as HipCenter
            conf[DERIVED], have[DERIVED], good[DERIVED] = conf[_HIP_CENTER], \
                have[_HIP_CENTER], good[_HIP_CENTER]
        # a prior from the previous frame, while it is fresh (the joint was seen recently)
        prior = np.zeros(JOINT_COUNT, bool) if prev is None else \
            (self.previous_states > 0) & (self.stale < c.max_stale)
        learned = np.array([len(s) >= (c.learn_frames if _FEET[j] else c.test_frames)
                            for j, s in enumerate(self._samples)])
        guessed = np.zeros(JOINT_COUNT, bool)
        lo, hi = c.length_ratio
        for j in range(JOINT_COUNT):
            p = PARENTS[j]
            if p < 0:                                      # the root
                if good[j]:
                    pos[j], states[j] = prop[j], TrackingState.TRACKED
                elif have[j]:
                    pos[j], states[j] = prop[j], TrackingState.INFERRED
                elif prior[j]:
                    pos[j], states[j] = prev[j], TrackingState.INFERRED
                continue
            if states[p] == _NOT_TRACKED:
                if have[j]:
                    pos[j], states[j] = prop[j], TrackingState.INFERRED
                continue
            length = self.lengths[j]
            if candidates is not None and REFIT[j] and learned[j]:
                d = _length(prop[j] - pos[p]) if have[j] else math.inf
                if not abs(d - length) <= c.leg_fit * length + c.length_slack_m:
                    m = int(MIRROR[j])
                    better = self._best_fit(j, pos[p], candidates, candidate_share,
                                            pos[m] if m < j and states[m] else None)
                    if better is not None:
                        pos[j], states[j] = better, TrackingState.INFERRED
                        continue
            if good[j]:
                d = _length(prop[j] - pos[p])
                if not learned[j] or lo * length - c.length_slack_m <= d <= \
                        hi * length + c.length_slack_m:
                    pos[j], states[j] = prop[j], TrackingState.TRACKED
                    continue
            # inferred: another mode that fits; else an unconfirmed proposal that did not
            # jump; else the previous offset to the parent while it is fresh; else any
            # proposal
            if candidates is not None and SECOND_CHOICE[j] and learned[j] and prior[j]:
                second = self._second_choice(j, pos[p], prev[j], candidates, candidate_share)
                if second is not None:
                    pos[j], states[j] = second, TrackingState.INFERRED
                    continue
            if have[j] and not jumped_from_tracked[j]:
                pos[j] = prop[j]
            elif prior[j] and prior[p]:
                offset = prev[j] - prev[p]
                n = _length(offset)
                if learned[j] and n > 1e-6:
                    offset = offset * (length / n)
                pos[j] = pos[p] + offset
            elif have[j]:
                pos[j] = prop[j]
            elif np.isfinite(self.offsets[j, 0]):
                # nothing of it seen for a while (a hand behind the body or in front of it):
                # where it last was from its parent, as a Kinect SDK infers a hidden joint
                pos[j], guessed[j] = pos[p] + self.offsets[j], True
            else:
                continue
            states[j] = TrackingState.INFERRED
        states[~self._in_view(pos)] = TrackingState.NOT_TRACKED
        states[self._no_room_for_legs(pos, lowest_row)] = TrackingState.NOT_TRACKED
        pos[states == _NOT_TRACKED] = np.nan
        given = (states > 0) & (states[np.maximum(PARENTS, 0)] > 0) & (PARENTS >= 0)
        self.offsets[given] = pos[given] - pos[PARENTS[given]]
        self._learn(pos, states)
        self._note_heights(pos, states, up, head_cut)
        self.stale = np.where(states == _TRACKED, 0, self.stale + 1)
        # a guess is no prior for the next frame (its second choices, its offset)
        self.stale[guessed] = np.maximum(self.stale[guessed], c.max_stale)
        self.earlier, self.previous = self.previous, pos.copy()
        self.previous_states = states.copy()
        reported = self._reported(states, prop, conf, frames, hips_placed)
        self._gap = frames
        return pos, reported

    def _no_room_for_legs(self, pos: np.ndarray, lowest_row: int | None) -> np.ndarray:
        """(20,) the leg joints for which the silhouette leaves no room below HipCenter."""
        out = np.zeros(JOINT_COUNT, bool)
        hip = pos[_HIP_CENTER]
        if lowest_row is None or self.intrinsics is None or not np.isfinite(hip).all() or \
                hip[2] <= 0:
            return out
        c = self.config
        i = self.intrinsics
        hip_row = i.cy - i.fy * hip[1] / hip[2]
        room = (lowest_row + 0.5 - hip_row) * hip[2] / i.fy
        for knee, ankle, foot in _LEG_CHAINS:
            thigh = self.lengths[knee] if np.isfinite(self.lengths[knee]) else c.thigh_m
            shin = self.lengths[ankle] if np.isfinite(self.lengths[ankle]) else c.shin_m
            if room < c.knee_room * thigh:
                out[[knee, ankle, foot]] = True
            elif room < c.ankle_room * (thigh + shin):
                out[[ankle, foot]] = True
        return out

    def ahead(self, frames: float) -> float:
        """How many of the last step's lengths of time a frame `frames` sensor periods after
        the previous one lies ahead of it: 1 at any steady rate, 3 for a frame that comes
        three periods after two consecutive ones."""
        return frames / self._gap

    def _reported(self, states: np.ndarray, prop: np.ndarray, conf: np.ndarray,
                  frames: float = 1.0, hips_placed: bool = False) -> np.ndarray:
        """The states to report: Tracked only for a proposal with `report_confidence_m2` of
        support where the two previous frames' proposals, moving on at their speed, predict
        it (within `report_step_m` for each of the `frames` periods since the last update);
        HipCenter, placed below Spine (`_pelvis_below_spine`), also where Spine and
        ShoulderCenter are reported Tracked; the hips, placed from HipCenter, only with it
        (and with it whenever `hips_placed` in the pelvis, `_hips_in_pelvis`). Other Tracked
        joints are reported Inferred (their positions are the same)."""
        c = self.config
        last, before = self._last_proposals
        predicted = last + self.ahead(frames) * (last - before)         # nan: not both seen
        step = np.linalg.norm(prop - predicted, axis=1)
        window = c.report_step_m * max(1.0, frames)
        self._last_proposals = np.stack([prop, last])
        tracked = states == TrackingState.TRACKED
        sure = tracked & (conf >= c.report_confidence_m2) & (step <= window)
        sure[_HIP_CENTER] |= tracked[_HIP_CENTER] & sure[_SPINE] & sure[_SHOULDER_CENTER]
        sure[DERIVED] = (tracked[DERIVED] if hips_placed else sure[DERIVED]) & \
            sure[_HIP_CENTER]
        out = states.copy()
        out[tracked & ~sure] = TrackingState.INFERRED
        return out
