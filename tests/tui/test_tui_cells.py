"""Pixel codes to half-block cells and character runs, checked cell by cell by hand."""

import numpy as np
import pytest

from kiosk_mocap.tui.cells import UNICODE, VT, Canvas, fit_grid, resample, row_runs, to_cells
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


def test_resampling_samples_pixel_centres():
    image = np.arange(16).reshape(4, 4)
    assert resample(image, 2, 2).tolist() == [[5, 7], [13, 15]]
    assert resample(image, 8, 4)[:, 0].tolist() == [0, 0, 4, 4, 8, 8, 12, 12]


def one_row(top, bottom):
    return np.array([top, bottom], np.uint8)


def test_colour_cells_are_background_spaces_where_both_pixels_agree():
    # Columns: nothing, both person, top person only, bottom person only, bone over person.
    pixels = one_row([0, P, P, 0, B], [0, P, 0, P, P])
    chars, fg, bg = to_cells(pixels, np.zeros((1, 5), np.uint32), np.zeros((1, 5), np.uint8), plain=False)
    assert "".join(map(chr, chars[0])) == "  ▀▄▀"
    assert fg[0].tolist() == [0, 0, P, P, B]
    assert bg[0].tolist() == [0, P, 0, 0, P]


def test_plain_cells_show_the_shape_by_coverage_and_a_lost_person_shaded():
    pixels = one_row([0, P, P, 0, Code.PERSON_LOST, Code.PERSON_SWITCHED],
                     [0, P, 0, P, Code.PERSON_LOST, 0])
    chars, fg, bg = to_cells(pixels, np.zeros((1, 6), np.uint32), np.zeros((1, 6), np.uint8), plain=True)
    assert "".join(map(chr, chars[0])) == " █▀▄░▒"
    assert not bg.any()


def test_glyphs_sit_on_top_and_keep_the_colour_under_them():
    canvas = Canvas(1, 3)
    canvas.pixels[:, :] = [[P, P, 0], [P, 0, 0]]
    canvas.put_glyph(0, 0, "●", Code.TRACKED)
    canvas.put_glyph(0, 1, "○", Code.INFERRED)
    canvas.put_glyph(5, 5, "x", Code.TRACKED)          # outside: ignored
    chars, fg, bg = canvas.cells()
    assert "".join(map(chr, chars[0])) == "●○ "
    assert fg[0].tolist() == [Code.TRACKED, Code.INFERRED, 0]
    assert bg[0].tolist() == [P, P, 0]


def test_runs_join_cells_that_share_their_colours():
    chars = np.array([[ord(c) for c in "ab  cd"]], np.uint32)
    fg = np.array([[1, 1, 0, 0, 2, 2]], np.uint8)
    bg = np.array([[0, 0, 0, 0, 0, 3]], np.uint8)
    assert row_runs(chars, fg, bg) == [[("ab", 1, 0), ("  ", 0, 0), ("c", 2, 0), ("d", 2, 3)]]


def test_a_filled_block_is_one_run_a_row():
    canvas = Canvas(3, 10)
    canvas.pixels[1:5, 2:6] = P          # pixel rows 1-4: half, full, half
    rows = canvas.rows()
    assert text_of(rows) == ["  ▄▄▄▄    ", "          ", "  ▀▀▀▀    "]
    assert rows[1] == [("  ", 0, 0), ("    ", 0, P), ("    ", 0, 0)]
    assert text_of(canvas.rows(plain=True)) == ["  ▄▄▄▄    ", "  ████    ", "  ▀▀▀▀    "]


def test_the_console_font_set_avoids_shapes_a_vt_may_lack():
    for glyphs in (VT,):
        for char in (glyphs.tracked, glyphs.inferred, glyphs.not_tracked, glyphs.rising,
                     glyphs.falling, glyphs.horizontal, glyphs.vertical):
            assert char.isascii()
    # The block elements are CP437's, which console fonts carry.
    assert {VT.upper, VT.lower, VT.full} == {UNICODE.upper, UNICODE.lower, UNICODE.full}
    assert {VT.upper, VT.lower, VT.full} <= set(bytes(range(128, 256)).decode("cp437"))
