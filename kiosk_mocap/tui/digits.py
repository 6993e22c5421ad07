"""Big digits for the countdown, readable from a few metres: a 5x7 pixel font in half blocks.

`bitmap(text, scale)` is the text as a bool image (7·scale rows); drawn with half blocks, a
digit at scale 1 is 4 cells tall and 5 wide, at scale 3 (the kiosk's) 11 tall and 15 wide.
"""

from __future__ import annotations

import numpy as np

from .cells import UNICODE, Canvas, Glyphs
from .palette import Code

FONT_ROWS = 7
FONT: dict[str, tuple[str, ...]] = {
    "0": (".###.", "#...#", "#..##", "#.#.#", "##..#", "#...#", ".###."),
    "1": ("..#..", ".##..", "..#..", "..#..", "..#..", "..#..", ".###."),
    "2": (".###.", "#...#", "....#", "...#.", "..#..", ".#...", "#####"),
    "3": ("#####", "...#.", "..#..", "...#.", "....#", "#...#", ".###."),
    "4": ("...#.", "..##.", ".#.#.", "#..#.", "#####", "...#.", "...#."),
    "5": ("#####", "#....", "####.", "....#", "....#", "#...#", ".###."),
    "6": ("..##.", ".#...", "#....", "####.", "#...#", "#...#", ".###."),
    "7": ("#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#..."),
    "8": (".###.", "#...#", "#...#", ".###.", "#...#", "#...#", ".###."),
    "9": (".###.", "#...#", "#...#", ".####", "....#", "...#.", ".##.."),
    ".": (".", ".", ".", ".", ".", ".", "#"),
    ":": (".", ".", "#", ".", "#", ".", "."),
    " ": ("..", "..", "..", "..", "..", "..", ".."),
}


def _glyph(char: str) -> np.ndarray:
    try:
        rows = FONT[char]
    except KeyError:
        raise ValueError(f"no big glyph for {char!r}") from None
    return np.array([[c == "#" for c in row] for row in rows], dtype=bool)


def bitmap(text: str, scale: int = 1) -> np.ndarray:
    """`text` as a bool image (7·scale, width): glyphs one pixel apart, each pixel a
    scale x scale square."""
    if scale < 1:
        raise ValueError("scale must be at least 1")
    parts = []
    for i, char in enumerate(text):
        if i:
            parts.append(np.zeros((FONT_ROWS, 1), bool))
        parts.append(_glyph(char))
    image = np.concatenate(parts, axis=1) if parts else np.zeros((FONT_ROWS, 0), bool)
    return np.kron(image, np.ones((scale, scale), bool)).astype(bool)


def size(text: str, scale: int = 1) -> tuple[int, int]:
    """(cols, rows) of cells that `text` takes at `scale`."""
    image = bitmap(text, scale)
    return image.shape[1], (image.shape[0] + 1) // 2


def canvas(text: str, scale: int = 1) -> Canvas:
    """The text drawn in Code.DIGIT on a canvas just its size."""
    image = bitmap(text, scale)
    cols, rows = image.shape[1], (image.shape[0] + 1) // 2
    out = Canvas(rows, cols)
    out.pixels[:image.shape[0]][image] = Code.DIGIT
    return out


def lines(text: str, scale: int = 1, glyphs: Glyphs = UNICODE) -> list[str]:
    """The big text as plain strings (what a terminal without colour shows)."""
    return ["".join(run for run, _, _ in row) for row in canvas(text, scale).rows(plain=True, glyphs=glyphs)]


def largest_scale(text: str, cols: int, rows: int, most: int = 4) -> int:
    """The largest scale (1..most) at which `text` fits in cols x rows cells; 1 if none does."""
    for scale in range(most, 1, -1):
        width, height = size(text, scale)
        if width <= cols and height <= rows:
            return scale
    return 1
