import numpy as np
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from kiosk_mocap.formats.numtext import format_rows


def reference(values, decimals):
    """Python's own formatting of the same rounded numbers, with -0 written as 0."""
    lines = []
    for row in np.round(values, decimals):
        cells = ["%.*f" % (decimals, v) for v in row]
        cells = [c[1:] if c.startswith("-") and float(c) == 0 else c for c in cells]
        lines.append(" ".join(cells) + "\n")
    return "".join(lines).encode()


@settings(max_examples=300, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 6), st.integers(1, 8)),
              elements=st.floats(-1e7, 1e7, allow_nan=False)),
       st.integers(0, 7))
def test_same_text_as_printf(values, decimals):
    assert format_rows(values, decimals) == reference(values, decimals)


def test_edge_values():
    values = np.array([[0.0, -0.0, -0.00004, 0.5, 9999.99995, -1e-9, 123456789.0]])
    assert format_rows(values, 4) == reference(values, 4)


def test_reads_back_as_the_rounded_values():
    rng = np.random.default_rng(0)
    values = rng.normal(scale=100, size=(50, 9))
    text = format_rows(values, 4).decode()
    back = np.array([[float(x) for x in line.split()] for line in text.splitlines()])
    np.testing.assert_array_equal(back, np.round(values, 4))


def test_refuses_non_finite():
    import pytest
    with pytest.raises(ValueError):
        format_rows(np.array([[1.0, np.nan]]), 3)
