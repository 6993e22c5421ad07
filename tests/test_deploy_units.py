"""The systemd units, sysusers.d and tmpfiles.d files, as `install-system` puts them in place:
each unit passes `systemd-analyze verify` silently, its ExecStart runs the installed command
with arguments that command accepts, the hardening scores as systemd rates it, and the real
systemd-sysusers / systemd-tmpfiles make the user and the folders in a test root."""

import dataclasses
import os
import re
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

from kiosk_mocap.cli import COMMANDS, build_parser
from kiosk_mocap.commands.install_system import SHIPPED_EXEC, UNITS, installed_command
from systemd_units import unit_lines

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "systemd"


def need(tool: str) -> str:
    found = shutil.which(tool)
    if found is None:
        if os.environ.get("KIOSK_MOCAP_REQUIRE_SYSTEMD"):
            pytest.fail(f"{tool} is missing but CI requires it (.ci/run installs systemd)")
        pytest.skip(f"{tool} is not installed (apt-get install systemd)")
    return found


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """A test root with everything installed by the real command."""
    if os.geteuid() != 0:
        pytest.skip("install-system makes users and chowns folders: needs root")
    need("systemd-sysusers")
    prefix = tmp_path_factory.mktemp("root")
    done = subprocess.run([str(installed_command()), "install-system", "--prefix", str(prefix)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return prefix


def installed_units(root):
    units = [root / "etc/systemd/system" / unit for unit in UNITS]
    instance = root / "etc/systemd/system/kiosk-mocap-tui@tty1.service"
    shutil.copy(root / "etc/systemd/system/kiosk-mocap-tui@.service", instance)
    return units + [instance]


def test_every_unit_passes_systemd_analyze_verify_silently(root):
    analyze = need("systemd-analyze")
    units = installed_units(root)
    # Any output is a failure: verify warns about unknown keys and bad values with exit code 0.
    done = subprocess.run([analyze, "verify", "--man=no", *map(str, units)],
                          capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stdout + done.stderr) == (0, "")
    # and it does catch a mistake in such a file (the check is not blind)
    broken = root / "etc/systemd/system/kiosk-mocap-broken.service"
    broken.write_text(units[0].read_text().replace("ProtectSystem=strict", "ProtectSystem=stritc"))
    done = subprocess.run([analyze, "verify", "--man=no", str(broken)], capture_output=True,
                          text=True, timeout=60)
    broken.unlink()
    assert "stritc" in done.stderr


@pytest.mark.parametrize("unit", [u for u in UNITS if u.endswith(".service")])
def test_units_run_the_installed_command_with_arguments_it_accepts(root, unit):
    [shipped_exec] = unit_lines(SHIPPED / unit)["ExecStart"]
    [installed_exec] = unit_lines(root / "etc/systemd/system" / unit)["ExecStart"]
    assert shipped_exec.startswith(SHIPPED_EXEC + " ")
    argv = shlex.split(installed_exec.replace("%t", "/run").replace("%S", "/var/lib"))
    assert argv[0] == str(installed_command())
    assert installed_exec == shipped_exec.replace(SHIPPED_EXEC, argv[0])
    if argv[1] not in COMMANDS:
        pytest.skip(f"`kiosk-mocap {argv[1]}` has not landed yet")
    build_parser().parse_args(argv[1:])   # exits 2 on arguments the command does not take


def test_the_key_settings_of_each_unit():
    serve = unit_lines(SHIPPED / "kiosk-mocap-serve.service")
    for key, value in [("Type", "notify"), ("WatchdogSec", "10"), ("Restart", "on-failure"),
                       ("User", "kiosk-mocap"), ("SupplementaryGroups", "plugdev"),
                       ("StateDirectory", "kiosk-mocap"), ("RuntimeDirectory", "kiosk-mocap"),
                       ("ProtectSystem", "strict"), ("ProtectHome", "yes"), ("PrivateTmp", "yes"),
                       ("NoNewPrivileges", "yes"), ("ReadWritePaths", "/var/spool/kiosk-mocap"),
                       ("PrivateDevices", "no")]:
        assert serve[key] == [value], key
    assert "DeviceAllow" not in serve       # not shown to reach a real sensor (see the unit)
    worker = unit_lines(SHIPPED / "kiosk-mocap-worker.service")
    assert worker["User"] == ["kiosk-mocap"] and worker["Restart"] == ["on-failure"]
    tui = unit_lines(SHIPPED / "kiosk-mocap-tui@.service")
    for key, value in [("TTYPath", "/dev/%I"), ("StandardInput", "tty"), ("TTYReset", "yes"),
                       ("TTYVHangup", "yes"), ("Restart", "always"), ("Type", "idle")]:
        assert tui[key] == [value], key
    assert "getty@%i.service" in tui["Conflicts"][0]
    assert "TERM=linux" in tui["Environment"][0].split()
    timer = unit_lines(SHIPPED / "kiosk-mocap-batch.timer")
    assert timer["OnCalendar"] == ["*-*-* 02:30:00"] and timer["Persistent"] == ["true"]
    assert timer["RandomizedDelaySec"] and timer["Unit"] == ["kiosk-mocap-batch.service"]
    assert unit_lines(SHIPPED / "kiosk-mocap-batch.service")["Type"] == ["oneshot"]


def test_the_calendar_means_half_past_two_every_night():
    analyze = need("systemd-analyze")
    done = subprocess.run([analyze, "calendar", "--iterations=2", "*-*-* 02:30:00"],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 0 and "Normalized form: *-*-* 02:30:00" in done.stdout
    nexts = [line for line in done.stdout.splitlines() if "Next elapse" in line or "Iter. #2" in line]
    assert all("02:30:00" in line for line in nexts) and len(nexts) == 2


@pytest.mark.parametrize("unit, threshold", [("kiosk-mocap-serve.service", 4.0),
                                             ("kiosk-mocap-worker.service", 3.5),
                                             ("kiosk-mocap-batch.service", 3.5)])
def test_hardening_as_systemd_rates_it(root, unit, threshold):
    analyze = need("systemd-analyze")
    done = subprocess.run([analyze, "security", "--offline=yes", f"--threshold={threshold * 10:.0f}",
                           str(root / "etc/systemd/system" / unit)],
                          capture_output=True, text=True, timeout=60)
    overall = [line for line in done.stdout.splitlines() if "Overall exposure" in line]
    assert overall, done.stdout + done.stderr
    score = float(overall[0].split(":")[-1].split()[0])
    assert score <= threshold, overall[0]


def test_sysusers_and_tmpfiles_make_the_user_and_the_folders(root):
    passwd = (root / "etc/passwd").read_text().splitlines()
    [entry] = [line for line in passwd if line.startswith("kiosk-mocap:")]
    name, _, uid, gid, _, home, shell = entry.split(":")
    assert int(uid) < 1000 and home == "/var/lib/kiosk-mocap" and shell.endswith("nologin")
    groups = {line.split(":")[0]: line.split(":") for line in (root / "etc/group").read_text().splitlines()}
    assert groups["kiosk-mocap"][2] == gid
    assert "kiosk-mocap" in groups["plugdev"][3].split(",")
    for folder, mode in [("var/spool/kiosk-mocap", 0o755), ("var/spool/kiosk-mocap/takes", 0o750),
                         ("var/spool/kiosk-mocap/outputs", 0o755), ("var/lib/kiosk-mocap", 0o750),
                         ("run/kiosk-mocap", 0o750)]:
        st = (root / folder).stat()
        assert (st.st_uid, st.st_gid, st.st_mode & 0o777) == (int(uid), int(gid), mode), folder


def test_the_config_example_is_every_default(root, tmp_path):
    from kiosk_mocap.config import SECTIONS, Config, load_config
    example = SHIPPED / "config.toml.example"
    assert load_config(example) == Config()
    # uncommenting every key gives the defaults too: the example shows the real defaults
    uncommented = tmp_path / "all.toml"
    key_line = re.compile(r"# ([a-z_]+) = ")
    lines = example.read_text().splitlines()
    uncommented.write_text("\n".join(line[2:] if key_line.match(line) else line for line in lines))
    assert load_config(uncommented) == Config()
    shown = [key_line.match(line).group(1) for line in lines if key_line.match(line)]
    assert sorted(shown) == sorted(f.name for section in SECTIONS.values()
                                   for f in dataclasses.fields(section))
    assert (root / "etc/kiosk-mocap/config.toml").read_text() == example.read_text()
