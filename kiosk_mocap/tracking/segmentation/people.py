"""People: which component of the candidates is whom.

A component that overlaps a player of the last frame (counting only pixels whose depth changed
by at most `temporal_gate_mm`) at a mean depth within `gate_mm` of theirs is that player
(several components may be one player: an arm in front of the body; a component carrying a
tenth or more of two players, e.g. a leg reaching back towards someone behind, is split: each
pixel keeps the player it carried from the last frame, the rest go to the nearest such pixel);
a smaller piece (at least `min_piece_m2`) with a point within `attach_m` (3D) of a player's
joins them. A new component becomes a new player if it is person-sized (`min_area_m2`,
`min_height_m`) and not mostly continuous with the background around it (uncovered
background, the shadow of a person during learning, a background that was wrong: those are
learned into the background at once; so is a group beyond `unknown_max_mm` where the
background was never read: readings flickering at the edge of the range). A new group at a
player's depth, beside them in the image with someone nearer in between (no more than
`occluder_gap_m` wide), is that player seen past the occluder. A piece or group within
`same_body_m` of a player's centroid on the floor plane, or inside the outline they had when
last seen (nearly) whole, at their depth, is that player (a head or legs seen past someone in
front). Indices are the lowest free of 1..6. A group that continues the background around it
is the scene, except next to a lately revealed spot (grow.py).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from .config import MAX_PLAYERS
from . import compiled
from .regions import NO_READING, RegionStats, cuts, image_flat, reattach_cut
from .tracks import Player


class People:
    """The Segmenter's ownership rules (a mixin: it uses the segmenter's state)."""

    def _people(self, depth_mm: np.ndarray, candidates: np.ndarray, box, players: np.ndarray
                ) -> None:
        """Label the candidates within box and write each person's index into players."""
        c = self.config
        image_rows, image_columns = self.shape
        found = self._regions(depth_mm, candidates, box)
        if found is None:
            return
        regions, previous, overlap, behind_share = found
        count = regions.bins - 1
        region = regions.region
        mean_mm, mean_m, area = regions.mean_mm, regions.mean_m, regions.flat_area_m2
        touches = (regions.top <= 0) | (regions.bottom >= image_rows - 1)
        owner = np.zeros(count + 1, dtype=np.int64)
        for p, player in self.players.items():
            if player.last_seen != self.frame - 1:
                continue
            gated = (overlap[:, p] > 0) & (np.abs(mean_mm - player.depth_mm) < c.gate_mm)
            gated[0] = False
            comps = np.flatnonzero(gated)
            other = owner[comps]
            # the component goes to whoever of them it carries most of
            wins = (other == 0) | (overlap[comps, p] > overlap[comps, other])
            owner[comps[wins]] = p
        split = self._shared_components(overlap, owner, regions.count, mean_m)
        # what is left: background that was learned wrong, pieces of people, new people
        x_m = -(regions.mean_u - self.intrinsics.cx) * mean_m / self.intrinsics.fx
        largest_first = np.argsort(-regions.count[1:]) + 1
        pieces = largest_first[(owner[largest_first] == 0) &
                               (area[largest_first] >= c.min_piece_m2)].tolist()
        contact = self._background_contact(depth_mm, regions, pieces) if pieces else None
        unmoved = self._unmoved(regions, count) if pieces and self._released.any() else \
            np.zeros(count + 1, dtype=bool)
        fresh = []
        for comp in pieces:
            if unmoved[comp] or (
                    behind_share[comp] > 0.5 and contact[comp] > c.background_contact):
                # farther than the background, or where it was unknown, and continuing the
                # background around it: what someone covered while it was learned; or
                # what stood out beside a person on the first frame and never moved
                self._absorb(depth_mm, regions.image_index(region == comp, image_columns))
                continue
            owner[comp] = self._touching_player(comp, regions, owner) or self._same_body(
                mean_mm[comp], regions.mean_u[comp], (regions.top[comp] + regions.bottom[comp]) / 2)
            if not owner[comp]:
                fresh.append(comp)
        for group in self._groups(fresh, x_m, mean_m, regions.top, regions.bottom):
            weights = regions.count[group]
            group_area = area[group].sum()
            group_height = (regions.bottom[group].max() - regions.top[group].min() + 1) * \
                float(np.average(mean_m[group], weights=weights)) / self.intrinsics.fy
            if group_area < c.min_area_m2 or (group_height < c.min_height_m and
                                              not touches[group].any()):
                continue
            group_contact = float(np.average(contact[group], weights=weights))
            group_behind = float(np.average(behind_share[group], weights=weights))
            if group_contact > c.background_contact and (group_behind > 0.5 or not self._revealed_near(
                    regions.image_index(np.isin(region, group), image_columns))):
                # part of the scene, not someone in front of it; unless something beside it
                # just moved off a spot the background holds: then what it continues may be
                # the still rest of a person who was there while the background was learned
                continue
            group_mm = float(np.average(mean_mm[group], weights=weights))
            group_u = float(np.average(regions.mean_u[group], weights=weights))
            if group_mm > c.unknown_max_mm and group_behind > 0.5:
                # readings flickering at the edge of the range where the background was never
                # read: background, not someone (nothing that near goes unread while learning)
                for comp in group:
                    self._absorb(depth_mm, regions.image_index(region == comp, image_columns))
                continue
            middle_row = (regions.top[group].min() + regions.bottom[group].max()) / 2
            p = self._touching_player(group, regions, owner) or \
                self._behind_occluder(group, group_mm, regions, owner) or \
                self._same_body(group_mm, group_u, middle_row)
            if p:
                owner[group] = p
                continue
            p = self._reacquire(group_mm, group_u, owner, area)
            if p is None:
                p = self._new_index(owner)
                if p is None:
                    continue
                self.players[p] = Player(p, first_seen=self.frame)
            owner[group] = p
        if self.reference:
            pixel_owner = owner[region]
            for comp, players_in in split.items():
                pixels = np.flatnonzero(region == comp)
                pixel_owner[pixels] = self._split_by_seeds(
                    players_in, previous[pixels], regions.columns[pixels], regions.rows[pixels])
            keep = pixel_owner > 0
            players.ravel()[regions.image_index(keep, image_columns)] = pixel_owner[keep]
            return
        compiled.write_players(players, regions.rows, regions.columns, region, owner)
        for comp, players_in in split.items():
            pixels = np.flatnonzero(region == comp)
            rows, columns = regions.rows[pixels], regions.columns[pixels]
            players[rows, columns] = self._split_by_seeds(players_in, previous[pixels], columns,
                                                          rows)

    def _regions(self, depth_mm: np.ndarray, candidates: np.ndarray, box
                 ) -> tuple[RegionStats, np.ndarray, np.ndarray, np.ndarray] | None:
        """The candidates within box cut at depth jumps (`regions`), labelled, the cut pixels
        joined back: (the regions' statistics; per region pixel the last frame's player it
        carries, 0 where its depth moved by more than temporal_gate_mm: a pixel carries a
        player only if its depth continues in time; per region the pixels carrying each
        player (count + 1, 7); per region the share of its pixels read farther than the
        background or where it is unknown), None for no region. In two compiled passes
        (`compiled.regions_of`, `compiled.people_pixels`), or with `reference` in numpy."""
        c = self.config
        image_rows = self.shape[0]
        if not self.reference:
            labels, count, _, _ = compiled.regions_of(
                depth_mm, candidates, box[0].start, box[0].stop, box[1].start, box[1].stop,
                c.jump_mm, c.jump_div, NO_READING)
            if count == 0:
                return None
            pixels = compiled.people_pixels(
                labels, depth_mm, box[0].start, box[1].start, count + 1, image_rows,
                self._previous, self._previous_depth, self.background, self._upper,
                c.temporal_gate_mm, MAX_PLAYERS + 1)
            regions = RegionStats.of_labels(labels, depth_mm, count, box, image_rows,
                                            self.intrinsics, pixels)
            previous, overlap, behind = pixels[compiled.REGION_ARRAYS:]
            return regions, previous, overlap, behind / np.maximum(regions.count, 1)
        box_candidates = candidates[box]
        box_depth = depth_mm[box]
        depth, threshold, cut = cuts(box_depth, c, reference=True)
        labels, count = ndimage.label(box_candidates & ~cut)
        if count == 0:
            return None
        label_flat = labels.ravel()
        loose = np.flatnonzero((box_candidates & cut).ravel())
        if loose.size:
            any_component = np.arange(count + 1) > 0
            label_flat[loose] = reattach_cut(loose, label_flat, any_component, depth.ravel(),
                                             threshold.ravel(), box_depth.shape)
        index = np.flatnonzero(label_flat)
        region = label_flat[index]
        regions = RegionStats(region, index, box_depth.ravel()[index], count, box,
                              box_depth.shape[1], image_rows, self.intrinsics)
        bins = count + 1
        previous = self._previous[box].ravel()[index].astype(np.int64)
        moved = np.abs(regions.depth - self._previous_depth[box].ravel()[index]) > c.temporal_gate_mm
        previous[moved] = 0
        overlap = np.bincount(region * (MAX_PLAYERS + 1) + previous,
                              minlength=bins * (MAX_PLAYERS + 1)).reshape(bins, -1)
        box_background = self.background[box].ravel()[index]
        behind = (box_background == 0) | (box_depth.ravel()[index] > self._upper[box].ravel()[index])
        behind_share = np.bincount(region, weights=behind, minlength=bins) / \
            np.maximum(regions.count, 1)
        return regions, previous, overlap, behind_share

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

    def _background_contact(self, depth_mm, regions: RegionStats, comps) -> np.ndarray:
        """Per component of `comps` (0 for the others): the fraction of its outline that
        continues the background around it (a neighbour that is not a candidate, has a
        reading, and a similar depth). In one compiled pass (`compiled.background_contact`),
        or with `reference` in numpy."""
        if not self.reference:
            chosen = np.zeros(regions.bins, dtype=bool)
            chosen[comps] = True
            box = regions.box
            contact, outline = compiled.background_contact(
                regions.labels, box[0].start, box[1].start, regions.region, regions.rows,
                regions.columns, chosen, depth_mm, self.background, self.config.jump_mm,
                self.config.jump_div, regions.bins)
            return contact / np.maximum(outline, 1)
        H, W = self.shape
        n = regions.bins - 1
        full = image_flat(regions.index, regions.box, regions.width, W)
        cand_flat = np.zeros(H * W, dtype=bool)
        cand_flat[full] = True
        mine = np.isin(regions.region, comps)   # the outlines asked for; the rest are not walked
        full, l = full[mine], regions.region[mine]
        fu, fv = full % W, full // W
        df = depth_mm.ravel()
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

    def _behind_occluder(self, group, depth_mm: float, regions: RegionStats, owner) -> int:
        """A player at this group's depth, near it across the image, with someone nearer in
        between: the same person seen on both sides of whoever walks in front of them.

        Along the image line from the group's centroid to the player's nearest pixel, most of
        the pixels that belong to neither must be another player nearer by gate_mm / 2."""
        c = self.config
        i = self.intrinsics
        region, columns, rows, depth = regions.region, regions.columns, regions.rows, regions.depth
        index, box = regions.index, regions.box
        shape = (box[0].stop - box[0].start, regions.width)
        pix_owner = owner[region]
        own = np.zeros(shape, dtype=np.int64)
        own.ravel()[index] = pix_owner
        near_depth = np.zeros(shape)
        near_depth.ravel()[index] = depth
        in_group = np.isin(region, group)
        gu, gv = columns[in_group].mean(), rows[in_group].mean()
        z = depth_mm / 1000.0
        for p in np.unique(pix_owner[pix_owner > 0]):
            mine = np.flatnonzero(pix_owner == p)
            p_depth = depth[mine].mean()
            if abs(p_depth - depth_mm) > c.gate_mm:
                continue
            gap = np.hypot((columns[mine] - gu) / i.fx, (rows[mine] - gv) / i.fy) * z
            k = mine[int(np.argmin(gap))]
            if gap.min() > c.occluder_gap_m:
                continue
            t = np.linspace(0.0, 1.0, 24)
            su = np.clip(np.rint(gu + t * (columns[k] - gu)).astype(int) - box[1].start, 0, shape[1] - 1)
            sv = np.clip(np.rint(gv + t * (rows[k] - gv)).astype(int) - box[0].start, 0, shape[0] - 1)
            o = own[sv, su]
            between = o != p
            others = between & (o > 0) & (near_depth[sv, su] < min(depth_mm, p_depth) - c.gate_mm / 2)
            free = between & (o == 0)
            if others.sum() >= 3 and 2 * others.sum() >= free.sum():
                return int(p)
        return 0

    def _touching_player(self, comp, regions: RegionStats, owner) -> int:
        """The player (among components owned so far) with a point within attach_m of this
        piece in 3D, the nearest if several; 0 if none. Samples keep it cheap. Compiled
        (`compiled.touching`), or with `reference` in numpy."""
        i = self.intrinsics
        if not self.reference:
            chosen = np.zeros(regions.bins, dtype=bool)
            chosen[comp] = True
            return int(compiled.touching(chosen, regions.region, regions.rows, regions.columns,
                                         regions.depth, owner, float(self.config.attach_m),
                                         float(i.fx), float(i.fy), float(i.cx), float(i.cy)))
        region, columns, rows, depth = regions.region, regions.columns, regions.rows, regions.depth
        mine = np.flatnonzero(region == comp if np.isscalar(comp) else np.isin(region, comp))
        if mine.size > 64:
            mine = mine[:: mine.size // 64]
        u0, u1 = columns[mine].min(), columns[mine].max()
        v0, v1 = rows[mine].min(), rows[mine].max()
        z = depth[mine].mean() / 1000.0
        mu = self.config.attach_m * i.fx / z
        mv = self.config.attach_m * i.fy / z
        # the box around the piece first, then who owns what in it (most pixels are outside)
        near = np.flatnonzero((columns > u0 - mu) & (columns < u1 + mu) & (rows > v0 - mv) & (rows < v1 + mv))
        near = near[owner[region[near]] > 0]
        if near.size == 0:
            return 0
        if near.size > 800:
            near = near[:: near.size // 800]

        def xyz(sel):
            zz = depth[sel] / 1000.0
            return np.stack([-(columns[sel] - i.cx) * zz / i.fx, -(rows[sel] - i.cy) * zz / i.fy, zz], 1)

        a, b = xyz(mine), xyz(near)
        dist = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)).min(axis=0)
        k = int(np.argmin(dist))
        return int(owner[region[near[k]]]) if dist[k] < self.config.attach_m else 0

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
