"""The background model: per pixel the depth of the static scene (float32 mm, 0 = unknown)
and the band around it within which a reading is the scene.

It is learned from the first `learn_frames` frames as the farthest reading of no one (a
person who moves uncovers what is behind them; someone who was there from the first frame is
held out of it, `first_sight`) and afterwards follows the scene slowly: pixels that belong
to no one move `update_rate` of the way towards the new reading (every `update_every` frames).
A reading nearer than the background by more than `tolerance(z)` = `tol_mm` + `tol_per_m2` z^2
(the disparity step grows with z^2) is a candidate; so is one farther away (the background was
wrong there) and one where the background is unknown.
"""

from __future__ import annotations

import numpy as np

from .config import SegmenterConfig


def thresholds(background: np.ndarray, config: SegmenterConfig) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) uint16 mm: readings outside [lower, upper] differ from the background;
    65535 for both where it is unknown (every reading is then nearer)."""
    c = config
    tolerance = c.tol_mm + c.tol_per_m2 * (background * np.float32(1e-3)) ** 2
    known = background > 0
    lower = np.where(known, np.maximum(background - tolerance, 0), 65535).astype(np.uint16)
    upper = np.where(known, np.minimum(background + tolerance, 65535), 65535).astype(np.uint16)
    return lower, upper


def follow(background: np.ndarray, depth_mm: np.ndarray, players: np.ndarray,
           rate: float) -> None:
    """Move no one's pixels `rate` of the way towards the new reading (in place); learn the
    reading at once where the background is unknown."""
    free = (players == 0) & (depth_mm > 0)
    reading = depth_mm.astype(np.float32)
    background += np.where(free & (background > 0), (reading - background) * np.float32(rate), 0)
    unknown = free & (background == 0)
    background[unknown] = reading[unknown]


def absorb(background: np.ndarray, lower: np.ndarray, upper: np.ndarray, depth_mm: np.ndarray,
           flat_pixels: np.ndarray, config: SegmenterConfig) -> None:
    """Learn these pixels (flat indices) into the background at once, with their band."""
    background.ravel()[flat_pixels] = depth_mm.ravel()[flat_pixels]
    learned = background.ravel()[flat_pixels]
    c = config
    tolerance = c.tol_mm + c.tol_per_m2 * (learned * 1e-3) ** 2
    lower.ravel()[flat_pixels] = np.maximum(learned - tolerance, 0).astype(np.uint16)
    upper.ravel()[flat_pixels] = np.minimum(learned + tolerance, 65535).astype(np.uint16)
