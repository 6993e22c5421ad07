"""The countdown's big digits."""

import numpy as np
import pytest

from kiosk_mocap.tui import digits
from kiosk_mocap.tui.widgets.countdown import countdown_label


def test_a_digit_is_its_font_bitmap_scaled():
    one = digits.bitmap("1")
    assert one.shape == (7, 5)
    assert one[:, 2].all() and one[6].tolist() == [False, True, True, True, False]
    big = digits.bitmap("1", 3)
    assert big.shape == (21, 15)
    assert (big[::3, ::3] == one).all() and big[:3, 6:9].all()


def test_digits_are_a_pixel_apart_and_sizes_are_in_cells():
    assert digits.bitmap("10").shape == (7, 11)
    assert digits.size("10", 1) == (11, 4) and digits.size("3", 3) == (15, 11)


def test_a_digit_reads_as_a_digit_in_plain_characters():
    assert digits.lines("1") == [" ▄█  ",
                                 "  █  ",
                                 "  █  ",
                                 " ▀▀▀ "]
    assert digits.lines("8", 2) == [
        "  ██████  ", "██      ██", "██      ██", "  ██████  ",
        "██      ██", "██      ██", "  ██████  "]


def test_the_largest_scale_that_fits():
    assert digits.largest_scale("3", 80, 24, most=6) == 6      # 30 x 21 cells
    assert digits.largest_scale("3", 80, 20, most=6) == 5      # 25 x 18; 6 would be 21 tall
    assert digits.largest_scale("3", 4, 3) == 1
    with pytest.raises(ValueError):
        digits.bitmap("x")


@pytest.mark.parametrize("seconds, label", [(2.4, "3"), (3.0, "3"), (2.0, "2"), (0.3, "1"),
                                            (0.0, "1"), (None, None), (-1, None), (float("nan"), None)])
def test_the_countdown_shows_the_seconds_a_person_counts(seconds, label):
    assert countdown_label(seconds) == label
