"""KeyTime strings: .NET TimeSpan `[-][d.]hh:mm:ss[.fffffff]` <-> seconds, exact to 100 ns."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from kiosk_mocap.formats.timespan import (
    MAX_TICKS, TICKS_PER_DAY, format_ticks, format_ticks_array, format_timespan, parse_ticks,
    parse_timespan, seconds_to_ticks)


@pytest.mark.parametrize("text, ticks", [
    ("00:00:00.0446657", 446_657),                       # the thesis example's first KeyTime
    ("00:00:00", 0),
    ("00:00:01.5", 15_000_000),                          # 1 fraction digit
    ("00:00:01.25", 12_500_000),
    ("00:00:00.0000001", 1),                             # 7 fraction digits: one tick
    ("23:59:59.9999999", TICKS_PER_DAY - 1),
    ("1.00:00:00", TICKS_PER_DAY),                       # day prefix past 24 h
    ("1.02:03:04.5", TICKS_PER_DAY + (2 * 3600 + 3 * 60 + 4) * 10_000_000 + 5_000_000),
    ("10675199.02:48:05.4775807", MAX_TICKS),            # TimeSpan.MaxValue
    ("-00:00:01.5", -15_000_000),
    ("-1.00:00:00.0000001", -TICKS_PER_DAY - 1),
    ("0:00:02", 20_000_000),                             # TimeSpan.Parse takes one-digit hours
    ("  00:00:03.0000000\n", 30_000_000),                # element text may carry whitespace
])
def test_parses_timespans(text, ticks):
    assert parse_ticks(text) == ticks
    assert parse_timespan(text) == ticks / 10_000_000


@pytest.mark.parametrize("ticks, text", [
    (446_657, "00:00:00.0446657"),
    (0, "00:00:00.0000000"),
    (15_000_000, "00:00:01.5000000"),
    (TICKS_PER_DAY - 1, "23:59:59.9999999"),
    (TICKS_PER_DAY, "1.00:00:00.0000000"),
    (3 * TICKS_PER_DAY + 36_000_000_000, "3.01:00:00.0000000"),
    (-15_000_000, "-00:00:01.5000000"),
    (MAX_TICKS, "10675199.02:48:05.4775807"),
])
def test_formats_as_the_thesis_files(ticks, text):
    assert format_ticks(ticks) == text
    if abs(ticks) < 2**53:     # beyond that a float64 of seconds no longer holds every tick
        assert format_timespan(ticks / 10_000_000) == text


@pytest.mark.parametrize("text, reason", [
    ("", "empty"),
    ("   ", "empty"),
    ("abc", "not a TimeSpan"),
    ("00:00", "not a TimeSpan"),
    ("00:00:00.", "not a TimeSpan"),
    ("00:00:00,5", "not a TimeSpan"),
    ("1:02", "not a TimeSpan"),
    ("--00:00:01", "not a TimeSpan"),
    ("24:00:00", "hours must be 00-23"),
    ("00:60:00", "minutes must be 00-59"),
    ("00:00:60", "seconds must be 00-59"),
    ("00:00:00.12345678", "at most 7 fraction digits"),
    ("10675199.02:48:05.4775808", "beyond the TimeSpan range"),
])
def test_bad_strings_say_why(text, reason):
    with pytest.raises(ValueError, match=reason):
        parse_ticks(text)


def test_refuses_what_is_not_text():
    with pytest.raises(ValueError, match="must be text"):
        parse_ticks(None)


def test_seconds_round_to_the_nearest_tick():
    assert seconds_to_ticks(0.04466574) == 446_657
    assert seconds_to_ticks(0.04466576) == 446_658
    with pytest.raises(ValueError, match="finite"):
        seconds_to_ticks(float("nan"))
    with pytest.raises(ValueError, match="beyond the TimeSpan range"):
        seconds_to_ticks(1e13)


@given(st.integers(min_value=-MAX_TICKS, max_value=MAX_TICKS))
def test_ticks_round_trip_exactly(ticks):
    assert parse_ticks(format_ticks(ticks)) == ticks


@given(st.integers(min_value=-400 * TICKS_PER_DAY, max_value=400 * TICKS_PER_DAY))
def test_seconds_round_trip_exactly_to_100_ns(ticks):
    # Times of takes (seconds as float64) survive the text to the tick, also past a day.
    seconds = ticks / 10_000_000
    assert format_timespan(seconds) == format_ticks(ticks)
    assert seconds_to_ticks(parse_timespan(format_timespan(seconds))) == ticks


@given(st.lists(st.integers(min_value=-3 * TICKS_PER_DAY, max_value=3 * TICKS_PER_DAY), max_size=40))
def test_array_formatting_matches_one_at_a_time(ticks):
    assert format_ticks_array(np.array(ticks, dtype=np.int64)) == [format_ticks(t) for t in ticks]


@pytest.mark.parametrize("text, ticks", [
    ("PT0.0446657S", 446657),
    ("PT0S", 0),
    ("P1DT2H3M4.5S", ((24 + 2) * 3600 + 3 * 60 + 4) * 10_000_000 + 5_000_000),
    ("-PT1M", -60 * 10_000_000),
    (" PT36H ", 36 * 3600 * 10_000_000),
])
def test_the_xs_duration_form_xmlserializer_writes_is_read_too(text, ticks):
    assert parse_ticks(text) == ticks


@pytest.mark.parametrize("text", ["P", "PT", "P1Y", "PT1.5H", "PT0.12345678S"])
def test_bad_durations_are_refused(text):
    with pytest.raises(ValueError):
        parse_ticks(text)
