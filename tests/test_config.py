"""The config file: the contract's sections, keys and defaults; every bad value refused with the
file, the line, the key and the reason; --config and $KIOSK_MOCAP_CONFIG chosen over the system
file."""

import dataclasses
import subprocess
from pathlib import Path

import pytest

from kiosk_mocap import config as C
from kiosk_mocap.errors import InputError, KioskError

from other_user import python_for

# The team contract's table, written out by hand (not derived from the code under test).
CONTRACT_DEFAULTS = {
    "sensor": {"source": "auto"},
    "paths": {"spool": "", "state": "", "shared": ""},
    "socket": {"path": "", "group": "kiosk-mocap"},
    "capture": {"countdown_s": 3.0, "auto": False, "auto_hold_s": 1.0, "auto_min_distance_m": 1.2,
                "auto_max_distance_m": 3.5, "min_take_s": 2.0, "max_take_s": 120.0,
                "free_space_floor_mb": 200, "tracker_budget_ms": 12.0},
    "queue": {"url": ""},
    "jobs": {"on_new_take": ("convert", "report"), "profiles": ("humanik", "thesis", "kinect"),
             "units": "cm", "formats": ("bvh",), "keep_days": 30.0},
    "tracker": {"smoothing": "default"},
}


def write(tmp_path, text, name="config.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def refused(tmp_path, text) -> InputError:
    path = write(tmp_path, text)
    with pytest.raises(InputError) as caught:
        C.load_config(path)
    assert caught.value.path == str(path)
    return caught.value


def test_defaults_are_the_contracts_and_every_section_is_frozen():
    config = C.load_config(None, environ={})  # nothing named: the system file only if it exists
    if config.source is not None:
        pytest.skip(f"{config.source} exists on this machine")
    got = {name: dataclasses.asdict(getattr(config, name)) for name in C.SECTIONS}
    assert got == CONTRACT_DEFAULTS
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.capture.countdown_s = 5


def test_a_full_file_is_read_with_every_value(tmp_path):
    path = write(tmp_path, """
# a kiosk in the lab
[sensor]
source = "replay:/srv/recordings/walk"
[paths]
spool = "/srv/mocap"
state = "~/state"
shared = "/mnt/share/"
[socket]
path = "/run/mocap/ctl.sock"
group = "plugdev"
[capture]
countdown_s = 5          # an integer is a number too
auto = true
auto_hold_s = 0.5
auto_min_distance_m = 1.5
auto_max_distance_m = 3
min_take_s = 1
max_take_s = 300
free_space_floor_mb = 1024
tracker_budget_ms = 25
[queue]
url = "redis://:pw@queue.lab:6380/2"
[jobs]
on_new_take = ["convert", "report", "fill"]
profiles = ["thesis"]
units = "mm"
formats = ["bvh", "fbx", "glb", "ma"]
[tracker]
smoothing = "gesture"
""")
    config = C.load_config(path)
    assert config.source == path
    assert config.sensor.source == "replay:/srv/recordings/walk"
    assert config.paths.spool == "/srv/mocap"
    assert config.paths.state == str(Path("~/state").expanduser())
    assert config.paths.shared == "/mnt/share"
    assert config.socket == C.SocketConfig(path="/run/mocap/ctl.sock", group="plugdev")
    assert config.capture.countdown_s == 5.0 and isinstance(config.capture.countdown_s, float)
    assert config.capture.auto is True and config.capture.max_take_s == 300
    assert config.capture.free_space_floor_mb == 1024
    assert config.queue.url == "redis://:pw@queue.lab:6380/2"
    assert config.jobs.on_new_take == ("convert", "report", "fill")
    assert config.jobs.formats == ("bvh", "fbx", "glb", "ma")
    assert config.jobs.units == "mm" and config.tracker.smoothing == "gesture"
    # a partial file keeps the defaults of what it leaves out
    partial = C.load_config(write(tmp_path, "[capture]\ncountdown_s = 1.5\n", "partial.toml"))
    assert partial.capture.countdown_s == 1.5 and partial.capture.max_take_s == 120.0
    assert partial.jobs == C.JobsConfig()


@pytest.mark.parametrize("text, line, words", [
    ("[capture]\ncountdown = 3\n", 2, ["[capture] countdown", "unknown key", "countdown_s"]),
    ("[camera]\nx = 1\n", 1, ["[camera]", "unknown section", "capture"]),
    ("countdown_s = 3\n", 1, ["countdown_s", "outside any section"]),
    ("[capture]\n\ncountdown_s = \"3\"\n", 3, ["countdown_s", "must be a number", "string"]),
    ("[capture]\ncountdown_s = -1\n", 2, ["countdown_s", "at least 0", "-1"]),
    ("[capture]\ncountdown_s = nan\n", 2, ["countdown_s", "finite"]),
    ("[capture]\nauto = 1\n", 2, ["[capture] auto", "true or false"]),
    ("[capture]\nauto = \"yes\"\n", 2, ["[capture] auto", "true or false"]),
    ("[capture]\ncountdown_s = true\n", 2, ["countdown_s", "must be a number", "boolean"]),
    ("[capture]\nfree_space_floor_mb = 20.5\n", 2, ["free_space_floor_mb", "whole number"]),
    ("[capture]\nmin_take_s = 10\nmax_take_s = 5\n", 3, ["max_take_s", "above min_take_s (10), not 5"]),
    ("[capture]\nauto_min_distance_m = 4.0\n", 1, ["auto_max_distance_m", "above auto_min_distance_m"]),
    ("[sensor]\nsource = \"kinnect\"\n", 2, ["[sensor] source", "not a sensor"]),
    ("[paths]\nspool = \"spool\"\n", 2, ["[paths] spool", "absolute path"]),
    ("[paths]\nshared = 7\n", 2, ["[paths] shared", "must be a string"]),
    ("[socket]\ngroup = \"bad group\"\n", 2, ["[socket] group", "group name"]),
    ("[queue]\nurl = \"sqlite://queue.db\"\n", 2, ["[queue] url", "three slashes"]),
    ("[queue]\nurl = \"postgres://db/1\"\n", 2, ["[queue] url", "redis://"]),
    ("[queue]\nurl = \"redis://host:port/0\"\n", 2, ["[queue] url", "port"]),
    ("[queue]\nurl = \"redis://host:6379/zero\"\n", 2, ["[queue] url", "number"]),
    ("[jobs]\non_new_take = \"convert\"\n", 2, ["on_new_take", "list"]),
    ("[jobs]\non_new_take = [\"interpolate\"]\n", 2, ["on_new_take", "'interpolate' is not one of"]),
    ("[jobs]\nprofiles = []\n", 2, ["profiles", "at least one"]),
    ("[jobs]\nprofiles = [\"thesis\", \"thesis\"]\n", 2, ["profiles", "twice"]),
    ("[jobs]\nunits = \"inch\"\n", 2, ["units", "cm"]),
    ("[jobs]\nformats = [\"obj\"]\n", 2, ["formats", "'obj' is not one of bvh, fbx, glb, ma"]),
    ("[tracker]\nsmoothing = \"heavy\"\n", 2, ["smoothing", "default, gesture, smooth"]),
    ("[capture]\ncountdown_s = \n", 2, ["not valid TOML"]),
    ("[capture]\n[capture]\n", 2, ["not valid TOML"]),
    ("capture = 3\n[capture]\n", 2, ["not valid TOML"]),
])
def test_bad_files_are_refused_with_line_key_and_reason(tmp_path, text, line, words):
    error = refused(tmp_path, text)
    assert error.line == line, str(error)
    for word in words:
        assert word in str(error), str(error)
    assert error.exit_code == 2


def test_a_redis_password_never_appears_in_an_error(tmp_path):
    error = refused(tmp_path, '[queue]\nurl = "redis://:hunter2@host:notaport/0"\n')
    assert "hunter2" not in str(error) and ":***@host" in str(error)


def test_files_that_cannot_be_read(tmp_path):
    with pytest.raises(InputError, match="not found"):
        C.load_config(tmp_path / "missing.toml")
    with pytest.raises(InputError, match="folder"):
        C.load_config(tmp_path)
    with pytest.raises(InputError, match="UTF-8"):
        latin1 = tmp_path / "latin1.toml"
        latin1.write_bytes(b'[sensor]\nsource = "\xe9"\n')
        C.load_config(latin1)
    unreadable = write(tmp_path, "[capture]\n", "secret.toml")
    unreadable.chmod(0o600)
    tmp_path.chmod(0o755)
    command, env = python_for("nobody")
    done = subprocess.run([*command, "-c", "from kiosk_mocap.config import load_config; "
                           f"load_config({str(unreadable)!r})"],
                          capture_output=True, text=True, timeout=60, env=env, cwd="/")
    assert done.returncode == 1
    assert "secret.toml: cannot read the config file: permission denied" in done.stderr


def test_config_and_environment_override_the_system_file(tmp_path, monkeypatch):
    from_env = write(tmp_path, "[capture]\ncountdown_s = 7\n", "env.toml")
    from_flag = write(tmp_path, "[capture]\ncountdown_s = 9\n", "flag.toml")
    env = {C.ENV_VAR: str(from_env)}
    assert C.load_config(None, environ=env).capture.countdown_s == 7
    assert C.load_config(from_flag, environ=env).capture.countdown_s == 9
    assert C.load_config(None, environ={C.ENV_VAR: ""}).source in (None, C.SYSTEM_CONFIG)
    with pytest.raises(InputError, match="KIOSK_MOCAP_CONFIG"):
        C.load_config(None, environ={C.ENV_VAR: str(tmp_path / "gone.toml")})
    # the system file is read when nothing else is named
    system = write(tmp_path, "[capture]\ncountdown_s = 4\n", "system.toml")
    monkeypatch.setattr(C, "SYSTEM_CONFIG", system)
    assert C.load_config(None, environ={}).capture.countdown_s == 4
    assert C.load_config(None, environ=env).capture.countdown_s == 7
    monkeypatch.setattr(C, "SYSTEM_CONFIG", tmp_path / "absent.toml")
    assert C.load_config(None, environ={}) == C.Config()


def test_permission_error_is_not_input_error():
    assert not issubclass(KioskError, InputError)
