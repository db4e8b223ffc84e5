"""Which laser clusters are legs: a random forest on cluster shape features (as leg_tracker).

Fitted by `python experiments/lidar_legs.py --fit` (scikit-learn, the `lidar` extra) on real
labelled scans only: leg_tracker's bags 1-4 for legs, the first half of its empty-room bag
for clutter (`../shared/data/lidar-legs`). Shipped as `legs.npz` beside this module: the
trees as arrays, walked by a compiled kernel, so a robot runs it with numpy and numba alone.
Lengths are divided by the world's scale (1 in metres, 4 in the paper world's units) and
resolution-bound features are brought to the training lidar's angular resolution, so one
fit serves both worlds and any lidar.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numba as nb
import numpy as np

from elevnav.io import write_bytes_atomic

__all__ = [
    "LegClassifier",
    "load_leg_classifier",
    "forest_scores",
    "SHIPPED",
    "FEATURES",
    "INPUTS",
]

SHIPPED = Path(__file__).with_name("legs.npz")
"""The shipped classifier."""

FEATURES = (
    "points",
    "width",
    "spread",
    "circle_radius",
    "circle_residual",
    "line_residual",
    "boundary_length",
    "boundary_jitter",
    "distance",
    "occluded",
    "depth",
)
"""The columns of `elevnav.perception.detector.cluster_features` (named here, where the
forest reads them): returns in the cluster; first-to-last distance; RMS distance to the
centroid; radius of the least-squares circle and the RMS distance of the
returns to it; RMS distance to the best line; summed and standard deviation of neighbouring
returns' distances; the centroid's distance from the laser; how many of the two neighbours
outside the cluster are nearer the laser (an occluded edge); how far the cluster bulges
towards the laser from its end points' chord (a leg's front is round)."""
INPUTS = FEATURES
"""The cluster features the first forest read, all of them (a fit may read fewer)."""

REFERENCE_RESOLUTION = 2 * np.pi / 1024
"""The training scans' angle between beams (leg_tracker's lasers: 0.352 degrees)."""

_UNITLESS = frozenset({"points", "occluded"})
_PER_BEAM = {"points": -1.0, "boundary_jitter": 1.0}
"""Features that scale with the beams' spacing (as its power): brought to the reference."""


@dataclass(frozen=True)
class LegClassifier:
    """A forest of T trees over `inputs`: node arrays (T, nodes) `left`, `right` (-1 at a
    leaf), `feature`, `threshold`, `leaf` (the share of leg samples at a leaf). A cluster's
    score is the trees' mean leaf value; it is a leg at `threshold` or above."""

    inputs: tuple[str, ...]
    left: np.ndarray
    right: np.ndarray
    feature: np.ndarray
    split: np.ndarray
    leaf: np.ndarray
    threshold: float
    resolution: float
    about: dict[str, Any]

    def design(
        self, features: np.ndarray, scale: float = 1.0, resolution: float | None = None
    ) -> np.ndarray:
        """(C, len(inputs)) the forest's inputs from (C, len(FEATURES)) cluster features seen
        by a lidar `resolution` radians between beams (None: the training lidar's)."""
        ratio = 1.0 if resolution is None else self.resolution / resolution
        cols = []
        for name in self.inputs:
            x = features[:, FEATURES.index(name)]
            if name not in _UNITLESS:
                x = x / scale
            if name in _PER_BEAM:
                x = x * ratio ** _PER_BEAM[name]
            cols.append(x)
        return np.stack(cols, 1) if cols else np.zeros((len(features), 0))

    def score(
        self, features: np.ndarray, scale: float = 1.0, resolution: float | None = None
    ) -> np.ndarray:
        """(C,) each cluster's leg score in [0, 1]."""
        X = np.ascontiguousarray(self.design(features, scale, resolution), dtype=np.float64)
        return forest_scores(X, self.left, self.right, self.feature, self.split, self.leaf)

    def save(self, path: Path) -> None:
        """Write the classifier (.npz), atomically."""
        buf = io.BytesIO()
        meta = {
            "kind": "elevnav-leg-classifier",
            "inputs": list(self.inputs),
            "threshold": self.threshold,
            "resolution": self.resolution,
            "about": self.about,
        }
        np.savez_compressed(
            buf,
            left=self.left,
            right=self.right,
            feature=self.feature,
            split=self.split,
            leaf=self.leaf,
            meta=np.array(json.dumps(meta)),
        )
        write_bytes_atomic(Path(path), buf.getvalue())

    @staticmethod
    def everything(
        resolution: float = REFERENCE_RESOLUTION, inputs: tuple[str, ...] = INPUTS
    ) -> LegClassifier:
        """A classifier that calls every cluster a leg: the naive leg-sized-cluster detector."""
        one = np.ones((1, 1))
        return LegClassifier(
            inputs,
            -one.astype(np.int64),
            -one.astype(np.int64),
            0 * one.astype(np.int64),
            0 * one,
            one,
            0.5,
            resolution,
            {"naive": "every cluster is a leg"},
        )

    @staticmethod
    def of_forest(
        forest: Any,
        inputs: tuple[str, ...],
        threshold: float,
        resolution: float,
        about: dict[str, Any],
    ) -> LegClassifier:
        """The arrays of a fitted scikit-learn RandomForestClassifier (classes 0, 1)."""
        trees = [t.tree_ for t in forest.estimators_]
        n = max(t.node_count for t in trees)
        left = np.full((len(trees), n), -1, np.int64)
        right, feature = left.copy(), np.zeros((len(trees), n), np.int64)
        split, leaf = np.zeros((len(trees), n)), np.zeros((len(trees), n))
        for i, t in enumerate(trees):
            k = t.node_count
            left[i, :k], right[i, :k] = t.children_left, t.children_right
            feature[i, :k], split[i, :k] = np.maximum(t.feature, 0), t.threshold
            value = t.value[:, 0, :]
            leaf[i, :k] = value[:, 1] / value.sum(1)
        return LegClassifier(
            inputs, left, right, feature, split, leaf, threshold, resolution, about
        )


