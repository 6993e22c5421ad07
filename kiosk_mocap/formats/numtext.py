"""Fast fixed-point text for big tables of numbers (BVH motion lines).

Python's float formatting costs about 200 ns a number and an hour of BVH motion holds millions
of them. Here the digits come from integer arithmetic and table look-ups on whole numpy arrays;
the text is the same as "%.{decimals}f" of the same numbers (tests compare the two), except that
a value that rounds to zero is written "0.0000", never "-0.0000".
"""

from __future__ import annotations

import numpy as np

# "0000".."9999" as one 32-bit word each: a gather gives four digits at a time.
_GROUPS = np.frombuffer("".join(f"{i:04d}" for i in range(10000)).encode(), dtype=np.uint32)


def format_rows(values: np.ndarray, decimals: int) -> bytes:
    """Rows of a 2-D array as text lines: numbers separated by one space, newline-terminated."""
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 2:
        raise ValueError("format_rows needs a 2-D array")
    rows, cols = values.shape
    if rows == 0 or cols == 0:
        return b""
    if not np.all(np.isfinite(values)):
        raise ValueError("cannot write non-finite numbers")
    scaled = np.rint(values * 10.0 ** decimals).astype(np.int64)
    magnitude = np.abs(scaled)
    groups = -(-max(decimals + 1, len(str(int(magnitude.max())))) // 4)
    width = 4 * groups
    int_width = width - decimals
    digits = np.empty((rows, cols, groups), dtype=np.uint32)
    for g in range(groups):
        digits[..., g] = _GROUPS[(magnitude // 10 ** (4 * (groups - 1 - g))) % 10000]
    digits = digits.view(np.uint8).reshape(rows, cols, width)

    # How many integer digits each number shows (at least one: "0.5").
    integer = magnitude // 10 ** decimals
    shown = np.ones(integer.shape, dtype=np.int64)
    for power in range(1, int_width):
        shown += integer >= 10 ** power

    # A cell per number: sign, integer digits, point, decimals, separator; `keep` drops the
    # unused sign and leading zeros.
    cell = np.empty((rows, cols, width + 3), dtype=np.uint8)
    keep = np.ones(cell.shape, dtype=bool)
    cell[..., 0] = ord("-")
    keep[..., 0] = scaled < 0
    cell[..., 1:int_width + 1] = digits[..., :int_width]
    keep[..., 1:int_width + 1] = np.arange(int_width) >= (int_width - shown)[..., None]
    cell[..., int_width + 1] = ord(".")
    keep[..., int_width + 1] = decimals > 0
    cell[..., int_width + 2:-1] = digits[..., int_width:]
    cell[..., -1] = ord(" ")
    cell[:, -1, -1] = ord("\n")
    return cell[keep].tobytes()
