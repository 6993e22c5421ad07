"""The segmenter: one depth frame in, the player image out, through the steps of the package
(background, floor, depth continuity, people, the background that holds people, tracks)."""

from __future__ import annotations

import numpy as np

from ...sensor.depth import DepthIntrinsics
from . import background as bg
from .config import SegmenterConfig
from .floor import FloorPlane, fit_floor, floor_limit
from .grow import Grow
from .people import People
from .tracks import Player, Segmentation, Tracks


class Segmenter(People, Grow, Tracks):
    """Background model, floor, people and their indices, one frame at a time."""

    def __init__(self, intrinsics: DepthIntrinsics, config: SegmenterConfig | None = None,
                 floor: FloorPlane | None = None):
        self.intrinsics = intrinsics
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
        self._thresholds()

    def _thresholds(self) -> None:
        self._lower, self._upper = bg.thresholds(self.background, self.config)

    def _set_floor(self, floor: FloorPlane) -> None:
        self.floor = floor
        self._floor_limit = floor_limit(floor, self.intrinsics, self.config.floor_mm)

    def update(self, depth_mm: np.ndarray) -> Segmentation:
        d = np.asarray(depth_mm)
        if d.shape != self.shape:
            raise ValueError(f"depth frames for this segmenter are {self.shape}, not {d.shape}")
        if d.dtype != np.uint16:
            d = d.astype(np.uint16)
        c = self.config
        self.frame += 1
        if self.frame < c.learn_frames:
            np.maximum(self.background, d, out=self.background)
            if self.frame == c.learn_frames - 1:
                self._learned()
            else:
                self._thresholds()
        beyond = d > self._upper           # farther than a known background: it moved away
        candidates = ((d < self._lower) | beyond) & (d > 0)
        if self.floor is not None:
            candidates &= d <= self._floor_limit
        players = np.zeros(self.shape, dtype=np.uint8)
        rows = np.flatnonzero(candidates.any(axis=1))
        boxes = []       # players are written only inside these: statistics scan them alone
        if rows.size:
            cols = np.flatnonzero(candidates.any(axis=0))
            box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
            if self.frame >= c.learn_frames:       # every such pixel is a candidate: in the box
                np.copyto(self._revealed_at[box], self.frame, where=beyond[box])
            self._people(d, candidates, box, players)
            boxes.append(box)
        grown_in = self._grow(d, players)
        if grown_in is not None:
            boxes.append(grown_in)
        visible = self._observe(d, players, boxes)
        self._forget()
        self._choose_tracked(visible)
        if self.frame >= c.learn_frames and self.frame % c.update_every == 0:
            bg.follow(self.background, d, players, c.update_rate)
            self._thresholds()
        self._previous = players
        self._previous_depth = d
        return Segmentation(players, self.tracked, visible, self.frame)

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
