"""Rotations for keyframing (course section 5): Euler orders, axis-angle, quaternions, interpolation.

Conventions follow Blender so values can be written to F-curves unchanged:
- quaternions are ``(w, x, y, z)`` (``rotation_quaternion``), Hamilton product, active rotation;
- Euler angles are stored per axis ``(x, y, z)`` (``rotation_euler``); the order names the axis
  applied first: order ``'ABC'`` means ``R = R_C · R_B · R_A`` ('XYZ' is ``Rz·Ry·Rx``; the course's
  roll → pitch → yaw is 'ZXY' = ``Ry·Rx·Rz``);
- axis-angle is ``(angle, x, y, z)`` (``rotation_axis_angle``).
Every function takes arrays with any leading shape and is vectorised over it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from . import kinegraph
from .hermite_fit import fit_hermite, hermite_eval
from .rotation_timing import Timing

EULER_ORDERS: tuple[str, ...] = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
MODES: tuple[str, ...] = ("EULER", "AXIS_FIXED", "AXIS_THEN_ANGLE", "NLERP", "SLERP", "SQUAD")
_AXIS = {"X": 0, "Y": 1, "Z": 2}
_TWO_PI = 2.0 * math.pi

AlphaFn = Callable[[np.ndarray], np.ndarray]
QuatFn = Callable[[np.ndarray], np.ndarray]
ROTATION_MODES: tuple[str, ...] = ("QUATERNION",) + EULER_ORDERS + ("AXIS_ANGLE",)


# ---------------------------------------------------------------- validation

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


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions from ``q`` (as Blender normalizes before building a matrix); zero/NaN raise."""
    return _normalized(q, 4, "quaternion", "zero quaternion: it describes no rotation")


# ---------------------------------------------------------------- quaternion algebra

def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a·b`` (apply ``b`` first, then ``a``)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate, the inverse of a unit quaternion."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """4D dot product (cosine of half the angle between unit quaternions, up to sign)."""
    return np.sum(np.asarray(a, dtype=np.float64) * np.asarray(b, dtype=np.float64), axis=-1)


def quat_log(q: np.ndarray) -> np.ndarray:
    """Logarithm of unit quaternions as 3-vectors ``(θ/2)·n`` (q = exp(log q))."""
    q = np.asarray(q, dtype=np.float64)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    half = np.arctan2(s, q[..., 0])
    scale = np.where(s > 1e-12, half / np.where(s > 1e-12, s, 1.0), 1.0 / np.where(s > 1e-12, 1.0, q[..., 0]))
    return v * scale[..., None]


def quat_exp(v: np.ndarray) -> np.ndarray:
    """Unit quaternions ``exp(v)`` of 3-vectors ``v = (θ/2)·n``."""
    v = np.asarray(v, dtype=np.float64)
    h = np.linalg.norm(v, axis=-1)
    sinc = np.where(h > 1e-12, np.sin(h) / np.where(h > 1e-12, h, 1.0), 1.0 - h * h / 6.0)
    return np.concatenate([np.cos(h)[..., None], v * sinc[..., None]], axis=-1)


def quat_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle (radians) between orientations, ``4·atan2(|a-b|, |a+b|)`` with the sign of q ignored.

    ``2·atan2(|a-b|, |a+b|)`` is the 4D angle between the unit quaternions, half the rotation
    angle. Accurate down to float64 round-off, unlike ``acos`` of the dot product.
    """
    a = quat_normalize(a)
    b = quat_normalize(b)
    b = np.where((quat_dot(a, b) < 0.0)[..., None], -b, b)
    return 4.0 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))


