"""kiosk-mocap report: how good a take is as motion, with terminal plots of what to look at."""

from __future__ import annotations

import argparse
import json
import shutil

import numpy as np

from ..formats.kinect_xml import read_take
from ..motion.quality import BONE_NAMES, bone_seen, joint_speed, measure, ranges_of
from ..motion.rest_pose import bone_length_samples
from ..motion.rest_pose import check_take

BLOCKS = " ▁▂▃▄▅▆▇█"


def add_parser(subparsers, name):
    p = subparsers.add_parser(
        name, help="bone lengths, seams, jerk and foot skate of a take, with terminal plots",
        description="Bone-length variation (per bone, and inside transitions), the pose step "
                    "and velocity change (frame to frame, across the seam) at every seam of a "
                    "joined take against the real frames' 95th percentile, jerk, and foot skate (cm "
                    "a foot slides per floor contact). Plots joint speed and each bone's length "
                    "deviation over time, with the made-up frames marked.")
    p.add_argument("take", help="the take, TAKE.xml")
    p.add_argument("--json", action="store_true", help="print the figures as JSON (no plots)")
    p.add_argument("--width", type=int, help="plot width in characters (default: the terminal's)")
    return p


def _bins(n: int, width: int) -> np.ndarray:
    """Column edges: `width` columns over n frames (fewer when there are fewer frames)."""
    width = max(1, min(width, n))
    return np.linspace(0, n, width + 1).astype(int)


def range_ruler(n: int, ranges: list[dict], width: int) -> str:
    """A line under the plots: '━' real frames, '░' columns holding made-up frames, '┃' seams."""
    edges = _bins(n, width)
    synthetic = np.zeros(n, dtype=bool)
    for r in ranges:
        if r.get("kind") == "synthetic":
            synthetic[r["first"]:r["last"] + 1] = True
    seams = np.zeros(n, dtype=bool)
    for r in ranges[1:]:
        seams[r["first"]] = True
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        if synthetic[a:b].any():
            out.append("░")
        elif seams[a:b].any():
            out.append("┃")
        else:
            out.append("━")
    return "".join(out)


def bar_chart(values: np.ndarray, width: int, height: int = 8) -> list[str]:
    """Columns of the largest value in each bin, in eighth blocks, `height` rows."""
    edges = _bins(len(values), width)
    cols = np.array([values[a:b].max() if b > a else 0.0 for a, b in zip(edges[:-1], edges[1:])])
    top = float(cols.max()) if cols.size and cols.max() > 0 else 1.0
    eighths = np.rint(cols / top * height * 8).astype(int)
    rows = []
    for row in range(height - 1, -1, -1):
        level = np.clip(eighths - row * 8, 0, 8)
        rows.append("".join(BLOCKS[v] for v in level))
    return rows, top


def strip(values: np.ndarray, valid: np.ndarray, width: int, top: float) -> str:
    """One line: the largest value per bin as a block height (blank where nothing was seen)."""
    edges = _bins(len(values), width)
    chars = []
    for a, b in zip(edges[:-1], edges[1:]):
        ok = valid[a:b]
        if not ok.any():
            chars.append("·")
            continue
        v = values[a:b][ok].max()
        chars.append(BLOCKS[int(np.clip(np.ceil(v / top * 8), 1 if v > 0 else 0, 8))])
    return "".join(chars)


