"""Axis-angle rotations ``(θ, x, y, z)`` as Blender's ``rotation_axis_angle``: Rodrigues, conversions, continuity."""
from __future__ import annotations

import math

import numpy as np

from .quaternion import quat_normalize
from .checks import _TWO_PI, _finite, _last, _normalized, _wrap_near


def _unit_axis(axis: np.ndarray) -> np.ndarray:
    """Normalized rotation axes; a zero axis raises ValueError."""
    return _normalized(axis, 3, "rotation axis", "zero rotation axis in axis-angle: it describes no rotation")


def rodrigues(axis_angle: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Rotate vectors ``r`` with ``Rr = cos θ·r + (1-cos θ)·n(n·r) + sin θ·n×r`` (course section 5)."""
    aa = _finite(axis_angle, "axis-angle")
    _last(aa, 4, "axis-angle")
    n = _unit_axis(aa[..., 1:])
    th = aa[..., :1]
    r = _finite(r, "vector")
    return np.cos(th) * r + (1 - np.cos(th)) * n * np.sum(n * r, -1, keepdims=True) + np.sin(th) * np.cross(n, r)


def axis_angle_to_matrix(axis_angle: np.ndarray) -> np.ndarray:
    """Rotation matrices whose columns are the Rodrigues images of the basis vectors."""
    aa = np.asarray(axis_angle, dtype=np.float64)
    cols = [rodrigues(aa, np.broadcast_to(e, aa.shape[:-1] + (3,))) for e in np.eye(3)]
    return np.stack(cols, axis=-1)


def axis_angle_to_quat(axis_angle: np.ndarray) -> np.ndarray:
    """Quaternions ``(cos θ/2, sin θ/2 · n)`` of axis-angle ``(θ, n)``."""
    aa = _finite(axis_angle, "axis-angle")
    _last(aa, 4, "axis-angle")
    n = _unit_axis(aa[..., 1:])
    h = 0.5 * aa[..., :1]
    return np.concatenate([np.cos(h), np.sin(h) * n], axis=-1)


def quat_to_axis_angle(q: np.ndarray) -> np.ndarray:
    """Axis-angle ``(θ, n)`` with θ in [0, 2π); identity gives axis (0, 1, 0) like Blender's default."""
    q = quat_normalize(q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    th = 2.0 * np.arctan2(s, q[..., :1])
    ok = s > 1e-12
    n = np.where(ok, v / np.where(ok, s, 1.0), np.array([0.0, 1.0, 0.0]))
    return np.concatenate([th, n], axis=-1)


def axis_angle_filter(axis_angle: np.ndarray) -> np.ndarray:
    """Continuity filter for axis-angle tracks: pick ``±(θ+2πk, ±n)`` nearest the previous sample.

    Identity samples (no axis) take the neighbouring axis. Sequential, so the loop runs on Python floats.
    """
    aa = _finite(axis_angle, "axis-angle").copy()
    _last(aa, 4, "axis-angle")
    turning = np.flatnonzero(np.abs(np.sin(0.5 * aa[:, 0])) >= 1e-9)
    if len(turning):
        aa[: turning[0], 1:] = aa[turning[0], 1:]          # identity samples take the first real axis
    rows = aa.tolist()
    prev = rows[0]
    tau = _TWO_PI
    for n in range(1, len(rows)):
        th, x, y, z = rows[n]
        if x * prev[1] + y * prev[2] + z * prev[3] < 0.0:
            th, x, y, z = -th, -x, -y, -z
        if abs(math.sin(0.5 * th)) < 1e-9:
            x, y, z = prev[1], prev[2], prev[3]
        th += tau * round((prev[0] - th) / tau)
        rows[n] = prev = [th, x, y, z]
    return np.array(rows, dtype=np.float64).reshape(aa.shape)


def _shortest_axis_angle(aa: np.ndarray) -> np.ndarray:
    """Make consecutive axis-angle keys take the short way: axes on one side, angle steps within ±π."""
    aa = aa.copy()
    for n in range(1, len(aa)):
        if np.dot(aa[n, 1:], aa[n - 1, 1:]) < 0.0:
            aa[n] = -aa[n]
        aa[n, 0] = _wrap_near(aa[n, 0], aa[n - 1, 0])
    return aa


def _slerp_vec(n0: np.ndarray, n1: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Great-arc interpolation of unit 3-vectors (opposite axes raise ValueError: no unique arc)."""
    d = np.clip(np.sum(n0 * n1, -1, keepdims=True), -1.0, 1.0)
    if np.any(d < -1.0 + 1e-12):
        raise ValueError("opposite rotation axes: the axis has no unique great arc; use shortest arc")
    om = np.arccos(d)
    so = np.sin(om)
    small = so < 1e-9
    so_safe = np.where(small, 1.0, so)
    a = a[..., None]
    w0 = np.where(small, 1.0 - a, np.sin((1.0 - a) * om) / so_safe)
    w1 = np.where(small, a, np.sin(a * om) / so_safe)
    v = w0 * n0 + w1 * n1
    return v / np.linalg.norm(v, axis=-1, keepdims=True)
