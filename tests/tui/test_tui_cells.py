"""Pixel codes to half-block cells and character runs, checked cell by cell by hand."""

import numpy as np
import pytest

from kiosk_mocap.tui.cells import (UNICODE, VT, Canvas, changed_spans, coverage, fit_grid,
                                   place, row_runs, to_cells)
from kiosk_mocap.tui.palette import Code

P, B = int(Code.PERSON), int(Code.BONE)


def text_of(rows):
    return ["".join(run for run, _, _ in row) for row in rows]


@pytest.mark.parametrize("src, box, expected", [
    ((80, 60), (80, 30), (80, 30)),     # exactly: 80 px across, 60 px down = 30 rows of 2
    ((80, 60), (80, 24), (64, 24)),     # height-bound: 48 px of 60 -> scale 0.8
    ((80, 60), (40, 40), (40, 15)),     # width-bound: scale 0.5
    ((80, 60), (160, 50), (133, 50)),   # scale 100/60: 133.3 columns
    ((80, 60), (0, 10), (0, 0)),
])
def test_the_fitted_grid_keeps_square_pixels(src, box, expected):
    assert fit_grid(*src, *box) == expected


def test_coverage_is_the_share_of_each_output_pixel_the_mask_covers():
    # 4 -> 2: each output pixel is a 2x2 block; by hand: 1/4, 2/4, 0, 4/4.
    mask = np.array([[1, 0, 1, 1], [0, 0, 0, 1], [0, 0, 1, 1], [0, 0, 1, 1]], bool)
    assert coverage(mask, 2, 2).tolist() == [[0.25, 0.75], [0.0, 1.0]]
    # 3 -> 2 across: output pixels span 1.5 columns; a one-column line in the middle column
    # is split half and half, 0.5 / 1.5 = 1/3 of each: it shrinks, but it does not vanish.
    line = np.array([[0, 1, 0]], bool)
    assert coverage(line, 1, 2) == pytest.approx(np.array([[1 / 3, 1 / 3]]))
    # Enlarging: every output pixel lies within one input pixel, the nearest one.
    assert coverage(np.array([[1, 0]], bool), 1, 4).tolist() == [[1, 1, 0, 0]]


def one_row(top, bottom):
    return np.array([top, bottom], np.uint8)


def test_colour_cells_draw_the_shape_and_colour_says_what_it_is():
    # Columns: nothing, both person, top person only, bottom person only, bone over person.
    pixels = one_row([0, P, P, 0, B], [0, P, 0, P, P])
    chars, fg, bg = to_cells(pixels, np.zeros((1, 5), np.uint32), np.zeros((1, 5), np.uint8), plain=False)
    assert "".join(map(chr, chars[0])) == " █▀▄▀"
    assert fg[0].tolist() == [0, P, P, P, B]
    assert bg[0].tolist() == [0, 0, 0, 0, P]


def test_plain_cells_show_the_shape_by_coverage_and_a_lost_person_shaded():
    pixels = one_row([0, P, P, 0, Code.PERSON_LOST, Code.PERSON_SWITCHED],
                     [0, P, 0, P, Code.PERSON_LOST, 0])
    chars, fg, bg = to_cells(pixels, np.zeros((1, 6), np.uint32), np.zeros((1, 6), np.uint8), plain=True)
    assert "".join(map(chr, chars[0])) == " █▀▄░▒"
    assert not bg.any()


def test_glyphs_sit_on_top_and_keep_the_colour_under_them():
    canvas = Canvas(1, 4)
    canvas.pixels[:, :] = [[P, P, B, 0], [P, 0, P, 0]]
    canvas.put_glyph(0, 0, "●", Code.TRACKED)
    canvas.put_glyph(0, 1, "○", Code.INFERRED)
    canvas.put_glyph(0, 2, "●", Code.TRACKED)          # on a bone through the person
    canvas.put_glyph(5, 5, "x", Code.TRACKED)          # outside: ignored
    chars, fg, bg = canvas.cells()
    assert "".join(map(chr, chars[0])) == "●○● "
    assert fg[0].tolist() == [Code.TRACKED, Code.INFERRED, Code.TRACKED, 0]
    # The person under the marker, not the bone: the body stays one colour.
    assert bg[0].tolist() == [P, P, P, 0]


def test_runs_join_cells_that_share_their_colours():
    chars = np.array([[ord(c) for c in "ab  cd"]], np.uint32)
    fg = np.array([[1, 1, 0, 0, 2, 2]], np.uint8)
    bg = np.array([[0, 0, 0, 0, 0, 3]], np.uint8)
    assert row_runs(chars, fg, bg) == [[("ab", 1, 0), ("  ", 0, 0), ("c", 2, 0), ("d", 2, 3)]]


def test_a_filled_block_is_one_run_a_row():
    canvas = Canvas(3, 10)
    canvas.pixels[1:5, 2:6] = P          # pixel rows 1-4: half, full, half
    rows = canvas.rows()
    assert text_of(rows) == ["  ▄▄▄▄    ", "  ████    ", "  ▀▀▀▀    "]
    assert rows[1] == [("  ", 0, 0), ("████", P, 0), ("    ", 0, 0)]
    assert text_of(canvas.rows(plain=True)) == ["  ▄▄▄▄    ", "  ████    ", "  ▀▀▀▀    "]


def test_the_console_font_set_avoids_shapes_a_vt_may_lack():
    for glyphs in (VT,):
        for char in (glyphs.tracked, glyphs.inferred, glyphs.not_tracked, glyphs.rising,
                     glyphs.falling, glyphs.horizontal, glyphs.vertical):
            assert char.isascii()
    # The block elements are CP437's, which console fonts carry.
    assert {VT.upper, VT.lower, VT.full} == {UNICODE.upper, UNICODE.lower, UNICODE.full}
    assert {VT.upper, VT.lower, VT.full} <= set(bytes(range(128, 256)).decode("cp437"))


def test_a_canvas_is_placed_in_the_middle_of_blank_cells():
    canvas = Canvas(1, 2)
    canvas.pixels[:] = P
    chars, fg, bg = place(canvas.cells(), 3, 6)
    assert ["".join(map(chr, row)) for row in chars] == ["      ", "  ██  ", "      "]
    assert fg.tolist() == [[0] * 6, [0, 0, P, P, 0, 0], [0] * 6] and not bg.any()
    # Larger than the screen: cut to it.
    assert place(Canvas(4, 9).cells(), 2, 3)[0].shape == (2, 3)


def test_changed_spans_are_the_changed_columns_of_each_row_joined_across_small_gaps():
    blank = place(Canvas(0, 0).cells(), 3, 20)
    new = tuple(a.copy() for a in blank)
    new[0][0, [2, 3, 5]] = ord("x")        # 2-3 and 5: one unchanged cell apart, one span
    new[1][2, [1, 15]] = 7                 # fg only; 13 apart: two spans
    assert changed_spans(blank, new, gap=4) == [(0, 2, 6), (2, 1, 2), (2, 15, 16)]
    assert changed_spans(blank, blank) == []
