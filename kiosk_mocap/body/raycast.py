"""Ray casting of affine capsules (`model.Solids`) into a depth buffer.

Rays leave the camera origin through pixel centres with direction d = (ray_x[u], ray_y[v], 1),
so the ray parameter t at a hit is the camera-frame Z: the depth the Kinect reports.

In a solid's local frame the ray is o + t d' (o = inverse @ (0 - origin), d' = inverse @ d);
the solid is the union of the infinite cylinder x^2 + y^2 <= 1 cut to 0 <= z <= L and the unit
spheres at z = 0 and z = L, all convex, so the first hit is the smallest entry parameter of the
three (the cylinder's only where its hit lies within 0..L). Affine maps keep ray parameters,
so t is the world depth too.

Each solid is tested only inside the image rectangle that holds its two bounding spheres; the
z-test keeps, per pixel, the nearest hit and the solid's index. Normals and body-part labels
are computed afterwards for the visible pixels only (`surface`).
"""

from __future__ import annotations

import numpy as np

from .camera import Camera
from .model import Solids

NEAR = 0.05   # metres: anything closer to the lens than this is not drawn


def sphere_pixel_bounds(camera: Camera, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(n, 4) conservative (u0, u1, v0, v1) pixel ranges (inclusive-exclusive) of spheres.

    A sphere lies inside the box centre +- r; u = cx - fx x / z and v = cy - fy y / z are
    monotone in x (or y) and in z separately, so their extremes over the box are at its
    corners. Spheres reaching closer than NEAR cover the whole image.
    """
    i = camera.intrinsics
    c = np.asarray(centres, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)[:, None]
    zs = np.stack([c[:, 2] - r[:, 0], c[:, 2] + r[:, 0]], axis=1)          # (n, 2)
    near = zs[:, 0] <= NEAR
    zs = np.maximum(zs, NEAR)
    xs = np.stack([c[:, 0] - r[:, 0], c[:, 0] + r[:, 0]], axis=1)
    ys = np.stack([c[:, 1] - r[:, 0], c[:, 1] + r[:, 0]], axis=1)
    us = i.cx - i.fx * (xs[:, :, None] / zs[:, None, :])                   # (n, 2, 2)
    vs = i.cy - i.fy * (ys[:, :, None] / zs[:, None, :])
    out = np.stack([np.floor(us.min(axis=(1, 2))), np.ceil(us.max(axis=(1, 2))) + 1,
                    np.floor(vs.min(axis=(1, 2))), np.ceil(vs.max(axis=(1, 2))) + 1], axis=1)
    out[near] = (0, i.width, 0, i.height)
    out[:, 0:2] = np.clip(out[:, 0:2], 0, i.width)
    out[:, 2:4] = np.clip(out[:, 2:4], 0, i.height)
    return out.astype(np.int64)


def solid_pixel_bounds(camera: Camera, solids: Solids) -> np.ndarray:
    """(n, 4) pixel rectangles holding each solid (the union of its two end spheres')."""
    n = len(solids)
    if n == 0:
        return np.zeros((0, 4), dtype=np.int64)
    both = sphere_pixel_bounds(camera, solids.ends.reshape(-1, 3), np.repeat(solids.bound, 2))
    both = both.reshape(n, 2, 4)
    return np.stack([both[:, :, 0].min(1), both[:, :, 1].max(1), both[:, :, 2].min(1),
                     both[:, :, 3].max(1)], axis=1)


def _first_hit(ox, oy, oz, dx, dy, dz, length):
    """Entry parameter of the ray o + t d into the local unit capsule (inf where missed).

    o is a scalar triple, d three arrays of one shape."""
    inf = np.float32(np.inf)
    a2 = dx * dx + dy * dy                      # cylinder: a2 t^2 + 2 b t + c = 0
    b = ox * dx + oy * dy
    c = ox * ox + oy * oy - 1.0
    dz2 = dz * dz
    aa = a2 + dz2                               # spheres: aa t^2 + 2 bs t + cs = 0
    bs0 = b + oz * dz
    cs0 = c + oz * oz
    disc = bs0 * bs0 - aa * cs0
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (-bs0 - np.sqrt(disc)) / aa          # nan where disc < 0
        t = np.where(disc >= 0, t, inf)
        if length > 0:
            ozl = oz - length
            bs1 = b + ozl * dz
            cs1 = c + ozl * ozl
            disc1 = bs1 * bs1 - aa * cs1
            t1 = (-bs1 - np.sqrt(disc1)) / aa
            t = np.where((disc1 >= 0) & (t1 < t), t1, t)
            discc = b * b - a2 * c
            tc = (-b - np.sqrt(discc)) / a2
            zc = oz + tc * dz
            t = np.where((discc >= 0) & (zc >= 0) & (zc <= length) & (tc < t), tc, t)
    return t


def draw_solids(camera: Camera, solids: Solids, depth: np.ndarray, index: np.ndarray,
                offset: int = 0) -> None:
    """Z-test every solid into `depth` (float32 metres, inf = nothing) and `index` (int32,
    the solid's number + offset where it is the nearest surface), in place."""
    if len(solids) == 0:
        return
    rx = camera.ray_x.astype(np.float32)
    ry = camera.ray_y.astype(np.float32)
    bounds = solid_pixel_bounds(camera, solids)
    origins = -np.einsum("nij,nj->ni", solids.inverse, solids.origin)   # local ray origins
    inv = solids.inverse.astype(np.float32)
    for k in range(len(solids)):
        u0, u1, v0, v1 = bounds[k]
        if u0 >= u1 or v0 >= v1:
            continue
        m = inv[k]
        xs = rx[u0:u1][None, :]
        ys = ry[v0:v1][:, None]
        # d' = m @ (x, y, 1), separable over rows and columns
        dx = xs * m[0, 0] + (ys * m[0, 1] + m[0, 2])
        dy = xs * m[1, 0] + (ys * m[1, 1] + m[1, 2])
        dz = xs * m[2, 0] + (ys * m[2, 1] + m[2, 2])
        ox, oy, oz = (float(v) for v in origins[k])
        t = _first_hit(ox, oy, oz, dx, dy, dz, float(solids.length[k]))
        window = depth[v0:v1, u0:u1]
        closer = (t < window) & (t > NEAR)
        if closer.any():
            window[closer] = t[closer]
            index[v0:v1, u0:u1][closer] = k + offset


def surface(camera: Camera, solids: Solids, depth: np.ndarray, index: np.ndarray,
            offset: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For the pixels whose nearest surface is one of `solids`: their flat pixel indices, the
    cosine between the view ray and the surface normal, and the body-part label."""
    flat = index.ravel()
    pix = np.flatnonzero((flat >= offset) & (flat < offset + len(solids)))
    if pix.size == 0:
        return pix, np.zeros(0, np.float32), np.zeros(0, np.uint8)
    k = flat[pix] - offset
    w = camera.intrinsics.width
    d = np.stack([camera.ray_x[pix % w], camera.ray_y[pix // w], np.ones(pix.size)], axis=1)
    t = depth.ravel()[pix].astype(np.float64)
    inv = solids.inverse[k]
    local = np.einsum("nij,nj->ni", inv, d * t[:, None] - solids.origin[k])
    zc = np.clip(local[:, 2], 0.0, solids.length[k])
    n_local = local.copy()
    n_local[:, 2] -= zc
    normal = np.einsum("nji,nj->ni", inv, n_local)                    # inverse^T @ n_local
    cos = np.abs(np.einsum("ni,ni->n", normal, d)) / (
        np.linalg.norm(normal, axis=1) * np.linalg.norm(d, axis=1) + 1e-12)
    bins = (local[:, 2:3] >= solids.breaks[k]).sum(axis=1)
    side = (local[:, 0] >= 0).astype(np.int64)
    labels = solids.labels[k, bins, side]
    return pix, cos.astype(np.float32), labels
