"""Building blocks of the activity GPs (:mod:`.gp`): hyperparameters, the SE kernel, spatial indexing.

Positions are 2D in ``map`` (m); the kernel is ``k(x, x') = sigma_y^2 exp(-|x - x'|^2 / (2 l^2))``.
"""
from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ['GPError', 'GPHyperparameters', 'squared_distances', 'se_kernel', 'spatial_blocks', 'TileIndex']


class GPError(ValueError):
    """Bad input to the GP (shapes, non-finite values, bounds)."""


@dataclasses.dataclass(frozen=True)
class GPHyperparameters:
    """``length_scale`` (m), ``signal_std`` and ``noise_std`` (units of the target)."""

    length_scale: float
    signal_std: float
    noise_std: float

    def as_dict(self) -> dict[str, float]:
        return {'length_scale': float(self.length_scale), 'signal_std': float(self.signal_std),
                'noise_std': float(self.noise_std)}


def squared_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances between rows of ``a`` (n, 2) and ``b`` (m, 2)."""
    dx = a[:, 0][:, None] - b[:, 0][None, :]
    dy = a[:, 1][:, None] - b[:, 1][None, :]
    result: np.ndarray = dx * dx + dy * dy
    return result


def se_kernel(a: np.ndarray, b: np.ndarray, length_scale: float, signal_var: float) -> np.ndarray:
    """Squared-exponential kernel matrix ``signal_var * exp(-|a_i - b_j|^2 / (2 l^2))``."""
    return signal_var * np.exp(squared_distances(a, b) * (-0.5 / (length_scale * length_scale)))


def spatial_blocks(X: np.ndarray, max_size: int) -> list[np.ndarray]:
    """Indices of ``X`` (n, 2) cut by k-d median splits (longer side first) into blocks <= ``max_size``."""
    if max_size < 1:
        raise GPError('max block size must be >= 1')
    out: list[np.ndarray] = []
    stack = [np.arange(len(X))]
    while stack:
        idx = stack.pop()
        if len(idx) <= max_size:
            if len(idx):
                out.append(idx)
            continue
        pts = X[idx]
        axis = int(np.argmax(pts.max(axis=0) - pts.min(axis=0)))
        order = np.argsort(pts[:, axis], kind='stable')
        half = len(idx) // 2
        stack.append(idx[order[half:]])
        stack.append(idx[order[:half]])
    return out


class TileIndex:
    """Training points bucketed by square tiles of side ``tile`` (m) anchored at ``origin``."""

    def __init__(self, X: np.ndarray, origin: np.ndarray, tile: float) -> None:
        self.origin = origin
        self.tile = tile
        ij = np.floor((X - origin) / tile).astype(np.int64)
        self.ij_min = ij.min(axis=0)
        self.ij_max = ij.max(axis=0)
        shape = self.ij_max - self.ij_min + 1
        flat = (ij[:, 1] - self.ij_min[1]) * shape[0] + (ij[:, 0] - self.ij_min[0])
        self.order = np.argsort(flat, kind='stable')
        counts = np.bincount(flat, minlength=int(shape[0] * shape[1]))
        self.starts = np.r_[0, np.cumsum(counts)]
        self.shape = shape

    def points_in_box(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Indices of the training points in tiles overlapping the box [lo, hi] (a superset)."""
        a = np.maximum(np.floor((lo - self.origin) / self.tile).astype(np.int64), self.ij_min)
        b = np.minimum(np.floor((hi - self.origin) / self.tile).astype(np.int64), self.ij_max)
        if np.any(b < a):
            return np.zeros(0, dtype=np.int64)
        parts = []
        for j in range(int(a[1]), int(b[1]) + 1):
            row = (j - self.ij_min[1]) * self.shape[0]
            s = self.starts[row + a[0] - self.ij_min[0]]
            e = self.starts[row + b[0] - self.ij_min[0] + 1]
            if e > s:
                parts.append(self.order[s:e])
        return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)

