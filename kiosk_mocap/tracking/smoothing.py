"""The Kinect SDK v1 joint filter: Holt double-exponential smoothing with a jitter radius and
a maximum deviation (the SDK's NuiTransformSmooth, as the SDK's own
SkeletonJointsFilterDoubleExponential sample and the "Skeletal Joint Smoothing" white paper
give it), over all 20 joints at once.

Per joint, with history (raw, filtered, trend, frame count):

- NotTracked (or an invalid position): the history is reset and the position passed through.
- first frame: filtered = raw, trend = 0.
- second frame: filtered = (raw + previous raw) / 2,
  trend = (filtered - previous filtered) correction + previous trend (1 - correction).
- later: jitter first — if |raw - previous filtered| <= jitterRadius the raw position is
  pulled towards the previous filtered one, raw' = raw (l / r) + previous filtered (1 - l / r);
  then filtered = raw' (1 - smoothing) + (previous filtered + previous trend) smoothing, and
  trend as above.
- output = filtered + trend prediction, clamped to within maxDeviationRadius of the raw
  position: if |output - raw| > R, output = output (R / l) + raw (1 - R / l).

Inferred joints use twice the jitter radius and twice the maximum deviation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..skeleton import JOINT_COUNT, TrackingState


@dataclass(frozen=True)
class SmoothParameters:
    smoothing: float = 0.5
    correction: float = 0.5
    prediction: float = 0.5
    jitter_radius: float = 0.05         # metres
    max_deviation_radius: float = 0.04  # metres

    def __post_init__(self) -> None:
        for name in ("smoothing", "correction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be within 0..1")
        if self.prediction < 0 or self.jitter_radius <= 0 or self.max_deviation_radius <= 0:
            raise ValueError("prediction must be >= 0 and both radii above 0")


# Named presets: the SDK default and the two the SDK documentation and samples recommend.
PRESETS: dict[str, SmoothParameters] = {
    "default": SmoothParameters(0.5, 0.5, 0.5, 0.05, 0.04),
    # "some smoothing with little latency": gestures
    "gesture": SmoothParameters(0.5, 0.1, 0.5, 0.1, 0.1),
    # "very smooth, but with a lot of latency": menus, avatars
    "smooth": SmoothParameters(0.7, 0.3, 1.0, 1.0, 1.0),
}


class JointFilter:
    """Holt double-exponential filter over (20, 3) joint positions with their states."""

    def __init__(self, parameters: SmoothParameters = PRESETS["default"],
                 joints: int = JOINT_COUNT, reference: bool = False):
        """reference: the filter in numpy; otherwise one compiled pass
        (`fused.joint_filter`), the same numbers."""
        self.p = parameters
        self.reference = reference
        self.raw = np.zeros((joints, 3))
        self.filtered = np.zeros((joints, 3))
        self.trend = np.zeros((joints, 3))
        self.count = np.zeros(joints, np.int64)

    def reset(self) -> None:
        self.count[:] = 0

    def update(self, positions: np.ndarray, states: np.ndarray) -> np.ndarray:
        p = self.p
        raw = np.asarray(positions, dtype=np.float64)
        states = np.asarray(states)
        valid = (states != TrackingState.NOT_TRACKED) & np.isfinite(raw).all(axis=1) & \
            (raw != 0).any(axis=1)
        if not self.reference:
            from .fused import joint_filter
            return joint_filter(np.ascontiguousarray(raw), valid,
                                states == TrackingState.INFERRED, self.raw, self.filtered,
                                self.trend, self.count, p.smoothing, p.correction,
                                p.prediction, p.jitter_radius, p.max_deviation_radius)
        inferred = (states == TrackingState.INFERRED)[:, None]
        jitter = np.where(inferred, 2 * p.jitter_radius, p.jitter_radius)
        max_dev = np.where(inferred, 2 * p.max_deviation_radius, p.max_deviation_radius)
        self.count[~valid] = 0

        first = (valid & (self.count == 0))[:, None]
        second = (valid & (self.count == 1))[:, None]
        later = (valid & (self.count >= 2))[:, None]

        # later frames: jitter, then double exponential smoothing
        diff = raw - self.filtered
        length = np.linalg.norm(diff, axis=1, keepdims=True)
        pull = np.where(length <= jitter, length / jitter, 1.0)
        jittered = raw * pull + self.filtered * (1.0 - pull)
        smoothed = jittered * (1.0 - p.smoothing) + (self.filtered + self.trend) * p.smoothing
        avg = (raw + self.raw) * 0.5
        filtered = np.where(first, raw, np.where(second, avg, np.where(later, smoothed, raw)))
        trend_new = (filtered - self.filtered) * p.correction + self.trend * (1.0 - p.correction)
        trend = np.where(first, 0.0, np.where(second | later, trend_new, 0.0))

        predicted = filtered + trend * p.prediction
        dev = predicted - raw
        dl = np.linalg.norm(dev, axis=1, keepdims=True)
        over = dl > max_dev
        scale = np.where(over, max_dev / np.where(over, dl, 1.0), 1.0)
        predicted = np.where(over, predicted * scale + raw * (1.0 - scale), predicted)

        v = valid[:, None]
        self.raw = np.where(v, raw, self.raw)
        self.filtered = np.where(v, filtered, self.filtered)
        self.trend = np.where(v, trend, self.trend)
        self.count[valid] += 1
        return np.where(v, predicted, raw)
