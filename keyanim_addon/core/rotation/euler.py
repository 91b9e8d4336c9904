"""Euler angles ``(x, y, z)`` in Blender's six orders: conversions, equivalents, continuity, gimbal lock.

Order ``'ABC'`` names the axis applied first: ``R = R_C · R_B · R_A``.
"""
from __future__ import annotations

import math

import numpy as np

from .quaternion import quat_mul, quat_to_matrix
from .checks import _AXIS, _TWO_PI, _finite, _last, _wrap_near, check_order


def _axis_quat(axis: int, angle: np.ndarray) -> np.ndarray:
    """Quaternions of rotations by ``angle`` about a coordinate axis."""
    h = 0.5 * angle
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(h)
    q[..., 1 + axis] = np.sin(h)
    return q


def euler_to_quat(euler: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """Quaternions of Euler angles ``(x, y, z)`` in a Blender order (continuous in the angles)."""
    e = _finite(euler, "Euler angles")
    _last(e, 3, "Euler angles")
    i, j, k = (_AXIS[c] for c in check_order(order))
    return quat_mul(_axis_quat(k, e[..., k]), quat_mul(_axis_quat(j, e[..., j]), _axis_quat(i, e[..., i])))


def _axis_matrix(axis: int, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about a coordinate axis (right-handed, counter-clockwise)."""
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros(angle.shape + (3, 3))
    a, b = [(1, 2), (2, 0), (0, 1)][axis]
    m[..., axis, axis] = 1.0
    m[..., a, a] = c
    m[..., b, b] = c
    m[..., a, b] = -s
    m[..., b, a] = s
    return m


def euler_to_matrix(euler: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """Rotation matrices ``R_C·R_B·R_A`` of Euler angles ``(x, y, z)`` in order ``'ABC'``."""
    e = _finite(euler, "Euler angles")
    _last(e, 3, "Euler angles")
    i, j, k = (_AXIS[c] for c in check_order(order))
    return _axis_matrix(k, e[..., k]) @ _axis_matrix(j, e[..., j]) @ _axis_matrix(i, e[..., i])


def matrix_to_euler(m: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """Principal Euler angles (middle angle in [-π/2, π/2]) of rotation matrices; at gimbal lock the last is 0."""
    m = _finite(m, "rotation matrix")
    i, j, k = (_AXIS[c] for c in check_order(order))
    s = 1.0 if (j - i) % 3 == 1 else -1.0
    cb = np.hypot(m[..., i, i], m[..., j, i])
    e = np.zeros(m.shape[:-2] + (3,))
    e[..., j] = np.arctan2(-s * m[..., k, i], cb)
    lock = cb < 1e-9
    e[..., i] = np.where(lock, np.arctan2(-s * m[..., j, k], m[..., j, j]), np.arctan2(s * m[..., k, j], m[..., k, k]))
    e[..., k] = np.where(lock, 0.0, np.arctan2(s * m[..., j, i], m[..., i, i]))
    return e


def quat_to_euler(q: np.ndarray, order: str = "XYZ", reference: np.ndarray | None = None) -> np.ndarray:
    """Euler angles of quaternions; with ``reference`` each result is the equivalent nearest to it."""
    e = matrix_to_euler(quat_to_matrix(q), order)
    return e if reference is None else euler_compatible(e, reference, order)


def euler_equivalent(euler: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """The other Euler triple of the same rotation: ``(a+π, π-b, c+π)`` in order-of-application terms."""
    e = np.array(euler, dtype=np.float64)
    i, j, k = (_AXIS[c] for c in check_order(order))
    out = e.copy()
    out[..., i] = e[..., i] + math.pi
    out[..., j] = math.pi - e[..., j]
    out[..., k] = e[..., k] + math.pi
    return out


def euler_compatible(euler: np.ndarray, reference: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """For each triple, the equivalent Euler triple (same rotation) nearest to ``reference`` (vectorised)."""
    e = _finite(euler, "Euler angles")
    ref = np.broadcast_to(_finite(reference, "reference Euler angles"), e.shape)
    a = _wrap_near(e, ref)
    b = _wrap_near(euler_equivalent(e, order), ref)
    da = np.sum((a - ref) ** 2, axis=-1, keepdims=True)
    db = np.sum((b - ref) ** 2, axis=-1, keepdims=True)
    return np.where(db < da, b, a)


def euler_filter(euler: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """Euler continuity filter: make each triple (first axis = time) compatible with the filtered previous one.

    Sequential by nature (each choice depends on the last), so the loop runs on Python floats.
    """
    e = _finite(euler, "Euler angles")
    _last(e, 3, "Euler angles")
    i, j, k = (_AXIS[c] for c in check_order(order))
    pi, tau = math.pi, _TWO_PI
    rows = e.tolist()
    prev = rows[0]
    for n in range(1, len(rows)):
        cur = rows[n]
        alt = [0.0, 0.0, 0.0]
        alt[i], alt[j], alt[k] = cur[i] + pi, pi - cur[j], cur[k] + pi
        best, best_d = cur, math.inf
        for cand in (cur, alt):
            w = [c + tau * round((p - c) / tau) for c, p in zip(cand, prev)]
            d = sum((a - b) ** 2 for a, b in zip(w, prev))
            if d < best_d:
                best, best_d = w, d
        rows[n] = prev = best
    return np.array(rows, dtype=np.float64).reshape(e.shape)


def gimbal_closeness(euler: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """Angle (radians) between the middle Euler angle and ±90° (0 = gimbal lock: first and last axes aligned)."""
    e = _finite(euler, "Euler angles")
    j = _AXIS[check_order(order)[1]]
    return np.arccos(np.clip(np.abs(np.sin(e[..., j])), 0.0, 1.0))


def near_gimbal_lock(times: np.ndarray, euler: np.ndarray, order: str,
                     margin: float) -> list[tuple[float, float, float]]:
    """Time ranges (start, end, closest approach in degrees) where an Euler track is within ``margin`` rad of lock."""
    t = _finite(times, "times")
    close = gimbal_closeness(euler, order)
    if close.shape != t.shape:
        raise ValueError("need one Euler triple per time")
    edges = np.flatnonzero(np.diff(np.concatenate([[0], (close < margin).astype(int), [0]])))
    return [(float(t[a]), float(t[b - 1]), math.degrees(float(close[a:b].min())))
            for a, b in zip(edges[::2], edges[1::2])]
