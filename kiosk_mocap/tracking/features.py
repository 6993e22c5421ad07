"""Depth-comparison features (Shotton et al., CVPR 2011, eq. 1).

f(x; u, v) = d(x + u / d(x)) - d(x + v / d(x))

d is the depth in metres of the person's pixels; every other pixel (the room, no reading,
outside the image) reads as `BACKGROUND_M`, a large positive depth, as in the paper. The
offsets u and v are in "pixel metres at unit focal length": the probe lands
round(u * f / d(x)) pixels away, f the focal length in pixels, so a feature does not change
with the person's distance nor with the image resolution (320x240 and 640x480 see the same
feature on the same body).
"""

from __future__ import annotations

import numpy as np

BACKGROUND_M = np.float32(10.0)


def person_depth(depth_mm: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(H, W) float32 metres: the person's depth, BACKGROUND_M everywhere else."""
    d = np.asarray(depth_mm, dtype=np.float32) * np.float32(0.001)
    ok = mask & (d > 0)
    return np.where(ok, d, BACKGROUND_M).astype(np.float32)


def probe(depth_m: np.ndarray, rows: np.ndarray, cols: np.ndarray, d: np.ndarray,
          offset: np.ndarray, focal: float) -> np.ndarray:
    """Depth at x + offset / d(x) for pixels (rows, cols) with depths d; offset (N, 2) as
    (du, dv) in pixel metres at unit focal length. Off the image: BACKGROUND_M."""
    h, w = depth_m.shape
    scale = np.float32(focal) / d
    pr = rows + np.rint(offset[:, 1] * scale).astype(np.int64)
    pc = cols + np.rint(offset[:, 0] * scale).astype(np.int64)
    inside = (pr >= 0) & (pr < h) & (pc >= 0) & (pc < w)
    out = np.full(rows.shape, BACKGROUND_M, dtype=np.float32)
    out[inside] = depth_m[pr[inside], pc[inside]]
    return out


def depth_features(depth_m: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                   offsets: np.ndarray, focal: float) -> np.ndarray:
    """One feature per pixel: offsets (N, 4) = (u_x, u_y, v_x, v_y), one row per pixel."""
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    offsets = np.asarray(offsets, dtype=np.float32)
    d = depth_m[rows, cols]
    return probe(depth_m, rows, cols, d, offsets[:, 0:2], focal) - \
        probe(depth_m, rows, cols, d, offsets[:, 2:4], focal)


def feature_matrix(depth_m: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                   pool: np.ndarray, focal: float) -> np.ndarray:
    """(N, F) every feature of the pool (F, 4) on every pixel: for training only (inference
    evaluates only the features on each pixel's path, `forest.Forest.predict`). The same
    arithmetic as `depth_features`, so a tree trained on it sees the same numbers."""
    rows = np.asarray(rows, dtype=np.int64)[:, None]
    cols = np.asarray(cols, dtype=np.int64)[:, None]
    pool = np.asarray(pool, dtype=np.float32)
    d = depth_m[rows, cols]                                    # (N, 1)
    shape = (rows.shape[0], pool.shape[0])
    r = np.broadcast_to(rows, shape).ravel()
    c = np.broadcast_to(cols, shape).ravel()
    dd = np.broadcast_to(d, shape).ravel()
    a = np.broadcast_to(pool[None, :, 0:2], shape + (2,)).reshape(-1, 2)
    b = np.broadcast_to(pool[None, :, 2:4], shape + (2,)).reshape(-1, 2)
    out = probe(depth_m, r, c, dd, a, focal) - probe(depth_m, r, c, dd, b, focal)
    return out.reshape(shape)


def random_pool(count: int, rng: np.random.Generator, reach: float = 0.5) -> np.ndarray:
    """(count, 4) random offset pairs: directions uniform, lengths uniform up to `reach`
    (metres on the body; pixel metres at unit focal length), so near probes (local shape)
    are as common as far ones (context: which side of the body); a quarter of them unary
    (v = 0, comparing one probe with the pixel itself)."""
    r = reach * rng.uniform(0.0, 1.0, (count, 2))
    a = rng.uniform(0.0, 2 * np.pi, (count, 2))
    pool = np.stack([r[:, 0] * np.cos(a[:, 0]), r[:, 0] * np.sin(a[:, 0]),
                     r[:, 1] * np.cos(a[:, 1]), r[:, 1] * np.sin(a[:, 1])], axis=1)
    pool[: count // 4, 2:] = 0.0
    return pool.astype(np.float32)


def pixel_points(depth_mm: np.ndarray, rows: np.ndarray, cols: np.ndarray, intrinsics
                 ) -> np.ndarray:
    """(N, 3) camera-space metres of pixels (rows, cols), as `DepthIntrinsics.unproject`."""
    z = depth_mm[rows, cols].astype(np.float64) / 1000.0
    i = intrinsics
    return np.stack([-(cols - i.cx) * z / i.fx, -(rows - i.cy) * z / i.fy, z], axis=1)