def hemisphere_fix(q: np.ndarray) -> np.ndarray:
    """Flip signs along the first axis so each quaternion has dot ≥ 0 with its predecessor (shortest arcs)."""
    q = np.asarray(q, dtype=np.float64)
    if len(q) < 2:
        return q.copy()
    step = np.where(quat_dot(q[1:], q[:-1]) < 0.0, -1.0, 1.0)
    sign = np.concatenate([[1.0], np.cumprod(step)])
    return q * sign.reshape((-1,) + (1,) * (q.ndim - 1))


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """3×3 rotation matrices of (normalized) quaternions."""
    w, x, y, z = np.moveaxis(quat_normalize(q), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (w ≥ 0) of rotation matrices, Shepperd's method (stable for every angle)."""
    m = _finite(m, "rotation matrix")
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        raise ValueError(f"rotation matrix must have shape (..., 3, 3), got {m.shape}")
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack([
        np.stack([1 + tr, m21 - m12, m02 - m20, m10 - m01], -1),
        np.stack([m21 - m12, 1 + 2 * m00 - tr, m01 + m10, m02 + m20], -1),
        np.stack([m02 - m20, m01 + m10, 1 + 2 * m11 - tr, m12 + m21], -1),
        np.stack([m10 - m01, m02 + m20, m12 + m21, 1 + 2 * m22 - tr], -1),
    ], axis=-2)
    pick = np.argmax(np.stack([tr, m00, m11, m22], -1), axis=-1)
    q = np.take_along_axis(cand, pick[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where((q[..., :1] < 0.0), -q, q)


# ---------------------------------------------------------------- axis-angle (Rodrigues)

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


# ---------------------------------------------------------------- Euler angles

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


def _wrap_near(x: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``x + 2πk`` nearest to ``ref``, elementwise."""
    return x + _TWO_PI * np.round((ref - x) / _TWO_PI)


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


# ---------------------------------------------------------------- interpolation

def segment_parameter(key_times: np.ndarray, t: np.ndarray,
                      alpha: AlphaFn | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Segment index and kinegraph weight α(T) of times ``t`` (held at the end keys outside)."""
    k = check_key_times(key_times)
    t = _finite(t, "times")
    idx = np.clip(np.searchsorted(k, t, side="right") - 1, 0, len(k) - 2)
    big_t = np.clip((t - k[idx]) / (k[idx + 1] - k[idx]), 0.0, 1.0)
    if isinstance(alpha, Timing):
        a = alpha.at(big_t, k[idx + 1] - k[idx])
    else:
        a = big_t if alpha is None else np.asarray(alpha(big_t), dtype=np.float64)
    if a.shape != big_t.shape or not np.all(np.isfinite(a)):
        raise ValueError("kinegraph returned values of the wrong shape or NaN")
    return idx, a


def check_key_times(key_times: np.ndarray) -> np.ndarray:
    """Key times as float64, raising ValueError unless there are ≥ 2 strictly increasing finite times."""
    k = _finite(key_times, "key times")
    if k.ndim != 1 or len(k) < 2:
        raise ValueError("rotation interpolation needs at least two keys")
    if np.any(np.diff(k) <= 0.0):
        raise ValueError("key times must be strictly increasing")
    return k


def _broadcast_quats(a: np.ndarray, *quats: np.ndarray) -> tuple[np.ndarray, ...]:
    """Normalized quaternions and weights broadcast to one shape: (*quats, a)."""
    qs = [quat_normalize(q) for q in quats]
    a = np.asarray(a, dtype=np.float64)
    shape = np.broadcast_shapes(a.shape, *(q.shape[:-1] for q in qs))
    return (*(np.broadcast_to(q, shape + (4,)) for q in qs), np.broadcast_to(a, shape))


def _slerp_unit(q0: np.ndarray, q1: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Slerp of unit quaternions without input checks (the inner loop of squad and fitting)."""
    a = a[..., None]
    d = np.clip(np.sum(q0 * q1, axis=-1), -1.0, 1.0)[..., None]
    om = np.arccos(d)
    so = np.sin(om)
    small = so < 1e-9
    so_safe = np.where(small, 1.0, so)
    w0 = np.where(small, 1.0 - a, np.sin((1.0 - a) * om) / so_safe)
    w1 = np.where(small, a, np.sin(a * om) / so_safe)
    out = w0 * q0 + w1 * q1
    return out / np.sqrt(np.sum(out * out, axis=-1, keepdims=True))


def _arcs(q0: np.ndarray, q1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pair of unit quaternions: the 4D angle ω and 1/sin ω (0 where the arc is too short to divide)."""
    om = np.arccos(np.clip(np.sum(q0 * q1, axis=-1), -1.0, 1.0))
    so = np.sin(om)
    return om, np.where(so < 1e-9, 0.0, 1.0 / np.where(so < 1e-9, 1.0, so))


def _slerp_arcs(q0: np.ndarray, q1: np.ndarray, om: np.ndarray, inv: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``_slerp_unit`` with the arcs (``_arcs``) computed once per key pair instead of per sample."""
    a = a[..., None]
    om, inv = om[..., None], inv[..., None]
    small = inv == 0.0
    w0 = np.where(small, 1.0 - a, np.sin((1.0 - a) * om) * inv)
    w1 = np.where(small, a, np.sin(a * om) * inv)
    out = w0 * q0 + w1 * q1
    return out / np.sqrt(np.sum(out * out, axis=-1, keepdims=True))


def slerp(q0: np.ndarray, q1: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation along the great arc from ``q0`` to ``q1`` (no sign flip here)."""
    q0, q1, a = _broadcast_quats(a, q0, q1)
    return _slerp_unit(q0, q1, a)


def nlerp(q0: np.ndarray, q1: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Component-wise interpolation then normalization (what Blender's quaternion F-curves do)."""
    a = np.asarray(a, dtype=np.float64)[..., None]
    return quat_normalize((1.0 - a) * quat_normalize(q0) + a * quat_normalize(q1))


def squad_controls(key_times: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outgoing and incoming squad control quaternions per key, C1 in time for uneven key spacing.

    The angular velocity at key i is the time-weighted Catmull-Rom average of the two chords;
    the end keys use their single chord. For even spacing this is Shoemake's
    ``s_i = q_i·exp(-(log(q_i⁻¹q_{i+1}) + log(q_i⁻¹q_{i-1}))/4)``.
    """
    k = check_key_times(key_times)
    q = quat_normalize(q)
    dt = np.diff(k)
    nxt = quat_log(quat_mul(quat_conj(q[:-1]), q[1:]))      # chord i→i+1 in the frame of key i
    prv = quat_log(quat_mul(quat_conj(q[1:]), q[:-1]))      # chord i+1→i in the frame of key i+1
    vel = np.empty((len(q), 3))                             # log-velocity per frame at each key
    vel[0] = nxt[0] / dt[0]
    vel[-1] = -prv[-1] / dt[-1]
    vel[1:-1] = 0.5 * (nxt[1:] / dt[1:, None] - prv[:-1] / dt[:-1, None])
    s_out = quat_mul(q[:-1], quat_exp(0.5 * (vel[:-1] * dt[:, None] - nxt)))
    s_in = quat_mul(q[1:], quat_exp(0.5 * (-vel[1:] * dt[:, None] - prv)))
    return s_out, s_in


def squad(q0: np.ndarray, q1: np.ndarray, s0: np.ndarray, s1: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Shoemake's squad: ``slerp(slerp(q0,q1,a), slerp(s0,s1,a), 2a(1-a))``."""
    q0, q1, s0, s1, a = _broadcast_quats(a, q0, q1, s0, s1)
    return _squad_unit(q0, q1, s0, s1, a)


def _squad_unit(q0: np.ndarray, q1: np.ndarray, s0: np.ndarray, s1: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Squad of unit quaternions of one shape, without input checks."""
    return _slerp_unit(_slerp_unit(q0, q1, a), _slerp_unit(s0, s1, a), 2.0 * a * (1.0 - a))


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


def interpolator(mode: str, key_times: np.ndarray, keys: np.ndarray, alpha: AlphaFn | None = None,
                 order: str = "XYZ", shortest: bool = True, axis_tol: float = 1e-6) -> QuatFn:
    """The function t ↦ orientations of ``interpolate``, with the keys checked and prepared once."""
    if mode not in MODES:
        raise ValueError(f"unknown interpolation mode {mode!r}; expected one of {', '.join(MODES)}")
    k = check_key_times(key_times)
    keys = _finite(keys, "keys")
    if keys.ndim != 2 or len(keys) != len(k):
        raise ValueError(f"need one key per key time: {len(k)} times, keys of shape {keys.shape}")
    if mode == "EULER":
        track = euler_interpolator(k, keys, alpha, order, shortest)
        return lambda t: euler_to_quat(track(t), order)
    if mode in ("AXIS_FIXED", "AXIS_THEN_ANGLE"):
        track = axis_angle_interpolator(mode, k, keys, alpha, shortest, axis_tol)
        return lambda t: axis_angle_to_quat(track(t))
    _last(keys, 4, "quaternion keys")
    q = quat_normalize(keys)
    if shortest:
        q = hemisphere_fix(q)
    s_out, s_in = squad_controls(k, q) if mode == "SQUAD" else (None, None)
    arcs = _arcs(q[:-1], q[1:])
    ctrl = _arcs(s_out, s_in) if mode == "SQUAD" else None

    def quaternion(t: np.ndarray) -> np.ndarray:
        idx, a = segment_parameter(k, t, alpha)
        if mode == "NLERP":
            return nlerp(q[idx], q[idx + 1], a)
        path = _slerp_arcs(q[idx], q[idx + 1], arcs[0][idx], arcs[1][idx], a)
        if mode == "SLERP":
            return path
        inner = _slerp_arcs(s_out[idx], s_in[idx], ctrl[0][idx], ctrl[1][idx], a)
        return _slerp_unit(path, inner, 2.0 * a * (1.0 - a))
    return quaternion


def axis_angle_interpolator(mode: str, key_times: np.ndarray, keys: np.ndarray, alpha: AlphaFn | None = None,
                            shortest: bool = True, axis_tol: float = 1e-6) -> Callable[[np.ndarray], np.ndarray]:
    """The function t ↦ axis-angle channels (θ, unit axis) of AXIS_FIXED / AXIS_THEN_ANGLE, continuous in t.

    These are the channels an axis-angle target is fitted in directly (no conversion, no identity case).
    """
    if mode not in ("AXIS_FIXED", "AXIS_THEN_ANGLE"):
        raise ValueError(f"{mode} does not interpolate axis-angle keys")
    k = check_key_times(key_times)
    keys = _finite(keys, "keys")
    _last(keys, 4, "axis-angle keys")
    if len(keys) != len(k):
        raise ValueError(f"need one key per key time: {len(k)} times, {len(keys)} keys")
    if mode == "AXIS_FIXED":
        fixed = linear_keys(mode, keys, shortest=shortest, axis_tol=axis_tol)
        th_keys, ref = fixed[:, 0], fixed[0, 1:]
    else:
        aa = np.concatenate([keys[:, :1], _unit_axis(keys[:, 1:])], axis=1)
        aa = _shortest_axis_angle(aa) if shortest else aa
        th_keys = aa[:, 0]

    def channels(t: np.ndarray) -> np.ndarray:
        idx, a = segment_parameter(k, t, alpha)
        if mode == "AXIS_FIXED":
            axis = np.broadcast_to(ref, a.shape + (3,))
        else:
            axis = _slerp_vec(aa[idx, 1:], aa[idx + 1, 1:], a)
        th = th_keys[idx] + a * (th_keys[idx + 1] - th_keys[idx])
        return np.concatenate([th[..., None], axis], axis=-1)
    return channels


def interpolate(mode: str, key_times: np.ndarray, keys: np.ndarray, t: np.ndarray,
                alpha: AlphaFn | None = None, order: str = "XYZ", shortest: bool = True,
                axis_tol: float = 1e-6) -> np.ndarray:
    """Orientations (unit quaternions, sign-continuous) at times ``t`` interpolated through ``keys``.

    ``keys`` are in the mode's own representation: Euler ``(x, y, z)`` in ``order`` for EULER,
    axis-angle ``(θ, x, y, z)`` for AXIS_FIXED / AXIS_THEN_ANGLE, quaternions ``(w, x, y, z)`` for
    NLERP / SLERP / SQUAD. Each segment is timed by the kinegraph ``alpha`` (T ↦ α, linear if None).
    ``shortest`` turns each step the short way (Euler: continuity filter; axis-angle: angle step
    within ±π; quaternions: hemisphere fix). AXIS_FIXED needs every key on the same axis (up to
    sign, within ``axis_tol``); use AXIS_THEN_ANGLE otherwise.
    """
    return interpolator(mode, key_times, keys, alpha, order, shortest, axis_tol)(t)


def euler_interpolator(key_times: np.ndarray, keys: np.ndarray, alpha: AlphaFn | None = None,
                       order: str = "XYZ", shortest: bool = True) -> Callable[[np.ndarray], np.ndarray]:
    """The function t ↦ Euler angles of component-wise interpolation, keys checked and filtered once."""
    check_order(order)
    k = check_key_times(key_times)
    e = _finite(keys, "Euler keys")
    _last(e, 3, "Euler keys")
    if len(e) != len(k):
        raise ValueError(f"need one key per key time: {len(k)} times, {len(e)} keys")
    if shortest:
        e = euler_filter(e, order)

    def track(t: np.ndarray) -> np.ndarray:
        idx, a = segment_parameter(k, t, alpha)
        return e[idx] + a[..., None] * (e[idx + 1] - e[idx])
    return track


def interpolate_euler(key_times: np.ndarray, keys: np.ndarray, t: np.ndarray, alpha: AlphaFn | None = None,
                      order: str = "XYZ", shortest: bool = True) -> np.ndarray:
    """Euler angles interpolated component-wise (the Euler track itself, not orientations)."""
    return euler_interpolator(key_times, keys, alpha, order, shortest)(t)


# ---------------------------------------------------------------- speed and conversion helpers

def angular_speed(times: np.ndarray, quats: np.ndarray) -> np.ndarray:
    """Angular speed (radians per time unit) of a sampled orientation track, central differences."""
    t = _finite(times, "times")
    q = quat_normalize(quats)
    if t.ndim != 1 or len(t) < 2 or len(q) != len(t):
        raise ValueError("angular speed needs at least two samples with one time each")
    ang = quat_angle(q[:-1], q[1:]) / np.diff(t)
    out = np.empty(len(t))
    out[0] = ang[0]
    out[-1] = ang[-1]
    out[1:-1] = 0.5 * (ang[:-1] + ang[1:])
    return out


def to_mode(quats: np.ndarray, rotation_mode: str, reference: np.ndarray | None = None) -> np.ndarray:
    """Convert a sign-continuous orientation track (first axis = time) to a Blender rotation mode's channels.

    ``rotation_mode`` is 'QUATERNION', 'AXIS_ANGLE' or an Euler order; the result is continuous along
    the track (Euler-filtered, axis-angle filtered, hemisphere-fixed), starting next to ``reference``
    (channels of the same mode) if given.
    """
    q = quat_normalize(quats)
    if rotation_mode == "QUATERNION":
        if reference is not None and quat_dot(q[0], reference) < 0.0:
            q = -q
        return hemisphere_fix(q)
    if rotation_mode == "AXIS_ANGLE":
        aa = quat_to_axis_angle(q)
        if reference is not None:
            aa = np.concatenate([np.asarray(reference, dtype=np.float64)[None], aa])
            return axis_angle_filter(aa)[1:]
        return axis_angle_filter(aa)
    e = matrix_to_euler(quat_to_matrix(q), check_order(rotation_mode))
    if reference is not None:
        e = np.concatenate([np.asarray(reference, dtype=np.float64)[None], e])
        return euler_filter(e, rotation_mode)[1:]
    return euler_filter(e, rotation_mode)


def from_mode(channels: np.ndarray, rotation_mode: str) -> np.ndarray:
    """Unit quaternions of a Blender rotation mode's channels (as Blender builds the matrix from them)."""
    if rotation_mode == "QUATERNION":
        return quat_normalize(channels)
    if rotation_mode == "AXIS_ANGLE":
        return axis_angle_to_quat(channels)
    return euler_to_quat(channels, rotation_mode)


# ---------------------------------------------------------------- fitting native keys

# First guess of the orientation error per unit of channel error (quaternion: angle ≈ 2·|δq⊥|);
# fit_rotation then halves the channel tolerance until the measured orientation error holds.
_ERROR_GAIN = {"QUATERNION": 2.0, "AXIS_ANGLE": 1.5}
_SAFETY = 0.8


def equivalence_map(rotation_mode: str, stored: np.ndarray, target: np.ndarray,
                    tol: float = 1e-5) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """Per-channel ``(scale, offset)`` with ``target = scale·stored + offset`` that keeps every orientation.

    Applied to all keys of a motion (values and handles) it leaves the motion unchanged: a uniform
    quaternion scale (incl. −1), 2π turns and the twin (a+π, π−b, c+π) of Euler angles, a uniform
    axis scale with the angle's sign and 2π turns for axis-angle. None if no such map reaches ``target``.
    """
    s = _finite(stored, "stored channels")
    f = _finite(target, "target channels")
    m = channel_count(rotation_mode)
    if s.shape != (m,) or f.shape != (m,):
        raise ValueError(f"need {m} channels for {rotation_mode}")
    if rotation_mode == "QUATERNION":
        c = float(f @ s) / max(float(s @ s), 1e-300)
        if abs(c) > 1e-9 and np.max(np.abs(f - c * s)) <= tol * max(1.0, float(np.max(np.abs(f)))):
            return np.full(4, c), np.zeros(4)
        return None
    if rotation_mode == "AXIS_ANGLE":
        c = float(f[1:] @ s[1:]) / max(float(s[1:] @ s[1:]), 1e-300)
        if abs(c) < 1e-9 or np.max(np.abs(f[1:] - c * s[1:])) > tol * max(1.0, float(np.max(np.abs(f[1:])))):
            return None
        sign = math.copysign(1.0, c)
        turns = _TWO_PI * round((f[0] - sign * s[0]) / _TWO_PI)
        if abs(f[0] - sign * s[0] - turns) > tol:
            return None
        return np.array([sign, c, c, c]), np.array([turns, 0.0, 0.0, 0.0])
    j = _AXIS[check_order(rotation_mode)[1]]
    twin_scale = np.ones(3)
    twin_scale[j] = -1.0
    for scale, offset in ((np.ones(3), np.zeros(3)), (twin_scale, np.full(3, math.pi))):
        base = scale * s + offset
        turns = _TWO_PI * np.round((f - base) / _TWO_PI)
        if np.max(np.abs(f - base - turns)) <= tol:
            return scale, offset + turns
    return None


def check_rotation_mode(rotation_mode: str) -> str:
    """Return ``rotation_mode`` if Blender knows it, else raise ValueError."""
    if rotation_mode not in ROTATION_MODES:
        raise ValueError(f"unknown rotation mode {rotation_mode!r}; expected one of {', '.join(ROTATION_MODES)}")
    return rotation_mode


def channel_count(rotation_mode: str) -> int:
    """Number of F-curve channels of a rotation mode (3 for Euler, 4 otherwise)."""
    return 3 if check_rotation_mode(rotation_mode) in EULER_ORDERS else 4


def channel_tolerance(rotation_mode: str, bound: float) -> float:
    """First per-channel absolute error to try for an orientation bound of ``bound`` radians."""
    gain = _ERROR_GAIN.get(check_rotation_mode(rotation_mode), 1.0)
    return _SAFETY * bound / gain


def compatible_channels(q: np.ndarray, rotation_mode: str, reference: np.ndarray) -> np.ndarray:
    """Channels of orientations ``q`` (N, 4) in a rotation mode, each the equivalent nearest to ``reference`` (N, m)."""
    q = quat_normalize(q)
    ref = np.asarray(reference, dtype=np.float64)
    if rotation_mode == "QUATERNION":
        return np.where((quat_dot(q, ref) < 0.0)[..., None], -q, q)
    if rotation_mode == "AXIS_ANGLE":
        aa = quat_to_axis_angle(q)
        aa = np.where((np.sum(aa[..., 1:] * ref[..., 1:], -1) < 0.0)[..., None], -aa, aa)
        still = np.abs(np.sin(0.5 * aa[..., 0])) < 1e-9
        ref_axis = ref[..., 1:] / np.maximum(np.linalg.norm(ref[..., 1:], axis=-1, keepdims=True), 1e-300)
        aa[..., 1:] = np.where(still[..., None], ref_axis, aa[..., 1:])
        aa[..., 0] = _wrap_near(aa[..., 0], ref[..., 0])
        return aa
    return euler_compatible(matrix_to_euler(quat_to_matrix(q), rotation_mode), ref, rotation_mode)


@dataclass(frozen=True)
class ChannelKeys:
    """Key data for the channels of one rotation mode, and the orientation error it reaches.

    ``interpolation``/``easing`` (one per key, for the segment leaving it) are None for Bézier keys.
    """

    rotation_mode: str
    frames: np.ndarray
    values: np.ndarray
    slopes_in: np.ndarray
    slopes_out: np.ndarray
    max_error: float
    tolerance: float
    interpolation: Optional[tuple[str, ...]] = None
    easing: Optional[tuple[str, ...]] = None


_EASED = {"QUAD": "QUADRATIC", "SINE": "SINE"}


def evaluate_channel_keys(keys: ChannelKeys, t: np.ndarray) -> np.ndarray:
    """The channels the keys describe at times ``t`` (float64), as Blender plays them.

    BEZIER segments are the cubic Hermites of the slopes, CONSTANT holds the left key, LINEAR and
    the QUAD/SINE eases blend the two keys; constant outside the keys.
    """
    f = keys.frames
    t = np.clip(np.asarray(t, dtype=np.float64), f[0], f[-1])
    i = np.clip(np.searchsorted(f, t, side="right") - 1, 0, len(f) - 2)
    h = (f[i + 1] - f[i])[:, None]
    u = ((t - f[i])[:, None]) / h
    v0, v1 = keys.values[i], keys.values[i + 1]
    u2, u3 = u * u, u * u * u
    out = ((2 * u3 - 3 * u2 + 1) * v0 + (u3 - 2 * u2 + u) * h * keys.slopes_out[i]
           + (-2 * u3 + 3 * u2) * v1 + (u3 - u2) * h * keys.slopes_in[i + 1])
    if keys.interpolation is None:
        return out
    interp = np.asarray(keys.interpolation, dtype=object)[i]
    easing = np.asarray(keys.easing, dtype=object)[i]
    out = np.where((interp == "CONSTANT")[:, None], v0, out)
    out[t >= f[-1]] = keys.values[-1]
    out = np.where((interp == "LINEAR")[:, None], v0 + u * (v1 - v0), out)
    for mode, shape in _EASED.items():
        for ease in kinegraph.EASES:
            sel = (interp == mode) & (easing == ease)
            if np.any(sel):
                a = kinegraph.alpha(ease, u[sel, 0], shape=shape)[:, None]
                out[sel] = v0[sel] + a * (v1[sel] - v0[sel])
    return out


def _check_error(quat_fn: QuatFn, rotation_mode: str, tk: np.ndarray, vk: np.ndarray, sk: np.ndarray,
                 per_frame: float = 40.0) -> float:
    """Largest orientation error (radians) of one fitted Hermite against ``quat_fn``, float64.

    Sampled at ``per_frame`` points per frame, at least 40 per fitted interval.
    """
    n = max(40, int(math.ceil(per_frame * float(np.max(np.diff(tk))))))
    u = np.linspace(0.0, 1.0, n + 1)[:-1]
    t = np.concatenate([(tk[:-1, None] + np.diff(tk)[:, None] * u).ravel(), tk[-1:]])
    got = from_mode(hermite_eval(t, tk, vk, sk), rotation_mode)
    return float(np.max(quat_angle(got, quat_fn(t))))


def _gnomonic(g: Callable[[np.ndarray], np.ndarray], track: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """Quaternion channels rescaled onto the tangent plane at the interval's mid-key direction.

    Blender normalizes quaternion channels, so any positive multiple of q(t) is the same orientation.
    Dividing by q·m (m the unit midpoint of the end keys) maps great arcs to straight lines: nlerp
    becomes exactly (1-α)·q0 + α·q1 and slerp a line with a smooth speed, which cubic keys follow with
    far fewer knots. The end values stay the unit end keys (q0·m = q1·m).
    """
    mid = track[0] + track[-1]
    norm = float(np.linalg.norm(mid))
    if norm < 1e-6:
        return g
    mid = mid / norm
    if float(np.min(track @ mid)) < 0.25:                    # the path leaves the hemisphere around m
        return g
    scale = float(track[0] @ mid)
    return lambda t: (lambda q: q * (scale / (q @ mid))[..., None])(g(t))


MIN_KEY_SPACING = 0.02
"""Closest two written keys may be (frames): Blender merges keys less than 0.01 frame apart on update."""


def _slopes(g: Callable[[np.ndarray], np.ndarray], t0: float, t1: float) -> Callable[[np.ndarray], np.ndarray]:
    """Five-point derivative of ``g`` with a step of 0.01 frame, one-sided near the interval ends.

    The step is large enough for sources evaluated in float32 (Blender's F-curves) and small enough
    for smooth motion; the stencil never leaves [t0, t1], where ``g`` may only be C0 at the ends.
    """
    h = min(0.01, (t1 - t0) / 16.0)
    central = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / (12.0 * h)
    forward = np.array([-25.0, 48.0, -36.0, 16.0, -3.0]) / (12.0 * h)

    def df(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        lo, hi = t - 2 * h < t0, t + 2 * h > t1
        off = np.where(lo[:, None], np.arange(5) * h, np.where(hi[:, None], -np.arange(5) * h, (np.arange(5) - 2) * h))
        y = np.asarray(g((t[:, None] + off).ravel()), dtype=np.float64).reshape(len(t), 5, -1)
        w = np.where(lo[:, None], forward, np.where(hi[:, None], -forward, central))
        return np.einsum("nj,njm->nm", w, y)
    return df


def _fit_interval(g: Callable[[np.ndarray], np.ndarray], quat_fn: QuatFn, rotation_mode: str, t0: float, t1: float,
                  bound: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """Fewest-knot Hermite of ``g`` on one key interval whose orientation error stays within 95 % of ``bound``.

    The adaptive fitter bisects (dyadic knots); evenly spaced knots often need fewer, so those are
    tried too and the smaller passing fit wins. Raises ValueError when the bound needs keys closer
    than MIN_KEY_SPACING (e.g. Euler channels right at gimbal lock).
    """
    limit = 0.95 * bound                                   # margin for Blender's float32 evaluation
    tol = channel_tolerance(rotation_mode, bound)
    df = _slopes(g, t0, t1)
    too_close = (f"frames {t0:g}-{t1:g} need keys closer than {MIN_KEY_SPACING:g} frame in {rotation_mode} "
                 "(the motion passes too close to gimbal lock for this mode, or the bound is too tight)")
    most = min(2000, int((t1 - t0) / MIN_KEY_SPACING) + 1)
    for _ in range(10):
        try:
            tk, vk, sk = fit_hermite(g, t0, t1, tol, df=df, max_knots=most)
        except ValueError as exc:
            raise ValueError(f"{too_close}: {exc}") from exc
        err = _check_error(quat_fn, rotation_mode, tk, vk, sk)
        if err <= limit:
            break
        tol *= 0.5
    else:
        raise ValueError(f"cannot fit frames {t0:g}-{t1:g} within {math.degrees(bound):g}°")
    best = (tk, vk, sk, err)
    lo, hi = max(1, (len(tk) - 1) // 2), len(tk) - 2           # bisect the number of even intervals
    while lo <= hi:
        n = (lo + hi) // 2
        try:
            uk, uv, us = fit_hermite(g, t0, t1, tol, df=df, knots=np.linspace(t0, t1, n + 1), max_knots=most)
        except ValueError:
            uk = np.empty(0)
        u_err = _check_error(quat_fn, rotation_mode, uk, uv, us) if len(uk) == n + 1 else math.inf
        if u_err <= limit:
            best, hi = (uk, uv, us, u_err), n - 1
        else:
            lo = n + 1
    if np.min(np.diff(best[0])) < MIN_KEY_SPACING:
        raise ValueError(too_close)
    return (*best, tol)


UNIFORM_CAP = 400
"""Most even pieces tried per interval before the interval is left to the adaptive fit."""
ADAPTIVE_FROM = 12
"""Intervals that need more even pieces than this are fitted adaptively too, and the fewer keys win."""


def _reference(quat_fn: QuatFn, k: np.ndarray, rotation_mode: str, start: np.ndarray,
               per_frame: float) -> tuple[np.ndarray, np.ndarray]:
    """Dense continuous channel samples over all key intervals (keys included), starting next to ``start``."""
    counts = np.maximum(33, np.ceil(per_frame * np.diff(k)).astype(int) + 1)
    for _ in range(8):
        t = np.concatenate([k[:1]] + [np.linspace(a, b, c)[1:] for a, b, c in zip(k[:-1], k[1:], counts)])
        track = to_mode(quat_fn(t), rotation_mode, reference=start)
        if np.max(np.abs(np.diff(track, axis=0))) < 0.25:
            break
        counts = 2 * counts - 1
    return t, track


def _channel_function(quat_fn: QuatFn, k: np.ndarray, rotation_mode: str, tr: np.ndarray,
                      track: np.ndarray) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Channels of ``quat_fn`` at (t, interval), each the equivalent nearest the reference track.

    Axis-angle channels take the limit axis where the rotation passes the identity (axis undefined),
    from inside the interval, so a motion from the rest pose has continuous axis channels.
    """
    m = track.shape[1]
    length = np.diff(k)

    def plain(t: np.ndarray) -> np.ndarray:
        ref = np.stack([np.interp(t, tr, track[:, c]) for c in range(m)], axis=-1)
        return compatible_channels(quat_fn(t), rotation_mode, ref)

    def channels(t: np.ndarray, seg: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        ch = plain(t)
        if rotation_mode == "AXIS_ANGLE":
            still = np.abs(np.sin(0.5 * ch[:, 0])) < 1e-7
            if np.any(still):
                s = seg[still]
                step = 1e-4 * length[s]
                near = np.where(t[still] + step <= k[s + 1], t[still] + step, t[still] - step)
                ch[still, 1:] = plain(near)[:, 1:]
        return ch
    return channels


def _gnomonic_all(g: Callable[[np.ndarray, np.ndarray], np.ndarray], k: np.ndarray, tr: np.ndarray,
                  track: np.ndarray) -> tuple[Callable[[np.ndarray, np.ndarray], np.ndarray], np.ndarray]:
    """``_gnomonic`` for every interval at once, and which intervals span wide arcs (> 100°)."""
    at = np.searchsorted(tr, k)
    q0, q1 = track[at[:-1]], track[at[1:]]
    mid = q0 + q1
    norm = np.linalg.norm(mid, axis=-1)
    mid = mid / np.maximum(norm, 1e-300)[:, None]
    seg = np.clip(np.searchsorted(k, tr, side="right") - 1, 0, len(k) - 2)
    lowest = np.minimum.reduceat(np.einsum("ij,ij->i", track, mid[seg]), at[:-1])
    ok = (norm >= 1e-6) & (lowest >= 0.25)
    scale = np.einsum("ij,ij->i", q0, mid)

    def projected(t: np.ndarray, s: np.ndarray) -> np.ndarray:
        q = g(t, s)
        factor = np.where(ok[s], scale[s] / np.einsum("ij,ij->i", q, mid[s]), 1.0)
        return q * factor[:, None]
    return projected, quat_angle(q0, q1) > math.radians(100.0)


def _fit_adaptive(g: Callable[[np.ndarray], np.ndarray], quat_fn: QuatFn, rotation_mode: str, t0: float, t1: float,
                  bound: float, track: Optional[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """One interval fitted on its own (adaptive and even knots; quaternions also projected, fewer keys win)."""
    if track is None or rotation_mode != "QUATERNION":
        return _fit_interval(g, quat_fn, rotation_mode, t0, t1, bound)
    fit = _fit_interval(_gnomonic(g, track), quat_fn, rotation_mode, t0, t1, bound)
    if len(fit[0]) > 2 and float(quat_angle(track[0], track[-1])) > math.radians(100.0):
        plain = _fit_interval(g, quat_fn, rotation_mode, t0, t1, bound)
        if len(plain[0]) < len(fit[0]):
            fit = plain
    return fit


def _uniform(g: Callable[[np.ndarray, np.ndarray], np.ndarray], quat_fn: QuatFn, rotation_mode: str, k: np.ndarray,
             limit: float, projected: bool, tr: np.ndarray, track: np.ndarray):
    """Even-piece fits of every interval in one vectorised batch (quaternions: projected, wide arcs both ways)."""
    from .rotation_fit import batches, fit_uniform

    cap = np.clip(np.floor(np.diff(k) / MIN_KEY_SPACING).astype(int), 1, UNIFORM_CAP)
    batch = batches(quat_fn, rotation_mode, k, from_mode)
    if not projected:
        return fit_uniform(g, batch, limit, cap)
    gn, wide = _gnomonic_all(g, k, tr, track)
    fit = fit_uniform(gn, batch, limit, cap)
    again = np.flatnonzero(wide & (fit.pieces != 1))
    if len(again):
        plain = fit_uniform(g, batch, limit, cap, only=again)
        for i in again:
            if plain.pieces[i] and (not fit.pieces[i] or plain.pieces[i] < fit.pieces[i]):
                fit.pieces[i], fit.errors[i] = plain.pieces[i], plain.errors[i]
                fit.knots[i], fit.values[i], fit.slopes[i] = plain.knots[i], plain.values[i], plain.slopes[i]
    return fit


def fit_rotation(quat_fn: QuatFn, key_times: np.ndarray, rotation_mode: str, bound: float = math.radians(0.05),
                 channel_fn: Optional[Callable[[np.ndarray], np.ndarray]] = None,
                 start: Optional[np.ndarray] = None, per_frame: float = 8.0, method: str = "UNIFORM") -> ChannelKeys:
    """As few Bézier keys in ``rotation_mode`` as keep the orientation within ``bound`` radians of ``quat_fn``.

    Each interval between ``key_times`` is fitted on its own (C1 inside, the slope may break at the
    keys, where slerp and friends only are C0); the channels are made continuous (Euler filter,
    hemisphere, axis flips), starting next to ``start``. ``channel_fn`` gives the channels directly
    (e.g. the Euler track of component-wise interpolation) instead of converting ``quat_fn``. The
    orientation error is checked in float64 at 40 samples per frame (at least 40 per interval).
    ``method`` UNIFORM fits even pieces on all intervals in one vectorised batch (rotation_fit) and
    leaves only intervals needing more than ADAPTIVE_FROM pieces to the adaptive fit too; ADAPTIVE
    fits every interval adaptively (slower, kept as the reference and the fallback).
    """
    k = check_key_times(key_times)
    m = channel_count(rotation_mode)
    if not (math.isfinite(bound) and bound > 0.0):
        raise ValueError(f"error bound must be positive, got {bound}")
    if method not in ("UNIFORM", "ADAPTIVE"):
        raise ValueError(f"unknown fit method {method!r}; expected UNIFORM or ADAPTIVE")
    prev = None if start is None else _finite(start, "start channels").reshape(m)
    if prev is None:
        q0 = quat_normalize(quat_fn(k[:1]))
        prev = (to_mode(q0, rotation_mode) if channel_fn is None else np.asarray(channel_fn(k[:1]), float))[0]
    tr = track = None
    if channel_fn is None:
        tr, track = _reference(quat_fn, k, rotation_mode, prev, per_frame)
        g2 = _channel_function(quat_fn, k, rotation_mode, tr, track)
    else:
        g2 = lambda t, seg: channel_fn(t)  # noqa: E731
    uniform = None
    if method == "UNIFORM":
        uniform = _uniform(g2, quat_fn, rotation_mode, k, 0.95 * bound,
                           channel_fn is None and rotation_mode == "QUATERNION", tr, track)
    frames, values, s_in, s_out = [], [], [], []
    worst, tol_used = 0.0, channel_tolerance(rotation_mode, bound)
    for i, (t0, t1) in enumerate(zip(k[:-1], k[1:])):
        pieces = 0 if uniform is None else int(uniform.pieces[i])
        fit = None
        if pieces:
            fit = (uniform.knots[i], uniform.values[i], uniform.slopes[i], float(uniform.errors[i]), tol_used)
        if not pieces or pieces > ADAPTIVE_FROM:
            g = lambda t, i=i: g2(t, np.full(len(np.atleast_1d(t)), i))  # noqa: E731
            part = None if track is None else track[np.searchsorted(tr, t0):np.searchsorted(tr, t1) + 1]
            try:
                adaptive = _fit_adaptive(g, quat_fn, rotation_mode, t0, t1, bound, part)
            except ValueError:
                if fit is None:
                    raise
            else:
                if fit is None or len(adaptive[0]) < len(fit[0]):
                    fit = adaptive
        tk, vk, sk, err, tol = fit
        worst, tol_used = max(worst, err), min(tol_used, tol)
        if frames:
            frames.extend(tk[1:]); values.extend(vk[1:]); s_in.extend(sk[1:]); s_out.extend(sk[1:])
        else:
            frames.extend(tk); values.extend(vk); s_in.extend(sk); s_out.extend(sk)
        s_out[-len(tk)] = sk[0]
    return ChannelKeys(rotation_mode, np.array(frames), np.array(values), np.array(s_in), np.array(s_out),
                       worst, tol_used)


LINEAR_MODES = {"EULER": None, "AXIS_FIXED": "AXIS_ANGLE", "NLERP": "QUATERNION"}
"""Modes whose channels are the keys blended by α: in these target modes they need no fitting."""


def linear_keys(mode: str, keys: np.ndarray, order: str = "XYZ", shortest: bool = True,
                axis_tol: float = 1e-6) -> np.ndarray:
    """Key channels whose component-wise blend by α(T) is exactly the interpolation ``mode``.

    EULER: the Euler angles (filtered), in ``order``; AXIS_FIXED: (signed angle, shared axis);
    NLERP: the (hemisphere-fixed) unit quaternions, which Blender normalizes after blending.
    """
    if mode not in LINEAR_MODES:
        raise ValueError(f"{mode} is not a component-wise blend of its keys")
    keys = _finite(keys, "keys")
    if mode == "EULER":
        _last(keys, 3, "Euler keys")
        return euler_filter(keys, check_order(order)) if shortest else keys.copy()
    _last(keys, 4, "keys")
    if mode == "NLERP":
        q = quat_normalize(keys)
        return hemisphere_fix(q) if shortest else q
    aa = np.concatenate([keys[:, :1], _unit_axis(keys[:, 1:])], axis=1)
    if shortest:
        aa = _shortest_axis_angle(aa)
    ref = aa[0, 1:]
    if np.any(np.linalg.norm(np.cross(aa[:, 1:], ref), axis=-1) > axis_tol):
        raise ValueError("AXIS_FIXED needs all keys on one rotation axis; use AXIS_THEN_ANGLE")
    return np.concatenate([(aa[:, 0] * np.sign(aa[:, 1:] @ ref))[:, None], np.broadcast_to(ref, (len(aa), 3))], 1)


def _sample_times(frames: np.ndarray, per_frame: float = 40.0) -> np.ndarray:
    """Error-check times: ``per_frame`` per frame, at least 40 per interval, the keys included."""
    parts = [frames[:1]]
    for a, b in zip(frames[:-1], frames[1:]):
        n = max(40, int(math.ceil(per_frame * (b - a))))
        parts.append(np.linspace(a, b, n + 1)[1:])
    return np.concatenate(parts)


def native_error(keys: ChannelKeys, quat_fn: QuatFn, key_times: np.ndarray) -> float:
    """Largest orientation error (radians, float64) of keys against ``quat_fn`` at 40 points per frame.

    Times within 1e-6 frame of a CONSTANT step inside a key interval (a jump) are left out: there the
    two sides differ by the whole step, and which one a sample takes is float round-off.
    """
    t = _sample_times(np.asarray(key_times, dtype=np.float64))
    if keys.interpolation is not None:
        steps = keys.frames[:-1][np.asarray(keys.interpolation[:-1]) == "CONSTANT"]
        inserted = steps[~np.isin(steps, key_times)]
        if len(inserted):
            near = np.abs(t[:, None] - inserted[None, :]).min(axis=1) < 1e-6
            t = t[~near]
    got = from_mode(evaluate_channel_keys(keys, t), keys.rotation_mode)
    return float(np.max(quat_angle(got, quat_fn(t))))


def native_keys(key_times: np.ndarray, channels: np.ndarray, rotation_mode: str, kind: str = "LINEAR", *,
                shape: str = "QUADRATIC", m: float = 0.0, n: float = 0.0, timing: Optional[Timing] = None,
                quat_fn: Optional[QuatFn] = None, bound: float = math.radians(0.05)) -> ChannelKeys:
    """Keys whose every interval blends the key channels by the kinegraph, in Blender's native form.

    LINEAR, QUAD and SINE eases become Blender's own interpolation/easing; HOLD and JUMP CONSTANT
    keys (JUMP with one more key per interval at the jump); cubic and spline kinegraphs and ease
    durations Bézier segments (kinegraph.plan_keys): exact up to float32. SKETCHED is α fitted by
    plan_keys; its α tolerance is halved until the orientation error against ``quat_fn`` stays within
    95 % of ``bound``. With ``quat_fn`` the reached error is measured (``native_error``).
    Raises ValueError when inserted keys would lie closer than MIN_KEY_SPACING (Blender merges them).
    """
    k = check_key_times(key_times)
    ch = _finite(channels, "key channels")
    if ch.shape != (len(k), channel_count(rotation_mode)):
        raise ValueError(f"need {len(k)} keys of {channel_count(rotation_mode)} channels for {rotation_mode}")
    timing = (timing or Timing(kind, shape, m, n)).check(np.diff(k))
    if timing.kind == "SKETCHED" and quat_fn is None:
        raise ValueError("a SKETCHED timing needs quat_fn to bound the orientation error")
    tol = kinegraph.DEFAULT_TOL
    for _ in range(12):
        plans = [kinegraph.plan_keys(k, ch[:, c], np.ones(len(k) - 1, dtype=bool), timing.kind, tol=tol,
                                     **timing.options()) for c in range(ch.shape[1])]
        frames = plans[0].frames
        if np.min(np.diff(frames)) < MIN_KEY_SPACING:
            raise ValueError(f"{timing.kind.lower()} timing puts keys closer than {MIN_KEY_SPACING:g} frame "
                             "(Blender would merge them): move the jump or ease durations away from the keys")
        out = ChannelKeys(rotation_mode, frames, np.stack([p.values for p in plans], 1),
                          np.stack([p.slopes_in for p in plans], 1), np.stack([p.slopes_out for p in plans], 1),
                          0.0, tol, tuple(plans[0].interpolation), tuple(plans[0].easing))
        if quat_fn is None:
            return out
        err = native_error(out, quat_fn, k)
        out = ChannelKeys(out.rotation_mode, out.frames, out.values, out.slopes_in, out.slopes_out, err, tol,
                          out.interpolation, out.easing)
        if timing.kind != "SKETCHED" or err <= 0.95 * bound:
            return out
        tol *= 0.5
    raise ValueError(f"cannot fit the sketched timing within {math.degrees(bound):g}°")


def stepped_channels(quat_fn: QuatFn, key_times: np.ndarray, rotation_mode: str, start: np.ndarray) -> np.ndarray:
    """Key orientations of ``quat_fn`` as continuous channels of a rotation mode, the first next to ``start``.

    For HOLD and JUMP timings, whose motion is the keys themselves held: any interpolation mode gives
    the same CONSTANT keys.
    """
    k = check_key_times(key_times)
    return to_mode(quat_fn(k), check_rotation_mode(rotation_mode), reference=_finite(start, "start channels"))
