"""A pixel grid drawn with half blocks: two pixels a cell, top and bottom, as character runs.

A `Canvas` of R rows and C columns of terminal cells holds a (2R, C) grid of pixel codes
(`palette.Code`), and above it a (R, C) layer of single-cell glyphs (joint markers, line
characters) with their own codes. `Canvas.rows()` turns both into, per row, runs of
`(text, fg, bg)`: consecutive cells that share one pair of codes, so a widget needs one styled
segment per run, not per cell.

Every cell is drawn by its shape: a space where both pixels are empty, `█` where both are
one thing, `▀`/`▄` where one is; so the picture is in the text itself (a terminal without
colour, a screen read back as text) and colour only says what each part is. Where the two
pixels are two different things, `▀` carries the top one's colour and the background the
bottom one's. Without colour at all, a person the tracker has lost or just switched to gets
shade glyphs, since no colour can say it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .palette import PERSON_CODES, Code


@dataclass(frozen=True)
class Glyphs:
    """The characters a terminal's font can show."""

    upper: str = "▀"
    lower: str = "▄"
    full: str = "█"
    lost: str = "░"        # plain mode: a person the tracker lost
    switched: str = "▒"    # plain mode: just after another person was taken
    tracked: str = "●"
    inferred: str = "○"
    not_tracked: str = "×"
    horizontal: str = "─"
    vertical: str = "│"
    rising: str = "╱"
    falling: str = "╲"


UNICODE = Glyphs()
# A Linux VT's console font holds 256 or 512 glyphs: the block elements are there (they are
# CP437's), the geometric shapes and diagonals may not be.
VT = Glyphs(tracked="O", inferred="o", not_tracked="x", horizontal="-", vertical="|",
            rising="/", falling="\\")


def fit_grid(src_w: int, src_h: int, cols: int, rows: int) -> tuple[int, int]:
    """The largest (cols, rows) of cells within `cols` x `rows` that shows a `src_w` x
    `src_h` image with square pixels (a cell is about twice as tall as wide: two pixels)."""
    if src_w <= 0 or src_h <= 0 or cols <= 0 or rows <= 0:
        return 0, 0
    scale = min(cols / src_w, 2 * rows / src_h)
    return max(1, min(cols, round(src_w * scale))), max(1, min(rows, round(src_h * scale / 2)))


def coverage(mask: np.ndarray, height: int, width: int) -> np.ndarray:
    """(height, width) floats: the share of each output pixel's area that `mask` (h, w) bool
    covers, when the mask is stretched over the output (box filter: exact overlaps, so a thin
    limb shrunk to less than a pixel still shows as part of one, where sampling one point per
    pixel would drop it or break it up)."""
    h, w = mask.shape
    return _overlaps(height, h) @ np.asarray(mask, np.float64) @ _overlaps(width, w).T


@functools.lru_cache(maxsize=16)
def _overlaps(n_out: int, n_in: int) -> np.ndarray:
    """(n_out, n_in): how much of output cell i input cell j covers, as a share of cell i.
    Kept: every frame of one view size uses the same ones."""
    edges = np.arange(n_out + 1) * (n_in / n_out)
    cells = np.arange(n_in)
    lo = np.maximum(edges[:-1, None], cells[None, :])
    hi = np.minimum(edges[1:, None], cells[None, :] + 1)
    overlaps = np.clip(hi - lo, 0.0, None) * (n_out / n_in)
    overlaps.setflags(write=False)
    return overlaps


