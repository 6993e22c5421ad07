"""The segmenter's settings: distances in metres or millimetres as their names say, areas in
square metres of surface seen (a pixel covers (z / fx) (z / fy) at depth z), times in frames
(30 a second)."""

from __future__ import annotations

from dataclasses import dataclass

MAX_PLAYERS = 6


@dataclass(frozen=True)
class SegmenterConfig:
    # -- background (background.py) --
    learn_frames: int = 12
    """Frames the background is learned from at the start (the farthest reading seen)."""
    update_rate: float = 0.08
    """Share of the way no one's pixels move towards the new reading, every update_every frames."""
    update_every: int = 4
    tol_mm: float = 30.0
    """A reading nearer than the background by more than tol_mm + tol_per_m2 z^2 is a candidate."""
    tol_per_m2: float = 9.0
    # -- people in view from the first frame (first_sight.py) --
    first_sight_free: float = 0.7
    """A region on the first frame stands out (is kept out of the background) when at least
    this share of its outline borders no reading, the floor or something farther."""
    first_sight_group_mm: float = 500.0
    """Regions beside each other in the image and this near in mean depth are one body."""
    first_sight_moved_m2: float = 0.01
    """Such a region is released from the background once this much of its inside moved."""
    # -- floor (floor.py) --
    floor_mm: float = 30.0
    """Candidates within this of the floor plane are dropped (feet rest on it)."""
    # -- depth continuity (regions.py) --
    jump_mm: int = 50
    """Neighbours whose depths differ by more than jump_mm + z / jump_div are cut apart."""
    jump_div: int = 32           # jump threshold z / 32 (about 3 % of the depth)
    # -- people (people.py) --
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
    # -- tracks (tracks.py) --
    keep_frames: int = 45
    track_grace_frames: int = 10
    reacquire_m: float = 0.8
    scrap_m2: float = 0.05
    same_body_m: float = 0.4
    # -- the background that holds people (grow.py) --
    grow_new_frames: int = 3
    """A player first seen this many frames ago or fewer is new: what was revealed beside a
    region proves it is them."""
    grow_learned_frames: int = 6
    """A player found while the background was learned stays new this long after learning."""
    grow_margin_m: float = 0.6
    """The window a region must stay inside: this far around the player (three times below:
    the feet)."""
    grow_max_m2: float = 1.2
    """The largest region that can be part of a person."""
    grow_max_height_m: float = 2.4
    """The tallest region that can be part of a person."""
    grow_reach_m: float = 0.5
    """A limb-sized region (at most grow_piece_m2) may join across a depth gap this wide."""
    grow_piece_m2: float = 0.12
    """The largest region that joins across a gap rather than by continuous depth."""
    reveal_frames: int = 90
    """A pixel read farther than the background counts as lately revealed for this long."""
    still_frames: int = 8
    """A player grown into within this many frames is followed so while they stand still."""
    still_min_m2: float = 0.01
    """The grown surface that counts as being held by the background (edge scraps do not)."""
    max_people: int = MAX_PLAYERS
