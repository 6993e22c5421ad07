"""Long takes are read by several processes at once; the result and the errors must be the
same as the one-process reader's."""

import numpy as np
import pytest

from kiosk_mocap.errors import InputError
from kiosk_mocap.formats import kinect_xml as kx

from test_kinect_xml import edit, make_take, save, set_leaf, take_text


@pytest.mark.parametrize("workers", [2, 3, 5])
def test_parallel_read_equals_the_one_process_read(tmp_path, workers):
    take = make_take(count=401, seed=3)
    path = save(tmp_path, take_text(tmp_path, take))
    one = kx.read_take(path, workers=1)
    many = kx.read_take(path, workers=workers)
    assert kx.parallel._read_in_parallel(str(path), workers) is not None     # it did run in parallel
    np.testing.assert_array_equal(many.times, one.times)
    np.testing.assert_array_equal(many.positions, one.positions)
    np.testing.assert_array_equal(many.states, one.states)
    assert many.meta == one.meta
    np.testing.assert_array_equal(one.positions, take.positions)


def test_a_bad_value_late_in_the_file_is_reported_with_its_line(tmp_path):
    text = take_text(tmp_path, make_take(count=300, seed=4))
    text, line = set_leaf(text, 290, "ElbowRight", "Y", "twelve")
    path = save(tmp_path, text)
    with pytest.raises(InputError) as caught:
        kx.read_take(path, workers=2)
    assert caught.value.line == line and "ElbowRight" in str(caught.value)


def test_time_going_backwards_across_the_split_is_found(tmp_path):
    take = make_take(count=200, seed=5)
    text = take_text(tmp_path, take)
    # Frame 101 (first of the second run with two workers, near enough) earlier than frame 100.
    keytimes = [t for t in text.split("<KeyTime>")[1:]]
    early = keytimes[0].split("</KeyTime>")[0]
    for number in (100, 101, 102):
        text, _ = edit(text, number, None, text.split("<KeyTime>")[number].split("</KeyTime>")[0], early)
    path = save(tmp_path, text)
    with pytest.raises(InputError, match="earlier than the frame before"):
        kx.read_take(path, workers=2)


def test_a_split_inside_a_comment_falls_back_and_still_reads(tmp_path):
    take = make_take(count=120, seed=6)
    text = take_text(tmp_path, take)
    middle = text.index("<SkeletonFrameHistory>", len(text) // 2)
    fake = "<!-- <SkeletonFrameHistory> a frame start tag that is not one -->\n"
    text = text[:middle] + fake * 40 + text[middle:]
    path = save(tmp_path, text)
    read = kx.read_take(path, workers=2)
    np.testing.assert_array_equal(read.positions, take.positions)