class Canvas:
    """R x C cells: pixels (2R, C) uint8 codes, glyphs (R, C) code points (0 = none) and
    glyph_codes (R, C) uint8."""

    def __init__(self, rows: int, cols: int):
        self.rows_count = rows
        self.cols = cols
        self.pixels = np.zeros((2 * rows, cols), np.uint8)
        self.glyphs = np.zeros((rows, cols), np.uint32)
        self.glyph_codes = np.zeros((rows, cols), np.uint8)

    def put_glyph(self, row: int, col: int, char: str, code: int) -> None:
        if 0 <= row < self.rows_count and 0 <= col < self.cols:
            self.glyphs[row, col] = ord(char)
            self.glyph_codes[row, col] = code

    def cells(self, plain: bool = False, glyphs: Glyphs = UNICODE
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(chars, fg, bg), each (R, C): code points and the two codes of every cell."""
        return to_cells(self.pixels, self.glyphs, self.glyph_codes, plain, glyphs)

    def rows(self, plain: bool = False, glyphs: Glyphs = UNICODE) -> list[list[tuple[str, int, int]]]:
        return row_runs(*self.cells(plain, glyphs))


def to_cells(pixels: np.ndarray, glyphs: np.ndarray, glyph_codes: np.ndarray, plain: bool,
             font: Glyphs = UNICODE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel codes (2R, C) and the glyph layer (R, C) to cells: (chars, fg, bg), each (R, C)."""
    top = pixels[0::2]
    bottom = pixels[1::2]
    chars = np.full(top.shape, ord(" "), np.uint32)
    chars[(top != 0) & (bottom == 0)] = ord(font.upper)
    chars[(top == 0) & (bottom != 0)] = ord(font.lower)
    chars[(top != 0) & (top == bottom)] = ord(font.full)
    fg = np.maximum(top, bottom)
    bg = np.zeros_like(fg)
    if plain:
        # Two different things in one cell: without colour, the cell is all of it.
        chars[(top != 0) & (bottom != 0)] = ord(font.full)
        chars[(top == Code.PERSON_LOST) | (bottom == Code.PERSON_LOST)] = ord(font.lost)
        chars[(top == Code.PERSON_SWITCHED) | (bottom == Code.PERSON_SWITCHED)] = ord(font.switched)
    else:
        two = (top != 0) & (bottom != 0) & (top != bottom)
        chars[two] = ord(font.upper)
        fg[two] = top[two]
        bg[two] = bottom[two]
    marked = glyphs != 0
    if marked.any():
        chars = np.where(marked, glyphs, chars)
        fg = np.where(marked, glyph_codes, fg).astype(np.uint8)
        # A marker keeps what it sits on as its background, where the terminal has colour:
        # the person rather than a bone through it, so the body stays one shape.
        person = np.isin(top, PERSON_CODES)
        under = 0 if plain else np.where(person, top, np.where(np.isin(bottom, PERSON_CODES),
                                                                bottom, np.maximum(top, bottom)))
        bg = np.where(marked, under, bg).astype(np.uint8)
    return chars, fg, bg


def place(cells: tuple[np.ndarray, np.ndarray, np.ndarray], rows: int, cols: int
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(chars, fg, bg) of a canvas centred on a `rows` x `cols` screen of blank cells (what
    does not fit is cut off on the right and at the bottom)."""
    chars, fg, bg = cells
    out_chars = np.full((rows, cols), ord(" "), np.uint32)
    out_fg = np.zeros((rows, cols), np.uint8)
    out_bg = np.zeros((rows, cols), np.uint8)
    h, w = min(chars.shape[0], rows), min(chars.shape[1], cols)
    y, x = (rows - h) // 2, (cols - w) // 2
    out_chars[y:y + h, x:x + w] = chars[:h, :w]
    out_fg[y:y + h, x:x + w] = fg[:h, :w]
    out_bg[y:y + h, x:x + w] = bg[:h, :w]
    return out_chars, out_fg, out_bg


def changed_spans(old: tuple[np.ndarray, ...], new: tuple[np.ndarray, ...], gap: int = 4
                  ) -> list[tuple[int, int, int]]:
    """Where two screens of cells (chars, fg, bg) of one shape differ, as (row, x0, x1) spans
    of changed columns [x0, x1). Changes fewer than `gap` unchanged cells apart make one span:
    another span costs a cursor move and a style, more than resending a few cells."""
    changed = np.zeros(old[0].shape, bool)
    for a, b in zip(old, new):
        changed |= a != b
    # All rows at once: changed cells in reading order, a new span at each new row or gap.
    rows, xs = np.divmod(np.flatnonzero(changed), changed.shape[1])
    if not len(xs):
        return []
    starts = np.ones(len(xs), bool)
    starts[1:] = (rows[1:] != rows[:-1]) | (np.diff(xs) > gap)
    first = np.flatnonzero(starts)
    last = np.append(first[1:], len(xs)) - 1
    return list(zip(rows[first].tolist(), xs[first].tolist(), (xs[last] + 1).tolist()))


def row_runs(chars: np.ndarray, fg: np.ndarray, bg: np.ndarray) -> list[list[tuple[str, int, int]]]:
    """Per row, runs of (text, fg, bg): the fewest segments that draw the row. All rows in one
    pass: a frame's changed rows cost one set of array operations, not one per row."""
    rows, cols = chars.shape
    if rows == 0 or cols == 0:
        return [[] for _ in range(rows)]
    text = chars.astype("<u4").tobytes().decode("utf-32-le")
    key = (fg.astype(np.uint16) << 8) | bg
    starts_at = np.ones((rows, cols), bool)
    starts_at[:, 1:] = key[:, 1:] != key[:, :-1]
    starts = np.flatnonzero(starts_at)
    ends = np.append(starts[1:], rows * cols).tolist()
    fgs, bgs = fg.ravel()[starts].tolist(), bg.ravel()[starts].tolist()
    out: list[list[tuple[str, int, int]]] = [[] for _ in range(rows)]
    for start, end, f, b in zip(starts.tolist(), ends, fgs, bgs):
        out[start // cols].append((text[start:end], f, b))
    return out


def line_runs(chars: np.ndarray, fg: np.ndarray, bg: np.ndarray) -> list[tuple[str, int, int]]:
    """One row of cells as runs of (text, fg, bg)."""
    return row_runs(chars[None], fg[None], bg[None])[0]
