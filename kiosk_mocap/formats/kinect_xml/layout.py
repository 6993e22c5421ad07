"""The take's XML layout: tag names, namespaces, tracking-state names, the document's head and
tail, and the parser settings every reader of it uses.

The layout is what .NET's XmlSerializer writes for `List<SkeletonFrameHistory>` (see
docs/conventions.md, "The take XML"): one `SkeletonFrameHistory` per frame with a `KeyTime` (a
.NET TimeSpan) and 20 `SerializableJoint`s, each a `JointID`, a `TrackingState` and a
`Position` with `X`, `Y`, `Z`.
"""

from __future__ import annotations

import operator
from typing import IO

from ...skeleton import JOINT_COUNT, JOINT_NAMES

ROOT_TAG = "ArrayOfSkeletonFrameHistory"
FRAME_TAG = "SkeletonFrameHistory"
XSI_NAMESPACE = "http://www.w3.org/2001/XMLSchema-instance"
XSD_NAMESPACE = "http://www.w3.org/2001/XMLSchema"
# Index = TrackingState value.
STATE_NAMES: tuple[str, ...] = ("NotTracked", "Inferred", "Tracked")
CHUNK_FRAMES = 2048

DOCUMENT_HEAD = (f'<?xml version="1.0"?>\n<{ROOT_TAG} xmlns:xsi="{XSI_NAMESPACE}" '
                 f'xmlns:xsd="{XSD_NAMESPACE}">\n')
DOCUMENT_TAIL = f"</{ROOT_TAG}>\n"

_REPAIR_HINT = "if the recording was cut off, run: kiosk-mocap repair {path}"

_ITERPARSE_OPTIONS = dict(
    events=("end",), tag=FRAME_TAG,
    resolve_entities=False, no_network=True, load_dtd=False,
    # Whitespace between elements, comments and processing instructions carry nothing; dropping
    # them while parsing makes the tree smaller (faster to build and to walk) and lets a frame
    # that has any of them still match the canonical layout.
    remove_blank_text=True, remove_comments=True, remove_pis=True,
)


# Leaf texts come out as KeyTime, then JointID, TrackingState, X, Y, Z for each joint.
_COORDINATES = operator.itemgetter(*[5 * j + k for j in range(JOINT_COUNT) for k in (3, 4, 5)])
_NAME_LIST = list(JOINT_NAMES)
_STATE_CODE = {name: code for code, name in enumerate(STATE_NAMES)}
# Tolerant spellings: case, spaces, underscores and hyphens do not matter ("Not tracked").
_STATE_BY_KEY = {name.lower(): code for code, name in enumerate(STATE_NAMES)}
# float32 rounds anything at or past the midpoint between its largest value and 2**128 to inf.
_FLOAT32_OVERFLOW = 2.0 ** 128 - 2.0 ** 103
_AXES = ("X", "Y", "Z")

_FRAME_END = f"</{FRAME_TAG}>".encode("ascii")
_FRAME_START = f"<{FRAME_TAG}".encode("ascii")
_ROOT_END = f"</{ROOT_TAG}>".encode("ascii")

# What the readers parse: a path, or a binary stream (a run of a long take, a repaired prefix).
Source = str | IO[bytes]
