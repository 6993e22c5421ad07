"""Default paths: system under systemd or as the kiosk-mocap user, per user otherwise; a flag
beats the config file, which beats the default."""

import os
import socket
from pathlib import Path

from kiosk_mocap import paths as P
from kiosk_mocap.config import load_config


def test_per_user_defaults_follow_xdg(tmp_path):
    env = {"HOME": str(tmp_path), "XDG_DATA_HOME": str(tmp_path / "data"),
           "XDG_STATE_HOME": str(tmp_path / "state"), "XDG_RUNTIME_DIR": str(tmp_path / "run")}
    assert P.default_spool(env) == tmp_path / "data/kiosk-mocap/spool"
    assert P.default_state(env) == tmp_path / "state/kiosk-mocap"
    assert P.default_socket(env) == tmp_path / "run/kiosk-mocap/control.sock"
    # unset or relative XDG values fall back to ~/.local/..., and the socket to /tmp/kiosk-mocap-UID
    bare = {"HOME": str(tmp_path), "XDG_DATA_HOME": "relative/data"}
    assert P.default_spool(bare) == tmp_path / ".local/share/kiosk-mocap/spool"
    assert P.default_state(bare) == tmp_path / ".local/state/kiosk-mocap"
    assert P.default_socket(bare) == Path(f"/tmp/kiosk-mocap-{os.geteuid()}/control.sock")


def test_systemd_directories_make_it_a_system_installation():
    env = {"STATE_DIRECTORY": "/var/lib/kiosk-mocap", "RUNTIME_DIRECTORY": "/run/kiosk-mocap",
           "HOME": "/nonexistent"}
    assert P.is_system(env)
    assert P.default_spool(env) == Path("/var/spool/kiosk-mocap")
    assert P.default_state(env) == Path("/var/lib/kiosk-mocap")
    assert P.default_socket(env) == Path("/run/kiosk-mocap/control.sock")
    # several StateDirectory= entries arrive joined by ':'; ours is the first
    assert P.default_state({"STATE_DIRECTORY": "/var/lib/kiosk-mocap:/var/lib/other"}) == \
        Path("/var/lib/kiosk-mocap")
    # the worker has a StateDirectory but no RuntimeDirectory: the socket is still the system one
    assert P.default_socket({"STATE_DIRECTORY": "/var/lib/kiosk-mocap"}) == \
        Path("/run/kiosk-mocap/control.sock")


def test_the_kiosk_mocap_user_is_a_system_installation(monkeypatch):
    monkeypatch.setattr(P, "_current_user", lambda: P.SYSTEM_USER)
    assert P.default_spool({"HOME": "/var/lib/kiosk-mocap"}) == P.SYSTEM_SPOOL
    assert P.default_socket({"XDG_RUNTIME_DIR": "/run/user/999"}) == P.SYSTEM_RUNTIME / "control.sock"


def test_flag_beats_config_beats_default(tmp_path):
    env = {"HOME": str(tmp_path), "XDG_RUNTIME_DIR": str(tmp_path / "run")}
    defaults = P.resolve_paths(None, environ=env)
    assert defaults.spool == defaults.shared == tmp_path / ".local/share/kiosk-mocap/spool"
    assert defaults.queue_db == tmp_path / ".local/state/kiosk-mocap/queue.db"
    file = tmp_path / "config.toml"
    file.write_text('[paths]\nspool = "/srv/spool"\nstate = "/srv/state"\n'
                    '[socket]\npath = "/srv/run/ctl.sock"\n')
    config = load_config(file)
    from_config = P.resolve_paths(config, environ=env)
    assert (from_config.spool, from_config.shared, from_config.state, from_config.socket) == \
        (Path("/srv/spool"), Path("/srv/spool"), Path("/srv/state"), Path("/srv/run/ctl.sock"))
    flagged = P.resolve_paths(config, tmp_path / "s", tmp_path / "c.sock", environ=env)
    assert (flagged.spool, flagged.shared, flagged.socket) == \
        (tmp_path / "s", tmp_path / "s", tmp_path / "c.sock")
    file.write_text('[paths]\nshared = "/mnt/share"\n')
    assert P.resolve_paths(load_config(file), tmp_path / "s", environ=env).shared == Path("/mnt/share")


def test_a_client_finds_the_system_service_when_it_has_none_of_its_own(tmp_path, monkeypatch):
    system_run = tmp_path / "system-run"
    system_run.mkdir()
    monkeypatch.setattr(P, "SYSTEM_RUNTIME", system_run)
    env = {"HOME": str(tmp_path), "XDG_RUNTIME_DIR": str(tmp_path / "user-run")}
    own = tmp_path / "user-run/kiosk-mocap/control.sock"
    assert P.resolve_paths(None, client=True, environ=env).socket == own   # neither listens
    with socket.socket(socket.AF_UNIX) as system_listener:
        system_listener.bind(str(system_run / "control.sock"))
        assert P.resolve_paths(None, client=True, environ=env).socket == system_run / "control.sock"
        assert P.resolve_paths(None, environ=env).socket == own   # a service still uses its own
        own.parent.mkdir(parents=True)
        with socket.socket(socket.AF_UNIX) as own_listener:
            own_listener.bind(str(own))
            assert P.resolve_paths(None, client=True, environ=env).socket == own
