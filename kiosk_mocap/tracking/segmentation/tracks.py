"""Players and their tracks: each visible player's pixels, centroid and area per frame; the track
(3D centroid, velocity, size, outline) updated only from sightings of at least `scrap_m2`; an
unseen player keeps their index for `keep_frames` frames; and which player is tracked.

A player seen only as scraps (a hand or a foot beside whoever walks in front of them; the size
in pixels grows as 1/z^2) is not in view, so the body reappearing within `reacquire_m` of their
last whole position, or of where their velocity would have taken them, gets their index back.
The tracked player is the one nearest the centre of the view, kept while present (a moment out
of sight, up to `track_grace_frames`, does not count as gone).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import compiled
from .config import MAX_PLAYERS
from .regions import surface_m2


@dataclass
class Player:
    index: int
    pixels: int = 0
    depth_mm: float = 0.0          # mean depth
    u: float = 0.0                 # mean column
    x_m: float = 0.0               # centroid, camera frame (this frame's pixels)
    z_m: float = 0.0
    area_m2: float = 0.0           # surface seen this frame
    last_seen: int = -1
    first_seen: int = -1
    # the track: updated only from sightings of at least scrap_m2, so that a few pixels
    # seen past an occluder neither move it nor count as the person being in view
    full_seen: int = -1
    track: tuple[float, float, float] = (0.0, 0.0, 0.0)   # centroid x, y, z (m)
    vx: float = 0.0                # metres per frame, smoothed
    vz: float = 0.0
    size_m2: float = 0.0           # smoothed area of whole sightings
    box: tuple[int, int, int, int] = (0, -1, 0, -1)   # rows, columns of the last near-whole one
    grown_at: int = -(1 << 30)     # the last frame part of them was found in the background


@dataclass
class Segmentation:
    players: np.ndarray            # (H, W) uint8: 0 = no one, 1..6
    tracked: int                   # the tracked player's index, 0 = none
    people: dict[int, Player] = field(default_factory=dict)   # visible this frame
    frame: int = 0

    def mask(self, index: int | None = None) -> np.ndarray:
        """The pixels of one player (the tracked one by default)."""
        index = self.tracked if index is None else index
        if index == 0:
            return np.zeros(self.players.shape, dtype=bool)
        return self.players == index



def _player_sums(depth_mm: np.ndarray, players: np.ndarray, r0: int, r1: int, c0: int, c1: int,
                 i) -> tuple:
    """The players' sums of `compiled.player_sums` in numpy (the reference): (pixels, sum of
    depth, surface (`surface_m2`), sum of columns, of rows, rows holding them (K, H),
    columns (K, W)) per player index."""
    H, W = players.shape
    K = MAX_PLAYERS + 1
    sub = np.flatnonzero(players[r0:r1, c0:c1])
    flat = (sub // (c1 - c0) + r0) * W + sub % (c1 - c0) + c0
    owner = players.ravel()[flat].astype(np.intp)
    depth = depth_mm.ravel()[flat].astype(np.float64)
    count = np.bincount(owner, minlength=K)
    depth_sum = np.bincount(owner, weights=depth, minlength=K)
    surface = surface_m2(owner, depth, K, i)
    column_sum = np.bincount(owner, weights=flat % W, minlength=K)
    row_sum = np.bincount(owner, weights=flat // W, minlength=K)
    in_row = np.bincount(owner * H + flat // W, minlength=K * H).reshape(K, H) > 0
    in_col = np.bincount(owner * W + flat % W, minlength=K * W).reshape(K, W) > 0
    return count, depth_sum, surface, column_sum, row_sum, in_row, in_col


class Tracks:
    """The Segmenter's per-player statistics and choice of the tracked player (a mixin: it
    uses the segmenter's shape, intrinsics, config, frame, players and tracked)."""

    def _observe(self, depth_mm: np.ndarray, players: np.ndarray, boxes: list) -> dict[int, Player]:
        """Each visible player's pixels, centroid and area; their track from whole sightings."""
        if not boxes:
            return {}
        r0 = min(b[0].start for b in boxes)
        r1 = max(b[0].stop for b in boxes)
        c0 = min(b[1].start for b in boxes)
        c1 = max(b[1].stop for b in boxes)
        i = self.intrinsics
        K = MAX_PLAYERS + 1
        if self.reference:
            count, depth_sum, surface, column_sum, row_sum, in_row, in_col = \
                _player_sums(depth_mm, players, r0, r1, c0, c1, i)

            def box(p):
                r = np.flatnonzero(in_row[p])
                q = np.flatnonzero(in_col[p])
                return (int(r[0]), int(r[-1]), int(q[0]), int(q[-1]))
            seen = [(int(p), int(count[p]), depth_sum[p], column_sum[p], row_sum[p],
                     float(surface[p]), box) for p in np.flatnonzero(count)]
        else:
            # the integer sums as Python numbers, each divided as numpy divides its floats
            sums = compiled.player_sums(players, depth_mm, r0, r1, c0, c1, K).tolist()
            seen = [(p, n, float(z), float(u), float(v), z2 * 1e-6 / (i.fx * i.fy),
                     lambda p, box=tuple(box): box)
                    for p, (n, z, z2, u, v, *box) in enumerate(sums) if n]
        visible = {}
        for p, pixels, depth_sum, column_sum, row_sum, area, box in seen:
            player = self.players[p]
            player.pixels = pixels
            player.depth_mm = float(depth_sum / pixels)
            player.u = float(column_sum / pixels)
            player.z_m = player.depth_mm / 1000.0
            player.x_m = float(-(player.u - i.cx) * player.z_m / i.fx)
            player.area_m2 = area
            if player.area_m2 >= self.config.scrap_m2:
                y_m = float(-(row_sum / pixels - i.cy) * player.z_m / i.fy)
                x0, _, z0 = player.track
                if player.full_seen == self.frame - 1:
                    player.vx = 0.7 * player.vx + 0.3 * (player.x_m - x0)
                    player.vz = 0.7 * player.vz + 0.3 * (player.z_m - z0)
                elif player.full_seen < 0:
                    player.size_m2 = player.area_m2
                player.size_m2 = 0.9 * player.size_m2 + 0.1 * player.area_m2
                if player.area_m2 >= 0.7 * player.size_m2:
                    player.box = box(p)
                player.track = (player.x_m, y_m, player.z_m)
                player.full_seen = self.frame
            player.last_seen = self.frame
            visible[p] = player
        return visible

    def _forget(self) -> None:
        for p in [p for p, pl in self.players.items()
                  if self.frame - pl.last_seen > self.config.keep_frames]:
            del self.players[p]
        if self.tracked and self.tracked not in self.players:
            self.tracked = 0

    def _choose_tracked(self, visible: dict[int, Player]) -> None:
        if self.tracked in visible:
            return
        held = self.players.get(self.tracked)
        if held is not None and self.frame - held.last_seen <= self.config.track_grace_frames:
            return                       # hidden for a moment: keep them
        if not visible:
            self.tracked = 0
            return
        cx = self.intrinsics.cx
        fx = self.intrinsics.fx
        # nearest to the centre of the view: the smallest angle off the optical axis
        self.tracked = min(visible, key=lambda p: (abs(visible[p].u - cx) / fx, p))
