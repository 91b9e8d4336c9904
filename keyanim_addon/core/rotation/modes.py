"""Blender rotation modes (QUATERNION, AXIS_ANGLE, the Euler orders): channels to and from orientations."""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from .axis_angle import axis_angle_filter, axis_angle_to_quat, quat_to_axis_angle
from .euler import euler_compatible, euler_filter, euler_to_quat, matrix_to_euler
from .quaternion import hemisphere_fix, quat_dot, quat_normalize, quat_to_matrix
from .checks import _AXIS, _TWO_PI, EULER_ORDERS, _finite, _wrap_near, check_order

ROTATION_MODES: tuple[str, ...] = ("QUATERNION",) + EULER_ORDERS + ("AXIS_ANGLE",)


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
