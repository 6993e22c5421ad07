"""`kiosk-mocap doctor` against real broken setups: a read-only filesystem, a full tmpfs, a
Redis that stops, a user outside the socket's group (`runuser -u nobody`), a bad config, a
clock behind the takes. Each must come out as a failing line with its fix, and exit 1."""

import contextlib
import json
import os
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

from kiosk_mocap.cli import main
from other_user import python_for

ROOT_ONLY = pytest.mark.skipif(os.geteuid() != 0, reason="mounts filesystems: needs root")


@pytest.fixture(autouse=True)
def no_blender_run(monkeypatch):
    # Blender's --version takes seconds; its check has a test of its own.
    monkeypatch.setenv("KIOSK_MOCAP_BLENDER", "/nonexistent/blender")


def config_file(folder: Path, **sections) -> Path:
    lines = []
    for section, keys in sections.items():
        lines.append(f"[{section}]")
        lines += [f"{key} = {json.dumps(value)}" for key, value in keys.items()]
    path = folder / "config.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def setup(tmp_path: Path, spool: Path | None = None, state: Path | None = None, **sections) -> Path:
    spool = spool or tmp_path / "spool"
    state = state or tmp_path / "state"
    for folder in (spool, state):
        if not folder.exists():
            folder.mkdir(parents=True)
    paths = {"spool": str(spool), "state": str(state)}
    sections.setdefault("socket", {"path": str(tmp_path / "control.sock")})
    return config_file(tmp_path, paths=paths, **sections)


def doctor(capsys, config: Path) -> tuple[int, dict]:
    code = main(["doctor", "--json", "--config", str(config)])
    report = json.loads(capsys.readouterr().out)
    return code, {c["name"]: c for c in report["checks"]}


def test_a_healthy_folder_setup_passes_its_checks_and_the_text_is_one_line_a_check(tmp_path, capsys):
    config = setup(tmp_path)
    code, checks = doctor(capsys, config)
    for name in ("config", "spool", "shared", "state", "queue", "free-space-spool", "libusb"):
        assert checks[name]["status"] == "ok", checks[name]
    assert code == (1 if any(c["status"] == "fail" for c in checks.values()) else 0)
    main(["doctor", "--config", str(config)])
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(checks) + 1 and lines[-1].endswith(")")
    for line in lines[:-1]:
        assert line.split()[0] in ("ok", "warn", "FAIL")
        assert ("fix:" in line) == (not line.startswith("ok"))


def test_a_bad_config_fails_and_the_other_checks_still_run(tmp_path, capsys):
    config = tmp_path / "config.toml"
    config.write_text("[capture]\nfree_space_floor = 10\n")
    code, checks = doctor(capsys, config)
    assert code == 1
    assert checks["config"]["status"] == "fail"
    assert "config.toml:2" in checks["config"]["message"]
    assert "free_space_floor" in checks["config"]["message"]
    assert "libusb" in checks and "clock" in checks


@contextlib.contextmanager
def tmpfs(where: Path, *options: str):
    where.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", ",".join(("size=2m", *options)), "tmpfs",
                    str(where)], check=True, timeout=30)
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=True, timeout=30)


@ROOT_ONLY
def test_a_read_only_spool_and_state(tmp_path, capsys):
    with tmpfs(tmp_path / "ro", "ro") as ro:
        code, checks = doctor(capsys, setup(tmp_path, spool=ro, state=ro))
    assert code == 1
    spool = checks["spool"]
    assert spool["status"] == "fail" and "read-only" in spool["message"]
    assert f"mount -o remount,rw {ro}" in spool["fix"]
    assert checks["state"]["status"] == "fail"
    assert checks["queue"]["status"] == "fail" and "cannot be made" in checks["queue"]["message"]


