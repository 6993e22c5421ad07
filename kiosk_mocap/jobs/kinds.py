"""What a job can do to a take: one entry of KINDS each.

A kind reads its settings from the config (or the `enqueue` command line), and builds its files
into a folder from the take(s) it is given, by calling the same functions as its command
(`convert`, `report`, `fill`, `interpolate`), so a job fails with the message the command would
print. Adding a kind (an FBX or glTF writer, say) is one more entry. `version` is part of every
output's key: bump it when the kind's files change for the same take and settings, and every
take gets them anew.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from ..skeleton import Take


@dataclass(frozen=True)
class Kind:
    name: str
    version: int
    help: str
    settings: Callable[[object, dict], dict]          # (config, options given by hand) -> settings
    build: Callable[[list[Path], str, dict, Path], None]   # (takes, output id, settings, folder)
    many_takes: bool = False      # two or more takes in, one new take out (interpolate)


def _read(path: Path) -> Take:
    from ..formats.kinect_xml import read_take
    return read_take(path)


def _options(options: dict, allowed: set[str], kind: str) -> None:
    unknown = set(options) - allowed
    if unknown:
        raise InputError(f"{kind} has no setting {', '.join(sorted(unknown))}",
                         hint=f"{kind} takes {', '.join(sorted(allowed)) or 'no settings'}")


# ---- convert: BVH, and glTF, Maya ASCII, FBX (the handoff formats), per profile ----

def _write(fmt: str):
    def write(take: Take, path: Path, profile: str, units: str, source: str) -> None:
        from ..handoff import write_output
        write_output(take, path, fmt, profile=profile, units=units, source=source)
    return write


# [jobs] formats -> writer(take, path, profile, units, source); a new file format is one entry.
FORMATS: dict[str, Callable[[Take, Path, str, str, str], None]] = {
    fmt: _write(fmt) for fmt in ("bvh", "glb", "ma", "fbx")}


def _convert_settings(config, options: dict) -> dict:
    _options(options, {"profiles", "units", "formats"}, "convert")
    from ..convert import UNITS
    from ..formats.bvh_write import PROFILES
    settings = {"profiles": list(options.get("profiles") or config.jobs.profiles),
                "units": options.get("units") or config.jobs.units,
                "formats": [f for f in (options.get("formats") or config.jobs.formats) if f in FORMATS]}
    for profile in settings["profiles"]:
        if profile not in PROFILES:
            raise InputError(f"unknown profile {profile!r}", hint=f"choose from {', '.join(PROFILES)}")
    if settings["units"] not in UNITS:
        raise InputError(f"unknown units {settings['units']!r}", hint=f"choose from {', '.join(UNITS)}")
    if not settings["formats"]:
        raise InputError("none of the configured formats can be written yet",
                         hint=f"this version writes {', '.join(FORMATS)}")
    return settings


def _convert(takes: list[Path], take_id: str, settings: dict, folder: Path) -> None:
    from ..handoff import default_extension
    take = _read(takes[0])
    for profile in settings["profiles"]:
        for fmt in settings["formats"]:
            # convert_take fills the positions it is given in place: each file from a fresh copy.
            copy = Take(take.times, take.positions.copy(), take.states.copy(), dict(take.meta))
            FORMATS[fmt](copy, folder / f"{take_id}.{profile}{default_extension(fmt)}", profile,
                         settings["units"], str(takes[0]))


# ---- report: the text of `kiosk-mocap report`, its figures as JSON, and a PNG plot ----

REPORT_WIDTH = 100


def _report_settings(config, options: dict) -> dict:
    _options(options, set(), "report")
    return {"width": REPORT_WIDTH}


def _report(takes: list[Path], take_id: str, settings: dict, folder: Path) -> None:
    from ..commands import report as report_command
    from ..motion.quality import measure
    from .plot import report_png
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        report_command.run(argparse.Namespace(take=str(takes[0]), json=False, width=settings["width"]))
    (folder / f"{take_id}.report.txt").write_text(text.getvalue(), encoding="utf-8")
    take = _read(takes[0])
    (folder / f"{take_id}.report.json").write_text(json.dumps(measure(take), indent=2) + "\n",
                                                   encoding="utf-8")
    report_png(take, take_id, folder / f"{take_id}.report.png")


# ---- fill: the take with its short gaps filled, as a take beside the others ----

def _fill_settings(config, options: dict) -> dict:
    from ..motion.fill import DEFAULT_MAX_GAP, DEFAULT_METHOD, METHODS
    _options(options, {"method", "max_gap"}, "fill")
    method = options.get("method") or DEFAULT_METHOD
    if method not in METHODS:
        raise InputError(f"unknown fill method {method!r}", hint=f"choose from {', '.join(METHODS)}")
    max_gap = float(options.get("max_gap", DEFAULT_MAX_GAP))
    if not max_gap >= 0:
        raise InputError(f"the longest gap to fill ({max_gap}) must be >= 0 seconds")
    return {"method": method, "max_gap": max_gap}


def _fill(takes: list[Path], take_id: str, settings: dict, folder: Path) -> None:
    from ..commands import fill as fill_command
    with contextlib.redirect_stdout(io.StringIO()):
        fill_command.run(argparse.Namespace(
            take=str(takes[0]), output=str(folder / f"{take_id}.filled.xml"), method=settings["method"],
            max_gap=settings["max_gap"], include_inferred=False, force=True, json=True))


# ---- interpolate: two or more takes joined into a new take (converted like any other) ----

def _interpolate_settings(config, options: dict) -> dict:
    from ..motion import transition
    _options(options, {"method"}, "interpolate")
    method = options.get("method") or transition.DEFAULT_METHOD
    if method not in transition.METHODS:
        raise InputError(f"unknown interpolation method {method!r}",
                         hint=f"choose from {', '.join(transition.METHODS)}")
    return {"method": method, "transition": "auto"}


def _interpolate(takes: list[Path], take_id: str, settings: dict, folder: Path) -> None:
    from ..commands import interpolate as interpolate_command
    with contextlib.redirect_stdout(io.StringIO()):
        interpolate_command.run(argparse.Namespace(
            takes=[str(t) for t in takes], output=str(folder / f"{take_id}.xml"),
            method=settings["method"], transition=settings["transition"], align=True,
            step=interpolate_command.tr.THESIS_STEP, tolerance=interpolate_command.tr.THESIS_TOLERANCE,
            keep_ends=False, force=True, json=True))


KINDS: dict[str, Kind] = {k.name: k for k in (
    Kind("convert", 1, "BVH (and glTF, Maya ASCII, FBX: [jobs] formats) in every configured "
         "profile", _convert_settings, _convert),
    Kind("report", 1, "the quality report: text, JSON and a PNG plot", _report_settings, _report),
    Kind("fill", 1, "the take with short gaps filled (TAKE.filled.xml)", _fill_settings, _fill),
    Kind("interpolate", 1, "two or more takes joined into a new take, then converted",
         _interpolate_settings, _interpolate, many_takes=True),
)}


def kind(name: str) -> Kind:
    if name not in KINDS:
        raise InputError(f"unknown job kind {name!r}", hint=f"choose from {', '.join(KINDS)}")
    return KINDS[name]


def joined_id(take_ids: list[str], method: str) -> str:
    """The id of the take interpolate makes: its parts and method, so a rerun names it again."""
    return "+".join(take_ids) + f"-{method}"
