"""The live view's pictures on a `cells.Canvas`: silhouette, skeleton, joint spheres, lines.

Points are (x, y) in the canvas's pixel grid: x across its C columns, y down its 2R pixel rows
(two a cell), floats, NaN for "not there". Joints are in the Kinect order of `skeleton`.
"""

from __future__ import annotations

import numpy as np

from ..skeleton import BONE_CHILD, BONE_PARENT, TrackingState
from .cells import UNICODE, Canvas, Glyphs, coverage
from .palette import Code, sphere_code

# A third: a limb one mask pixel wide, shrunk as far as 2/3, still covers that much of some
# pixel wherever it falls; a half would drop it where it straddles two.
MASK_SHARE = 1 / 3
STATE_CODES = {TrackingState.TRACKED: Code.TRACKED, TrackingState.INFERRED: Code.INFERRED,
               TrackingState.NOT_TRACKED: Code.NOT_TRACKED}


def sample_lines(p0: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The grid points of the segments from p0 to p1, (N, 2) each, all in one pair of arrays:
    per segment one point per step along its longer axis, so a line has no gaps (a DDA line,
    as Bresenham's without the branches), and no Python loop over the segments."""
    p0, p1 = np.asarray(p0, np.float64), np.asarray(p1, np.float64)
    delta = p1 - p0
    steps = (np.abs(delta).max(axis=1, initial=0.0) + 1).astype(np.intp)
    segment = np.repeat(np.arange(len(steps)), steps + 1)
    first = np.cumsum(steps + 1) - (steps + 1)
    k = np.arange(len(segment)) - first[segment]
    # k / steps as np.linspace(0, 1, steps + 1) computes it, the end exactly 1.
    s = k * (1.0 / steps)[segment]
    s[first + steps] = 1.0
    xs = np.floor(p0[segment, 0] + delta[segment, 0] * s).astype(np.intp)
    ys = np.floor(p0[segment, 1] + delta[segment, 1] * s).astype(np.intp)
    return xs, ys


def sample_line(x0: float, y0: float, x1: float, y1: float) -> tuple[np.ndarray, np.ndarray]:
    """The grid points of the segment from (x0, y0) to (x1, y1) (see `sample_lines`)."""
    return sample_lines(np.array([[x0, y0]]), np.array([[x1, y1]]))


def _inside(xs: np.ndarray, ys: np.ndarray, height: int, width: int) -> np.ndarray:
    return (xs >= 0) & (xs < width) & (ys >= 0) & (ys < height)


def clip_segments(p0: np.ndarray, p1: np.ndarray, width: float, height: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The parts of the segments p0-p1, (N, 2) each, inside the box 0..width x 0..height
    (Liang-Barsky): (kept (N,) bool, starts, ends) of the kept ones. So a joint projected
    far off the grid costs no more than one across it."""
    p0, p1 = np.asarray(p0, np.float64), np.asarray(p1, np.float64)
    x0, y0 = p0[:, 0], p0[:, 1]
    dx, dy = p1[:, 0] - x0, p1[:, 1] - y0
    finite = np.isfinite(x0) & np.isfinite(y0) & np.isfinite(dx) & np.isfinite(dy)
    p = np.where(finite[:, None], np.stack([-dx, dx, -dy, dy], axis=1), 1.0)
    q = np.where(finite[:, None], np.stack([x0, width - x0, y0, height - y0], axis=1), 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = q / p
    t0 = np.maximum(np.where(p < 0, t, -np.inf).max(axis=1), 0.0)
    t1 = np.minimum(np.where(p > 0, t, np.inf).min(axis=1), 1.0)
    kept = finite & ~((p == 0) & (q < 0)).any(axis=1) & (t0 <= t1)
    x0, y0, dx, dy, t0, t1 = (a[kept] for a in (x0, y0, dx, dy, t0, t1))
    return kept, np.stack([x0 + t0 * dx, y0 + t0 * dy], 1), np.stack([x0 + t1 * dx, y0 + t1 * dy], 1)


def clip_segment(p0, p1, width: float, height: float):
    """The part of the segment p0-p1 inside the box 0..width x 0..height, or None."""
    kept, starts, ends = clip_segments(np.array([p0], np.float64), np.array([p1], np.float64),
                                       width, height)
    if not kept[0]:
        return None
    return tuple(starts[0].tolist()), tuple(ends[0].tolist())


def draw_lines(grid: np.ndarray, p0: np.ndarray, p1: np.ndarray, code: int) -> None:
    """Set the pixels of the segments p0-p1, (N, 2) each, of `grid` (H, W) to `code`; what
    falls outside is clipped."""
    if len(p0) == 0:
        return
    _, starts, ends = clip_segments(p0, p1, grid.shape[1], grid.shape[0])
    xs, ys = sample_lines(starts, ends)
    keep = _inside(xs, ys, *grid.shape)
    grid[ys[keep], xs[keep]] = code


def draw_line(grid: np.ndarray, p0, p1, code: int) -> None:
    """One segment (see `draw_lines`)."""
    draw_lines(grid, np.array([p0], np.float64), np.array([p1], np.float64), code)


def draw_disc(grid: np.ndarray, centre, radius: float, code: int) -> None:
    """Fill the pixels whose centres lie within `radius` of `centre` (at least the one under
    it)."""
    cx, cy = centre
    if not (np.isfinite(cx) and np.isfinite(cy)):
        return
    r = max(float(radius), 0.5)
    height, width = grid.shape
    x0, x1 = max(int(np.floor(cx - r)), 0), min(int(np.ceil(cx + r)), width)
    y0, y1 = max(int(np.floor(cy - r)), 0), min(int(np.ceil(cy + r)), height)
    if x0 >= x1 or y0 >= y1:
        return
    ys, xs = np.mgrid[y0:y1, x0:x1]
    inside = (xs + 0.5 - cx) ** 2 + (ys + 0.5 - cy) ** 2 <= r * r
    grid[ys[inside], xs[inside]] = code
    ix, iy = int(np.floor(cx)), int(np.floor(cy))
    if 0 <= iy < height and 0 <= ix < width:
        grid[iy, ix] = code


def paint_mask(grid: np.ndarray, mask: np.ndarray, code: int) -> None:
    """The bool image `mask` (any size) stretched over the whole grid, in `code`: a pixel is
    painted when the mask covers MASK_SHARE of it."""
    grid[coverage(mask, *grid.shape) >= MASK_SHARE - 1e-9] = code


def line_glyph(dx: float, dy: float, glyphs: Glyphs = UNICODE) -> str:
    """The character that best draws a line going (dx, dy) in cells (y down)."""
    if dx == 0 and dy == 0:
        return glyphs.horizontal
    angle = np.degrees(np.arctan2(-dy, dx)) % 180.0
    if angle < 22.5 or angle >= 157.5:
        return glyphs.horizontal
    if angle < 67.5:
        return glyphs.rising
    if angle < 112.5:
        return glyphs.vertical
    return glyphs.falling


def _bones(points: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bones worth drawing, as (starts, ends) (B, 2): both ends placed and at least one
    of them seen."""
    a, b = points[BONE_PARENT], points[BONE_CHILD]
    unseen = states == TrackingState.NOT_TRACKED
    keep = (np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
            & ~(unseen[BONE_PARENT] & unseen[BONE_CHILD]))
    return a[keep], b[keep]


def draw_skeleton(canvas: Canvas, points: np.ndarray, states: np.ndarray, plain: bool = False,
                  glyphs: Glyphs = UNICODE) -> None:
    """Bones as lines and each joint as a marker that shows its tracking state.

    points (20, 2) pixel-grid positions; states (20,) TrackingState values. With colour the
    bones are pixel lines (twice the vertical detail); without, line characters, since a
    pixel line would vanish into the silhouette's blocks.
    """
    starts, ends = _bones(points, states)
    if plain:
        for a, b in zip(starts, ends):
            clipped = clip_segment((a[0], a[1] / 2), (b[0], b[1] / 2), canvas.cols,
                                   canvas.rows_count)
            if clipped is None:
                continue
            (x0, y0), (x1, y1) = clipped
            char = line_glyph(x1 - x0, y1 - y0, glyphs)
            xs, ys = sample_line(x0, y0, x1, y1)
            for x, y in zip(xs.tolist(), ys.tolist()):
                canvas.put_glyph(y, x, char, Code.BONE)
    else:
        draw_lines(canvas.pixels, starts, ends, Code.BONE)
    markers = {TrackingState.TRACKED: glyphs.tracked, TrackingState.INFERRED: glyphs.inferred,
               TrackingState.NOT_TRACKED: glyphs.not_tracked}
    for joint, (x, y) in enumerate(points):
        if np.isfinite(x) and np.isfinite(y):
            state = TrackingState(int(states[joint]))
            canvas.put_glyph(int(np.floor(y / 2)), int(np.floor(x)), markers[state], STATE_CODES[state])


def draw_spheres(canvas: Canvas, points: np.ndarray, radii, depth: np.ndarray | None = None) -> None:
    """Each joint as a disc in its thesis colour (`palette.sphere_code`), the nearest on top.

    radii: one radius in pixels or (20,) of them; depth (20,): larger is farther, drawn first.
    """
    radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(points),))
    order = np.argsort(-depth) if depth is not None else range(len(points))
    for joint in order:
        draw_disc(canvas.pixels, points[joint], radii[joint], sphere_code(int(joint)))
