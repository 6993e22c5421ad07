"""The floor: a plane fitted to the background, and per pixel the depth beyond which a reading
lies on it.

RANSAC over the background's lower part (normal within 50° of the camera's up), then least
squares; every candidate within `floor_mm` of the plane is dropped, for feet rest on it and it
must not join them to the room.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...sensor.depth import DepthIntrinsics


@dataclass(frozen=True)
class FloorPlane:
    """a x + b y + c z + d = height above the floor (metres, camera frame, (a, b, c) unit)."""
    normal: tuple[float, float, float]
    offset: float
    inliers: float = 0.0           # fraction of the fitted points on the plane

    def height(self, points: np.ndarray) -> np.ndarray:
        return points @ np.asarray(self.normal) + self.offset


def fit_floor(depth_mm: np.ndarray, intrinsics: DepthIntrinsics,
              rng: np.random.Generator | None = None, samples: int = 3000,
              iterations: int = 200, tolerance_m: float = 0.03,
              max_angle_deg: float = 50.0, min_image_share: float = 0.1) -> FloorPlane | None:
    """The floor in a depth image (typically the background model), or None if none is seen.

    RANSAC over points of the lower two thirds of the image: planes whose normal is within
    max_angle_deg of the camera's +Y, below the camera; the one with the most points within
    tolerance_m wins, ties to the lower one, then a least-squares refit on its inliers.
    A floor covers at least min_image_share of that part of the image: a smaller plane is a
    person's thighs or feet where the background was removed, not the floor.
    """
    rng = rng or np.random.default_rng(0)
    d = np.asarray(depth_mm)
    h, w = d.shape
    rows = slice(h // 3, h)
    sub = d[rows]
    idx = np.flatnonzero(sub > 0)
    if idx.size < 50:
        return None
    pick = idx if idx.size <= samples else rng.choice(idx, samples, replace=False)
    v = pick // w + h // 3
    u = pick % w
    z = sub.ravel()[pick] / 1000.0
    pts = np.stack([-(u - intrinsics.cx) * z / intrinsics.fx,
                    -(v - intrinsics.cy) * z / intrinsics.fy, z], axis=1)
    tri = rng.integers(0, len(pts), (iterations, 3))
    a, b, c = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1)
    ok = norm > 1e-9
    n = n[ok] / norm[ok, None]
    a = a[ok]
    n *= np.where(n[:, 1:2] < 0, -1.0, 1.0)           # normals point up
    off = -np.einsum("ij,ij->i", n, a)
    cos_limit = np.cos(np.radians(max_angle_deg))
    good = (n[:, 1] >= cos_limit) & (off > 0.05)        # camera above the plane
    if not good.any():
        return None
    n, off = n[good], off[good]
    dist = np.abs(pts @ n.T + off)                       # (points, planes)
    counts = (dist < tolerance_m).sum(axis=0)
    best = np.flatnonzero(counts == counts.max())
    k = best[np.argmax(off[best])]                       # the lowest of equally good planes
    inliers = dist[:, k] < tolerance_m
    if inliers.sum() < max(30, 0.05 * len(pts)) or \
            inliers.mean() * idx.size < min_image_share * sub.size:
        return None
    p = pts[inliers]
    centre = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - centre, full_matrices=False)
    normal = vt[2] * (1.0 if vt[2][1] >= 0 else -1.0)
    if normal[1] < cos_limit:
        return None
    offset = -float(normal @ centre)
    return FloorPlane(tuple(float(x) for x in normal), offset, float(inliers.mean()))



def floor_limit(floor: FloorPlane, intrinsics: DepthIntrinsics, floor_mm: float) -> np.ndarray:
    """Per pixel (uint16 mm), the depth beyond which a reading lies within floor_mm of the floor;
    65535 where the pixel's ray never meets it."""
    i = intrinsics
    a, b, c = floor.normal
    rx = -(np.arange(i.width) - i.cx) / i.fx
    ry = -(np.arange(i.height) - i.cy) / i.fy
    g = a * rx[None, :] + b * ry[:, None] + c        # height = z g + offset
    with np.errstate(divide="ignore", invalid="ignore"):
        limit = (floor_mm / 1000.0 - floor.offset) / g * 1000.0
    limit = np.where(g < -1e-6, limit, 65535.0)
    return np.clip(limit, 0, 65535).astype(np.uint16)
