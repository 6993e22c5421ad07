"""Motion files for the animators' tools: FBX, glTF and Maya, written from our BVH.

`write_output(take, path, fmt, ...)` is the one entry point (the convert command and the job
queue's kinds use it); each format also has its own plain function, `write_gltf`,
`write_fbx`, `write_maya_ascii`, taking a take or a BVH file of ours.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import InputError

# Format -> (file extensions, what it is for). The first extension is the default one.
FORMATS: dict[str, tuple[tuple[str, ...], str]] = {
    "bvh": ((".bvh",), "Biovision BVH: MotionBuilder, Maya, Blender"),
    "fbx": ((".fbx",), "binary FBX (through Blender): Maya, MotionBuilder, Unity, Unreal"),
    "glb": ((".glb",), "binary glTF 2.0: Blender, Godot, three.js, the web"),
    "gltf": ((".gltf",), "glTF 2.0 as JSON with its buffer embedded"),
    "ma": ((".ma",), "Maya ASCII scene: a keyed joint skeleton"),
}


def format_for(path: str | os.PathLike, fmt: str | None = None) -> str:
    """The format to write `path` in: `fmt` if given, else the one its extension names."""
    if fmt is not None:
        if fmt not in FORMATS:
            raise InputError(f"unknown format {fmt!r}", hint=f"choose one of {', '.join(FORMATS)}")
        return fmt
    suffix = Path(path).suffix.lower()
    for name, (extensions, _) in FORMATS.items():
        if suffix in extensions:
            return name
    known = ", ".join(e for extensions, _ in FORMATS.values() for e in extensions)
    raise InputError(f"convert does not write {suffix or 'files without an extension'}", path,
                     hint=f"name the output with one of {known}, or say the format with --format")


def default_extension(fmt: str) -> str:
    return FORMATS[fmt][0][0]


def write_output(take, path: str | os.PathLike, fmt: str | None = None, **options):
    """Convert a take to `path` in `fmt` (default: by the extension), atomically; returns
    convert's ConversionReport. `options` are convert_take's (profile, units, fps, ...)."""
    fmt = format_for(path, fmt)
    if fmt == "bvh":
        from ..convert import convert_take
        return convert_take(take, path, **options)
    if fmt in ("glb", "gltf"):
        from .gltf import write_gltf
        return write_gltf(take, path, binary=fmt == "glb", **options)
    if fmt == "fbx":
        from .fbx import write_fbx
        return write_fbx(take, path, **options)
    from .maya_ascii import write_maya_ascii
    return write_maya_ascii(take, path, **options)
