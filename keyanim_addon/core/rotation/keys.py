"""Native keys of rotation channels: the key data, how Blender plays it, kinegraph-timed keys and their error."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..kinegraph import graphs as kinegraph
from .quaternion import quat_angle
from .checks import QuatFn, _finite, check_key_times
from .modes import channel_count, check_rotation_mode, from_mode, to_mode
from .timing import Timing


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


MIN_KEY_SPACING = 0.02
"""Closest two written keys may be (frames): Blender merges keys less than 0.01 frame apart on update."""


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
