"""Quaternion algebra and interpolation: products, log/exp, angles, matrices, nlerp, slerp, squad.

Quaternions are ``(w, x, y, z)`` as Blender's ``rotation_quaternion``, Hamilton product, active rotation;
every function is vectorised over leading axes.
"""
from __future__ import annotations

import numpy as np

from .checks import _finite, _normalized, check_key_times


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions from ``q`` (as Blender normalizes before building a matrix); zero/NaN raise."""
    return _normalized(q, 4, "quaternion", "zero quaternion: it describes no rotation")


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
