"""A long take of real Kinect motion for the benchmarks: the MSRC-12 takes in
../shared/data/msrc12 one after another, each with its own timestamps, written by the live
TakeWriter."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from kiosk_mocap.formats.kinect_xml import TakeWriter
from kiosk_mocap.formats.msrc12 import read_msrc12

MSRC = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "msrc12"


def write_msrc_take(path: Path, frames: int, blank_every_s: float | None = None,
                    blank_s: float = 0.3, seed: int = 0) -> None:
    """`frames` frames into `path`; with `blank_every_s`, one joint at random is NotTracked for
    `blank_s` that often (gaps for the fill benchmark)."""
    rng = np.random.default_rng(seed)
    sources = [read_msrc12(p) for p in sorted(MSRC.glob("*.csv"))]
    written, offset = 0, 0.0
    with TakeWriter(path, {"source": "MSRC-12 takes, concatenated for a benchmark"}, overwrite=True) as writer:
        while written < frames:
            for take in sources:
                n = min(len(take), frames - written)
                if n <= 0:
                    break
                states, positions = take.states[:n].copy(), take.positions[:n].copy()
                if blank_every_s:
                    width, every = round(blank_s * 30), round(blank_every_s * 30)
                    for start in range(every // 2, n - width - 30, every):
                        joint = rng.integers(20)
                        states[start:start + width, joint] = 0
                        positions[start:start + width, joint] = 0.0
                writer.append_many(offset + take.times[:n], positions, states)
                written += n
                offset += take.times[n - 1] + float(np.median(np.diff(take.times)))