@ROOT_ONLY
def test_a_full_spool_is_below_the_floor(tmp_path, capsys):
    with tmpfs(tmp_path / "full") as full:
        config = setup(tmp_path, spool=full, capture={"free_space_floor_mb": 2})
        _, checks = doctor(capsys, config)
        assert checks["free-space-spool"]["status"] == "warn"     # 2 MiB free, floor 2 MB
        with open(full / "filler", "wb") as filler, contextlib.suppress(OSError):
            while True:
                filler.write(b"\0" * 65536)
        code, checks = doctor(capsys, config)
    assert code == 1
    free = checks["free-space-spool"]
    assert free["status"] == "fail" and "below the floor of 2 MB" in free["message"]
    assert "free space under" in free["fix"]
    # writing fails on it too, and doctor says so rather than "ok"
    assert checks["spool"]["status"] == "fail" and "no space" in checks["spool"]["message"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def redis_server(tmp_path):
    server = shutil.which("redis-server")
    if server is None:
        pytest.skip("redis-server is not installed (apt-get install redis-server)")
    pytest.importorskip("redis", reason="the redis client is not installed")
    port = free_port()
    process = subprocess.Popen([server, "--port", str(port), "--bind", "127.0.0.1", "--save", "",
                                "--appendonly", "no", "--requirepass", "s3cret-pw",
                                "--dir", str(tmp_path)], stdout=subprocess.DEVNULL)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 0.2):
            break
        time.sleep(0.05)
    yield process, port
    process.kill()
    process.wait(10)


def test_redis_answering_refusing_the_password_and_stopped(tmp_path, capsys, redis_server):
    process, port = redis_server
    good = setup(tmp_path, queue={"url": f"redis://:s3cret-pw@127.0.0.1:{port}/0"})
    _, checks = doctor(capsys, good)
    assert checks["queue"]["status"] == "ok" and "answers PING" in checks["queue"]["message"]
    assert "s3cret-pw" not in checks["queue"]["message"]
    wrong = setup(tmp_path, queue={"url": f"redis://:wrong-pw@127.0.0.1:{port}/0"})
    _, checks = doctor(capsys, wrong)
    assert checks["queue"]["status"] == "fail" and "password" in checks["queue"]["message"]
    process.terminate()
    process.wait(10)
    code, checks = doctor(capsys, good)
    queue = checks["queue"]
    assert code == 1 and queue["status"] == "fail" and "does not answer" in queue["message"]
    assert "s3cret-pw" not in json.dumps(checks) and "redis-server" in queue["fix"]
    assert checks["worker"]["status"] in ("fail", "warn")


def run_as_nobody(config: Path) -> tuple[int, dict]:
    command, env = python_for("nobody")
    env["KIOSK_MOCAP_BLENDER"] = "/nonexistent/blender"
    done = subprocess.run([*command, "-m", "kiosk_mocap.cli", "doctor", "--json", "--config",
                           str(config)], capture_output=True, text=True, env=env, cwd="/",
                          timeout=120)
    report = json.loads(done.stdout)
    assert report["user"] == "nobody"
    return done.returncode, {c["name"]: c for c in report["checks"]}


@pytest.fixture
def shared_tmp():
    """A folder other users can reach (pytest's own tmp_path is private to root)."""
    folder = Path(tempfile.mkdtemp(prefix="kiosk-mocap-doctor-"))
    folder.chmod(0o755)
    yield folder
    shutil.rmtree(folder)


def test_a_user_outside_the_socket_group_and_without_write_access(shared_tmp):
    config = setup(shared_tmp, socket={"path": str(shared_tmp / "control.sock"), "group": "root"})
    code, checks = run_as_nobody(config)
    assert code == 1
    group = checks["socket-group"]
    assert group["status"] == "fail" and "nobody is not in the socket's group 'root'" in group["message"]
    assert group["fix"].startswith("`sudo usermod -aG root nobody`")
    spool = checks["spool"]
    assert spool["status"] == "fail" and "permission denied" in spool["message"]
    assert "chown nobody" in spool["fix"]
    # nobody's own group is fine
    config.write_text(config.read_text().replace('group = "root"', 'group = "nogroup"'))
    _, checks = run_as_nobody(config)
    assert checks["socket-group"]["status"] == "ok"


def test_a_clock_behind_the_takes(tmp_path, capsys):
    spool = tmp_path / "spool"
    (spool / "takes" / "2999-01-01").mkdir(parents=True)
    _, checks = doctor(capsys, setup(tmp_path, spool=spool))
    assert checks["clock"]["status"] == "fail" and "went back" in checks["clock"]["message"]
