"""What a viewer is sent of a frame: the tracked person's silhouette, small, and the skeleton
placed on it. Pure functions on numpy arrays.

Silhouette encoding ("rle1", docs/capture.md): the tracked player's mask at `SILHOUETTE_W` x
`SILHOUETTE_H` (the thesis's 80x60 depth view), read row by row from the top left, as run
lengths of alternately empty and person cells, starting with an empty run (0 when the first
cell is the person's). A run longer than 255 is written as 255, 0, and the rest (a zero-length
run of the other kind in between), so every run is one byte; the bytes are base64. An empty
view is a few bytes, a person a few hundred.
"""

from __future__ import annotations

import base64

import numpy as np

from ..sensor.depth import DepthIntrinsics

SILHOUETTE_W = 80
SILHOUETTE_H = 60
ENCODING = "rle1"
# A cell is the person's when at least this share of the pixels it covers are.
CELL_SHARE = 0.3


def downsample_mask(mask: np.ndarray, width: int = SILHOUETTE_W,
                    height: int = SILHOUETTE_H) -> np.ndarray:
    """(H, W) bool -> (height, width) bool: a cell is set when CELL_SHARE of its block is.
    H and W must be whole multiples of height and width (320x240 and 640x480 are)."""
    h, w = mask.shape
    if h % height or w % width:
        raise ValueError(f"a {w}x{h} mask does not divide into {width}x{height} cells")
    blocks = mask.reshape(height, h // height, width, w // width)
    return blocks.mean(axis=(1, 3), dtype=np.float32) >= CELL_SHARE


def run_lengths(cells: np.ndarray) -> bytes:
    """The rle1 bytes of a bool image (before base64)."""
    flat = np.asarray(cells, dtype=bool).ravel()
    if flat.size == 0:
        return b""
    change = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    edges = np.concatenate(([0], change, [flat.size]))
    runs = np.diff(edges).tolist()
    if flat[0]:
        runs.insert(0, 0)
    out = bytearray()
    for run in runs:
        while run > 255:
            out += b"\xff\x00"
            run -= 255
        out.append(run)
    return bytes(out)


def encode_silhouette(cells: np.ndarray) -> dict:
    h, w = cells.shape
    return {"w": w, "h": h, "enc": ENCODING,
            "rle": base64.b64encode(run_lengths(cells)).decode("ascii")}


def decode_silhouette(obj: dict) -> np.ndarray:
    """An event's "silhouette" object -> (h, w) bool. ValueError when it is malformed."""
    try:
        w, h = int(obj["w"]), int(obj["h"])
        data = base64.b64decode(obj["rle"], validate=True)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"not a silhouette: {exc}") from None
    if obj.get("enc", ENCODING) != ENCODING:
        raise ValueError(f"unknown silhouette encoding {obj.get('enc')!r}")
    if not (0 < w <= 1024 and 0 < h <= 1024):
        raise ValueError(f"a silhouette of {w}x{h} cells")
    runs = np.frombuffer(data, dtype=np.uint8).astype(np.int64)
    if runs.sum() != w * h:
        raise ValueError(f"the runs cover {int(runs.sum())} cells, not {w}x{h}")
    values = np.arange(runs.size) % 2 == 1          # empty, person, empty, ...
    return np.repeat(values, runs).reshape(h, w)


def project_joints(positions: np.ndarray, intrinsics: DepthIntrinsics,
                   width: int = SILHOUETTE_W, height: int = SILHOUETTE_H) -> np.ndarray:
    """(20, 3) camera-space metres -> (20, 2) (column, row) on the silhouette grid, as floats;
    nan where a joint has no position. The inverse of `DepthIntrinsics.unproject`."""
    p = np.asarray(positions, dtype=np.float64)
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = intrinsics.cx - intrinsics.fx * p[:, 0] / z
        v = intrinsics.cy - intrinsics.fy * p[:, 1] / z
    uv = np.stack([u * width / intrinsics.width, v * height / intrinsics.height], axis=-1)
    uv[~(z > 0)] = np.nan
    return uv
