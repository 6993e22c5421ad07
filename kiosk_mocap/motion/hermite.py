"""Hermite curves for points and for rotations, vectorised over any leading dimensions.

A Hermite segment runs from a value with a given velocity to another value with a given
velocity. The cubic (`hermite_basis`) is the textbook polynomial; it is what chains of
segments through samples use (resampling, gap filling), where the acceleration should be free
to vary. The quintic (`quintic_basis`) also has zero acceleration at both ends: a single
segment bridging two pieces of real motion (a transition) then leaves and enters them
following each one's own straight-line motion for the first and last frames, where a cubic
curves at once (its end acceleration is 6 x the displacement / duration^2) and the seam shows a
jump in frame-to-frame velocity. For points either is a polynomial. For rotations it is the same polynomial in
the rotation-vector space of the segment's first rotation (as scipy's RotationSpline does):

    q(s) = q0 * exp(r(s)),   r(0) = 0,  r(1) = log(q0^-1 q1),

with r'(0) and r'(1) chosen so that the body-frame angular velocity is the one asked for at
both ends. Since d/dt (q0 exp r) = q0 exp r [J_r(r) r'], the end tangent is J_r(theta)^-1 w1
(J_r: the right Jacobian of SO(3)). Consecutive segments that share an end rotation and its
angular velocity join without a kink.

Quaternions are (w, x, y, z) as in rotations.py; angular velocities are rotation vectors per
second in the rotating body's own frame.
"""

from __future__ import annotations

import numpy as np

from .rotations import normalize


def hermite_basis(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """h00, h10, h01, h11 at s in [0, 1]."""
    s = np.asarray(s, dtype=np.float64)
    s2, s3 = s * s, s * s * s
    return 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2


def quintic_basis(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The quintic Hermite weights of p0, v0, p1, v1 with zero acceleration at both ends."""
    s = np.asarray(s, dtype=np.float64)
    s3 = s * s * s
    s4, s5 = s3 * s, s3 * s * s
    h01 = 10 * s3 - 15 * s4 + 6 * s5
    return 1 - h01, s - 6 * s3 + 8 * s4 - 3 * s5, h01, -4 * s3 + 7 * s4 - 3 * s5


def ease(s: np.ndarray) -> np.ndarray:
    """The ease-in/ease-out weight 3s^2 - 2s^3: 0 to 1 with zero slope at both ends."""
    return hermite_basis(s)[2]


def hermite_points(p0, v0, p1, v1, s, duration, basis=hermite_basis) -> np.ndarray:
    """Points on Hermite segments: p0 with velocity v0 (per second) to p1 with v1, over
    `duration` seconds, at fractions s. Arrays broadcast; s and duration over the last axis."""
    h00, h10, h01, h11 = basis(s)
    h00, h10, h01, h11 = (h[..., None] for h in (h00, h10, h01, h11))
    d = np.asarray(duration, dtype=np.float64)[..., None]
    return h00 * p0 + h10 * d * v0 + h01 * p1 + h11 * d * v1


# ---- quaternion algebra ------------------------------------------------------------------

def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) of unit quaternions, the short way round (angle <= pi)."""
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    sin_half = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(sin_half, q[..., :1])
    # angle / sin(angle / 2) -> 2 as the angle goes to 0.
    small = sin_half < 1e-9
    factor = np.where(small, 2.0, angle / np.where(small, 1.0, sin_half))
    return v * factor


def quat_exp(r: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation vectors (..., 3)."""
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    small = angle < 1e-9
    # sin(angle / 2) / angle -> 1/2 as the angle goes to 0.
    factor = np.where(small, 0.5, np.sin(0.5 * angle) / np.where(small, 1.0, angle))
    return normalize(np.concatenate([np.cos(0.5 * angle), r * factor], axis=-1))


def relative_rotvec(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """log(q0^-1 q1): the body-frame turn from q0 to q1."""
    return quat_log(quat_multiply(quat_conjugate(q0), q1))


def inverse_right_jacobian_apply(phi: np.ndarray, v: np.ndarray) -> np.ndarray:
    """J_r(phi)^-1 v = v + phi x v / 2 + c phi x (phi x v), c = 1/t^2 - (1 + cos t) / (2 t sin t)."""
    t = np.linalg.norm(phi, axis=-1, keepdims=True)
    small = t < 1e-4
    ts = np.where(small, 1.0, t)
    # Series near zero: c = 1/12 + t^2/720.
    c = np.where(small, 1.0 / 12.0 + t * t / 720.0,
                 1.0 / (ts * ts) - (1.0 + np.cos(ts)) / (2.0 * ts * np.sin(ts)))
    cross = np.cross(phi, v)
    return v + 0.5 * cross + c * np.cross(phi, cross)


def hermite_rotations(q0, w0, q1, w1, s, duration, basis=hermite_basis) -> np.ndarray:
    """Quaternions on Hermite rotation segments from q0 turning at w0 (body frame, rad/s) to
    q1 turning at w1, over `duration` seconds, at fractions s (see module notes). With
    w0 = w1 = 0 and the cubic basis this is slerp with the ease weight."""
    theta = relative_rotvec(q0, q1)
    d = np.asarray(duration, dtype=np.float64)[..., None]
    m0 = d * w0
    m1 = d * inverse_right_jacobian_apply(theta, w1)
    _, h10, h01, h11 = basis(s)
    r = h10[..., None] * m0 + h01[..., None] * theta + h11[..., None] * m1
    return normalize(quat_multiply(q0, quat_exp(r)))


def angular_velocity(q_from: np.ndarray, q_to: np.ndarray, seconds) -> np.ndarray:
    """The constant body-frame angular velocity that turns q_from into q_to in `seconds`."""
    return relative_rotvec(q_from, q_to) / np.asarray(seconds, dtype=np.float64)[..., None]


def _central_rates(times: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Rates (N, ...) at each of N samples from the steps (N-1, ...) between neighbours: the
    two steps around a sample over the time they span (central differences), one step at the
    ends; 0 where no time passes."""
    n = len(times)
    dt = np.diff(times).reshape((n - 1,) + (1,) * (steps.ndim - 1))
    rate = np.empty((n,) + steps.shape[1:])
    safe = np.where(dt > 0, dt, 1.0)
    rate[0] = np.where(dt[0] > 0, steps[0] / safe[0], 0.0)
    rate[-1] = np.where(dt[-1] > 0, steps[-1] / safe[-1], 0.0)
    if n > 2:
        span = dt[:-1] + dt[1:]
        rate[1:-1] = np.where(span > 0, (steps[:-1] + steps[1:]) / np.where(span > 0, span, 1.0), 0.0)
    return rate


def sample_angular_velocities(times: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Body-frame angular velocity (N, ..., 3) at each sample of a rotation track q (N, ..., 4)
    sampled at `times`, by central differences of the turns between neighbours. The turn from
    q[k-1] to q[k] is the same rotation vector in the frames of both, so the two halves add."""
    if len(times) < 2:
        return np.zeros(q.shape[:-1] + (3,))
    return _central_rates(times, relative_rotvec(q[:-1], q[1:]))


def sample_velocities(times: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Velocity (N, ..., 3) of a point track by central differences (one-sided at the ends)."""
    if len(times) < 2:
        return np.zeros_like(p)
    return _central_rates(times, np.diff(p, axis=0))
