"""A pixel grid drawn with half blocks: two pixels a cell, top and bottom, as character runs.

A `Canvas` of R rows and C columns of terminal cells holds a (2R, C) grid of pixel codes
(`palette.Code`), and above it a (R, C) layer of single-cell glyphs (joint markers, line
characters) with their own codes. `Canvas.rows()` turns both into, per row, runs of
`(text, fg, bg)`: consecutive cells that share one pair of codes, so a widget needs one styled
segment per run, not per cell.

Two ways to show a cell, chosen per terminal:
- colour: a cell whose two pixels agree is a space on that background (1 byte, where a block
  is 3); two that differ are an upper half block, fg the top pixel, bg the bottom one.
- plain (no colour at all): the shape alone, by coverage: `▀`, `▄`, `█`, with shade glyphs
  for a person the tracker has lost or just switched to, since no colour can say it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .palette import Code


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


def resample(image: np.ndarray, height: int, width: int) -> np.ndarray:
    """`image` (h, w) to (height, width) by nearest neighbour, sampling pixel centres."""
    h, w = image.shape[:2]
    rows = np.minimum(((np.arange(height) + 0.5) * h / height).astype(np.intp), h - 1)
    cols = np.minimum(((np.arange(width) + 0.5) * w / width).astype(np.intp), w - 1)
    return image[rows[:, None], cols[None, :]]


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
    upper, lower = ord(font.upper), ord(font.lower)
    if plain:
        chars = np.full(top.shape, ord(" "), np.uint32)
        chars[(top != 0) & (bottom == 0)] = upper
        chars[(top == 0) & (bottom != 0)] = lower
        chars[(top != 0) & (bottom != 0)] = ord(font.full)
        fg = np.maximum(top, bottom)
        bg = np.zeros_like(fg)
        lost = (top == Code.PERSON_LOST) | (bottom == Code.PERSON_LOST)
        switched = (top == Code.PERSON_SWITCHED) | (bottom == Code.PERSON_SWITCHED)
        chars[lost] = ord(font.lost)
        chars[switched] = ord(font.switched)
    else:
        same = top == bottom
        chars = np.where(same, np.uint32(ord(" ")), np.uint32(upper))
        fg = np.where(same, 0, top).astype(np.uint8)
        bg = bottom.copy()
        only_bottom = (top == 0) & (bottom != 0)
        chars[only_bottom] = lower
        fg[only_bottom] = bottom[only_bottom]
        bg[only_bottom] = 0
    marked = glyphs != 0
    if marked.any():
        chars = np.where(marked, glyphs, chars)
        fg = np.where(marked, glyph_codes, fg).astype(np.uint8)
        # A marker keeps what it sits on as its background, where the terminal has colour.
        under = 0 if plain else np.where(top == bottom, top, np.maximum(top, bottom))
        bg = np.where(marked, under, bg).astype(np.uint8)
    return chars, fg, bg


def row_runs(chars: np.ndarray, fg: np.ndarray, bg: np.ndarray) -> list[list[tuple[str, int, int]]]:
    """Per row, runs of (text, fg, bg): the fewest segments that draw the row."""
    keys = (fg.astype(np.uint16) << 8) | bg
    out = []
    for r in range(chars.shape[0]):
        text = chars[r].astype("<u4").tobytes().decode("utf-32-le")
        key = keys[r]
        starts = np.concatenate(([0], np.flatnonzero(key[1:] != key[:-1]) + 1, [len(key)]))
        out.append([(text[a:b], int(fg[r, a]), int(bg[r, a]))
                    for a, b in zip(starts[:-1].tolist(), starts[1:].tolist())])
    return out
