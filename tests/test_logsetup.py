"""Logging: one line a record, coloured only on a terminal, the journal's priority prefix under
systemd, and no password of a URL ever written."""

import io
import logging
import os
import pty
import subprocess
import tempfile
import sys

import pytest

from kiosk_mocap.logsetup import redact, setup_logging


@pytest.fixture
def restore_logging():
    root, ours = logging.getLogger(), logging.getLogger("kiosk_mocap")
    saved = root.handlers[:], root.level, ours.level
    yield
    root.handlers[:], root.level = saved[0], saved[1]
    ours.setLevel(saved[2])


@pytest.mark.parametrize("text, expected", [
    ("redis://:secret@host:6379/0", "redis://:***@host:6379/0"),
    ("queue redis://worker:s3cr3t@10.0.0.5/1 is down", "queue redis://worker:***@10.0.0.5/1 is down"),
    ("url='rediss://:p@ss:w/rd@host:6380/0'", "url='rediss://:***@host:6380/0'"),
    ("redis://host:6379/0?password=hunter2&db=1", "redis://host:6379/0?password=***&db=1"),
    ("redis://user@host/0 and http://example.com/a:b@c", "redis://user@host/0 and http://example.com/a:b@c"),
    ("no url at all: a=b", "no url at all: a=b"),
])
def test_redact(text, expected):
    assert redact(text) == expected


def test_plain_records_are_one_line_with_no_colour_and_no_secret(restore_logging):
    stream = io.StringIO()
    setup_logging("info", stream)
    log = logging.getLogger("kiosk_mocap.jobs")
    log.info("connecting to %s", "redis://:topsecret@queue:6379/0")
    log.debug("not shown at info")
    try:
        raise ConnectionError("redis://:topsecret@queue:6379/0 refused\nsecond line")
    except ConnectionError:
        log.exception("queue lost")
    logging.getLogger("some.library").info("library chatter is not shown")
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2, lines
    assert "topsecret" not in stream.getvalue() and "\x1b" not in stream.getvalue()
    assert lines[0].endswith(" INFO jobs: connecting to redis://:***@queue:6379/0")
    assert " ERROR jobs: queue lost | Traceback" in lines[1] and "ConnectionError" in lines[1]
    assert "| second line" in lines[1]


def test_log_level_and_a_second_setup_do_not_double(restore_logging):
    stream = io.StringIO()
    setup_logging("warning", stream)
    setup_logging("debug", stream)
    logging.getLogger("kiosk_mocap.capture").debug("frame %d", 7)
    assert stream.getvalue().count("frame 7") == 1
    with pytest.raises(ValueError):
        setup_logging("loud", stream)


def test_on_a_terminal_the_level_is_coloured(restore_logging, monkeypatch):
    monkeypatch.delenv("NO_COLOR", raising=False)
    monkeypatch.setenv("TERM", "xterm")
    leader, follower = pty.openpty()
    try:
        with os.fdopen(follower, "w", closefd=False) as tty:
            setup_logging("info", tty)
            logging.getLogger("kiosk_mocap.capture").warning("sensor lost")
            tty.flush()
        written = os.read(leader, 1000).decode()
    finally:
        os.close(leader)
        os.close(follower)
    assert "\x1b[33mWARNING" in written and "capture: sensor lost" in written


def test_under_the_journal_the_priority_is_a_prefix():
    # A child whose stderr is a file named by $JOURNAL_STREAM, as systemd sets it up.
    script = ("import logging; from kiosk_mocap.logsetup import setup_logging; setup_logging('info');"
              "log = logging.getLogger('kiosk_mocap.capture'); log.info('ready'); log.error('usb hung')")
    with tempfile.TemporaryFile() as err:
        st = os.fstat(err.fileno())
        env = dict(os.environ, JOURNAL_STREAM=f"{st.st_dev}:{st.st_ino}")
        subprocess.run([sys.executable, "-c", script], stderr=err, env=env, check=True, timeout=60)
        err.seek(0)
        assert err.read().decode().splitlines() == ["<6>capture: ready", "<3>capture: usb hung"]
    piped = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                           env=dict(os.environ, JOURNAL_STREAM="1:2"), timeout=60)
    assert piped.stderr.splitlines()[1].endswith(" ERROR capture: usb hung")
