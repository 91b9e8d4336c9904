"""Input checks and angle constants shared by the rotation modules (Euler, axis-angle, quaternion)."""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

EULER_ORDERS: tuple[str, ...] = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
_AXIS = {"X": 0, "Y": 1, "Z": 2}
_TWO_PI = 2.0 * math.pi
AlphaFn = Callable[[np.ndarray], np.ndarray]
QuatFn = Callable[[np.ndarray], np.ndarray]


def _finite(a: np.ndarray, what: str) -> np.ndarray:
    """Return ``a`` as float64, raising ValueError on NaN or infinity."""
    a = np.asarray(a, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} contains NaN or infinite values")
    return a


def _last(a: np.ndarray, n: int, what: str) -> None:
    """Raise ValueError unless the last axis of ``a`` has length ``n``."""
    if a.ndim == 0 or a.shape[-1] != n:
        raise ValueError(f"{what} must have shape (..., {n}), got {a.shape}")


def check_order(order: str) -> str:
    """Return ``order`` if it is one of Blender's six Euler orders, else raise ValueError."""
    if order not in EULER_ORDERS:
        raise ValueError(f"unknown Euler order {order!r}; expected one of {', '.join(EULER_ORDERS)}")
    return order


def _normalized(v: np.ndarray, size: int, name: str, zero_message: str) -> np.ndarray:
    """Finite vectors of length ``size`` along the last axis, scaled to unit length; zero raises."""
    v = _finite(v, name)
    _last(v, size, name)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise ValueError(zero_message)
    return v / n


def check_key_times(key_times: np.ndarray) -> np.ndarray:
    """Key times as float64, raising ValueError unless there are ≥ 2 strictly increasing finite times."""
    k = _finite(key_times, "key times")
    if k.ndim != 1 or len(k) < 2:
        raise ValueError("rotation interpolation needs at least two keys")
    if np.any(np.diff(k) <= 0.0):
        raise ValueError("key times must be strictly increasing")
    return k


def _wrap_near(x: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``x + 2πk`` nearest to ``ref``, elementwise."""
    return x + _TWO_PI * np.round((ref - x) / _TWO_PI)
