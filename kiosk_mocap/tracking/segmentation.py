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
   theirs is that player (several components may be one player: an arm in front
   of the body; a component over two players is split by nearest player); a smaller piece
   (at least `min_piece_m2`) with a point within `attach_m` (3D) of a player's joins them. A new component
   becomes a new player if it is person-sized (`min_area_m2`, `min_height_m`) and not mostly
   continuous with the background around it (uncovered background, the shadow of a person
   during learning, a background that was wrong: those are learned into the background
   at once; so is a group beyond `unknown_max_mm` where the background was never read:
   readings flickering at the edge of the range). A new group at a player's depth, beside them in the image with someone nearer
   in between (no more than `occluder_gap_m` wide), is that player seen past the occluder.
   Indices are the lowest free of 1..6; a player out of sight keeps their index for
   `keep_frames` frames and gets it back when they reappear within `reacquire_m` of where
   they were heading (last position plus smoothed velocity times the frames out of sight).
5. **Tracked** — the player nearest the centre of the view is chosen and kept while present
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
    max_people: int = MAX_PLAYERS


@dataclass
class Player:
    index: int
    pixels: int = 0
    depth_mm: float = 0.0          # mean depth
    u: float = 0.0                 # mean column
    x_m: float = 0.0               # centroid, camera frame
    z_m: float = 0.0
    last_seen: int = -1
    first_seen: int = -1
    vx: float = 0.0                # metres per frame, smoothed
    vz: float = 0.0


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
        candidates = ((d < self._lower) | (d > self._upper)) & (d > 0)
        if self.floor is not None:
            candidates &= d <= self._floor_limit
        players = np.zeros(self.shape, dtype=np.uint8)
        rows = np.flatnonzero(candidates.any(axis=1))
        visible: dict[int, Player] = {}
        if rows.size:
            cols = np.flatnonzero(candidates.any(axis=0))
            box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
            visible = self._people(d, candidates, box, players)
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
        b = self.background.ravel()[flat_pixels]
        c = self.config
        tol = c.tol_mm + c.tol_per_m2 * (b * 1e-3) ** 2
        self._lower.ravel()[flat_pixels] = np.maximum(b - tol, 0).astype(np.uint16)
        self._upper.ravel()[flat_pixels] = np.minimum(b + tol, 65535).astype(np.uint16)

    # -- components -> people -----------------------------------------------------------
    def _people(self, d: np.ndarray, candidates: np.ndarray, box, players: np.ndarray
                ) -> dict[int, Player]:
        c = self.config
        H, W = self.shape
        sub_c = candidates[box]
        sub_d = d[box]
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
        core = sub_c & ~cut
        labels, n = ndimage.label(core)
        if n == 0:
            return {}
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
        height = (vmax - vmin + 1) * zm / fy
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
        split = self._shared_components(overlap, owner, mean_d)
        # what is left: background that was learned wrong, pieces of people, new people
        x_m = -(mean_u - self.intrinsics.cx) * zm / fx
        bg_sub = self.background[box].ravel()[idx]
        behind = (bg_sub == 0) | (sub_d.ravel()[idx] > self._upper[box].ravel()[idx])
        behind_share = np.bincount(l, weights=behind, minlength=n + 1) / np.maximum(count, 1)
        pieces = [int(k) for k in np.argsort(-count[1:]) + 1
                  if not owner[k] and area[k] >= c.min_piece_m2]
        contact = self._background_contact(d, lab, idx, l, n, box, w) if pieces else None
        fresh = []
        for comp in pieces:
            if behind_share[comp] > 0.5 and contact[comp] > c.background_contact:
                # farther than the background, or where it was unknown, and continuing the
                # background around it: what someone covered while it was learned
                self._absorb(d, self._flat(idx[l == comp], box, w))
                continue
            owner[comp] = self._touching_player(comp, l, uu, vv, dd, owner)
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
            if g_contact > c.background_contact:
                continue                  # part of the scene, not someone in front of it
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
                self._behind_occluder(group, g_depth, l, uu, vv, dd, owner, idx, box, (h, w))
            if p:
                owner[group] = p
                continue
            p = self._reacquire(g_depth, g_u, owner)
            if p is None:
                p = self._new_index(owner)
                if p is None:
                    continue
                self.players[p] = Player(p, first_seen=self.frame)
            owner[group] = p
        pix_owner = owner[l]
        for comp, players_in in split.items():
            sel = np.flatnonzero(l == comp)
            pix_owner[sel] = self._nearest_player(players_in, uu[sel], dd[sel])
        keep = pix_owner > 0
        flat = self._flat(idx[keep], box, w)
        players.ravel()[flat] = pix_owner[keep]
        # per-player statistics
        visible = {}
        po = pix_owner[keep]
        if po.size:
            cnt = np.bincount(po, minlength=MAX_PLAYERS + 1)
            sd = np.bincount(po, weights=dd[keep], minlength=MAX_PLAYERS + 1)
            su = np.bincount(po, weights=uu[keep], minlength=MAX_PLAYERS + 1)
            for p in np.flatnonzero(cnt):
                player = self.players[int(p)]
                x0, z0, seen = player.x_m, player.z_m, player.last_seen
                player.pixels = int(cnt[p])
                player.depth_mm = float(sd[p] / cnt[p])
                player.u = float(su[p] / cnt[p])
                player.z_m = player.depth_mm / 1000.0
                player.x_m = float(-(player.u - self.intrinsics.cx) * player.z_m / fx)
                if seen == self.frame - 1:
                    player.vx = 0.7 * player.vx + 0.3 * (player.x_m - x0)
                    player.vz = 0.7 * player.vz + 0.3 * (player.z_m - z0)
                player.last_seen = self.frame
                visible[int(p)] = player
        return visible

    def _flat(self, idx: np.ndarray, box, w: int) -> np.ndarray:
        """Flat indices within the box (w columns wide) -> flat indices in the full image."""
        return (idx // w + box[0].start) * self.shape[1] + (idx % w + box[1].start)

    def _shared_components(self, overlap, owner, mean_d) -> dict[int, list[int]]:
        """Components holding a large part of two or more last-frame players."""
        split = {}
        sizes = {p: pl.pixels for p, pl in self.players.items() if pl.last_seen == self.frame - 1}
        if len(sizes) < 2:
            return split
        for comp in np.flatnonzero(owner):
            inside = [p for p in sizes if overlap[comp, p] > 0.2 * max(sizes[p], 1)
                      and abs(mean_d[comp] - self.players[p].depth_mm) < 2 * self.config.gate_mm]
            # only people at about the same depth touch in one component; one far behind
            # the other is cut off by the depth jump already
            depths = [self.players[p].depth_mm for p in inside]
            if len(inside) > 1 and max(depths) - min(depths) < self.config.gate_mm:
                split[int(comp)] = inside
        return split

    def _nearest_player(self, candidates: list[int], u: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Each pixel to the player whose last centroid (column, depth) is closest."""
        fx = self.intrinsics.fx
        best = np.zeros(u.size, dtype=np.int64)
        best_cost = np.full(u.size, np.inf)
        for p in candidates:
            pl = self.players[p]
            cost = ((u - pl.u) * pl.z_m / fx) ** 2 + ((d - pl.depth_mm) / 1000.0) ** 2
            better = cost < best_cost
            best[better] = p
            best_cost[better] = cost[better]
        return best

    def _background_contact(self, d, lab, idx, l, n, box, w) -> np.ndarray:
        """Per component: the fraction of its outline that continues the background around it
        (a neighbour that is not a candidate, has a reading, and a similar depth)."""
        H, W = self.shape
        full = self._flat(idx, box, w)
        fu, fv = full % W, full // W
        df = d.ravel()
        z = df[full].astype(np.int32)
        thr = z // self.config.jump_div + self.config.jump_mm
        cand_flat = np.zeros(H * W, dtype=bool)
        cand_flat[full] = True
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
        mine = np.flatnonzero(np.isin(l, comp))
        if mine.size > 64:
            mine = mine[:: mine.size // 64]
        pix_owner = owner[l]
        u0, u1 = uu[mine].min(), uu[mine].max()
        v0, v1 = vv[mine].min(), vv[mine].max()
        z = dd[mine].mean() / 1000.0
        mu = self.config.attach_m * i.fx / z
        mv = self.config.attach_m * i.fy / z
        near = np.flatnonzero((pix_owner > 0) & (uu > u0 - mu) & (uu < u1 + mu)
                              & (vv > v0 - mv) & (vv < v1 + mv))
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
        return int(pix_owner[near[k]]) if dist[k] < self.config.attach_m else 0

    def _nearby_player(self, x_m: float, z_m: float, depth_mm: float) -> int:
        """The player of the last frame whose centroid is within attach_m (and whose depth is
        within gate_mm) of this piece, 0 if none."""
        best, best_dist = 0, self.config.attach_m
        for p, pl in self.players.items():
            if pl.last_seen != self.frame - 1 or abs(depth_mm - pl.depth_mm) > self.config.gate_mm:
                continue
            dist = float(np.hypot(x_m - pl.x_m, z_m - pl.z_m))
            if dist < best_dist:
                best, best_dist = p, dist
        return best

    def _new_index(self, owner) -> int | None:
        used = set(self.players) | set(int(o) for o in owner if o)
        for p in range(1, self.config.max_people + 1):
            if p not in used:
                return p
        return None

    def _reacquire(self, depth_mm: float, u: float, owner) -> int | None:
        """A player lost lately, near where this component is."""
        taken = set(int(o) for o in owner if o)
        best, best_dist = None, self.config.reacquire_m
        z = depth_mm / 1000.0
        x = -(u - self.intrinsics.cx) * z / self.intrinsics.fx
        for p, pl in self.players.items():
            if pl.last_seen >= self.frame - 1 or p in taken:
                continue
            gone = self.frame - pl.last_seen
            dist = float(np.hypot(x - pl.x_m - pl.vx * gone, z - pl.z_m - pl.vz * gone))
            if dist < best_dist:
                best, best_dist = p, dist
        return best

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