@nb.njit(cache=True, error_model="numpy")
def forest_scores(
    X: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    feature: np.ndarray,
    split: np.ndarray,
    leaf: np.ndarray,
) -> np.ndarray:
    """(C,) the mean over trees of the leaf value each row of X (C, F) falls in (a sample
    goes left where its feature is <= the split, as scikit-learn's trees)."""
    out = np.zeros(X.shape[0])
    T = left.shape[0]
    for t in range(T):  # tree by tree: one tree's nodes stay in cache for every row
        for c in range(X.shape[0]):
            node = 0
            while left[t, node] >= 0:
                if X[c, feature[t, node]] <= split[t, node]:
                    node = left[t, node]
                else:
                    node = right[t, node]
            out[c] += leaf[t, node]
    return out / T


def _children_after_parents(child: np.ndarray) -> bool:
    """Whether every child index is a later node (or -1, a leaf): no tree walk can loop."""
    node = np.arange(child.shape[1])
    return bool(np.all((child == -1) | ((child > node) & (child < child.shape[1]))))


def load_leg_classifier(path: str | Path | None = None) -> LegClassifier:
    """The classifier saved at `path` (the shipped one by default)."""
    path = Path(path) if path is not None else SHIPPED
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in ("left", "right", "feature", "split", "leaf")}
            meta = json.loads(str(z["meta"]))
    except (OSError, ValueError, KeyError) as e:
        raise ValueError(f"{path}: not a readable leg classifier ({e})") from e
    if not isinstance(meta, dict) or meta.get("kind") != "elevnav-leg-classifier":
        raise ValueError(f"{path}: not an elevnav leg classifier")
    shape = arrays["left"].shape
    nodes = shape[1] if len(shape) == 2 else 0
    inputs = tuple(meta["inputs"])
    if (
        nodes == 0
        or any(a.shape != shape for a in arrays.values())
        or not all(np.isfinite(arrays[k]).all() for k in ("split", "leaf"))
        or arrays["feature"].min() < 0
        or arrays["feature"].max() >= len(inputs)
        or not _children_after_parents(arrays["left"])
        or not _children_after_parents(arrays["right"])
        or not 0 < meta["threshold"] < 1
    ):
        raise ValueError(f"{path}: a damaged leg classifier (misshapen or non-finite trees)")
    return LegClassifier(
        inputs,
        arrays["left"].astype(np.int64),
        arrays["right"].astype(np.int64),
        arrays["feature"].astype(np.int64),
        arrays["split"].astype(np.float64),
        arrays["leaf"].astype(np.float64),
        float(meta["threshold"]),
        float(meta["resolution"]),
        meta.get("about", {}),
    )
