"""FBX (binary) through Blender run headless: our BVH imported by Blender's BVH importer and
exported by its FBX exporter, with the settings in blender/bvh_to_fbx.py (and docs/handoff.md).

No FBX library of our own: the FBX SDK is closed, and Blender's exporter is what studios already
trust for Maya, MotionBuilder, Unity and Unreal. Blender is found on the PATH, or named by
$KIOSK_MOCAP_BLENDER; without it `write_fbx` says how to install it and fails with exit code 1
(every other format works without Blender).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from ..errors import KioskError
from ..formats.atomic import atomic_output
from .rig import METRES_PER_UNIT, bvh_file_from

SCRIPT = Path(__file__).parent / "blender" / "bvh_to_fbx.py"
BLENDER_TIMEOUT_S = 600
INSTALL_HINT = ("FBX is written by Blender, run headless: install it (Debian/Ubuntu: "
                "sudo apt-get install blender) or point KIOSK_MOCAP_BLENDER at its executable; "
                "BVH, glTF (.glb/.gltf) and Maya ASCII (.ma) need no Blender")


def find_blender() -> str | None:
    named = os.environ.get("KIOSK_MOCAP_BLENDER")
    if named:
        return named if os.access(named, os.X_OK) else None
    return shutil.which("blender")


def blender_command(blender: str, script: Path, *args: str) -> list[str]:
    return [blender, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
            os.fspath(script), "--", *args]


def write_fbx(motion, path: str | os.PathLike, *, name: str | None = None, units: str = "cm",
              **convert_options):
    """Write `motion` (a take, or the path of a BVH of ours in `units`) as binary FBX with
    lengths in centimetres.
    Returns convert's report when `motion` was a take."""
    blender = find_blender()
    if blender is None:
        raise KioskError("cannot write FBX: Blender is not installed", path, hint=INSTALL_HINT)
    path = os.fspath(path)
    name = name or os.path.splitext(os.path.basename(path))[0]
    with tempfile.TemporaryDirectory(prefix="kiosk-mocap-fbx-") as folder:
        bvh_path, report = bvh_file_from(motion, Path(folder), units, **convert_options)
        fbx_tmp = Path(folder) / "take.fbx"
        cm_per_unit = METRES_PER_UNIT[units] * 100.0
        run = subprocess.run(blender_command(blender, SCRIPT, os.fspath(bvh_path), os.fspath(fbx_tmp),
                                             repr(cm_per_unit), name),
                             capture_output=True, text=True, timeout=BLENDER_TIMEOUT_S)
        if run.returncode != 0 or not fbx_tmp.is_file():
            tail = "\n".join((run.stdout + run.stderr).strip().splitlines()[-8:])
            raise KioskError(f"Blender could not write the FBX (exit code {run.returncode})", path,
                             hint="Blender said:\n" + tail)
        with atomic_output(path, "wb") as stream, open(fbx_tmp, "rb") as written:
            shutil.copyfileobj(written, stream)
    return report
