"""The background that holds people: players extended into the background where it holds them.

The background is the farthest reading of the learning frames, so someone standing there all
through them is in it, and only what they move off that spot differs from it. Once they are
found (what moved is person-sized), regions of no one's pixels above the floor that continue
them in depth (or, limb-sized, lie beside them across a gap under `grow_reach_m`), are closed
and no bigger than a person, join them, if there is evidence the background there is a person:
a pixel beside it was lately read farther than the learned background (part of the same body
moved off its spot; furniture never does that), or it was grown into before, or it was theirs
last frame. They are followed so while they stand still again; grown pixels are players, so
the slow update never learns them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from . import compiled
from .config import MAX_PLAYERS
from .regions import NO_READING, RegionStats, cuts, reattach_cut, surface_m2

_SLOTS = MAX_PLAYERS + 1        # player indices 0..6 (0 = no one)
# Neighbours one and two pixels away in the four directions (row step, column step): two as
# well, because the far side of a jump is cut and would otherwise keep a piece from ever
# touching what is in front of it.
_NEAR_OFFSETS = ((0, 1), (0, -1), (1, 0), (-1, 0), (0, 2), (0, -2), (2, 0), (-2, 0))


@dataclass
class _FreeRegions:
    """No one's pixels above the floor in the window, cut at depth jumps and labelled."""
    window: tuple[slice, slice]
    depth_mm: np.ndarray         # (h, w) uint16, the window's readings
    players: np.ndarray          # (h, w) uint8, a view into the frame's player image
    depth: np.ndarray            # (h, w) int16, as regions.cuts gives it
    threshold: np.ndarray        # (h, w) int16
    cut: np.ndarray              # (h, w) bool
    free: np.ndarray             # (h, w) bool
    labels: np.ndarray           # (h, w) int32, 0 = none
    count: int


@dataclass
class _BorderPairs:
    """What touches each region, counted over the pixels at its border."""
    contact: np.ndarray          # (count + 1, 7): 4-neighbours of a player at a continuous depth
    beside: np.ndarray           # (count + 1, 7): neighbours (1-2 px) of a player within reach
    revealed: np.ndarray         # (count + 1,): 4-neighbours of another region lately revealed
    links: np.ndarray | None     # (k, 3): region, neighbouring region, 4-adjacent and continuous


