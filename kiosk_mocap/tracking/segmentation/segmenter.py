"""The segmenter: one depth frame in, the player image out, through the steps of the package
(background, floor, depth continuity, people, the background that holds people, tracks)."""

from __future__ import annotations

import numpy as np

from ...sensor.depth import DepthIntrinsics
from . import background as bg
from . import compiled
from .config import SegmenterConfig
from .first_sight import Islands, standing_out
from .floor import FloorPlane, fit_floor, floor_limit
from .grow import Grow
from .people import People
from .tracks import Player, Segmentation, Tracks


class Segmenter(People, Grow, Tracks):
    """Background model, floor, people and their indices, one frame at a time."""

    def __init__(self, intrinsics: DepthIntrinsics, config: SegmenterConfig | None = None,
                 floor: FloorPlane | None = None, reference: bool = False):
        """reference: the per-pixel passes in numpy, not compiled (`compiled`): the same
        results more slowly; otherwise the compiled code is made ready here, so that the
        first frame does not wait for it."""
        self.intrinsics = intrinsics
        self.reference = reference
        if not reference:
            compiled.warm_up()
        self.config = config or SegmenterConfig()
        self.shape = (intrinsics.height, intrinsics.width)
        self.frame = -1
        self.background = np.zeros(self.shape, dtype=np.float32)   # mm, 0 = unknown
        self._lower = np.zeros(self.shape, dtype=np.uint16)
        self._upper = np.zeros(self.shape, dtype=np.uint16)
        self.floor = floor
        self._fixed_floor = floor is not None
        self._floor_limit = np.full(self.shape, 65535, dtype=np.uint16)
        if floor is not None:
            self._set_floor(floor)
        self.players: dict[int, Player] = {}        # known players, visible or lately lost
        self.tracked = 0
        self._previous = np.zeros(self.shape, dtype=np.uint8)
        self._previous_depth = np.zeros(self.shape, dtype=np.uint16)
        # pixels where the background model holds (or held) a person: grown into a player
        self._suspect = np.zeros(self.shape, dtype=bool)
        self._revealed_at = np.full(self.shape, -(1 << 30), dtype=np.int32)
        self._rng = np.random.default_rng(0)
        self._islands: Islands | None = None
        # released islands' first readings (0 elsewhere): what still reads so is static
        self._released = np.zeros(self.shape, dtype=np.uint16)
        self._read_at_start = np.zeros(self.shape, dtype=bool)     # the first frame's readings
        self._thresholds()

    def _thresholds(self, depth_mm: np.ndarray | None = None, players: np.ndarray | None = None
                    ) -> None:
        """The background's band (`background.thresholds`); with a frame and its players,
        the background follows them first (`background.follow`). Compiled, in place and in
        one pass (`compiled.follow_thresholds`), or with `reference` in numpy."""
        c = self.config
        if self.reference:
            if depth_mm is not None:
                bg.follow(self.background, depth_mm, players, c.update_rate)
            self._lower, self._upper = bg.thresholds(self.background, c)
            return
        follow = depth_mm is not None
        # without a frame to follow, any arrays of the frame's types stand in for it
        compiled.follow_thresholds(self.background, depth_mm if follow else self._upper,
                                   players if follow else self._previous, c.update_rate,
                                   c.tol_mm, c.tol_per_m2, self._lower, self._upper, follow)

    def _candidates(self, d: np.ndarray) -> tuple[np.ndarray, tuple[slice, slice] | None]:
        """(the readings that differ from the background and are not the floor, their box or
        None); the readings farther than the background in the box are marked revealed
        (once learned). Compiled in one pass (`compiled.candidates`), or with `reference`
        in numpy."""
        learned = self.frame >= self.config.learn_frames
        if not self.reference:
            candidates, r0, r1, c0, c1 = compiled.candidates(
                d, self._lower, self._upper, self._floor_limit, self._revealed_at, self.frame,
                learned)
            return candidates, (slice(r0, r1), slice(c0, c1)) if r1 else None
        beyond = d > self._upper           # farther than a known background: it moved away
        candidates = ((d < self._lower) | beyond) & (d > 0)
        if self.floor is not None:
            candidates &= d <= self._floor_limit
        rows = np.flatnonzero(candidates.any(axis=1))
        if rows.size == 0:
            return candidates, None
        cols = np.flatnonzero(candidates.any(axis=0))
        box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
        if learned:                        # every such pixel is a candidate: in the box
            np.copyto(self._revealed_at[box], self.frame, where=beyond[box])
        return candidates, box

    def _set_floor(self, floor: FloorPlane) -> None:
        self.floor = floor
        self._floor_limit = floor_limit(floor, self.intrinsics, self.config.floor_mm)

    def update(self, depth_mm: np.ndarray) -> Segmentation:
        d = np.asarray(depth_mm)
        if d.shape != self.shape:
            raise ValueError(f"depth frames for this segmenter are {self.shape}, not {d.shape}")
        if d.dtype != np.uint16 or not (self.reference or d.flags.c_contiguous):
            d = np.ascontiguousarray(d, dtype=np.uint16)
        c = self.config
        self.frame += 1
        if self.frame == 0:
            self._first_sight(d)
        elif self._islands:
            moved = self._islands.moved(d)
            if moved.size:
                self._release(moved)
        players = np.zeros(self.shape, dtype=np.uint8)
        candidates, box = self._candidates(d)
        boxes = []       # players are written only inside these: statistics scan them alone
        if box is not None:
            self._people(d, candidates, box, players)
            boxes.append(box)
        grown_in = self._grow(d, players)
        if grown_in is not None:
            boxes.append(grown_in)
        if self.frame < c.learn_frames:
            # the farthest reading of no one: a person who moves uncovers what is behind them,
            # and what they cover (or where the background was removed) is never learned
            np.maximum(self.background, d, out=self.background, where=players == 0)
            if self.frame == c.learn_frames - 1:
                self._learned()
            else:
                self._thresholds()
        visible = self._observe(d, players, boxes)
        self._forget()
        self._choose_tracked(visible)
        if self.frame >= c.learn_frames and self.frame % c.update_every == 0:
            self._thresholds(d, players)
        self._previous = players
        self._previous_depth = d
        return Segmentation(players, self.tracked, visible, self.frame)

    def _first_sight(self, depth_mm: np.ndarray) -> None:
        """The first frame: the background is what it reads; the regions that stand out like
        a person (`first_sight.standing_out`) are held, to be released (their background
        unknown, so that whoever is there becomes a candidate, whole) once they move, or at
        once where the background was removed (no floor, most of the frame no reading)."""
        if not self._fixed_floor:
            floor = fit_floor(depth_mm, self.intrinsics)
            if floor is not None:
                self._set_floor(floor)
        islands = standing_out(depth_mm, self._floor_limit, self.intrinsics, self.config,
                               self.reference)
        self._islands = Islands(islands, depth_mm, self.intrinsics, self.config,
                                self.floor is not None)
        self._read_at_start = depth_mm > 0
        if self._islands.nothing_uncovers:
            # the background was removed: whatever is left is someone, nothing to wait for
            self.background[:] = np.where(islands > 0, 0, depth_mm)
            self._islands = None
        else:
            self.background[:] = depth_mm
        self._thresholds()

    def _release(self, pixels: np.ndarray) -> None:
        """An island moved: its background becomes unknown, and so does what was learned
        around it where the first frame had no reading (where the background was removed,
        what the person covered while still held: it was theirs)."""
        self.background.ravel()[pixels] = 0
        self._released.ravel()[pixels] = self._islands.first_mm.ravel()[pixels]
        h, w = self.shape
        rows, columns = pixels // w, pixels % w
        z = float(np.median(self._islands.first_mm.ravel()[pixels])) / 1000.0
        margin_u = int(self.config.grow_margin_m * self.intrinsics.fx / max(z, 0.5))
        margin_v = int(self.config.grow_margin_m * self.intrinsics.fy / max(z, 0.5))
        window = (slice(max(rows.min() - margin_v, 0), rows.max() + 1 + margin_v),
                  slice(max(columns.min() - margin_u, 0), columns.max() + 1 + margin_u))
        self.background[window][~self._read_at_start[window]] = 0
        self._thresholds()

    def _learned(self) -> None:
        if not self._fixed_floor:
            floor = fit_floor(self.background.astype(np.uint16), self.intrinsics, self._rng)
            if floor is not None:
                self._set_floor(floor)
        self._thresholds()

    def _absorb(self, depth_mm: np.ndarray, flat_pixels: np.ndarray) -> None:
        """Learn these pixels into the background at once (they were background all along)."""
        bg.absorb(self.background, self._lower, self._upper, depth_mm, flat_pixels, self.config)
        self._suspect.ravel()[flat_pixels] = False
        self._released.ravel()[flat_pixels] = 0

    def _unmoved(self, regions, count: int) -> np.ndarray:
        """Per region, whether it holds pixels of a released island (`first_sight.Islands`)
        and shows almost nothing new since the first frame (less than min_piece_m2 read
        nearer than then, or, elsewhere, nearer than the background; a reading where the
        first frame had none is the shadow someone cast then): what stood out beside the
        person who moved off (a box they touched), not them, for a person who moved shows
        up in front of something."""
        box = regions.box
        first = self._released[box].ravel()[regions.index].astype(np.float64)
        c = self.config
        tolerance = c.tol_mm + c.tol_per_m2 * (first * 1e-3) ** 2
        known = self.background[box].ravel()[regions.index] > 0
        lower = self._lower[box].ravel()[regions.index]
        new = np.where(first > 0, regions.depth < first - tolerance,
                       known & (regions.depth < lower))
        bins = count + 1
        new_m2 = np.bincount(regions.region, weights=new * regions.depth ** 2,
                             minlength=bins) * 1e-6 / (self.intrinsics.fx * self.intrinsics.fy)
        held = np.bincount(regions.region, weights=first > 0, minlength=bins)
        return (held > 0) & (new_m2 < c.min_piece_m2)
