"""The thesis take XML: a streaming reader, a live writer, and repair of a cut-off recording.

The layout is what .NET's XmlSerializer writes for `List<SkeletonFrameHistory>` (see
docs/conventions.md and ../shared/data/thesis_appendix_a.xml). One module per concern:

- `layout`: tags, namespaces, state names, the document's head and tail, parser settings;
- `prolog`: the bytes before the root element, checked before lxml opens the file (no DTDs);
- `frame_fast`, `frame_exact`: one frame, by the canonical-layout fast path or exactly;
- `stream`: the stream of frames, as arrays a chunk at a time; `read`: `iter_chunks` and
  `read_take`; `parallel`: a long take read by several processes;
- `write`: `TakeWriter` (live, frame by frame) and `write_take`;
- `recovery`: `repair_take` for a take whose writer was killed.
"""

from __future__ import annotations

from .frame_exact import tracking_state_code
from .layout import (CHUNK_FRAMES, DOCUMENT_HEAD, DOCUMENT_TAIL, FRAME_TAG, ROOT_TAG, STATE_NAMES,
                     XSD_NAMESPACE, XSI_NAMESPACE, Source)
from .parallel import PARALLEL_BYTES
from .read import iter_chunks, read_take
from .recovery import RepairReport, repair, repair_take
from .write import TakeWriter, write_take

__all__ = ["CHUNK_FRAMES", "DOCUMENT_HEAD", "DOCUMENT_TAIL", "FRAME_TAG", "PARALLEL_BYTES", "ROOT_TAG",
           "STATE_NAMES", "XSD_NAMESPACE", "XSI_NAMESPACE", "RepairReport", "Source", "TakeWriter",
           "iter_chunks", "read_take", "repair", "repair_take", "tracking_state_code", "write_take"]
