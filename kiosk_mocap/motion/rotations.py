"""Rotation maths, vectorised over any leading dimensions.

Matrices act on column vectors (v' = R @ v). Quaternions are (w, x, y, z). Euler angles follow
the BVH convention: for channels "Zrotation Xrotation Yrotation" the matrix is Rz @ Rx @ Ry
(each axis turned in the frame the previous ones left behind), angles in degrees.
"""

from __future__ import annotations

import numpy as np

AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}


def normalize(v: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(norm, eps)


def frame_from(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Orthonormal frames whose first column is along `primary` and whose second lies in the
    plane of `primary` and `secondary`, on the side of `secondary`; third = first x second."""
    e1 = normalize(primary)
    e2 = normalize(secondary - np.sum(secondary * e1, axis=-1, keepdims=True) * e1)
    e3 = np.cross(e1, e2)
    return np.stack([e1, e2, e3], axis=-1)


def shortest_arc(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotation matrix turning direction u onto direction v (no twist about either).

    Undefined only for exactly opposite directions, which callers avoid by construction.
    """
    u = normalize(u)
    v = normalize(v)
    axis = np.cross(u, v)
    cos = np.sum(u * v, axis=-1)[..., None, None]
    k = _skew(axis)
    # Rodrigues with sin folded in: R = I + K + K^2 / (1 + cos).
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + k + (k @ k) / np.maximum(1.0 + cos, 1e-12)


def _skew(v: np.ndarray) -> np.ndarray:
    zero = np.zeros(v.shape[:-1])
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([zero, -z, y], -1),
                     np.stack([z, zero, -x], -1),
                     np.stack([-y, x, zero], -1)], -2)


_AXIS_PLANES = {"X": (1, 2), "Y": (2, 0), "Z": (0, 1)}


def axis_rotation(axis: str, degrees: np.ndarray) -> np.ndarray:
    """Rotation matrices about one principal axis."""
    if axis not in _AXIS_PLANES:
        raise ValueError(f"unknown axis {axis!r}")
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    i, j = _AXIS_PLANES[axis]
    m = np.zeros(np.shape(a) + (3, 3))
    m[..., AXIS_INDEX[axis], AXIS_INDEX[axis]] = 1.0
    m[..., i, i] = c
    m[..., j, j] = c
    m[..., i, j] = -s
    m[..., j, i] = s
    return m


def euler_to_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """Matrices from Euler angles (..., 3) in degrees, applied in `order` (e.g. "ZXY")."""
    m = axis_rotation(order[0], angles[..., 0])
    for i in (1, 2):
        m = m @ axis_rotation(order[i], angles[..., i])
    return m


def matrix_to_euler(m: np.ndarray, order: str) -> np.ndarray:
    """Euler angles (degrees) for R = R_a @ R_b @ R_c with order "abc", three distinct axes.

    Returns the solution with the middle angle in [-90, 90]; the other solution is
    (a + 180, 180 - b, c + 180), which `continuous_euler` switches to when that keeps the
    curve continuous.
    """
    i, j, k = (AXIS_INDEX[a] for a in order)
    if len({i, j, k}) != 3:
        raise ValueError(f"rotation order {order!r} must name three different axes")
    sign = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    middle = np.arcsin(np.clip(sign * m[..., i, k], -1.0, 1.0))
    first = np.arctan2(-sign * m[..., j, k], m[..., k, k])
    last = np.arctan2(-sign * m[..., i, j], m[..., i, i])
    # Near gimbal lock the first and last angles share one degree of freedom: put it all on
    # the first so the result stays defined.
    locked = np.abs(m[..., i, k]) > 1.0 - 1e-9
    if np.any(locked):
        alt_first = np.arctan2(sign * m[..., k, j], m[..., j, j])
        first = np.where(locked, alt_first, first)
        last = np.where(locked, 0.0, last)
    return np.degrees(np.stack([first, middle, last], axis=-1))


