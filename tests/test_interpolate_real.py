"""The issue's measured figures: joining pairs of real Kinect takes (MSRC-12)."""

import numpy as np
import pytest

from kiosk_mocap.formats.msrc12 import read_msrc12
from kiosk_mocap.motion.quality import measure
from kiosk_mocap.motion.transition import METHODS, join_takes

DATA = __import__("pathlib").Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def pair_figures():
    """Per method and pair: the worst bone change inside the transition (m) and the seam
    velocity jumps entering and leaving it (m/s, mean over joints)."""
    takes = [read_msrc12(p) for p in sorted((DATA / "msrc12").glob("*.csv"))]
    pairs = [(i, (i + 1) % len(takes)) for i in range(len(takes))]
    figures = {m: [] for m in METHODS}
    for a, b in pairs:
        for method in METHODS:
            q = measure(join_takes([takes[a], takes[b]], method=method).take)
            jumps = [s["velocity_jump_mean_ms"] for s in q["seams"]]
            figures[method].append((q["transition_bone_change_max_m"],
                                    *[np.nan if j is None else j for j in jumps]))
    return pairs, {m: np.array(v, dtype=float) for m, v in figures.items()}


@pytest.fixture(scope="module")
def figures():
    return pair_figures()


def test_measured_figures_on_real_pairs(figures, capsys):
    pairs, fig = figures
    with capsys.disabled():
        print(f"\njoining {len(pairs)} pairs of MSRC-12 takes (each take with the next), default "
              f"transition length (auto):")
        print(f"{'method':<8} {'bone change inside, mm (max / median)':>38} "
              f"{'seam velocity jump, m/s (mean over joints and seams)':>54}")
        for method, v in fig.items():
            print(f"{method:<8} {v[:, 0].max() * 1000:>20.4g} / {np.median(v[:, 0]) * 1000:<15.4g} "
                  f"{np.nanmean(v[:, 1:]):>30.3f}")
        better = np.nansum(fig["spline"][:, 1:], axis=1) <= np.nansum(fig["linear"][:, 1:], axis=1)
        print(f"pairs where spline's seam jumps (summed) <= linear's: {int(better.sum())} of {len(pairs)}")
        for method in ("linear", "spline"):
            v = fig[method]
            print(f"{method} seam jump leaving a take {np.nanmean(v[:, 1]):.3f} m/s, entering the next {np.nanmean(v[:, 2]):.3f} m/s")
    for method in ("slerp", "spline"):
        assert fig[method][:, 0].max() < 1e-4      # under 0.1 mm
    for method in ("linear", "thesis"):
        assert fig[method][:, 0].max() > 1e-3      # positions blended: bones do change
    # Leaving a take the spline keeps its velocity where linear starts from rest, and entering
    # the next it arrives at that take's speed where linear arrives at rest.
    assert np.nanmean(fig["spline"][:, 1]) < np.nanmean(fig["linear"][:, 1])
    assert np.nanmean(fig["spline"][:, 2]) < np.nanmean(fig["linear"][:, 2])
