"""Rotation interpolation through keys (EULER, AXIS_FIXED, AXIS_THEN_ANGLE, NLERP, SLERP, SQUAD) timed by kinegraphs."""
from __future__ import annotations

from typing import Callable

import numpy as np

from .axis_angle import _shortest_axis_angle, _slerp_vec, _unit_axis, axis_angle_to_quat
from .euler import euler_filter, euler_to_quat
from .quaternion import _arcs, _slerp_arcs, _slerp_unit, hemisphere_fix, nlerp, quat_normalize, squad_controls
from .checks import AlphaFn, QuatFn, _finite, _last, check_key_times, check_order
from .timing import Timing

MODES: tuple[str, ...] = ("EULER", "AXIS_FIXED", "AXIS_THEN_ANGLE", "NLERP", "SLERP", "SQUAD")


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
