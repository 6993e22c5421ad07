"""Finding people in a depth stream: the SDK's per-pixel player index, without the SDK.

`Segmenter.update(depth_mm)` takes one depth frame (uint16 millimetres, 0 = no reading, any
resolution with its intrinsics) and returns a `Segmentation`: a player image (0 = no one,
1..6 = a person, indices stable from frame to frame) and which player is tracked.

Per frame, one module a step:

0. `first_sight` (the first frame only): regions that stand out like a person are held out
   of the background until they move, so that no empty room is needed; where the
   background was already removed, at once;
1. `background`: the static scene's depth per pixel; readings that differ are candidates;
2. `floor`: a plane fitted to the background; candidates on it are dropped;
3. `regions`: candidates split where neighbouring depths jump, labelled, cut pixels joined
   back, and the statistics of the regions;
4. `people`: which region is whom (overlap with the last frame, pieces, new people, people
   seen past an occluder);
5. `grow`: players extended into the background where it holds them (someone who stood
   still while it was learned);
6. `tracks`: each player's statistics and track, and the tracked player.

`segmenter` runs them in that order; `config` holds their settings.
"""

from __future__ import annotations

from .config import MAX_PLAYERS, SegmenterConfig
from .floor import FloorPlane, fit_floor
from .segmenter import Segmenter
from .tracks import Player, Segmentation

__all__ = ["MAX_PLAYERS", "FloorPlane", "Player", "Segmentation", "Segmenter", "SegmenterConfig",
           "fit_floor"]
