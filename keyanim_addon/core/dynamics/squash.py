"""Squash and stretch that keeps the volume (Disney): scale s along one axis, 1/√s across it.

s > 1 stretches, s < 1 squashes; the product of the three scales is 1, so the volume stays. s comes
from the speed along the axis, s = 1 + gain · |v · e| clamped to [1/max_stretch, max_stretch], or from
a factor the animator keys.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

AXES = "XYZ"


def axis_index(axis: str) -> int:
    """0, 1, 2 for "X", "Y", "Z"; ValueError otherwise."""
    if axis not in AXES or len(axis) != 1:
        raise ValueError(f"axis must be one of X, Y, Z, got {axis!r}")
    return AXES.index(axis)


def volume_scale(s: np.ndarray, axis: str = "Z") -> np.ndarray:
    """Scales (..., 3): s along `axis`, 1/√s on the two others (product 1). s must be positive."""
    s = np.asarray(s, dtype=np.float64)
    if not (np.isfinite(s).all() and (s > 0).all()):
        raise ValueError("squash/stretch factors must be positive and finite")
    out = np.repeat((1.0 / np.sqrt(s))[..., None], 3, axis=-1)
    out[..., axis_index(axis)] = s
    return out


def stretch_from_velocity(velocity: np.ndarray, direction: np.ndarray, gain: float, max_stretch: float = 2.0,
                          velocity_after: Optional[np.ndarray] = None) -> np.ndarray:
    """s = 1 + gain · |v · e| for velocities (N, 3) and directions e (3,) or (N, 3), clamped to max_stretch.

    With `velocity_after` the speed is the mean of |v · e| before and after each sample, so a bounce (v
    flipping sign at a key) keeps its speed instead of reading as a stop.
    """
    if velocity_after is not None:
        return 0.5 * (stretch_from_velocity(velocity, direction, gain, max_stretch)
                      + stretch_from_velocity(velocity_after, direction, gain, max_stretch))
    v = np.asarray(velocity, dtype=np.float64)
    e = np.asarray(direction, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or not np.isfinite(v).all():
        raise ValueError(f"velocities must be finite (N, 3) vectors, got shape {v.shape}")
    e = np.broadcast_to(e, v.shape)
    norm = np.linalg.norm(e, axis=1)
    if not (np.isfinite(norm).all() and (norm > 0).all()):
        raise ValueError("the stretch direction must be a finite non-zero vector")
    if not (gain >= 0 and np.isfinite(gain)):
        raise ValueError(f"gain must be non-negative and finite, got {gain}")
    if not (max_stretch >= 1 and np.isfinite(max_stretch)):
        raise ValueError(f"max_stretch must be at least 1, got {max_stretch}")
    speed = np.abs(np.einsum("ij,ij->i", v, e)) / norm
    return np.minimum(1.0 + gain * speed, max_stretch)


def clamp_factor(s: np.ndarray, max_stretch: float = 2.0) -> np.ndarray:
    """A user factor clamped to [1/max_stretch, max_stretch]; ValueError if not positive and finite."""
    s = np.asarray(s, dtype=np.float64)
    if not (np.isfinite(s).all() and (s > 0).all()):
        raise ValueError("squash/stretch factors must be positive and finite")
    if not (max_stretch >= 1 and np.isfinite(max_stretch)):
        raise ValueError(f"max_stretch must be at least 1, got {max_stretch}")
    return np.clip(s, 1.0 / max_stretch, max_stretch)


def volume_ratio(scales: np.ndarray) -> np.ndarray:
    """Volume relative to the unscaled object: the product of the three scales (..., 3) -> (...)."""
    return np.prod(np.asarray(scales, dtype=np.float64), axis=-1)


def motion_directions(velocity: np.ndarray, min_speed: float = 1e-9) -> np.ndarray:
    """Unit directions (N, 3) of the velocities (N, 3), for squashing along the motion.

    A squash along d equals one along -d, so each direction is flipped to agree with the previous one
    (a bounce does not turn the keyed direction through zero); samples slower than min_speed take the
    nearest moving sample's direction. ValueError if nothing moves.
    """
    v = np.asarray(velocity, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or not np.isfinite(v).all():
        raise ValueError(f"velocities must be finite (N, 3) vectors, got shape {v.shape}")
    speed = np.linalg.norm(v, axis=1)
    moving = np.flatnonzero(speed > min_speed)
    if not moving.size:
        raise ValueError("the object does not move: there is no motion direction to squash along")
    nearest = moving[np.clip(np.searchsorted(moving, np.arange(len(v))), 0, moving.size - 1)]
    before = moving[np.clip(np.searchsorted(moving, np.arange(len(v)), side="right") - 1, 0, moving.size - 1)]
    pick = np.where(np.abs(before - np.arange(len(v))) <= np.abs(nearest - np.arange(len(v))), before, nearest)
    d = v[pick] / speed[pick, None]
    flips = np.concatenate([[1.0], np.sign(np.einsum("ij,ij->i", d[1:], d[:-1]))])
    flips[flips == 0] = 1.0
    return d * np.cumprod(flips)[:, None]


def squash_along(points: np.ndarray, s: float, direction: np.ndarray,
                 pivot: np.ndarray = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Points (N, 3) scaled by s along the unit direction and 1/√s across it, about pivot (volume kept).

    p' = c + q/√s + (s - 1/√s)(q·d) d with q = p - c: what the "KeyAnim Squash" modifier computes.
    """
    d = np.asarray(direction, dtype=np.float64)
    norm = np.linalg.norm(d)
    if not (np.isfinite(norm) and norm > 0):
        raise ValueError("the squash direction must be a finite non-zero vector")
    if not (np.isfinite(s) and s > 0):
        raise ValueError(f"the squash factor must be positive and finite, got {s}")
    d = d / norm
    c = np.asarray(pivot, dtype=np.float64)
    q = np.asarray(points, dtype=np.float64) - c
    r = 1.0 / np.sqrt(s)
    return c + q * r + ((s - r) * (q @ d))[:, None] * d


def stretch_from_speed(speed: np.ndarray, gain: float, max_stretch: float = 2.0,
                       speed_after: Optional[np.ndarray] = None) -> np.ndarray:
    """s = 1 + gain · speed, clamped to max_stretch, for a squash along the motion itself; with
    `speed_after` the mean of both one-sided values (a bounce keeps its speed)."""
    if not (gain >= 0 and np.isfinite(gain)):
        raise ValueError(f"gain must be non-negative and finite, got {gain}")
    if not (max_stretch >= 1 and np.isfinite(max_stretch)):
        raise ValueError(f"max_stretch must be at least 1, got {max_stretch}")
    sides = [speed] if speed_after is None else [speed, speed_after]
    values = [np.minimum(1.0 + gain * np.asarray(v, dtype=np.float64), max_stretch) for v in sides]
    if not all(np.isfinite(v).all() and (v >= 1.0).all() for v in values):
        raise ValueError("speeds must be finite and non-negative")
    return np.mean(values, axis=0)
