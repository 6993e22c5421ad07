"""Tests that reach for a real-data file the clone does not have are skipped (failed in CI)
with one reason: see realdata.py."""

from __future__ import annotations

import os
import shutil
import tempfile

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


def pytest_configure(config):
    # Commands the tests start (serve, worker, the app's embedded service) fall back to the
    # per-user spool, queue and socket when a test names none: keep those in a folder of the
    # test run's own, never the tester's real ones, and ignore an installed system config.
    home = tempfile.mkdtemp(prefix="kiosk-mocap-tests-")
    config.add_cleanup(lambda: shutil.rmtree(home, ignore_errors=True))
    for variable, name in (("XDG_STATE_HOME", "state"), ("XDG_DATA_HOME", "data"),
                           ("XDG_RUNTIME_DIR", "run")):
        os.makedirs(os.path.join(home, name), mode=0o700)
        os.environ[variable] = os.path.join(home, name)
    for variable in ("STATE_DIRECTORY", "RUNTIME_DIRECTORY", "KIOSK_MOCAP_CONFIG"):
        os.environ.pop(variable, None)
