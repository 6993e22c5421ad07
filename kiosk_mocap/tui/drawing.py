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


def sample_line(x0: float, y0: float, x1: float, y1: float) -> tuple[np.ndarray, np.ndarray]:
    """The grid points of the segment from (x0, y0) to (x1, y1): one per step along its
    longer axis, so the line has no gaps (a DDA line, as Bresenham's without the branches)."""
    steps = int(max(abs(x1 - x0), abs(y1 - y0), 0) + 1)
    s = np.linspace(0.0, 1.0, steps + 1)
    xs = np.floor(x0 + (x1 - x0) * s).astype(np.intp)
    ys = np.floor(y0 + (y1 - y0) * s).astype(np.intp)
    return xs, ys


def _inside(xs: np.ndarray, ys: np.ndarray, height: int, width: int) -> np.ndarray:
    return (xs >= 0) & (xs < width) & (ys >= 0) & (ys < height)


def clip_segment(p0, p1, width: float, height: float):
    """The part of the segment p0-p1 inside the box 0..width x 0..height (Liang-Barsky), or
    None: so a joint projected far off the grid costs no more than one across it."""
    x0, y0 = float(p0[0]), float(p0[1])
    dx, dy = float(p1[0]) - x0, float(p1[1]) - y0
    if not all(np.isfinite([x0, y0, dx, dy])):
        return None
    t0, t1 = 0.0, 1.0
    for p, q in ((-dx, x0), (dx, width - x0), (-dy, y0), (dy, height - y0)):
        if p == 0:
            if q < 0:
                return None
            continue
        t = q / p
        if p < 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return None
    return (x0 + t0 * dx, y0 + t0 * dy), (x0 + t1 * dx, y0 + t1 * dy)


def draw_line(grid: np.ndarray, p0, p1, code: int) -> None:
    """Set the pixels of the segment p0-p1 of `grid` (H, W) to `code`; what falls outside is
    clipped."""
    clipped = clip_segment(p0, p1, grid.shape[1], grid.shape[0])
    if clipped is None:
        return
    (x0, y0), (x1, y1) = clipped
    xs, ys = sample_line(x0, y0, x1, y1)
    keep = _inside(xs, ys, *grid.shape)
    grid[ys[keep], xs[keep]] = code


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


def _bones(points: np.ndarray, states: np.ndarray):
    """The bones worth drawing: both ends placed and at least one of them seen."""
    for parent, child in zip(BONE_PARENT.tolist(), BONE_CHILD.tolist()):
        a, b = points[parent], points[child]
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            continue
        if states[parent] == TrackingState.NOT_TRACKED and states[child] == TrackingState.NOT_TRACKED:
            continue
        yield a, b


def draw_skeleton(canvas: Canvas, points: np.ndarray, states: np.ndarray, plain: bool = False,
                  glyphs: Glyphs = UNICODE) -> None:
    """Bones as lines and each joint as a marker that shows its tracking state.

    points (20, 2) pixel-grid positions; states (20,) TrackingState values. With colour the
    bones are pixel lines (twice the vertical detail); without, line characters, since a
    pixel line would vanish into the silhouette's blocks.
    """
    for a, b in _bones(points, states):
        if plain:
            clipped = clip_segment((a[0], a[1] / 2), (b[0], b[1] / 2), canvas.cols, canvas.rows_count)
            if clipped is None:
                continue
            (x0, y0), (x1, y1) = clipped
            char = line_glyph(x1 - x0, y1 - y0, glyphs)
            xs, ys = sample_line(x0, y0, x1, y1)
            for x, y in zip(xs.tolist(), ys.tolist()):
                canvas.put_glyph(y, x, char, Code.BONE)
        else:
            draw_line(canvas.pixels, a, b, Code.BONE)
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
