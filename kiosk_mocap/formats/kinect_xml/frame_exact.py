"""One frame, checked exactly, element by element (the slow path).

A frame that differs in any way from the canonical layout (joints in another order, a spelling
such as "Not tracked", an extra element, a missing one...) comes here, and is either accepted
or refused with an InputError naming the line and what is wrong.
"""

from __future__ import annotations

import math
from typing import Any, NoReturn

from lxml import etree

from ...errors import InputError
from ...skeleton import JOINT_COUNT, JOINT_INDEX, JOINT_NAMES
from ..timespan import parse_ticks
from .layout import _AXES, _FLOAT32_OVERFLOW, _STATE_BY_KEY, _STATE_CODE

def _fail(path: str, line: int | None, number: int | None, message: str,
          hint: str | None = None) -> NoReturn:
    prefix = "" if number is None else f"frame {number}: "
    raise InputError(prefix + message, path, line=line, hint=hint)


def _describe(node: Any) -> str:
    return f"<{node.tag}>" if isinstance(node.tag, str) else "an entity reference"


def _not_allowed(node: Any, parent: etree._Element, path: str, number: int | None,
                 expected: tuple[str, ...]) -> NoReturn:
    listed = ", ".join(f"<{tag}>" for tag in expected)
    _fail(path, node.sourceline, number,
          f"{_describe(node)} is not allowed inside <{parent.tag}> (expected {listed})")


def _leaf_text(element: etree._Element, path: str, number: int | None) -> str:
    for child in element:
        _fail(path, child.sourceline, number,
              f"<{element.tag}> must hold only text, not {_describe(child)}")
    return element.text or ""


def _children(element: etree._Element, wanted: tuple[str, ...], path: str,
              number: int | None) -> dict[str, etree._Element]:
    """The children of `element` by tag: each wanted tag at most once, nothing else."""
    found: dict[str, etree._Element] = {}
    for child in element:
        tag = child.tag
        if tag not in wanted:
            _not_allowed(child, element, path, number, wanted)
        if tag in found:
            _fail(path, child.sourceline, number,
                  f"<{element.tag}> has two <{tag}> elements (the first at line "
                  f"{found[tag].sourceline})")
        found[tag] = child
    return found


def _require(found: dict, tag: str, parent: etree._Element, path: str, number: int | None,
             what: str) -> etree._Element:
    if tag not in found:
        _fail(path, parent.sourceline, number, f"{what} has no <{tag}>")
    return found[tag]


def tracking_state_code(text: str) -> int | None:
    """The TrackingState value for a spelling such as "Tracked" or "Not tracked", else None."""
    code = _STATE_CODE.get(text)
    if code is None:
        key = "".join(text.split()).replace("_", "").replace("-", "").lower()
        code = _STATE_BY_KEY.get(key)
    return code


def _coordinate_problem(text: str | None) -> str | None:
    """Why `text` is not a usable coordinate, or None when it is."""
    if text is None or not text.strip():
        return "is empty"
    # Python's float() takes "1_0" and non-ASCII digits, which no XML number allows.
    if not text.isascii() or "_" in text:
        return "is not a number"
    try:
        value = float(text)
    except ValueError:
        return "is not a number"
    if not math.isfinite(value):
        return "is not a finite number"
    if abs(value) >= _FLOAT32_OVERFLOW:
        return "is too large for a 32-bit float (Kinect positions are System.Single)"
    return None


def _exact_frame(frame: etree._Element, path: str,
                 number: int | None) -> tuple[int, int, list[str], bytes]:
    """(ticks, KeyTime line, 60 coordinate texts in joint order, 20 state codes) of one frame.

    `number` (from 1) names the frame in messages; None when it is not known.
    """
    parts = _children(frame, ("KeyTime", "Joints"), path, number)
    keytime = _require(parts, "KeyTime", frame, path, number, "the frame")
    try:
        ticks = parse_ticks(_leaf_text(keytime, path, number))
    except ValueError as exc:
        _fail(path, keytime.sourceline, number, f"bad KeyTime: {exc}")
    joints = _require(parts, "Joints", frame, path, number, "the frame")
    coordinates: list[str] = [""] * (3 * JOINT_COUNT)
    states = bytearray(JOINT_COUNT)
    seen_at: list[int | None] = [None] * JOINT_COUNT
    for joint in joints:
        if joint.tag != "SerializableJoint":
            _not_allowed(joint, joints, path, number, ("SerializableJoint",))
        fields = _children(joint, ("JointID", "TrackingState", "Position"), path, number)
        joint_id = _require(fields, "JointID", joint, path, number, "the joint")
        name = _leaf_text(joint_id, path, number).strip()
        index = JOINT_INDEX.get(name)
        if index is None:
            _fail(path, joint_id.sourceline, number, f"unknown joint name {name!r}",
                  hint="a joint is one of " + ", ".join(JOINT_NAMES))
        if seen_at[index] is not None:
            _fail(path, joint_id.sourceline, number,
                  f"joint {name} appears twice (the first at line {seen_at[index]})")
        seen_at[index] = joint_id.sourceline
        state_element = _require(fields, "TrackingState", joint, path, number, f"joint {name}")
        state_text = _leaf_text(state_element, path, number)
        code = tracking_state_code(state_text)
        if code is None:
            _fail(path, state_element.sourceline, number,
                  f"joint {name}: unknown tracking state {state_text.strip()!r}",
                  hint="a tracking state is Tracked, Inferred or NotTracked")
        states[index] = code
        position = _require(fields, "Position", joint, path, number, f"joint {name}")
        axes = _children(position, _AXES, path, number)
        for axis, tag in enumerate(_AXES):
            element = _require(axes, tag, position, path, number, f"the Position of joint {name}")
            text = _leaf_text(element, path, number)
            problem = _coordinate_problem(text)
            if problem:
                _fail(path, element.sourceline, number, f"joint {name}: {tag} {text.strip()!r} {problem}")
            coordinates[3 * index + axis] = text
    missing = [JOINT_NAMES[i] for i, line in enumerate(seen_at) if line is None]
    if missing:
        _fail(path, joints.sourceline, number,
              f"missing joint{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
              f"(a frame has all {JOINT_COUNT})")
    return ticks, keytime.sourceline, coordinates, bytes(states)
