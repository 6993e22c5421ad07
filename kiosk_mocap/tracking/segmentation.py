"""Finding people in a depth stream: the SDK's per-pixel player index, without the SDK.

`Segmenter.update(depth_mm)` takes one depth frame (uint16 millimetres, 0 = no reading, any
resolution with its intrinsics) and returns a `Segmentation`: a player image (0 = no one,
1..6 = a person, indices stable from frame to frame) and which player is tracked.

Per frame:

1. **Background** — the model holds per pixel the depth of the static scene. It is learned
   from the first `learn_frames` frames as the farthest reading seen (a person who moves
   uncovers what is behind them) and afterwards follows the scene slowly: pixels that belong to
   no one move `update_rate` of the way towards the new reading (every `update_every` frames).
   A reading nearer than the background by more than `tolerance(z)` = `tol_mm` +
   `tol_per_m2` z^2 (the disparity step grows with z^2) is a candidate; so is one farther
   away (the background was wrong there) and one where the background is unknown.
2. **Floor** — a plane fitted to the background (RANSAC over its lower part, normal within 50°
   of the camera's up, then least squares) and every candidate within `floor_mm` of it is
   dropped: feet rest on it, so it must not join them to the room.
3. **Depth continuity** — candidates are split wherever neighbouring depths jump by more
   than `jump_mm` + z / `jump_div` (the pixel on the far side of the jump is cut, labelled
   4-connected, and cut pixels then join a neighbouring component whose depth they continue).
4. **People** — a component that overlaps a player of the last frame (counting only pixels
   whose depth changed by at most `temporal_gate_mm`) at a mean depth within `gate_mm` of
   theirs is that player (several components may be one player: an arm in front of the
   body; a component carrying a tenth or more of two players, e.g. a leg reaching back
   towards someone behind, is split: each pixel keeps the player it carried from the last
   frame, the rest go to the nearest such pixel); a smaller piece
   (at least `min_piece_m2`) with a point within `attach_m` (3D) of a player's joins them. A new component
   becomes a new player if it is person-sized (`min_area_m2`, `min_height_m`) and not mostly
   continuous with the background around it (uncovered background, the shadow of a person
   during learning, a background that was wrong: those are learned into the background
   at once; so is a group beyond `unknown_max_mm` where the background was never read:
   readings flickering at the edge of the range). A new group at a player's depth, beside them in the image with someone nearer
   in between (no more than `occluder_gap_m` wide), is that player seen past the occluder.
   A piece or group within `same_body_m` of a player's centroid on the floor plane, or inside
   the outline they had when last seen (nearly) whole, at their depth, is that player (a
   head or legs seen past someone in front).
   Indices are the lowest free of 1..6. Each player has a track (3D centroid, velocity,
   size, outline) updated only from sightings of at least `scrap_m2`: a player seen only
   as scraps (a hand or a foot beside whoever walks in front of them; the size in pixels
   grows as 1/z^2) is not in view, so the body reappearing within `reacquire_m` of their
   last whole position, or of where their velocity would have taken them, gets their
   index back; an unseen player keeps it for `keep_frames` frames.
5. **The background that holds people** (`_grow`) — the background is the farthest reading
   of the learning frames, so someone standing there all through them is in it, and only
   what they move off that spot differs from it. Once they are found (what moved is
   person-sized), regions of no one's pixels above the floor that continue them in depth
   (or, limb-sized, lie beside them across a gap under `grow_reach_m`), are closed and no
   bigger than a person, join them, if there is evidence the background there is a person:
   a pixel beside it was lately read farther than the learned background (part of the same
   body moved off its spot; furniture never does that), or it was grown into before, or it
   was theirs last frame. They are followed so while they stand still again; grown pixels
   are players, so the slow update never learns them. A group that continues the
   background around it is the scene (step 4), except next to such a lately revealed spot.
6. **Tracked** — the player nearest the centre of the view is chosen and kept while present
   (a moment out of sight, up to `track_grace_frames`, does not count as gone).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from ..sensor.depth import DepthIntrinsics

MAX_PLAYERS = 6
_BIG = np.int16(20000)         # stands for "no reading" in the continuity test: always far


@dataclass(frozen=True)
class SegmenterConfig:
    learn_frames: int = 12
    update_rate: float = 0.08
    update_every: int = 4
    tol_mm: float = 30.0
    tol_per_m2: float = 9.0
    floor_mm: float = 30.0
    jump_mm: int = 50
    jump_div: int = 32           # jump threshold z / 32 (about 3 % of the depth)
    gate_mm: float = 450.0
    temporal_gate_mm: float = 200.0
    min_area_m2: float = 0.05
    min_height_m: float = 0.45
    min_piece_m2: float = 0.002
    attach_m: float = 0.25
    group_m: float = 0.5
    occluder_gap_m: float = 0.9
    unknown_max_mm: float = 4000.0
    background_contact: float = 0.35
    keep_frames: int = 45
    track_grace_frames: int = 10
    reacquire_m: float = 0.8
    scrap_m2: float = 0.05
    same_body_m: float = 0.4
    grow_new_frames: int = 3
    grow_learned_frames: int = 6
    grow_margin_m: float = 0.6
    grow_max_m2: float = 1.2
    grow_max_height_m: float = 2.4
    grow_reach_m: float = 0.5
    grow_piece_m2: float = 0.12
    reveal_frames: int = 90
    still_frames: int = 8
    still_min_m2: float = 0.01
    max_people: int = MAX_PLAYERS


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


@dataclass(frozen=True)
class FloorPlane:
    """a x + b y + c z + d = height above the floor (metres, camera frame, (a, b, c) unit)."""
    normal: tuple[float, float, float]
    offset: float
    inliers: float = 0.0           # fraction of the fitted points on the plane

    def height(self, points: np.ndarray) -> np.ndarray:
        return points @ np.asarray(self.normal) + self.offset


def fit_floor(depth_mm: np.ndarray, intrinsics: DepthIntrinsics,
              rng: np.random.Generator | None = None, samples: int = 3000,
              iterations: int = 200, tolerance_m: float = 0.03,
              max_angle_deg: float = 50.0) -> FloorPlane | None:
    """The floor in a depth image (typically the background model), or None if none is seen.

    RANSAC over points of the lower two thirds of the image: planes whose normal is within
    max_angle_deg of the camera's +Y, below the camera; the one with the most points within
    tolerance_m wins, ties to the lower one, then a least-squares refit on its inliers.
    """
    rng = rng or np.random.default_rng(0)
    d = np.asarray(depth_mm)
    h, w = d.shape
    rows = slice(h // 3, h)
    sub = d[rows]
    idx = np.flatnonzero(sub > 0)
    if idx.size < 50:
        return None
    pick = idx if idx.size <= samples else rng.choice(idx, samples, replace=False)
    v = pick // w + h // 3
    u = pick % w
    z = sub.ravel()[pick] / 1000.0
    pts = np.stack([-(u - intrinsics.cx) * z / intrinsics.fx,
                    -(v - intrinsics.cy) * z / intrinsics.fy, z], axis=1)
    tri = rng.integers(0, len(pts), (iterations, 3))
    a, b, c = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1)
    ok = norm > 1e-9
    n = n[ok] / norm[ok, None]
    a = a[ok]
    n *= np.where(n[:, 1:2] < 0, -1.0, 1.0)           # normals point up
    off = -np.einsum("ij,ij->i", n, a)
    cos_limit = np.cos(np.radians(max_angle_deg))
    good = (n[:, 1] >= cos_limit) & (off > 0.05)        # camera above the plane
    if not good.any():
        return None
    n, off = n[good], off[good]
    dist = np.abs(pts @ n.T + off)                       # (points, planes)
    counts = (dist < tolerance_m).sum(axis=0)
    best = np.flatnonzero(counts == counts.max())
    k = best[np.argmax(off[best])]                       # the lowest of equally good planes
    inliers = dist[:, k] < tolerance_m
    if inliers.sum() < max(30, 0.05 * len(pts)):
        return None
    p = pts[inliers]
    centre = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - centre, full_matrices=False)
    normal = vt[2] * (1.0 if vt[2][1] >= 0 else -1.0)
    if normal[1] < cos_limit:
        return None
    offset = -float(normal @ centre)
    return FloorPlane(tuple(float(x) for x in normal), offset, float(inliers.mean()))


class Segmenter:
    """Background model, floor, people and their indices, one frame at a time."""

    def __init__(self, intrinsics: DepthIntrinsics, config: SegmenterConfig | None = None,
                 floor: FloorPlane | None = None):
        self.intrinsics = intrinsics
        self.config = config or SegmenterConfig()
        self.shape = (intrinsics.height, intrinsics.width)
        h, w = self.shape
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
        self._rx = (-(np.arange(w) - intrinsics.cx) / intrinsics.fx).astype(np.float32)
        self._rng = np.random.default_rng(0)
        self._thresholds()

    # -- background ---------------------------------------------------------------------
    def _thresholds(self) -> None:
        c = self.config
        b = self.background
        tol = c.tol_mm + c.tol_per_m2 * (b * np.float32(1e-3)) ** 2
        known = b > 0
        self._lower = np.where(known, np.maximum(b - tol, 0), 65535).astype(np.uint16)
        self._upper = np.where(known, np.minimum(b + tol, 65535), 65535).astype(np.uint16)

    def _set_floor(self, floor: FloorPlane) -> None:
        """Per pixel, the depth beyond which a reading lies within floor_mm of the floor."""
        self.floor = floor
        h, w = self.shape
        i = self.intrinsics
        a, b, c = floor.normal
        rx = -(np.arange(w) - i.cx) / i.fx
        ry = -(np.arange(h) - i.cy) / i.fy
        g = a * rx[None, :] + b * ry[:, None] + c        # height = z g + offset
        with np.errstate(divide="ignore", invalid="ignore"):
            limit = (self.config.floor_mm / 1000.0 - floor.offset) / g * 1000.0
        limit = np.where(g < -1e-6, limit, 65535.0)
        self._floor_limit = np.clip(limit, 0, 65535).astype(np.uint16)

    # -- one frame ----------------------------------------------------------------------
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
        if rows.size:
            cols = np.flatnonzero(candidates.any(axis=0))
            box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
            if self.frame >= c.learn_frames:       # every such pixel is a candidate: in the box
                np.copyto(self._revealed_at[box], self.frame, where=beyond[box])
            self._people(d, candidates, box, players)
        self._grow_win = None
        self._grow(d, players)
        # players are written only inside these: the statistics need not scan the whole image
        boxes = ([box] if rows.size else []) + ([self._grow_win] if self._grow_win else [])
        visible = self._observe(d, players, boxes)
        self._forget()
        self._choose_tracked(visible)
        if self.frame >= c.learn_frames and self.frame % c.update_every == 0:
            self._follow_background(d, players)
        self._previous = players
        self._previous_depth = d
        return Segmentation(players, self.tracked, visible, self.frame)

    def _learned(self) -> None:
        if not self._fixed_floor:
            floor = fit_floor(self.background.astype(np.uint16), self.intrinsics, self._rng)
            if floor is not None:
                self._set_floor(floor)
        self._thresholds()

    def _follow_background(self, d: np.ndarray, players: np.ndarray) -> None:
        b = self.background
        free = (players == 0) & (d > 0)
        df = d.astype(np.float32)
        rate = np.float32(self.config.update_rate)
        b += np.where(free & (b > 0), (df - b) * rate, 0)
        unknown = free & (b == 0)
        b[unknown] = df[unknown]
        self._thresholds()

    def _absorb(self, d: np.ndarray, flat_pixels: np.ndarray) -> None:
        """Learn these pixels into the background at once (they were background all along)."""
        self.background.ravel()[flat_pixels] = d.ravel()[flat_pixels]
        self._suspect.ravel()[flat_pixels] = False
        b = self.background.ravel()[flat_pixels]
        c = self.config
        tol = c.tol_mm + c.tol_per_m2 * (b * 1e-3) ** 2
        self._lower.ravel()[flat_pixels] = np.maximum(b - tol, 0).astype(np.uint16)
        self._upper.ravel()[flat_pixels] = np.minimum(b + tol, 65535).astype(np.uint16)

    # -- components -> people -----------------------------------------------------------
    def _people(self, d: np.ndarray, candidates: np.ndarray, box, players: np.ndarray) -> None:
        """Label the candidates within box and write each person's index into players."""
        c = self.config
        H, W = self.shape
        sub_c = candidates[box]
        sub_d = d[box]
        h, w = sub_d.shape
        z, thr, cut = self._cuts(sub_d)
        core = sub_c & ~cut
        labels, n = ndimage.label(core)
        if n == 0:
            return
        # re-attach cut candidates to a neighbouring component they continue
        lab = labels.ravel()
        zf = z.ravel()
        thr_f = thr.ravel()
        loose = np.flatnonzero((sub_c & cut).ravel())
        if loose.size:
            lu, lv = loose % w, loose // w
            assigned = np.zeros(loose.size, dtype=np.int32)
            for du, dv_, ok in ((1, 0, lu < w - 1), (-1, 0, lu > 0), (0, 1, lv < h - 1),
                                (0, -1, lv > 0)):
                nb = np.where(ok, loose + du + dv_ * w, loose)
                take = (assigned == 0) & ok & (lab[nb] > 0) & \
                    (np.abs(zf[nb].astype(np.int32) - zf[loose]) <= thr_f[loose])
                assigned[take] = lab[nb[take]]
            lab[loose] = assigned
        idx = np.flatnonzero(lab)
        l = lab[idx]
        dd = sub_d.ravel()[idx].astype(np.float64)
        count = np.bincount(l, minlength=n + 1)
        sum_d = np.bincount(l, weights=dd, minlength=n + 1)
        uu = idx % w + box[1].start
        vv = idx // w + box[0].start
        sum_u = np.bincount(l, weights=uu, minlength=n + 1)
        mean_d = sum_d / np.maximum(count, 1)
        mean_u = sum_u / np.maximum(count, 1)
        vmin = np.full(n + 1, H, dtype=np.int64)
        vmax = np.full(n + 1, -1, dtype=np.int64)
        np.minimum.at(vmin, l, vv)
        np.maximum.at(vmax, l, vv)
        fx, fy = self.intrinsics.fx, self.intrinsics.fy
        zm = mean_d / 1000.0
        area = count * (zm / fx) * (zm / fy)
        touches = (vmin <= 0) | (vmax >= H - 1)
        # overlap with last frame's players
        prev = self._previous[box].ravel()[idx].astype(np.int64)
        # a pixel carries last frame's player only if its depth continues in time
        moved = np.abs(dd - self._previous_depth[box].ravel()[idx]) > c.temporal_gate_mm
        prev[moved] = 0
        overlap = np.bincount(l * (MAX_PLAYERS + 1) + prev,
                              minlength=(n + 1) * (MAX_PLAYERS + 1)).reshape(n + 1, -1)
        owner = np.zeros(n + 1, dtype=np.int64)
        for p, player in self.players.items():
            if player.last_seen != self.frame - 1:
                continue
            ov = overlap[:, p].copy()
            ov[0] = 0
            gated = (ov > 0) & (np.abs(mean_d - player.depth_mm) < c.gate_mm)
            for comp in np.flatnonzero(gated):
                other = owner[comp]
                if other == 0 or overlap[comp, p] > overlap[comp, other]:
                    owner[comp] = p
        split = self._shared_components(overlap, owner, count, zm)
        # what is left: background that was learned wrong, pieces of people, new people
        x_m = -(mean_u - self.intrinsics.cx) * zm / fx
        bg_sub = self.background[box].ravel()[idx]
        behind = (bg_sub == 0) | (sub_d.ravel()[idx] > self._upper[box].ravel()[idx])
        behind_share = np.bincount(l, weights=behind, minlength=n + 1) / np.maximum(count, 1)
        pieces = [int(k) for k in np.argsort(-count[1:]) + 1
                  if not owner[k] and area[k] >= c.min_piece_m2]
        contact = self._background_contact(d, lab, idx, l, n, box, w, pieces) if pieces else None
        fresh = []
        for comp in pieces:
            if behind_share[comp] > 0.5 and contact[comp] > c.background_contact:
                # farther than the background, or where it was unknown, and continuing the
                # background around it: what someone covered while it was learned
                self._absorb(d, self._flat(idx[l == comp], box, w))
                continue
            owner[comp] = self._touching_player(comp, l, uu, vv, dd, owner) or \
                self._same_body(mean_d[comp], mean_u[comp], (vmin[comp] + vmax[comp]) / 2)
            if not owner[comp]:
                fresh.append(comp)
        for group in self._groups(fresh, x_m, zm, vmin, vmax):
            g_area = area[group].sum()
            g_height = (vmax[group].max() - vmin[group].min() + 1) * \
                float(np.average(zm[group], weights=count[group])) / fy
            g_touch = touches[group].any()
            if g_area < c.min_area_m2 or (g_height < c.min_height_m and not g_touch):
                continue
            g_contact = float(np.average(contact[group], weights=count[group]))
            g_behind = float(np.average(behind_share[group], weights=count[group]))
            if g_contact > c.background_contact and (g_behind > 0.5 or not self._revealed_near(
                    self._flat(idx[np.isin(l, group)], box, w))):
                # part of the scene, not someone in front of it; unless something beside it
                # just moved off a spot the background holds: then what it continues may be
                # the still rest of a person who was there while the background was learned
                continue
            g_depth = float(np.average(mean_d[group], weights=count[group]))
            g_u = float(np.average(mean_u[group], weights=count[group]))
            if g_depth > c.unknown_max_mm and \
                    float(np.average(behind_share[group], weights=count[group])) > 0.5:
                # readings flickering at the edge of the range where the background was never
                # read: background, not someone (nothing that near goes unread while learning)
                for comp in group:
                    self._absorb(d, self._flat(idx[l == comp], box, w))
                continue
            p = self._touching_player(group, l, uu, vv, dd, owner) or \
                self._behind_occluder(group, g_depth, l, uu, vv, dd, owner, idx, box, (h, w)) or \
                self._same_body(g_depth, g_u, (vmin[group].min() + vmax[group].max()) / 2)
            if p:
                owner[group] = p
                continue
            p = self._reacquire(g_depth, g_u, owner, area)
            if p is None:
                p = self._new_index(owner)
                if p is None:
                    continue
                self.players[p] = Player(p, first_seen=self.frame)
            owner[group] = p
        pix_owner = owner[l]
        for comp, players_in in split.items():
            sel = np.flatnonzero(l == comp)
            pix_owner[sel] = self._split_by_seeds(players_in, prev[sel], uu[sel], vv[sel])
        keep = pix_owner > 0
        flat = self._flat(idx[keep], box, w)
        players.ravel()[flat] = pix_owner[keep]

    def _cuts(self, sub_d: np.ndarray):
        """Depth as int16 (no reading = far), the continuity threshold per pixel, and the
        pixels on the far side of a jump to a 4-neighbour."""
        c = self.config
        h, w = sub_d.shape
        z = np.where(sub_d > 0, sub_d.astype(np.int16), _BIG)
        thr = (z >> 5) + np.int16(c.jump_mm) if c.jump_div == 32 else \
            (z // c.jump_div + c.jump_mm).astype(np.int16)
        cut = np.zeros((h, w), dtype=bool)
        dh = z[:, 1:] - z[:, :-1]
        th = np.minimum(thr[:, 1:], thr[:, :-1])
        cut[:, 1:] |= dh > th
        cut[:, :-1] |= dh < -th
        dv = z[1:, :] - z[:-1, :]
        tv = np.minimum(thr[1:, :], thr[:-1, :])
        cut[1:, :] |= dv > tv
        cut[:-1, :] |= dv < -tv
        return z, thr, cut

    def _flat(self, idx: np.ndarray, box, w: int) -> np.ndarray:
        """Flat indices within the box (w columns wide) -> flat indices in the full image."""
        return (idx // w + box[0].start) * self.shape[1] + (idx % w + box[1].start)

    def _shared_components(self, overlap, owner, count, zm) -> dict[int, list[int]]:
        """Components that carry a real share of two or more last-frame players (at least a
        tenth of the component and at least min_piece_m2 each): people touching in the image
        at a continuous depth, which can happen at any distance between them (a leg reaching
        back towards someone walking behind), so it is not gated by their mean depths."""
        split = {}
        live = [p for p, pl in self.players.items() if pl.last_seen == self.frame - 1]
        if len(live) < 2:
            return split
        i = self.intrinsics
        piece = self.config.min_piece_m2 * i.fx * i.fy / np.maximum(zm, 0.1) ** 2
        for comp in np.flatnonzero(owner):
            need = max(0.1 * count[comp], piece[comp])
            inside = [p for p in live if overlap[comp, p] >= need]
            if len(inside) > 1:
                split[int(comp)] = inside
        return split

    @staticmethod
    def _split_by_seeds(players_in: list[int], prev: np.ndarray, u: np.ndarray, v: np.ndarray
                        ) -> np.ndarray:
        """The pixels of one component shared by several players: each pixel that carries one
        of them from the last frame (depth continuous in time) keeps them, the rest go to the
        nearest such pixel in the image, so the boundary follows the people's outlines
        instead of a line between their centroids."""
        seed = np.where(np.isin(prev, players_in), prev, 0)
        if not seed.any():
            return np.full(u.size, players_in[0], dtype=np.int64)
        u0, v0 = u.min(), v.min()
        grid = np.zeros((v.max() - v0 + 1, u.max() - u0 + 1), dtype=np.int64)
        grid[v - v0, u - u0] = seed
        unseeded = grid == 0
        _, (iv, iu) = ndimage.distance_transform_edt(unseeded, return_indices=True)
        return grid[iv, iu][v - v0, u - u0]

    def _background_contact(self, d, lab, idx, l, n, box, w, comps) -> np.ndarray:
        """Per component of `comps` (0 for the others): the fraction of its outline that
        continues the background around it (a neighbour that is not a candidate, has a
        reading, and a similar depth)."""
        H, W = self.shape
        full = self._flat(idx, box, w)
        cand_flat = np.zeros(H * W, dtype=bool)
        cand_flat[full] = True
        mine = np.isin(l, comps)            # the outlines asked for; the rest are not walked
        full, l = full[mine], l[mine]
        fu, fv = full % W, full // W
        df = d.ravel()
        z = df[full].astype(np.int32)
        thr = z // self.config.jump_div + self.config.jump_mm
        outline = np.zeros(n + 1)
        contact = np.zeros(n + 1)
        for du, dv, ok in ((1, 0, fu < W - 1), (-1, 0, fu > 0), (0, 1, fv < H - 1),
                           (0, -1, fv > 0)):
            nb = np.where(ok, full + du + dv * W, full)
            edge = ok & ~cand_flat[nb]
            outline += np.bincount(l, weights=edge, minlength=n + 1)
            dn = df[nb].astype(np.int32)
            touch = edge & (dn > 0) & (np.abs(dn - z) <= thr) & \
                (np.abs(dn - self.background.ravel()[nb]) <= thr)
            contact += np.bincount(l, weights=touch, minlength=n + 1)
        return contact / np.maximum(outline, 1)

    def _groups(self, comps: list[int], x_m, z_m, vmin, vmax) -> list[list[int]]:
        """Components that make one body: centroids within group_m of each other (on the
        floor plane) with overlapping rows, joined transitively."""
        parent = {k: k for k in comps}

        def root(k):
            while parent[k] != k:
                parent[k] = parent[parent[k]]
                k = parent[k]
            return k

        g = self.config.group_m
        for i, a in enumerate(comps):
            for b in comps[i + 1:]:
                if np.hypot(x_m[a] - x_m[b], z_m[a] - z_m[b]) < g and \
                        vmin[a] <= vmax[b] + 2 and vmin[b] <= vmax[a] + 2:
                    parent[root(b)] = root(a)
        groups: dict[int, list[int]] = {}
        for k in comps:
            groups.setdefault(root(k), []).append(k)
        return sorted(groups.values(), key=lambda grp: -len(grp))

    def _behind_occluder(self, group, depth_mm, l, uu, vv, dd, owner, idx, box, shape) -> int:
        """A player at this group's depth, near it across the image, with someone nearer in
        between: the same person seen on both sides of whoever walks in front of them.

        Along the image line from the group's centroid to the player's nearest pixel, most of
        the pixels that belong to neither must be another player nearer by gate_mm / 2."""
        c = self.config
        i = self.intrinsics
        pix_owner = owner[l]
        own = np.zeros(shape, dtype=np.int64)
        own.ravel()[idx] = pix_owner
        near_depth = np.zeros(shape)
        near_depth.ravel()[idx] = dd
        in_group = np.isin(l, group)
        gu, gv = uu[in_group].mean(), vv[in_group].mean()
        z = depth_mm / 1000.0
        for p in np.unique(pix_owner[pix_owner > 0]):
            mine = np.flatnonzero(pix_owner == p)
            p_depth = dd[mine].mean()
            if abs(p_depth - depth_mm) > c.gate_mm:
                continue
            gap = np.hypot((uu[mine] - gu) / i.fx, (vv[mine] - gv) / i.fy) * z
            k = mine[int(np.argmin(gap))]
            if gap.min() > c.occluder_gap_m:
                continue
            t = np.linspace(0.0, 1.0, 24)
            su = np.clip(np.rint(gu + t * (uu[k] - gu)).astype(int) - box[1].start, 0, shape[1] - 1)
            sv = np.clip(np.rint(gv + t * (vv[k] - gv)).astype(int) - box[0].start, 0, shape[0] - 1)
            o = own[sv, su]
            between = o != p
            others = between & (o > 0) & (near_depth[sv, su] < min(depth_mm, p_depth) - c.gate_mm / 2)
            free = between & (o == 0)
            if others.sum() >= 3 and 2 * others.sum() >= free.sum():
                return int(p)
        return 0

    def _touching_player(self, comp, l, uu, vv, dd, owner) -> int:
        """The player (among components owned so far) with a point within attach_m of this
        piece in 3D, the nearest if several; 0 if none. Samples keep it cheap."""
        i = self.intrinsics
        mine = np.flatnonzero(l == comp if np.isscalar(comp) else np.isin(l, comp))
        if mine.size > 64:
            mine = mine[:: mine.size // 64]
        u0, u1 = uu[mine].min(), uu[mine].max()
        v0, v1 = vv[mine].min(), vv[mine].max()
        z = dd[mine].mean() / 1000.0
        mu = self.config.attach_m * i.fx / z
        mv = self.config.attach_m * i.fy / z
        # the box around the piece first, then who owns what in it (most pixels are outside)
        near = np.flatnonzero((uu > u0 - mu) & (uu < u1 + mu) & (vv > v0 - mv) & (vv < v1 + mv))
        near = near[owner[l[near]] > 0]
        if near.size == 0:
            return 0
        if near.size > 800:
            near = near[:: near.size // 800]

        def xyz(sel):
            zz = dd[sel] / 1000.0
            return np.stack([-(uu[sel] - i.cx) * zz / i.fx, -(vv[sel] - i.cy) * zz / i.fy, zz], 1)

        a, b = xyz(mine), xyz(near)
        dist = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)).min(axis=0)
        k = int(np.argmin(dist))
        return int(owner[l[near[k]]]) if dist[k] < self.config.attach_m else 0

    def _new_index(self, owner) -> int | None:
        used = set(self.players) | set(int(o) for o in owner if o)
        for p in range(1, self.config.max_people + 1):
            if p not in used:
                return p
        return None

    def _revealed_near(self, flat: np.ndarray) -> bool:
        """Whether pixels within a few pixels of these were revealed in the last
        reveal_frames frames (read farther than the learned background)."""
        H, W = self.shape
        v, u = flat // W, flat % W
        win = (slice(max(v.min() - 3, 0), min(v.max() + 4, H)),
               slice(max(u.min() - 3, 0), min(u.max() + 4, W)))
        recent = self._revealed_at[win] >= self.frame - self.config.reveal_frames
        if not recent.any():
            return False
        mask = np.zeros(recent.shape, dtype=bool)
        mask[v - win[0].start, u - win[1].start] = True
        return int((ndimage.binary_dilation(mask, iterations=3) & recent & ~mask).sum()) >= 3

    def _same_body(self, depth_mm: float, u: float, v: float) -> int:
        """A player seen last frame whose centroid is within same_body_m of this piece's
        (horizontally; and within half a tall body vertically): their head or legs reappearing
        past someone in front, 0 if none. Two people do not stand that close: a body is about
        0.3 m deep."""
        i = self.intrinsics
        z = depth_mm / 1000.0
        x = -(u - i.cx) * z / i.fx
        y = -(v - i.cy) * z / i.fy
        best, best_dist = 0, self.config.same_body_m
        for p, pl in self.players.items():
            if pl.last_seen != self.frame - 1 or pl.full_seen < 0:
                continue
            tx, ty, tz = pl.track
            if abs(z - tz) < self.config.gate_mm / 1000.0:
                # inside the outline they had when last seen (nearly) whole, moved on by their
                # velocity: a foot or a hand seen past whoever is in front of them
                gone = self.frame - pl.full_seen
                shift = pl.vx * gone * i.fx / max(tz, 0.5)
                pad = 0.1 * i.fx / max(tz, 0.5)
                r0, r1, c0, c1 = pl.box
                if r0 - pad <= v <= r1 + pad and c0 - pad <= u - (-shift) <= c1 + pad:
                    return p
            if abs(y - ty) > 1.1:
                continue
            dist = float(np.hypot(x - tx, z - tz))
            if dist < best_dist:
                best, best_dist = p, dist
        return best

    def _reacquire(self, depth_mm: float, u: float, owner: np.ndarray, area: np.ndarray
                   ) -> int | None:
        """The known player this new person-sized group is, if any: one not in view so far this
        frame (unseen, or seen only as scraps: less than scrap_m2 of them), whose track puts
        them within reacquire_m of the group (on the floor plane) where they were last seen
        whole, or where their velocity since would have taken them.

        Scraps must not count as the person being in view: when someone walks in front of a
        player, pieces of a hand or a foot stay visible beside the occluder, keep the player's
        index by overlap, and would otherwise make the reappearing body a new person."""
        owned = np.bincount(owner, weights=area, minlength=MAX_PLAYERS + 1)
        best, best_dist = None, self.config.reacquire_m
        z = depth_mm / 1000.0
        x = -(u - self.intrinsics.cx) * z / self.intrinsics.fx
        for p, pl in self.players.items():
            if owned[p] >= self.config.scrap_m2 or pl.full_seen < 0:
                continue
            gone = self.frame - pl.full_seen
            tx, _, tz = pl.track
            dist = min(float(np.hypot(x - tx, z - tz)),
                       float(np.hypot(x - tx - pl.vx * gone, z - tz - pl.vz * gone)))
            if dist < best_dist:
                best, best_dist = p, dist
        return best

    # -- people the background model holds --------------------------------------------
    def _grow(self, d: np.ndarray, players: np.ndarray) -> None:
        """Extend players into the background where it holds them.

        The background is learned as the farthest reading of the first frames, so a person who
        stands on one spot through them is in it: afterwards only what they move off that spot
        is a candidate, and the rest of them (often most) would be lost to the background for
        as long as they stay. Here a region of no one's pixels above the floor (matching the
        background, or candidate scraps left out) joins a player when
        - it is closed and no bigger than a person: it does not reach the edge of a window
          grow_margin_m around them, area <= grow_max_m2, height <= grow_max_height_m (the
          wall is never taken, the floor is cut off by its plane);
        - it touches them: 4-neighbours within the depth-jump threshold, or, for a piece the
          size of a limb (<= grow_piece_m2), across a gap of at most grow_reach_m (a far arm
          seen only past the chest);
        - and there is evidence that the background there holds a person, not furniture:
          something next to it was revealed (read farther than the learned background, in
          the last reveal_frames frames: a part of the same body moved off the spot it held
          while the background was learned; a box never does that), for a player first seen
          within grow_new_frames; or most of its static pixels were grown into before (the
          suspect pixels); or most of it was this player in the last frame, at their depth,
          and it still touches them (or nothing of them moves at all: someone standing
          perfectly still after they were found).
        Grown pixels are players, so the slow background update never learns them; when the
        person leaves the spot the reading goes farther than the background and is learned.
        """
        c = self.config
        f = self.frame
        # new: first seen within grow_new_frames, or while the background was being learned
        # (then nothing can have been revealed yet: they get until grow_learned_frames after)
        new = {p for p, pl in self.players.items()
               if pl.first_seen == f or (pl.last_seen == f - 1 and (
                   f - pl.first_seen <= c.grow_new_frames or
                   (pl.first_seen < c.learn_frames and f < c.learn_frames + c.grow_learned_frames)))}
        still = {p for p, pl in self.players.items()
                 if f - pl.grown_at <= c.still_frames and pl.last_seen == f - 1}
        eligible = sorted(new | still)
        if not eligible:
            return
        H, W = self.shape
        i = self.intrinsics
        lut = np.zeros(256, dtype=bool)
        lut[eligible] = True
        mine = lut[players] | lut[self._previous]
        rows = np.flatnonzero(mine.any(axis=1))
        if rows.size == 0:
            return
        cols = np.flatnonzero(mine.any(axis=0))
        near_mm = max(min([self.players[p].depth_mm for p in eligible
                           if self.players[p].depth_mm > 0] or [1000.0]) * 0.85, 500.0)
        mu = int(c.grow_margin_m * i.fx * 1000.0 / near_mm)
        mv = int(c.grow_margin_m * i.fy * 1000.0 / near_mm)
        r0, r1 = max(rows[0] - mv, 0), min(rows[-1] + 1 + 3 * mv, H)   # the feet are below
        c0, c1 = max(cols[0] - mu, 0), min(cols[-1] + 1 + mu, W)
        win = (slice(r0, r1), slice(c0, c1))
        sub_d = d[win]
        P = players[win]
        z, thr, cut = self._cuts(sub_d)
        free = (sub_d > 0) & (P == 0)
        if self.floor is not None:
            free &= sub_d <= self._floor_limit[win]
        labels, n = ndimage.label(free & ~cut)
        if n == 0:
            return
        K = MAX_PLAYERS + 1
        N = (n + 1) * K
        recent = self._revealed_at[win] >= f - c.reveal_frames
        h, w = labels.shape
        contact = np.zeros(N)
        beside = np.zeros(N)
        revealed = np.zeros(n + 1)
        reach = int(c.grow_reach_m * 1000)
        links = []                               # (region, neighbouring region, continuous)
        # neighbours one and two pixels away (4 directions): two as well, because the far side
        # of a jump is cut and would otherwise keep a piece from ever touching what is in
        # front of it. Only pixels at the border of a region can have a neighbour that is
        # not of it, so the pairs are gathered for those alone.
        offsets = ((0, 1), (0, -1), (1, 0), (-1, 0), (0, 2), (0, -2), (2, 0), (-2, 0))
        Lp = np.pad(labels, 2)
        Pp = np.pad(P, 2)
        wp = w + 4
        # two regions are never 4-adjacent (they would be one), so a pixel with a neighbour
        # of another region or a player within two pixels has a pixel of no region there
        zero = np.pad(labels == 0, 2, constant_values=True)
        border = np.zeros((h, w), dtype=bool)
        for dv, du in offsets:
            border |= zero[2 + dv:2 + dv + h, 2 + du:2 + du + w]
        bi = np.flatnonzero(border & (labels > 0))
        pf = (bi // w + 2) * wp + bi % w + 2
        Lf, Pf = Lp.ravel(), Pp.ravel()
        Zf = np.pad(z, 2, constant_values=_BIG).ravel().astype(np.int32)
        Tf = np.pad(thr, 2, constant_values=np.int16(c.jump_mm)).ravel()
        Rf = np.pad(recent, 2).ravel()
        la, za, ta = Lf[pf].astype(np.int64), Zf[pf], Tf[pf]
        for dv, du in offsets:
            nf = pf + dv * wp + du
            lb, pb = Lf[nf], Pf[nf].astype(np.int64)
            gap = np.abs(za - Zf[nf])
            step = abs(dv) + abs(du) == 1
            cont = gap <= np.minimum(ta, Tf[nf])
            near = gap <= reach
            pair = pb > 0
            if step:
                ok = pair & cont
                contact += np.bincount(la[ok] * K + pb[ok], minlength=N)
                other = Rf[nf] & (lb != la)
                revealed += np.bincount(la[other], minlength=n + 1)
            ok = pair & near
            beside += np.bincount(la[ok] * K + pb[ok], minlength=N)
            across = (lb > 0) & (lb != la) & near
            if across.any():
                links.append(np.stack([la[across], lb[across], step & cont[across]], axis=1))
        contact = contact.reshape(n + 1, K)
        beside = beside.reshape(n + 1, K)
        # regions reaching the window's edge (inside the image) are the room, not a body
        closed = np.ones(n + 1, dtype=bool)
        for line, inside in ((labels[0], r0 > 0), (labels[-1], r1 < H), (labels[:, 0], c0 > 0),
                             (labels[:, -1], c1 < W)):
            if inside:
                closed[line] = False
        prev_px = lut[self._previous[win]] & (labels > 0)
        prev = np.bincount(labels[prev_px].astype(np.int64) * K + self._previous[win][prev_px],
                           minlength=N).reshape(n + 1, K)
        relevant = closed & ((beside.sum(axis=1) > 0) | (prev.sum(axis=1) > 0))
        if links:
            linked = np.zeros(n + 1, dtype=bool)
            linked[np.concatenate(links)[:, 0]] = True
            relevant |= closed & linked
        relevant[0] = False
        if not relevant.any():
            return
        lab = np.where(relevant[labels], labels, 0).ravel()
        sel = np.flatnonzero(lab)
        l = lab[sel]
        count = np.bincount(l, minlength=n + 1)
        matches = ((sub_d >= self._lower[win]) & (sub_d <= self._upper[win])).ravel()[sel]
        held = np.bincount(l, weights=matches, minlength=n + 1)
        suspect = np.bincount(l, weights=self._suspect[win].ravel()[sel] & matches,
                              minlength=n + 1)
        dd = sub_d.ravel()[sel].astype(np.float64)
        area = np.bincount(l, weights=dd * dd, minlength=n + 1) * 1e-6 / (i.fx * i.fy)
        mean_d = np.bincount(l, weights=dd, minlength=n + 1) / np.maximum(count, 1)
        h, w = labels.shape
        vv = sel // w
        vmin = np.full(n + 1, h, dtype=np.int64)
        vmax = np.full(n + 1, -1, dtype=np.int64)
        np.minimum.at(vmin, l, vv)
        np.maximum.at(vmax, l, vv)
        height = (vmax - vmin + 1) * mean_d * 1e-3 / i.fy
        ok = relevant & (area <= c.grow_max_m2) & (height <= c.grow_max_height_m)
        ok[0] = False
        pd = sub_d[P > 0].astype(np.float64)
        live = np.bincount(P[P > 0], weights=pd * pd, minlength=K) * 1e-6 / (i.fx * i.fy)
        owner = np.zeros(n + 1, dtype=np.int64)
        best = np.zeros(n + 1)
        was_held = (suspect >= 0.5 * np.maximum(held, 1)) & (held > 0)
        proven = np.zeros(K, dtype=bool)
        for p in eligible:
            pl = self.players[p]
            touching = ok & ((contact[:, p] >= 2) |
                             ((beside[:, p] >= 2) & (area <= c.grow_piece_m2)))
            proven[p] = p in new and bool((touching & (revealed >= 3)).any())
            by_touch = touching & (proven[p] | was_held)
            by_previous = ok & (prev[:, p] > 0.5 * count) & \
                (np.abs(mean_d - pl.depth_mm) < c.gate_mm) & \
                (touching | (live[p] < c.scrap_m2))
            score = np.where(by_previous, count, 0) + np.where(by_touch, beside[:, p] + 1, 0)
            take = (by_touch | by_previous) & (score > best)
            owner[take] = p
            best[take] = score[take]
        if not owner.any():
            return
        if links:
            # regions that touch a grown region (not the player's moving pixels) are theirs too:
            # a far arm beside a still chest that was itself in the background
            # Unique rows as one integer each: np.unique(axis=0) sorts structured rows, ~10x slower.
            link = np.concatenate(links).astype(np.int64)
            code = np.unique((link[:, 0] * (n + 1) + link[:, 1]) * 2 + link[:, 2])
            ka, kb, kc = code // 2 // (n + 1), code // 2 % (n + 1), (code % 2).astype(bool)
            for _ in range(3):
                src = owner[kb]
                join = (owner[ka] == 0) & (src > 0) & ok[ka] & \
                    (kc | (area[ka] <= c.grow_piece_m2)) & (proven[src] | was_held[ka])
                if not join.any():
                    break
                owner[ka[join]] = src[join]
        grown = owner[labels]
        # the pixels cut at a jump that still continue a grown region or a player join it
        loose = np.flatnonzero((free & cut).ravel())
        if loose.size:
            g = np.where(grown > 0, grown, P).ravel()
            zf = z.ravel()
            tf = thr.ravel()
            lu, lv = loose % w, loose // w
            got = np.zeros(loose.size, dtype=np.int64)
            for du, dv, inside in ((1, 0, lu < w - 1), (-1, 0, lu > 0), (0, 1, lv < h - 1),
                                   (0, -1, lv > 0)):
                nb = np.where(inside, loose + du + dv * w, loose)
                take = (got == 0) & inside & lut[g[nb]] & \
                    (np.abs(zf[nb].astype(np.int32) - zf[loose]) <= tf[loose])
                got[take] = g[nb[take]]
            grown.ravel()[loose] = got
        hit = grown > 0
        P[hit] = grown[hit]
        self._grow_win = win
        self._suspect[win] |= hit
        gd = sub_d[hit].astype(np.float64)
        grown_m2 = np.bincount(grown[hit], weights=gd * gd, minlength=K) * 1e-6 / (i.fx * i.fy)
        for p in np.flatnonzero(grown_m2 >= c.still_min_m2):
            # the spot may hold them again when they return to the pose they had there, or
            # after an occlusion; a second after the last of it was left, it no longer does
            # (edge scraps picked up on the way do not count: they would keep this running)
            self.players[int(p)].grown_at = f

    # -- per-player statistics ----------------------------------------------------------
    def _observe(self, d: np.ndarray, players: np.ndarray, boxes: list) -> dict[int, Player]:
        """Each visible player's pixels, centroid and area; their track from whole sightings."""
        if not boxes:
            return {}
        r0 = min(b[0].start for b in boxes)
        r1 = max(b[0].stop for b in boxes)
        c0 = min(b[1].start for b in boxes)
        c1 = max(b[1].stop for b in boxes)
        sub = np.flatnonzero(players[r0:r1, c0:c1])
        flat = (sub // (c1 - c0) + r0) * self.shape[1] + sub % (c1 - c0) + c0
        if flat.size == 0:
            return {}
        i = self.intrinsics
        W = self.shape[1]
        po = players.ravel()[flat].astype(np.intp)
        dd = d.ravel()[flat].astype(np.float64)
        K = MAX_PLAYERS + 1
        cnt = np.bincount(po, minlength=K)
        sd = np.bincount(po, weights=dd, minlength=K)
        sd2 = np.bincount(po, weights=dd * dd, minlength=K)
        su = np.bincount(po, weights=flat % W, minlength=K)
        sv = np.bincount(po, weights=flat // W, minlength=K)
        H = self.shape[0]
        in_row = np.bincount(po * H + flat // W, minlength=K * H).reshape(K, H) > 0
        in_col = np.bincount(po * W + flat % W, minlength=K * W).reshape(K, W) > 0
        visible = {}
        for p in np.flatnonzero(cnt):
            player = self.players[int(p)]
            player.pixels = int(cnt[p])
            player.depth_mm = float(sd[p] / cnt[p])
            player.u = float(su[p] / cnt[p])
            player.z_m = player.depth_mm / 1000.0
            player.x_m = float(-(player.u - i.cx) * player.z_m / i.fx)
            player.area_m2 = float(sd2[p] * 1e-6 / (i.fx * i.fy))
            if player.area_m2 >= self.config.scrap_m2:
                y_m = float(-(sv[p] / cnt[p] - i.cy) * player.z_m / i.fy)
                x0, _, z0 = player.track
                if player.full_seen == self.frame - 1:
                    player.vx = 0.7 * player.vx + 0.3 * (player.x_m - x0)
                    player.vz = 0.7 * player.vz + 0.3 * (player.z_m - z0)
                elif player.full_seen < 0:
                    player.size_m2 = player.area_m2
                player.size_m2 = 0.9 * player.size_m2 + 0.1 * player.area_m2
                if player.area_m2 >= 0.7 * player.size_m2:
                    r = np.flatnonzero(in_row[p])
                    q = np.flatnonzero(in_col[p])
                    player.box = (int(r[0]), int(r[-1]), int(q[0]), int(q[-1]))
                player.track = (player.x_m, y_m, player.z_m)
                player.full_seen = self.frame
            player.last_seen = self.frame
            visible[int(p)] = player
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
