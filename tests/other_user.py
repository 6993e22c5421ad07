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

import pytest


def _runs_as(user: str, python: str) -> bool:
    return subprocess.run(["runuser", "-u", user, "--", python, "-c", "import sys"],
                          capture_output=True, timeout=30).returncode == 0


def python_for(user: str = "nobody") -> tuple[list[str], dict[str, str]]:
    """(command prefix, environment) that start this project's Python as `user`; skips the
    test when that is impossible here (not root, no runuser)."""
    if os.geteuid() != 0 or shutil.which("runuser") is None:
        pytest.skip("needs root and runuser to act as another user")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    for python in (sys.executable, shutil.which(version) or "", f"/usr/bin/{version}"):
        if python and _runs_as(user, python):
            return ["runuser", "-u", user, "--", python], env
    pytest.skip(f"no {version} that {user} may run")