def continuous_euler(angles: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
    """Make Euler angle curves (T, ..., 3) continuous along the first axis.

    Two kinds of jump are removed: the switch between the two Euler solutions of one rotation
    (a, b, c) ~ (a + 180, 180 - b, c + 180), and 360 degree wraps. `previous` (..., 3), the last
    frame already written, lets a long take be processed in chunks with the same result.
    """
    angles = np.asarray(angles, dtype=np.float64)
    if previous is not None:
        angles = np.concatenate([np.asarray(previous, dtype=np.float64)[None], angles])
    alternative = angles + np.array([180.0, 0.0, 180.0])
    alternative[..., 1] = 180.0 - angles[..., 1]
    # Whether frame t is on the other branch than frame t-1 does not depend on which branch
    # t-1 ended up on (the distances are symmetric), so the branch is a running parity,
    # counted from the first frame (or from `previous`, which stays as it was written).
    stay = _angular_distance(angles[1:], angles[:-1])
    swap = _angular_distance(angles[1:], alternative[:-1])
    switched = np.concatenate([np.zeros((1,) + angles.shape[1:-1], dtype=bool), swap < stay])
    on_alternative = np.cumsum(switched, axis=0) % 2 == 1
    chosen = np.where(on_alternative[..., None], alternative, angles)
    unwrapped = np.unwrap(chosen, period=360.0, axis=0)
    return unwrapped[1:] if previous is not None else unwrapped


def _angular_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = (a - b + 180.0) % 360.0 - 180.0
    return np.sum(d * d, axis=-1)


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z) from rotation matrices, w >= 0.

    Each component's size comes from the diagonal and its sign from the off-diagonal
    difference (the "copysign" form): no branches, so it vectorises; a component near zero,
    where that sign is uncertain, is near zero either way.
    """
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    q = np.empty(m.shape[:-2] + (4,))
    q[..., 0] = 1.0 + m00 + m11 + m22
    q[..., 1] = 1.0 + m00 - m11 - m22
    q[..., 2] = 1.0 - m00 + m11 - m22
    q[..., 3] = 1.0 - m00 - m11 + m22
    q = 0.5 * np.sqrt(np.maximum(q, 0.0))
    q[..., 1] = np.copysign(q[..., 1], m[..., 2, 1] - m[..., 1, 2])
    q[..., 2] = np.copysign(q[..., 2], m[..., 0, 2] - m[..., 2, 0])
    q[..., 3] = np.copysign(q[..., 3], m[..., 1, 0] - m[..., 0, 1])
    return normalize(q)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - w * z)
    m[..., 0, 2] = 2 * (x * z + w * y)
    m[..., 1, 0] = 2 * (x * y + w * z)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - w * x)
    m[..., 2, 0] = 2 * (x * z - w * y)
    m[..., 2, 1] = 2 * (y * z + w * x)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def continuous_quats(q: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
    """Flip signs along the first axis so consecutive quaternions lie in the same hemisphere
    (q and -q are the same rotation; slerp and splines need the near one). `previous`, the
    last quaternion of the chunk before, carries the choice across chunks."""
    q = np.asarray(q, dtype=np.float64)
    seq = q if previous is None else np.concatenate([np.asarray(previous)[None], q])
    flips = np.sum(seq[1:] * seq[:-1], axis=-1) < 0.0
    parity = np.cumsum(flips, axis=0) % 2
    if previous is None:
        parity = np.concatenate([np.zeros_like(parity[:1]), parity])
    return q * np.where(parity == 1, -1.0, 1.0)[..., None]


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation between quaternions (same shape), t broadcast over the last axis.

    Takes the short way round: callers need not pre-align signs.
    """
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0.0, -q1, q1)
    dot = np.abs(dot)
    angle = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(angle)
    near = sin < 1e-6
    safe = np.where(near, 1.0, sin)
    w0 = np.where(near, 1.0 - t, np.sin((1.0 - t) * angle) / safe)
    w1 = np.where(near, t, np.sin(t * angle) / safe)
    return normalize(w0 * q0 + w1 * q1)
