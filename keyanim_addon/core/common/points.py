"""Validating the point arrays the geometry functions take: one check, one message, wherever points come in."""

from __future__ import annotations

import numpy as np


def as_points(points: np.ndarray, what: str = "points") -> np.ndarray:
    """`points` as a float64 (N, 3) array of finite coordinates; ValueError naming `what` otherwise."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"{what} must have shape (N, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{what} contain NaN or infinite values")
    return pts
