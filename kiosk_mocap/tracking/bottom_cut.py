"""A person cut off at the bottom inside the view (a desk, or depth blanked below their
waist): what the forest sees below them.

The forest places each part by where the body goes on around it; trained on whole people,
it takes the lower torso above a cut for the bottom of a body (legs, feet) and everything
above it for the part below its own. Below a cut the body would go on, so the depth image
the forest probes is continued there: each column of the person whose lowest pixel lies on
the cut line keeps its depth straight down, `CONTINUE_M` metres' worth of rows (into the
blank rows, and past the image's last row on rows appended to it). Only the person's own
pixels are classified; the continued ones are context for their probes.

A cut is a silhouette that ends above the image's last row in a wide straight line (at
least `MIN_CUT_M` across over its last `CUT_BAND_M`: a torso cut off, not two feet). Where
the image's last row cuts the person off, the forest is left to itself: it was grown on such
views (a sensor aimed at the body from 1.3 m), and a depth continued there was not.
"""

from __future__ import annotations

import numpy as np

CONTINUE_M = 1.0
MIN_CUT_M = 0.25
CUT_BAND_M = 0.05


def bottom_cut_rows(mask: np.ndarray, depth_mm: np.ndarray, focal: float) -> tuple[int, int] | None:
    """(the silhouette's lowest row, the first row of the cut line) where the person is cut
    off at the bottom, None where they are not (their feet end the silhouette)."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    lowest = int(rows[-1])
    if lowest == mask.shape[0] - 1:
        return None              # the image's own edge: the forest was grown on such views
    z = float(np.median(depth_mm[mask])) / 1000.0
    band = max(1, int(round(CUT_BAND_M * focal / max(z, 0.3))))
    first = max(lowest - band + 1, int(rows[0]))
    widths = mask[first:lowest + 1].sum(axis=1) * z / focal
    return (lowest, first) if widths.min() >= MIN_CUT_M else None


def continue_below(depth_m: np.ndarray, mask: np.ndarray, cut: tuple[int, int],
                   focal: float, background: float) -> np.ndarray:
    """The forest's depth image (metres, `background` off the person) with the person's
    columns on the cut line continued straight down (rows appended where the image ends)."""
    lowest, first = cut
    h, w = depth_m.shape
    z = float(np.median(depth_m[mask]))
    extra = int(np.ceil(CONTINUE_M * focal / max(z, 0.3)))
    stop = lowest + 1 + extra
    out = np.full((max(h, stop), w), background, dtype=np.float32)
    out[:h] = depth_m
    below = mask[first:lowest + 1]
    columns = np.flatnonzero(below.any(axis=0))
    if columns.size == 0:
        return out
    # per column, the depth of its lowest person pixel on the cut line
    last = lowest - np.argmax(below[::-1, columns], axis=0)
    fill = depth_m[last, columns]
    region = out[lowest + 1:stop, columns]
    free = region >= background            # never over someone's (or anything's) own pixel
    region[free] = np.broadcast_to(fill, region.shape)[free]
    out[lowest + 1:stop, columns] = region
    return out
