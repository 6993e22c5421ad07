"""What a plain `pip install .` (the quick start's) installs: the wheel, not the source tree.

The tests run from an editable install, which reads every file from the checkout, so a file the
package opens at run time but the wheel leaves out (the app's stylesheet, the Blender script, the
units) only fails for a newcomer. Every file under kiosk_mocap/ must be in the wheel.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def package_files() -> set[str]:
    names = set()
    # followlinks: kiosk_mocap/systemd is a link to the repository's systemd/ folder
    for folder, dirs, files in os.walk(ROOT / "kiosk_mocap", followlinks=True):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        for name in files:
            names.add((Path(folder) / name).relative_to(ROOT).as_posix())
    return names


def test_the_wheel_carries_every_file_of_the_package(tmp_path):
    # Built from a copy: setuptools leaves a build/ folder in the tree it builds, whose stale
    # files would end up in the next wheel.
    source = tmp_path / "source"
    for name in ("pyproject.toml", "README.md"):
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / name, source / name)
    for name in ("kiosk_mocap", "systemd"):
        shutil.copytree(ROOT / name, source / name, symlinks=True,
                        ignore=shutil.ignore_patterns("__pycache__"))
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                    str(tmp_path), str(source)], check=True, timeout=300)
    wheel = next(tmp_path.glob("kiosk_mocap-*.whl"))
    in_wheel = set(zipfile.ZipFile(wheel).namelist())
    missing = sorted(package_files() - in_wheel)
    assert not missing, f"not in the wheel (add them to package-data in pyproject.toml): {missing}"
