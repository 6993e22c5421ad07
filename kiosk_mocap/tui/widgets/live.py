"""The live view: the tracked person's silhouette with the skeleton over it, or a played take
seen from the orbit camera with a floor grid."""

from __future__ import annotations

import numpy as np
from textual.reactive import reactive

from .. import orbit as orb
from ..cells import UNICODE, Canvas, Glyphs, fit_grid
from ..drawing import draw_lines, draw_skeleton, draw_spheres, paint_mask
from ..model import LiveState
from ..palette import Code
from .canvas import CanvasWidget

SKELETON = "skeleton"
SPHERES = "spheres"
SPHERE_RADIUS_M = 0.06          # a joint sphere's size in the orbit view
SILHOUETTE_SIZE = (80, 60)      # until the service says otherwise


def person_code(state: LiveState) -> Code:
    if state.person_lost:
        return Code.PERSON_LOST
    return Code.PERSON_SWITCHED if state.person_switched else Code.PERSON


def draw_live(state: LiveState, cols: int, rows: int, style: str = SKELETON, plain: bool = False,
              glyphs: Glyphs = UNICODE) -> Canvas:
    """The live state on a canvas fitted into cols x rows cells (silhouette aspect kept)."""
    h, w = state.silhouette.shape if state.silhouette is not None else SILHOUETTE_SIZE[::-1]
    fit_cols, fit_rows = fit_grid(w, h, cols, rows)
    canvas = Canvas(fit_rows, fit_cols)
    if state.silhouette is not None:
        paint_mask(canvas.pixels, state.silhouette, person_code(state))
    if state.joints_px is not None and state.joint_states is not None:
        points = state.joints_px * [fit_cols / w, 2 * fit_rows / h]
        if style == SPHERES:
            draw_spheres(canvas, points, max(1.0, fit_cols / w * 1.5))
        else:
            draw_skeleton(canvas, points, state.joint_states, plain, glyphs)
    return canvas


def draw_pose(positions: np.ndarray, states: np.ndarray, target: np.ndarray, floor_y: float,
              view: orb.Orbit, cols: int, rows: int, style: str = SKELETON, plain: bool = False,
              glyphs: Glyphs = UNICODE) -> Canvas:
    """One frame of a played take, (20, 3) camera space, from the orbit camera."""
    canvas = Canvas(rows, cols)
    width, height = cols, 2 * rows
    segments = orb.project_segments(orb.floor_grid(target, floor_y), target, view, width, height)
    draw_lines(canvas.pixels, segments[:, 0], segments[:, 1], Code.FLOOR)
    points, depth = orb.project(positions, target, view, width, height)
    if style == SPHERES:
        radii = orb.focal_px(width) * SPHERE_RADIUS_M / np.maximum(depth, orb.NEAR_M)
        draw_spheres(canvas, points, radii, depth)
    else:
        draw_skeleton(canvas, points, states, plain, glyphs)
    return canvas


class LiveView(CanvasWidget):
    """Shows either the live state (`show_live`) or a pose of a played take (`show_pose`)."""

    DEFAULT_CSS = "LiveView { width: 1fr; height: 1fr; }"

    style_name: reactive[str] = reactive(SKELETON)
    orbit: reactive[orb.Orbit] = reactive(orb.Orbit)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._live: LiveState | None = None
        self._pose: tuple | None = None

    def show_live(self, state: LiveState | None) -> None:
        self._live = state
        self._pose = None
        self.redraw()

    def show_pose(self, positions: np.ndarray, states: np.ndarray, target: np.ndarray,
                  floor_y: float) -> None:
        self._pose = (positions, states, target, floor_y)
        self.redraw()

    @property
    def playing(self) -> bool:
        return self._pose is not None

    def stop_pose(self) -> None:
        self._pose = None
        self.redraw()

    def watch_style_name(self) -> None:
        self.redraw()

    def watch_orbit(self) -> None:
        self.redraw()

    def redraw(self) -> None:
        cols, rows = self.size
        if cols <= 0 or rows <= 0:
            return
        if self._pose is not None:
            positions, states, target, floor_y = self._pose
            self.show(draw_pose(positions, states, target, floor_y, self.orbit, cols, rows,
                                self.style_name, self.plain, self.glyphs))
        elif self._live is not None:
            self.show(draw_live(self._live, cols, rows, self.style_name, self.plain, self.glyphs))
        else:
            self.clear_canvas()

