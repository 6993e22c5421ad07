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
    return np.where(ok, d, BACKGROUND_M).astype(np.float32, copy=False)


def flat_image(depth_m: np.ndarray) -> np.ndarray:
    """The image as one row with BACKGROUND_M appended: index h * w is "off the image"."""
    return np.append(np.asarray(depth_m, dtype=np.float32).ravel(), BACKGROUND_M)


def probe(flat: np.ndarray, shape: tuple[int, int], rows: np.ndarray, cols: np.ndarray,
          scale: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Depth at x + offset / d(x) for pixels (rows, cols), scale = focal / d(x) (float32);
    offset (N, 2) as (du, dv) in pixel metres at unit focal length; flat from `flat_image`.
    Off the image: BACKGROUND_M."""
    h, w = shape
    pr = rows + np.rint(offset[:, 1] * scale).astype(np.int64)
    pc = cols + np.rint(offset[:, 0] * scale).astype(np.int64)
    # negative indices wrap to huge unsigned ones: one comparison per axis
    inside = (pr.astype(np.uint64) < h) & (pc.astype(np.uint64) < w)
    return flat[np.where(inside, pr * w + pc, h * w)]


def probe_features(flat: np.ndarray, shape: tuple[int, int], rows: np.ndarray,
                   cols: np.ndarray, scale: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """One feature per pixel, offsets (N, 4) = (u_x, u_y, v_x, v_y): the arithmetic every
    feature goes through (training, `depth_features` and the forest's path walk)."""
    return probe(flat, shape, rows, cols, scale, offsets[:, 0:2]) - \
        probe(flat, shape, rows, cols, scale, offsets[:, 2:4])


def pixel_scale(depth_m: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                focal: float) -> np.ndarray:
    """focal / d(x) per pixel, float32: pixels per pixel metre at each pixel's depth."""
    return np.float32(focal) / depth_m[rows, cols]


def depth_features(depth_m: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                   offsets: np.ndarray, focal: float) -> np.ndarray:
    """One feature per pixel: offsets (N, 4) = (u_x, u_y, v_x, v_y), one row per pixel."""
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    return probe_features(flat_image(depth_m), depth_m.shape, rows, cols,
                          pixel_scale(depth_m, rows, cols, focal),
                          np.asarray(offsets, dtype=np.float32))


def feature_matrix(depth_m: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                   pool: np.ndarray, focal: float) -> np.ndarray:
    """(N, F) every feature of the pool (F, 4) on every pixel: for training only (inference
    evaluates only the features on each pixel's path, `forest.Forest.predict`). The same
    arithmetic as `depth_features`, so a tree trained on it sees the same numbers."""
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    pool = np.asarray(pool, dtype=np.float32)
    shape = (rows.shape[0], pool.shape[0])
    scale = pixel_scale(depth_m, rows, cols, focal)
    r = np.broadcast_to(rows[:, None], shape).ravel()
    c = np.broadcast_to(cols[:, None], shape).ravel()
    sc = np.broadcast_to(scale[:, None], shape).ravel()
    off = np.broadcast_to(pool[None], shape + (4,)).reshape(-1, 4)
    return probe_features(flat_image(depth_m), depth_m.shape, r, c, sc, off).reshape(shape)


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


def top_cut_width(mask: np.ndarray, depth_mm: np.ndarray, focal: float) -> float:
    """How wide the top of the image cuts the person off: the longest run of their pixels
    along the image's first row, in metres at the run's median depth; 0 where the row
    misses them. A head or a raised hand is narrow; a torso cut off is not."""
    row = np.asarray(mask[0], bool) & (np.asarray(depth_mm[0]) > 0)
    if not row.any():
        return 0.0
    edges = np.flatnonzero(np.diff(np.concatenate([[0], row.view(np.int8), [0]])))
    starts, ends = edges[::2], edges[1::2]
    widths = [(b - a) * float(np.median(depth_mm[0, a:b])) / 1000.0 / focal
              for a, b in zip(starts, ends)]
    return max(widths)
