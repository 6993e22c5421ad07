"""`kiosk-mocap install-system` into a test root: what it writes, that --dry-run writes nothing,
that an edited config survives a reinstall, --user, and the administrator's list of what is
left to do."""

import os
from dataclasses import dataclass
from pathlib import Path

import pytest

from kiosk_mocap.cli import main
from kiosk_mocap.commands.install_system import PLACES, installed_command

pytestmark = pytest.mark.skipif(os.geteuid() != 0, reason="makes users and chowns: needs root")


@dataclass
class Done:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def install(capsys):
    def run(prefix: Path, *extra: str) -> Done:
        code = main(["install-system", "--prefix", str(prefix), *extra])
        out, err = capsys.readouterr()
        return Done(code, out, err)
    return run


def tree(prefix: Path) -> dict[str, bytes]:
    return {str(p.relative_to(prefix)): p.read_bytes() if p.is_file() else b"/"
            for p in sorted(prefix.rglob("*"))}


def test_dry_run_changes_nothing_and_says_what_it_would_do(tmp_path, install):
    done = install(tmp_path, "--dry-run")
    assert done.returncode == 0, done.stderr
    assert tree(tmp_path) == {}
    for place in PLACES.values():
        assert f"would write {tmp_path / place}" in done.stdout
    assert "would run systemd-sysusers" in done.stdout and "Left to do:" in done.stdout


def test_install_then_reinstall(tmp_path, install):
    first = install(tmp_path)
    assert first.returncode == 0, first.stderr
    for place in [*PLACES.values(), "etc/kiosk-mocap/config.toml"]:
        assert (tmp_path / place).is_file(), place
    unit = (tmp_path / "etc/systemd/system/kiosk-mocap-serve.service").read_text()
    assert f"ExecStart={installed_command()} serve\n" in unit
    todo = first.stdout.split("Left to do:")[1]
    for step in ["systemctl enable --now kiosk-mocap-serve.service", "getty@tty1",
                 "kiosk-mocap-tui@tty1.service", "kiosk-mocap doctor", "edit "]:
        assert step in todo, step
    # a second run changes nothing and says so
    before = tree(tmp_path)
    second = install(tmp_path)
    assert second.returncode == 0 and tree(tmp_path) == before
    assert second.stdout.count("unchanged ") == len(PLACES) + 1


def test_an_edited_config_is_never_overwritten(tmp_path, install):
    assert install(tmp_path).returncode == 0
    config = tmp_path / "etc/kiosk-mocap/config.toml"
    example = tmp_path / "etc/kiosk-mocap/config.toml.example"
    edited = config.read_text().replace('# countdown_s = 3.0', 'countdown_s = 5.0')
    config.write_text(edited)
    # a newer release ships a different example: the edited config stays, the example moves on
    example.write_text(example.read_text() + "# an older example\n")
    done = install(tmp_path)
    assert done.returncode == 0
    assert config.read_text() == edited
    assert f"kept {config}: it has been edited" in done.stdout
    assert "older example" not in example.read_text()
    # an unedited config of the previous release follows the new example
    old_release = example.read_text() + "# an older example\n"
    config.write_text(old_release)
    example.write_text(old_release)
    assert install(tmp_path).returncode == 0
    assert config.read_text() == example.read_text() and "older example" not in config.read_text()


def test_another_user_runs_the_services(tmp_path, install):
    (tmp_path / "etc").mkdir()
    (tmp_path / "etc/passwd").write_text("nobody:x:65534:65534:nobody:/nonexistent:/usr/sbin/nologin\n")
    done = install(tmp_path, "--user", "nobody")
    assert done.returncode == 0, done.stderr
    for unit in ["kiosk-mocap-serve.service", "kiosk-mocap-worker.service"]:
        text = (tmp_path / "etc/systemd/system" / unit).read_text()
        assert "User=nobody\n" in text and "Group=kiosk-mocap\n" in text
    sysusers = (tmp_path / "etc/sysusers.d/kiosk-mocap.conf").read_text()
    assert "\nu " not in sysusers and "m nobody plugdev" in sysusers
    assert "kiosk-mocap:" not in (tmp_path / "etc/passwd").read_text()
    assert "kiosk-mocap:x:" in (tmp_path / "etc/group").read_text()
    assert (tmp_path / "var/spool/kiosk-mocap").stat().st_uid == 65534


def test_refusals(tmp_path, install):
    root = install(tmp_path, "--user", "root")
    assert root.returncode == 2 and "must not run as root" in root.stderr
    unknown = install(Path("/"), "--user", "no-such-user-here", "--dry-run")
    assert unknown.returncode == 2 and "no such account" in unknown.stderr
    in_image = install(tmp_path, "--user", "nobody")     # the test root has no etc/passwd
    assert in_image.returncode == 2 and "no such account" in in_image.stderr
    missing = install(tmp_path / "absent")
    assert missing.returncode == 2 and "not a folder" in missing.stderr
    assert tree(tmp_path) == {}
