"""Fewest Bézier keys of a rotation mode that keep the orientation within a bound (``fit_rotation``).

Intervals are fitted in one vectorised batch of even pieces (rotation_fit) and, where that needs many
pieces or fails, adaptively one by one (hermite_fit); the fewer keys win.
"""
from __future__ import annotations

import math
from typing import Callable, Optional

import numpy as np

from ..common.hermite_fit import fit_hermite, hermite_eval
from .quaternion import quat_angle, quat_normalize
from .checks import QuatFn, _finite, check_key_times
from .keys import MIN_KEY_SPACING, ChannelKeys
from .modes import channel_count, check_rotation_mode, compatible_channels, from_mode, to_mode

# First guess of the orientation error per unit of channel error (quaternion: angle ≈ 2·|δq⊥|);
# fit_rotation then halves the channel tolerance until the measured orientation error holds.
_ERROR_GAIN = {"QUATERNION": 2.0, "AXIS_ANGLE": 1.5}
_SAFETY = 0.8


def channel_tolerance(rotation_mode: str, bound: float) -> float:
    """First per-channel absolute error to try for an orientation bound of ``bound`` radians."""
    gain = _ERROR_GAIN.get(check_rotation_mode(rotation_mode), 1.0)
    return _SAFETY * bound / gain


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
    from .fit import batches, fit_uniform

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
