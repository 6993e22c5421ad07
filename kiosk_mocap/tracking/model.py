"""The tracker's model file: the forest plus what the proposals learned (depth push-in per
joint, kernel bandwidths, blend shares) and the part weights, and the cut-off forest if it
has one (its arrays named with a `cut_` prefix), one .npz (numpy only: no pickle, no
scikit-learn to load it).

The shipped model is `kiosk_mocap/data/tracker-model.npz`; docs/tracking.md says how it
was trained.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..skeleton import JOINT_COUNT
from .features import BACKGROUND_M
from .forest import FORMAT, Forest, forest_from_arrays, walk_thresholds
from .proposals import DEFAULT_BANDWIDTH, no_blend

SHIPPED = Path(__file__).resolve().parent.parent / "data" / "tracker-model.npz"


@dataclass
class TrackerModel:
    forest: Forest
    push_m: np.ndarray                       # (20,) depth push-in per joint
    bandwidth: np.ndarray = field(default_factory=lambda: DEFAULT_BANDWIDTH.copy())
    blend: np.ndarray = field(default_factory=no_blend)   # (20,) see proposals.BOUNDARY
    # (classes,) each part's probability is weighted by this and the rows renormalised
    # (`training.part_weights`); ones: the forest's own probabilities
    part_weight: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    # trees grown on views the top of the image cuts off (`training.cut_scene_options`)
    cut_forest: Forest | None = None
    # the median pelvis width (`proposals.pelvis_width`) of the frames `push_m` was learned
    # on: the torso's push-in is `push_m` for a pelvis this wide and scaled for others
    # (`Tracker.push_m`; nan: not learned, the same push-in for every body)
    pelvis_width_m: float = float("nan")

    def __post_init__(self) -> None:
        if self.part_weight is None:
            self.part_weight = np.ones(self.forest.classes)

    @property
    def cut_width_m(self) -> float:
        """A frame is cut off (and the cut-off forest joins in) where the top of the image
        cuts the person off at least this wide (`features.top_cut_width`)."""
        return float(self.meta.get("options", {}).get("cut_width_m", 0.25))

    def part_probabilities(self, depth_m: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                           focal: float, cut_off: bool = False, reference: bool = False
                           ) -> np.ndarray:
        """(N, classes) float32: the forest's probabilities, weighted per part; with cut_off
        (and a cut-off forest), the two forests' weighted probabilities averaged over their
        trees, each tree counting the same (two cut-off trees beside ten others do not
        outweigh them). reference: the forests' numpy walk (`Forest.predict_reference`) and
        weighting; otherwise the compiled ones (`fused.weigh_parts`), the same numbers."""
        if reference:
            def predict(forest: Forest) -> np.ndarray:
                return self._weighted(forest.predict_reference(depth_m, rows, cols, focal))
        else:
            from .compiled import framed_image
            from .fused import PAIRWISE_MOST, weigh_parts
            framed = framed_image(np.ascontiguousarray(depth_m, np.float32), BACKGROUND_M)
            weight = self.part_weight.astype(np.float32)

            def predict(forest: Forest) -> np.ndarray:
                probs = forest.predict(depth_m, rows, cols, focal, framed)
                if forest.classes > PAIRWISE_MOST:
                    return self._weighted(probs)
                return weigh_parts(probs, weight)         # the same numbers, in place

        probs = predict(self.forest)
        if cut_off and self.cut_forest is not None:
            cut = predict(self.cut_forest)
            share = np.float32(self.cut_forest.trees
                               / (self.cut_forest.trees + self.forest.trees))
            probs = (np.float32(1) - share) * probs + share * cut
        return probs

    def warm_up(self) -> None:
        """Derive the forests' walk tables and compile the tracker's kernels (or load them
        from numba's cache) now, not in the first frame (`compiled.warm_up`)."""
        from .compiled import warm_up
        for forest in (self.forest, self.cut_forest):
            if forest is not None:
                forest.walk_table
        warm_up()

    def _weighted(self, probs: np.ndarray) -> np.ndarray:
        probs = probs * self.part_weight.astype(np.float32)
        return probs / np.maximum(probs.sum(axis=1, keepdims=True), np.float32(1e-12))

    def save(self, path: str | os.PathLike) -> None:
        """Write atomically (a temporary file beside it, then renamed)."""
        path = Path(path)
        arrays = _stored(self.forest)
        meta = dict(self.forest.meta, **self.meta)
        meta.update(format=FORMAT, depth=self.forest.depth)
        if self.cut_forest is not None:
            arrays.update({"cut_" + k: v for k, v in _stored(self.cut_forest).items()
                           if k != "pool"})                # the pool is the forest's
            meta["cut_depth"] = self.cut_forest.depth
        buf = io.BytesIO()
        np.savez_compressed(buf, push_m=self.push_m.astype(np.float64),
                            bandwidth=self.bandwidth.astype(np.float64),
                            blend=np.asarray(self.blend, np.float64),
                            part_weight=np.asarray(self.part_weight, np.float64),
                            pelvis_width_m=np.float64(self.pelvis_width_m),
                            meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)
        tmp = path.with_name("." + path.name + ".part")
        tmp.write_bytes(buf.getvalue())
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str | os.PathLike | None = None) -> "TrackerModel":
        path = SHIPPED if path is None else Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except FileNotFoundError:
            raise InputError("no such model file", path) from None
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
            # numpy's own words for a file that is no .npz advise loading it unsafely
            why = exc.strerror if isinstance(exc, OSError) and exc.strerror else \
                "not a complete .npz of plain arrays"
            raise InputError(f"is not a tracker model ({why})", path,
                             hint="give a model file train-tracker wrote") from None
        try:
            meta = json.loads(str(arrays.pop("meta")))
            if meta.get("format") != FORMAT:
                raise ValueError(f"format {meta.get('format')!r}")
            push = np.asarray(arrays.pop("push_m"), np.float64)
            bandwidth = np.asarray(arrays.pop("bandwidth"), np.float64)
            blend = np.asarray(arrays.pop("blend"), np.float64) if "blend" in arrays \
                else no_blend()
            weight = np.asarray(arrays.pop("part_weight"), np.float64) \
                if "part_weight" in arrays else None
            width = float(arrays.pop("pelvis_width_m")) if "pelvis_width_m" in arrays \
                else float("nan")
            if not (np.isnan(width) or 0.05 <= width <= 1.0):
                raise ValueError(f"a pelvis width of {width} m")
            if push.shape != (JOINT_COUNT,) or bandwidth.shape != (JOINT_COUNT,) or \
                    blend.shape != (JOINT_COUNT,):
                raise ValueError("per-joint arrays of the wrong size")
            cut = {k[4:]: arrays.pop(k) for k in list(arrays) if k.startswith("cut_")}
            forest = forest_from_arrays(arrays, meta)
            cut_forest = forest_from_arrays(dict(cut, pool=arrays["pool"]),
                                            {"depth": meta.get("cut_depth", 0)}) \
                if cut else None
            if cut_forest is not None and cut_forest.classes != forest.classes:
                raise ValueError("a cut-off forest of other classes")
            if weight is not None and (weight.shape != (forest.classes,) or
                                       not np.all(np.isfinite(weight) & (weight >= 0))):
                raise ValueError("part weights of the wrong size or not finite")
        except (KeyError, ValueError, json.JSONDecodeError) as exc:
            raise InputError(f"is not a kiosk-mocap tracker model ({exc})", path) from None
        return cls(forest, push, bandwidth, blend, weight, meta, cut_forest, width)


def as_stored(forest: Forest | None) -> Forest | None:
    """The forest as a model file holds it, and so as the tracker runs it once loaded
    (`_stored`: half-precision leaf probabilities, the walk's float32 thresholds)."""
    if forest is None:
        return None
    return forest_from_arrays(_stored(forest), forest.meta)


def _stored(forest: Forest) -> dict[str, np.ndarray]:
    arrays = forest.arrays()
    arrays["leaf_probs"] = arrays["leaf_probs"].astype(np.float16)
    # the thresholds the walk uses: the same decisions in half the bytes
    arrays["threshold"] = walk_thresholds(arrays["threshold"])
    return arrays
