"""Tests that reach for a real-data file the clone does not have are skipped (failed in CI)
with one reason: see realdata.py."""

from __future__ import annotations

import pytest

from realdata import about_missing_data, missing


def _missing_data_is_skipped(item):
    try:
        return (yield)
    except Exception as exc:
        if about_missing_data(exc, getattr(item, "obj", None)):
            missing()
        raise


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item):
    return (yield from _missing_data_is_skipped(item))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    return (yield from _missing_data_is_skipped(item))
