"""Where the tests find real data, and what they do when it is not there.

The full data sets live in `../shared/data` beside the repository (see tests/README.md for
where each comes from). A small subset, with its attribution, is in `tests/data/` with the
same layout, so the core real-data tests run from a clone alone:

- `DATA` is `../shared/data` when it is there, otherwise `tests/data`;
- `full_set(name)` is a folder of `../shared/data` that a test needs whole (every MSRC-12
  take, every CMU clip); without it the test is skipped with one clear reason, and
- a test that opens a file the subset does not hold is skipped with the same reason (the
  hooks in conftest.py).

In CI (`CI` set to true, as .ci/run's environment does) the data must be there: instead of
being skipped such a test fails, saying why.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
SUBSET = Path(__file__).resolve().parent / "data"
DATA = SHARED if SHARED.is_dir() else SUBSET
MISSING = "real data not found at ../shared/data: see tests/README.md"


def required() -> bool:
    """Whether a missing data set is a failure (in CI) rather than a reason to skip."""
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def missing() -> None:
    if required():
        pytest.fail(f"{MISSING} (CI needs the full data sets)", pytrace=False)
    pytest.skip(MISSING)


def full_set(name: str) -> Path:
    """The folder `name` of ../shared/data, whole; skips (fails in CI) when it is not there."""
    folder = SHARED / name
    if not folder.is_dir():
        missing()
    return folder


def about_missing_data(exc: BaseException, function=None) -> bool:
    """Whether an error is a test reaching for a real-data file that is not there: the error
    names such a file, or the test function refers to a module-level path of one (a command
    it ran then said so and exited 2)."""
    if SHARED.is_dir():
        return False
    text = f"{exc} {getattr(exc, 'path', '')}"
    reached = isinstance(exc, OSError) or type(exc).__name__ == "InputError"
    if reached and ("shared/data" in text or "tests/data" in text):
        return True
    code, names = getattr(function, "__code__", None), getattr(function, "__globals__", {})
    referred = [names.get(name) for name in (code.co_names if code else ())]
    return any(isinstance(path, Path) and SUBSET in path.parents and not path.exists()
               for path in referred)
