"""Run Python as another user (`runuser -u nobody`), for tests of permissions and peer checks.

The test interpreter may live where another user cannot reach it (a Python under root's home):
then a system Python of the same version runs instead, with this interpreter's import path, so
the package and its compiled dependencies (same ABI) load as they do here.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest


def _runs_as(user: str, python: str) -> bool:
    return subprocess.run(["runuser", "-u", user, "--", python, "-c", "import sys"],
                          capture_output=True, timeout=30).returncode == 0


def import_path() -> list[str]:
    """This interpreter's import path (the package and its dependencies), minus the stdlib."""
    stdlib = {os.path.dirname(os.__file__), os.path.join(os.path.dirname(os.__file__), "lib-dynload")}
    return [p for p in sys.path if p and p not in stdlib and not p.endswith(".zip")]


def interpreter_for(user: str = "nobody") -> str:
    """A Python of this version that `user` may run; skips the test when there is none (or
    this is not root, or there is no runuser)."""
    if os.geteuid() != 0 or shutil.which("runuser") is None:
        pytest.skip("needs root and runuser to act as another user")
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    for python in (sys.executable, shutil.which(version) or "", f"/usr/bin/{version}"):
        if python and _runs_as(user, python):
            return python
    pytest.skip(f"no {version} that {user} may run")


def python_for(user: str = "nobody") -> tuple[list[str], dict[str, str]]:
    """(command prefix, environment) that start this project's Python as `user`."""
    python = interpreter_for(user)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    return ["runuser", "-u", user, "--", python], env


def installation_for(user: str, folder: Path) -> Path:
    """An installation of kiosk-mocap that `user` may run, in `folder` (which they can reach):
    a venv of a Python they may run whose import path reaches this package and its
    dependencies, with the `bin/kiosk-mocap` script pip would write. Returns that script."""
    python = interpreter_for(user)
    subprocess.run([python, "-m", "venv", "--without-pip", str(folder)], check=True, timeout=120)
    site = next((folder / "lib").glob("python3*/site-packages"))
    # addsitedir, not a plain path line: the .pth files there (an editable install's finder)
    # must run too.
    lines = [f"import site; site.addsitedir({p!r})" if p.endswith("site-packages") else p
             for p in import_path()]
    (site / "kiosk-mocap-under-test.pth").write_text("\n".join(lines) + "\n")
    script = folder / "bin" / "kiosk-mocap"
    script.write_text(f"#!{folder / 'bin' / 'python'}\nimport sys\nfrom kiosk_mocap.cli import main\n"
                      "sys.exit(main())\n")
    script.chmod(0o755)
    return script