class Grow:
    """The Segmenter's growing into the background (a mixin: it uses the segmenter's state)."""

    def _grow(self, depth_mm: np.ndarray, players: np.ndarray) -> tuple[slice, slice] | None:
        """Extend players into the background where it holds them; the window grown in, or
        None when nothing was.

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
        new, eligible = self._eligible()
        if not eligible:
            return None
        is_eligible = np.zeros(256, dtype=bool)
        is_eligible[eligible] = True
        window = self._window(players, is_eligible, eligible)
        if window is None:
            return None
        free = self._free_regions(depth_mm, players, window)
        if free is None:
            return None
        pairs = self._border_pairs(free, players)
        closed = self._closed(free)
        previous = self._previous[window]
        previous_pixels = is_eligible[previous] & (free.labels > 0)
        bins = (free.count + 1) * _SLOTS
        was_theirs = np.bincount(free.labels[previous_pixels].astype(np.int64) * _SLOTS +
                                 previous[previous_pixels], minlength=bins
                                 ).reshape(free.count + 1, _SLOTS)
        relevant = closed & ((pairs.beside.sum(axis=1) > 0) | (was_theirs.sum(axis=1) > 0))
        if pairs.links is not None:
            linked = np.zeros(free.count + 1, dtype=bool)
            linked[pairs.links[:, 0]] = True
            relevant |= closed & linked
        relevant[0] = False
        if not relevant.any():
            return None
        if self.reference:
            region_flat = np.where(relevant[free.labels], free.labels, 0).ravel()
            index = np.flatnonzero(region_flat)
            regions = RegionStats(region_flat[index], index, free.depth_mm.ravel()[index],
                                  free.count, window, free.labels.shape[1], self.shape[0],
                                  self.intrinsics)
        else:
            regions = RegionStats.of_labels(np.where(relevant[free.labels], free.labels, 0),
                                            depth_mm, free.count, window, self.shape[0],
                                            self.intrinsics)
        person_sized = relevant & (regions.surface_m2 <= self.config.grow_max_m2) & \
            (regions.height_m <= self.config.grow_max_height_m)
        person_sized[0] = False
        was_held = self._was_held(free, regions)
        owner, proven = self._claim(free, pairs, regions, was_theirs, person_sized, was_held,
                                    new, eligible)
        if not owner.any():
            return None
        if pairs.links is not None:
            self._spread_along_links(owner, pairs.links, free.count, person_sized, was_held,
                                     proven, regions.surface_m2)
        grown = owner[free.labels]
        # the pixels cut at a jump that still continue a grown region or a player join it
        if self.reference:
            loose = np.flatnonzero((free.free & free.cut).ravel())
            if loose.size:
                grown_or_player = np.where(grown > 0, grown, free.players).ravel()
                grown.ravel()[loose] = reattach_cut(loose, grown_or_player, is_eligible,
                                                    free.depth.ravel(), free.threshold.ravel(),
                                                    free.labels.shape)
        else:
            compiled.reattach(np.where(grown > 0, grown, free.players), free.free & free.cut,
                              free.depth, free.threshold, is_eligible, grown)
        self._commit(free, grown)
        return window

    def _eligible(self) -> tuple[set[int], list[int]]:
        """(the new players, every player that may grow): new ones, first seen within
        grow_new_frames, or while the background was being learned (then nothing can have
        been revealed yet: they get until grow_learned_frames after), and those grown into
        within still_frames."""
        c = self.config
        f = self.frame
        new = {p for p, pl in self.players.items()
               if pl.first_seen == f or (pl.last_seen == f - 1 and (
                   f - pl.first_seen <= c.grow_new_frames or
                   (pl.first_seen < c.learn_frames and f < c.learn_frames + c.grow_learned_frames)))}
        still = {p for p, pl in self.players.items()
                 if f - pl.grown_at <= c.still_frames and pl.last_seen == f - 1}
        return new, sorted(new | still)

    def _window(self, players: np.ndarray, is_eligible: np.ndarray, eligible: list[int]
                ) -> tuple[slice, slice] | None:
        """The eligible players' pixels (this frame's and the last) with grow_margin_m around,
        three times that below (the feet); None when they have none."""
        c = self.config
        image_rows, image_columns = self.shape
        if self.reference:
            theirs = is_eligible[players] | is_eligible[self._previous]
            rows = np.flatnonzero(theirs.any(axis=1))
            if rows.size == 0:
                return None
            columns = np.flatnonzero(theirs.any(axis=0))
            top, bottom, left, right = rows[0], rows[-1] + 1, columns[0], columns[-1] + 1
        else:
            top, bottom, left, right = compiled.extent(players, self._previous, is_eligible)
            if bottom == 0:
                return None
        nearest_mm = max(min([self.players[p].depth_mm for p in eligible
                              if self.players[p].depth_mm > 0] or [1000.0]) * 0.85, 500.0)
        margin_u = int(c.grow_margin_m * self.intrinsics.fx * 1000.0 / nearest_mm)
        margin_v = int(c.grow_margin_m * self.intrinsics.fy * 1000.0 / nearest_mm)
        return (slice(max(top - margin_v, 0), min(bottom + 3 * margin_v, image_rows)),
                slice(max(left - margin_u, 0), min(right + margin_u, image_columns)))

    def _free_regions(self, depth_mm: np.ndarray, players: np.ndarray, window
                      ) -> _FreeRegions | None:
        """No one's pixels above the floor in the window, cut at depth jumps and labelled;
        None when there are none. In one compiled pass (`compiled.free_regions`), or with
        `reference` in numpy."""
        window_depth = depth_mm[window]
        window_players = players[window]
        if self.reference:
            depth, threshold, cut = cuts(window_depth, self.config, reference=True)
            free = (window_depth > 0) & (window_players == 0)
            if self.floor is not None:
                free &= window_depth <= self._floor_limit[window]
            labels, count = ndimage.label(free & ~cut)
        else:
            # without a floor the limit is 65535 everywhere: every reading is within it
            depth, threshold, cut, free, labels, count = compiled.free_regions(
                depth_mm, players, self._floor_limit, window[0].start, window[0].stop,
                window[1].start, window[1].stop, self.config.jump_mm, self.config.jump_div,
                NO_READING)
        if count == 0:
            return None
        return _FreeRegions(window, window_depth, window_players, depth, threshold, cut, free,
                            labels, count)

    def _border_pairs(self, free: _FreeRegions, players: np.ndarray) -> _BorderPairs:
        """Contact, nearness and revealed pixels between each region and its neighbours. Only
        pixels at the border of a region can have a neighbour that is not of it, so the pairs
        are gathered for those alone. In one compiled pass (`compiled.border_pairs`), or with
        `reference` in numpy."""
        c = self.config
        labels, count = free.labels, free.count
        if not self.reference:
            contact, beside, revealed, links = compiled.border_pairs(
                labels, count, free.depth, free.threshold, players, self._revealed_at,
                free.window[0].start, free.window[1].start, self.frame - c.reveal_frames,
                int(c.grow_reach_m * 1000), np.int16(c.jump_mm), NO_READING, _SLOTS)
            return _BorderPairs(contact, beside, revealed, links if len(links) else None)
        bins = (count + 1) * _SLOTS
        h, w = labels.shape
        recent = self._revealed_at[free.window] >= self.frame - c.reveal_frames
        contact = np.zeros(bins)
        beside = np.zeros(bins)
        revealed = np.zeros(count + 1)
        reach = int(c.grow_reach_m * 1000)
        links = []
        padded_labels = np.pad(labels, 2).ravel()
        padded_players = np.pad(free.players, 2).ravel()
        padded_width = w + 4
        # two regions are never 4-adjacent (they would be one), so a pixel with a neighbour
        # of another region or a player within two pixels has a pixel of no region there
        unlabelled = np.pad(labels == 0, 2, constant_values=True)
        border = np.zeros((h, w), dtype=bool)
        for dv, du in _NEAR_OFFSETS:
            border |= unlabelled[2 + dv:2 + dv + h, 2 + du:2 + du + w]
        border_index = np.flatnonzero(border & (labels > 0))
        at = (border_index // w + 2) * padded_width + border_index % w + 2
        padded_depth = np.pad(free.depth, 2, constant_values=NO_READING).ravel().astype(np.int32)
        padded_threshold = np.pad(free.threshold, 2, constant_values=np.int16(c.jump_mm)).ravel()
        padded_recent = np.pad(recent, 2).ravel()
        region = padded_labels[at].astype(np.int64)
        depth, threshold = padded_depth[at], padded_threshold[at]
        for dv, du in _NEAR_OFFSETS:
            neighbour = at + dv * padded_width + du
            other_region = padded_labels[neighbour]
            player = padded_players[neighbour].astype(np.int64)
            gap = np.abs(depth - padded_depth[neighbour])
            step = abs(dv) + abs(du) == 1
            continuous = gap <= np.minimum(threshold, padded_threshold[neighbour])
            near = gap <= reach
            is_player = player > 0
            if step:
                touching = is_player & continuous
                contact += np.bincount(region[touching] * _SLOTS + player[touching], minlength=bins)
                other = padded_recent[neighbour] & (other_region != region)
                revealed += np.bincount(region[other], minlength=count + 1)
            close = is_player & near
            beside += np.bincount(region[close] * _SLOTS + player[close], minlength=bins)
            across = (other_region > 0) & (other_region != region) & near
            if across.any():
                links.append(np.stack([region[across], other_region[across],
                                       step & continuous[across]], axis=1))
        return _BorderPairs(contact.reshape(count + 1, _SLOTS), beside.reshape(count + 1, _SLOTS),
                            revealed, np.concatenate(links) if links else None)

    def _closed(self, free: _FreeRegions) -> np.ndarray:
        """Per region, whether it stays inside the window: one reaching the window's edge
        (inside the image) is the room, not a body."""
        (r0, r1), (c0, c1) = ((s.start, s.stop) for s in free.window)
        image_rows, image_columns = self.shape
        labels = free.labels
        closed = np.ones(free.count + 1, dtype=bool)
        for line, inside in ((labels[0], r0 > 0), (labels[-1], r1 < image_rows),
                             (labels[:, 0], c0 > 0), (labels[:, -1], c1 < image_columns)):
            if inside:
                closed[line] = False
        return closed

    def _was_held(self, free: _FreeRegions, regions: RegionStats) -> np.ndarray:
        """Per region, whether most of its pixels that match the background were grown into
        before (the suspect pixels)."""
        window = free.window
        matches = ((free.depth_mm >= self._lower[window]) &
                   (free.depth_mm <= self._upper[window])).ravel()[regions.index]
        held = np.bincount(regions.region, weights=matches, minlength=regions.bins)
        suspect = np.bincount(regions.region,
                              weights=self._suspect[window].ravel()[regions.index] & matches,
                              minlength=regions.bins)
        return (suspect >= 0.5 * np.maximum(held, 1)) & (held > 0)

    def _claim(self, free: _FreeRegions, pairs: _BorderPairs, regions: RegionStats,
               was_theirs: np.ndarray, person_sized: np.ndarray, was_held: np.ndarray,
               new: set[int], eligible: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """(owner per region, 0 = none; per player whether what was revealed beside them
        proves the background holds them): each eligible player claims the regions they touch
        with evidence, or that were theirs last frame; the best score wins a region."""
        c = self.config
        surface = regions.surface_m2
        player_pixels = free.players > 0
        live = surface_m2(free.players[player_pixels],
                          free.depth_mm[player_pixels].astype(np.float64), _SLOTS, self.intrinsics)
        owner = np.zeros(regions.bins, dtype=np.int64)
        best = np.zeros(regions.bins)
        proven = np.zeros(_SLOTS, dtype=bool)
        for p in eligible:
            player = self.players[p]
            touching = person_sized & ((pairs.contact[:, p] >= 2) |
                                       ((pairs.beside[:, p] >= 2) & (surface <= c.grow_piece_m2)))
            proven[p] = p in new and bool((touching & (pairs.revealed >= 3)).any())
            by_touch = touching & (proven[p] | was_held)
            by_previous = person_sized & (was_theirs[:, p] > 0.5 * regions.count) & \
                (np.abs(regions.mean_mm - player.depth_mm) < c.gate_mm) & \
                (touching | (live[p] < c.scrap_m2))
            score = np.where(by_previous, regions.count, 0) + \
                np.where(by_touch, pairs.beside[:, p] + 1, 0)
            take = (by_touch | by_previous) & (score > best)
            owner[take] = p
            best[take] = score[take]
        return owner, proven

    def _spread_along_links(self, owner: np.ndarray, links: np.ndarray, count: int,
                            person_sized: np.ndarray, was_held: np.ndarray, proven: np.ndarray,
                            surface: np.ndarray) -> None:
        """Regions that touch a grown region (not the player's moving pixels) are theirs too
        (in place, three steps out): a far arm beside a still chest that was itself in the
        background."""
        # Unique rows as one integer each: np.unique(axis=0) sorts structured rows, ~10x slower.
        link = links.astype(np.int64)
        code = np.unique((link[:, 0] * (count + 1) + link[:, 1]) * 2 + link[:, 2])
        region, neighbour = code // 2 // (count + 1), code // 2 % (count + 1)
        continuous = (code % 2).astype(bool)
        for _ in range(3):
            source = owner[neighbour]
            join = (owner[region] == 0) & (source > 0) & person_sized[region] & \
                (continuous | (surface[region] <= self.config.grow_piece_m2)) & \
                (proven[source] | was_held[region])
            if not join.any():
                break
            owner[region[join]] = source[join]

    def _commit(self, free: _FreeRegions, grown: np.ndarray) -> None:
        """Write the grown pixels into the player image, mark them suspect, and note who was
        grown into (enough of them, still_min_m2) this frame."""
        hit = grown > 0
        free.players[hit] = grown[hit]
        self._suspect[free.window] |= hit
        grown_m2 = surface_m2(grown[hit], free.depth_mm[hit].astype(np.float64), _SLOTS,
                              self.intrinsics)
        for p in np.flatnonzero(grown_m2 >= self.config.still_min_m2):
            # the spot may hold them again when they return to the pose they had there, or
            # after an occlusion; a second after the last of it was left, it no longer does
            # (edge scraps picked up on the way do not count: they would keep this running)
            self.players[int(p)].grown_at = self.frame
