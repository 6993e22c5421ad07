"""The report's PNG: the same two views as `kiosk-mocap report` draws in the terminal, joint
speed over time and each bone's distance from its median length, for people who open the shared
folder rather than a terminal."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..formats.atomic import atomic_output
from ..motion.quality import BONE_NAMES, bone_seen, joint_speed, ranges_of
from ..motion.rest_pose import bone_length_samples
from ..skeleton import Take


def report_png(take: Take, title: str, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    times = take.times - (take.times[0] if len(take) else 0.0)
    speed = joint_speed(take.positions, take.states, take.times)
    lengths = bone_length_samples(take.positions)
    seen = bone_seen(take.states)
    deviation_mm = np.full(lengths.shape, np.nan)
    for bone in range(lengths.shape[1]):
        if seen[:, bone].any():
            median = np.median(lengths[seen[:, bone], bone])
            deviation_mm[:, bone] = np.where(seen[:, bone], np.abs(lengths[:, bone] - median) * 1000, np.nan)

    figure = Figure(figsize=(10, 7), dpi=100)
    top, bottom = figure.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [1, 2]})
    top.plot(times, speed, linewidth=0.8, color="tab:blue")
    top.set_ylabel("joint speed (m/s)")
    top.set_title(f"{title}: {len(take)} frames, {take.duration:.1f} s")
    for r in ranges_of(take):
        if r.get("kind") == "synthetic":
            for axes in (top, bottom):
                axes.axvspan(times[r["first"]], times[min(r["last"], len(times) - 1)],
                             color="0.85", linewidth=0)
    image = bottom.imshow(deviation_mm.T, aspect="auto", interpolation="nearest", cmap="magma",
                          extent=(times[0], times[-1] if len(times) > 1 else 1.0, len(BONE_NAMES) - 0.5, -0.5),
                          vmin=0, vmax=max(np.nanpercentile(deviation_mm, 99) if seen.any() else 1.0, 1.0))
    bottom.set_yticks(range(len(BONE_NAMES)), BONE_NAMES, fontsize=7)
    bottom.set_xlabel("time (s); grey: made-up frames")
    bottom.set_title("bone length, distance from its median (mm; blank: not seen)", fontsize=9)
    figure.colorbar(image, ax=bottom, pad=0.01)
    figure.tight_layout()
    with atomic_output(path, "wb") as stream:
        # No timestamp in the file: the same take gives the same bytes.
        figure.savefig(stream, format="png", metadata={"Software": None})