def plots(take, width: int) -> list[str]:
    ranges = ranges_of(take)
    n = len(take)
    lines = []
    speed = joint_speed(take.positions, take.states, take.times)
    rows, top = bar_chart(speed, width - 10)
    lines.append(f"joint speed over time (mean over joints, largest per column; top {top:.2f} m/s)")
    for i, row in enumerate(rows):
        label = f"{top:6.2f} " if i == 0 else (f"{0:6.2f} " if i == len(rows) - 1 else " " * 7)
        lines.append(f"{label}  │{row}")
    lines.append(" " * 9 + "└" + range_ruler(n, ranges, width - 10))
    lines.append(" " * 10 + f"0 s{'':>{max(0, width - 24)}}{take.duration:8.1f} s")
    lines.append("          ━ real frames  ░ made-up frames  ┃ seam")
    lengths = bone_length_samples(take.positions)
    seen = bone_seen(take.states)
    deviation = np.zeros_like(lengths)
    for bone in range(lengths.shape[1]):
        if seen[:, bone].any():
            deviation[:, bone] = np.abs(lengths[:, bone] - np.median(lengths[seen[:, bone], bone]))
    worst = float(deviation[seen].max()) if seen.any() else 0.0
    scale = max(float(np.percentile(deviation[seen], 99)) if seen.any() else 0.0, 1e-4)
    lines.append("")
    lines.append(f"bone length, distance from its median (full block = {scale * 1000:.0f} mm or more; "
                 f"· not seen)")
    name_width = max(len(b) for b in BONE_NAMES)
    for bone, name in enumerate(BONE_NAMES):
        line = strip(np.minimum(deviation[:, bone], scale), seen[:, bone], width - name_width - 14, scale)
        peak = deviation[seen[:, bone], bone].max() * 1000 if seen[:, bone].any() else float("nan")
        lines.append(f"{name:>{name_width}} {line} {peak:6.0f} mm")
    lines.append(f"{'':>{name_width}} {range_ruler(n, ranges, width - name_width - 14)}")
    lines.append(f"largest deviation {worst * 1000:.1f} mm")
    return lines


def _mm(value) -> str:
    return "-" if value is None else f"{value * 1000:.3g} mm"


def _v(value) -> str:
    return "-" if value is None else f"{value:.2f}"


def run(args: argparse.Namespace) -> int:
    take = read_take(args.take)
    check_take(take, args.take, every_joint=False)
    figures = measure(take)
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    width = args.width or min(shutil.get_terminal_size((100, 24)).columns, 120)
    width = max(width, 40)
    print(f"{args.take}: {figures['frames']} frames, {figures['duration_s']:.2f} s, "
          f"{figures['synthetic_frames']} made up")
    print()
    for line in plots(take, width):
        print(line)
    print()
    print(f"{'bone':<28} {'samples':>8} {'median':>8} {'std':>7} {'p5-p95':>7} {'min':>7} {'max':>7}  (cm)")
    for b in figures["bones"]:
        if not b["samples"]:
            print(f"{b['bone']:<28} {0:>8}")
            continue
        print(f"{b['bone']:<28} {b['samples']:>8} {b['median_m'] * 100:8.1f} {b['std_m'] * 100:7.2f} "
              f"{b['p5_p95_m'] * 100:7.2f} {b['min_m'] * 100:7.1f} {b['max_m'] * 100:7.1f}")
    if figures["transitions"]:
        print()
        print("inside transitions: the worst bone's length change")
        for t in figures["transitions"]:
            print(f"  frames {t['first']}-{t['last']} ({t['method']}): {_mm(t['max_change_m'])} ({t['bone']})")
    if figures["seams"]:
        print()
        print(f"{'seam at frame':<14} {'from -> to':<22} {'pose step mean/max':>20} "
              f"{'velocity change mean/max':>26} {'root':>6}")
        for s in figures["seams"]:
            step = f"{_mm(s['pose_step_mean_m'])} / {_mm(s['pose_step_max_m'])}"
            jump = f"{_v(s['velocity_change_mean_ms'])} / {_v(s['velocity_change_max_ms'])} m/s"
            print(f"{s['frame']:<14} {s['from'] + ' -> ' + s['to']:<22} {step:>20} {jump:>26} "
                  f"{_v(s['root_velocity_change_ms']):>6}")
        print(f"velocity change: frame to frame across the seam (m/s); in the real frames its "
              f"95th percentile is {_v(figures['real_velocity_change_p95_ms'])} m/s (mean over joints)")
    jerk = figures["jerk_rms_ms3"]
    print()
    print(f"jerk (RMS): real frames {_v(jerk['real'])} m/s^3, made-up frames {_v(jerk['synthetic'])} m/s^3")
    skate = figures["foot_skate"]
    if skate["contacts"]:
        print(f"foot skate: {skate['contacts']} floor contacts, {skate['skate_cm_mean']:.1f} cm "
              f"per contact on average (median {skate['skate_cm_median']:.1f}, "
              f"largest {skate['skate_cm_max']:.1f})")
    else:
        print("foot skate: no floor contact found" + ("" if skate["floor_m"] is not None
                                                      else " (the feet are never seen)"))
    return 0
