"""Kinegraphs: weights α(T) over normalized time between two keys, and their exact native key forms.

Public API (stable; other features build on it):

- ``alpha(kind, T, *, shape="QUADRATIC", m=0.0, n=0.0, jump_at=0.5, samples=None,
  ease_in_frames=0.0, ease_out_frames=0.0, length=1.0) -> ndarray``: α at each T in [0, 1].
- ``dalpha(...)`` (same arguments): the derivative dα/dT.
- ``auto_slopes(frames, values, tension=0.0) -> ndarray``: slope (value per frame) at each key along
  the line from the previous to the next key, ``(1 - tension)·(v[i+1] - v[i-1]) / (f[i+1] - f[i-1])``;
  one-sided at the first and last key. ``values`` may be (N,) or (N, m).
- ``ease_duration_profile(frames, n_in, n_out, length, *, derivative=False) -> ndarray``: α at
  ``frames`` (offsets in frames from the segment start, 0..length) for a motion that accelerates
  uniformly over ``n_in`` frames, moves at constant speed and decelerates over ``n_out`` frames, with
  continuous velocity; ``derivative=True`` gives dα/dframe.
- ``hermite(T, m, n)``: the spline kinegraph ``aT³ + bT² + cT``, a = m+n-2, b = -2m-n+3, c = m.
- ``native_form(kind, ...) -> NativeForm``: the kinegraph as Blender keys in (T, α) space: knots,
  α and dα/dT at each knot, and per piece the interpolation/easing mode that reproduces it exactly
  (SKETCHED: fitted within ``tol`` in α).
- ``plan_keys(frames, values, segments, kind, ...) -> KeyPlan``: the new keys of one F-curve whose
  selected segments take the kinegraph (value space), ready for ``keys.hermite_keys``.

Kinds: HOLD, LINEAR, EASE_IN, EASE_OUT, EASE_IN_OUT, SPLINE, JUMP, SKETCHED.
Shapes (for the eases): QUADRATIC (course's corrected formula = Blender's QUAD easing), SINE
(= Blender's SINE easing), CUBIC (single cubics: in T³, out 1-(1-T)³, in+out 3T²-2T³, written as
Bézier keys), DURATION (ease-in/ease-out durations in frames, ``ease_duration_profile``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

KINDS = ("HOLD", "LINEAR", "EASE_IN", "EASE_OUT", "EASE_IN_OUT", "SPLINE", "JUMP", "SKETCHED")
SHAPES = ("QUADRATIC", "SINE", "CUBIC", "DURATION")
EASES = ("EASE_IN", "EASE_OUT", "EASE_IN_OUT")
DEFAULT_TOL = 1e-4

# (m, n) of the CUBIC eases as spline kinegraphs.
_CUBIC_SLOPES = {"EASE_IN": (0.0, 3.0), "EASE_OUT": (3.0, 0.0), "EASE_IN_OUT": (0.0, 0.0)}


def _check_kind(kind: str, shape: str) -> None:
    """Raise ValueError for an unknown kind or shape."""
    if kind not in KINDS:
        raise ValueError(f"unknown kinegraph kind {kind!r}; expected one of {', '.join(KINDS)}")
    if shape not in SHAPES:
        raise ValueError(f"unknown ease shape {shape!r}; expected one of {', '.join(SHAPES)}")


def _finite(name: str, x: float) -> float:
    """`x` as float, or ValueError if it is NaN or infinite."""
    x = float(x)
    if not np.isfinite(x):
        raise ValueError(f"{name} must be finite, got {x}")
    return x


def _times(T: np.ndarray) -> np.ndarray:
    """T as a float array clipped to [0, 1], rejecting NaN."""
    T = np.asarray(T, dtype=np.float64)
    if np.isnan(T).any():
        raise ValueError("normalized time T contains NaN")
    return np.clip(T, 0.0, 1.0)


def hermite(T: np.ndarray, m: float, n: float) -> np.ndarray:
    """Spline kinegraph α = aT³ + bT² + cT with start slope m and end slope n (course §2)."""
    a, b, c = m + n - 2.0, -2.0 * m - n + 3.0, m
    return ((a * T + b) * T + c) * T


def dhermite(T: np.ndarray, m: float, n: float) -> np.ndarray:
    """dα/dT of the spline kinegraph."""
    a, b, c = m + n - 2.0, -2.0 * m - n + 3.0, m
    return (3.0 * a * T + 2.0 * b) * T + c


def hermite_values(t: np.ndarray, t0: np.ndarray, t1: np.ndarray, v0: np.ndarray, v1: np.ndarray,
                   s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
    """Cubic Hermite in value space on [t0, t1] with end values v0, v1 and slopes s0, s1 (per frame)."""
    h = t1 - t0
    u = (t - t0) / h
    u2, u3 = u * u, u * u * u
    return ((2 * u3 - 3 * u2 + 1) * v0 + (u3 - 2 * u2 + u) * h * s0
            + (-2 * u3 + 3 * u2) * v1 + (u3 - u2) * h * s1)


def pchip_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Fritsch-Carlson monotone slopes (the PCHIP rule): C1, no overshoot between samples."""
    h = np.diff(x)
    delta = np.diff(y) / h
    d = np.zeros_like(y)
    if len(x) == 2:
        return np.full_like(y, delta[0])
    w1 = 2 * h[1:] + h[:-1]
    w2 = h[1:] + 2 * h[:-1]
    same = (delta[:-1] * delta[1:]) > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        hm = (w1 + w2) / (w1 / delta[:-1] + w2 / delta[1:])
    d[1:-1] = np.where(same, hm, 0.0)
    d[0] = _pchip_end(h[0], h[1], delta[0], delta[1])
    d[-1] = _pchip_end(h[-1], h[-2], delta[-1], delta[-2])
    return d


def _pchip_end(h0: float, h1: float, m0: float, m1: float) -> float:
    """One-sided three-point end slope of PCHIP, shape preserving."""
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    if np.sign(d) != np.sign(m0):
        return 0.0
    if np.sign(m0) != np.sign(m1) and abs(d) > abs(3 * m0):
        return 3 * m0
    return d


def _sketch(samples: Optional[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated (T_samples, alpha_samples, PCHIP slopes) of a sketched kinegraph."""
    if samples is None:
        raise ValueError("a SKETCHED kinegraph needs samples=(T_samples, alpha_samples)")
    ts, al = (np.asarray(s, dtype=np.float64).ravel() for s in samples)
    if ts.shape != al.shape or len(ts) < 2:
        raise ValueError("sketch samples need at least 2 (T, alpha) pairs of equal length")
    if not (np.isfinite(ts).all() and np.isfinite(al).all()):
        raise ValueError("sketch samples must be finite")
    if np.any(np.diff(ts) <= 0):
        raise ValueError("sketch sample times must be strictly increasing")
    if ts[0] < 0 or ts[-1] > 1:
        raise ValueError("sketch sample times must lie in [0, 1]")
    return ts, al, pchip_slopes(ts, al)


def _sketch_eval(T: np.ndarray, ts: np.ndarray, al: np.ndarray, d: np.ndarray, deriv: bool) -> np.ndarray:
    """PCHIP through the sketch samples, constant outside their range."""
    Tc = np.clip(T, ts[0], ts[-1])
    i = np.clip(np.searchsorted(ts, Tc, side="right") - 1, 0, len(ts) - 2)
    h = ts[i + 1] - ts[i]
    u = (Tc - ts[i]) / h
    if deriv:
        du = ((6 * u * u - 6 * u) * al[i] + (3 * u * u - 4 * u + 1) * h * d[i]
              + (-6 * u * u + 6 * u) * al[i + 1] + (3 * u * u - 2 * u) * h * d[i + 1]) / h
        return np.where((T < ts[0]) | (T > ts[-1]), 0.0, du)
    return hermite_values(Tc, ts[i], ts[i + 1], al[i], al[i + 1], d[i], d[i + 1])


def _durations(kind: str, ease_in_frames: float, ease_out_frames: float, length: float) -> tuple[float, float, float]:
    """(n_in, n_out, length) actually used by a DURATION ease of `kind`, validated."""
    n_in = _finite("ease_in_frames", ease_in_frames) if kind in ("EASE_IN", "EASE_IN_OUT") else 0.0
    n_out = _finite("ease_out_frames", ease_out_frames) if kind in ("EASE_OUT", "EASE_IN_OUT") else 0.0
    length = _finite("length", length)
    _check_durations(n_in, n_out, length)
    return n_in, n_out, length


def _check_durations(n_in: float, n_out: float, length) -> None:
    """ValueError unless 0 <= n_in, n_out and n_in + n_out <= length > 0 (length may be an array)."""
    length = np.asarray(length, dtype=np.float64)
    if not np.all(np.isfinite(length)) or not np.all(length > 0):
        raise ValueError(f"segment length must be positive and finite, got {length.min():g}")
    if n_in < 0 or n_out < 0:
        raise ValueError(f"ease durations must not be negative (in {n_in:g}, out {n_out:g} frames)")
    if n_in + n_out > length.min() * (1 + 1e-12):
        raise ValueError(f"ease durations ({n_in:g} + {n_out:g} frames) are longer than the "
                         f"segment ({length.min():g} frames)")


def ease_duration_profile(frames: np.ndarray, n_in: float, n_out: float, length, *,
                          derivative: bool = False) -> np.ndarray:
    """α (or dα/dframe) of accelerate-cruise-decelerate over `length` frames with continuous velocity.

    `length` may be an array broadcasting against `frames` (one segment length per row).
    """
    n_in, n_out = _finite("n_in", n_in), _finite("n_out", n_out)
    length = np.asarray(length, dtype=np.float64)
    _check_durations(n_in, n_out, length)
    f = np.clip(np.asarray(frames, dtype=np.float64), 0.0, length)
    v = 1.0 / (length - 0.5 * (n_in + n_out))
    f_out = length - n_out
    if derivative:
        up = v * f / n_in if n_in > 0 else v + 0 * f
        down = v * (length - f) / n_out if n_out > 0 else v + 0 * f
        return np.where(f < n_in, up, np.where(f > f_out, down, v + 0 * f))
    a_in = 0.5 * v * n_in
    up = 0.5 * v * f * f / n_in if n_in > 0 else 0 * f
    down = 1.0 - 0.5 * v * (length - f) ** 2 / n_out if n_out > 0 else 1 + 0 * f
    cruise = a_in + v * (f - n_in)
    return np.where(f < n_in, up, np.where(f > f_out, down, cruise))


def _eval(kind: str, T: np.ndarray, deriv: bool, shape: str, m: float, n: float, jump_at: float,
          samples, ease_in_frames: float, ease_out_frames: float, length: float) -> np.ndarray:
    """Shared body of alpha and dalpha."""
    _check_kind(kind, shape)
    T = _times(T)
    zero = np.zeros_like(T)
    if kind == "HOLD":
        return zero if deriv else np.where(T >= 1.0, 1.0, 0.0)
    if kind == "JUMP":
        j = _jump(jump_at)
        return zero if deriv else np.where(T >= j, 1.0, 0.0)
    if kind == "LINEAR":
        return zero + 1.0 if deriv else T.copy()
    if kind == "SPLINE":
        m, n = _finite("slope m", m), _finite("slope n", n)
        return dhermite(T, m, n) if deriv else hermite(T, m, n)
    if kind == "SKETCHED":
        return _sketch_eval(T, *_sketch(samples), deriv)
    if shape == "CUBIC":
        mm, nn = _CUBIC_SLOPES[kind]
        return dhermite(T, mm, nn) if deriv else hermite(T, mm, nn)
    if shape == "DURATION":
        n_in, n_out, L = _durations(kind, ease_in_frames, ease_out_frames, length)
        return L * ease_duration_profile(T * L, n_in, n_out, L, derivative=True) if deriv else \
            ease_duration_profile(T * L, n_in, n_out, L)
    if shape == "QUADRATIC":
        if kind == "EASE_IN":
            return 2 * T if deriv else T * T
        if kind == "EASE_OUT":
            return 2 - 2 * T if deriv else 2 * T - T * T
        lo = T <= 0.5
        if deriv:
            return np.where(lo, 4 * T, 4 - 4 * T)
        return np.where(lo, 2 * T * T, -1 + 4 * T - 2 * T * T)
    h = 0.5 * np.pi
    if kind == "EASE_IN":
        return h * np.sin(h * T) if deriv else 1 - np.cos(h * T)
    if kind == "EASE_OUT":
        return h * np.cos(h * T) if deriv else np.sin(h * T)
    return 0.5 * np.pi * np.sin(np.pi * T) if deriv else 0.5 * (1 - np.cos(np.pi * T))


def _jump(jump_at: float) -> float:
    """Validated jump position, strictly inside (0, 1)."""
    j = _finite("jump_at", jump_at)
    if not 0.0 < j < 1.0:
        raise ValueError(f"jump_at must lie strictly between 0 and 1 (use HOLD for a jump at the end), got {j}")
    return j


def alpha(kind: str, T: np.ndarray, *, shape: str = "QUADRATIC", m: float = 0.0, n: float = 0.0,
          jump_at: float = 0.5, samples=None, ease_in_frames: float = 0.0, ease_out_frames: float = 0.0,
          length: float = 1.0) -> np.ndarray:
    """Kinegraph weight α(T) for T in [0, 1] (T is clipped to that range)."""
    return _eval(kind, T, False, shape, m, n, jump_at, samples, ease_in_frames, ease_out_frames, length)


def dalpha(kind: str, T: np.ndarray, *, shape: str = "QUADRATIC", m: float = 0.0, n: float = 0.0,
           jump_at: float = 0.5, samples=None, ease_in_frames: float = 0.0, ease_out_frames: float = 0.0,
           length: float = 1.0) -> np.ndarray:
    """Derivative dα/dT of the kinegraph (0 on the plateaus of HOLD and JUMP)."""
    return _eval(kind, T, True, shape, m, n, jump_at, samples, ease_in_frames, ease_out_frames, length)


def auto_slopes(frames: np.ndarray, values: np.ndarray, tension: float = 0.0) -> np.ndarray:
    """Slope at each key along the chord from the previous to the next key, scaled by (1 - tension)."""
    f = np.asarray(frames, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    tension = _finite("tension", tension)
    if f.ndim != 1 or len(f) < 2:
        raise ValueError("auto slopes need at least 2 keys")
    if v.shape[0] != len(f):
        raise ValueError("frames and values must have the same number of keys")
    if not (np.isfinite(f).all() and np.isfinite(v).all()):
        raise ValueError("key frames and values must be finite")
    if np.any(np.diff(f) <= 0):
        raise ValueError("key frames must be strictly increasing")
    fb = f.reshape((-1,) + (1,) * (v.ndim - 1))
    s = np.empty_like(v)
    s[1:-1] = (v[2:] - v[:-2]) / (fb[2:] - fb[:-2])
    s[0] = (v[1] - v[0]) / (fb[1] - fb[0])
    s[-1] = (v[-1] - v[-2]) / (fb[-1] - fb[-2])
    return (1.0 - tension) * s


@dataclass(frozen=True)
class NativeForm:
    """A kinegraph as keys in (T, α) space; piece i runs from knot i to knot i+1."""

    T: np.ndarray
    alpha: np.ndarray
    slope_in: np.ndarray
    slope_out: np.ndarray
    interpolation: tuple[str, ...]
    easing: tuple[str, ...]


def native_form(kind: str, *, shape: str = "QUADRATIC", m: float = 0.0, n: float = 0.0, jump_at: float = 0.5,
                samples=None, ease_in_frames: float = 0.0, ease_out_frames: float = 0.0, length: float = 1.0,
                tol: float = DEFAULT_TOL) -> NativeForm:
    """Knots, α, dα/dT and Blender interpolation/easing per piece that reproduce the kinegraph."""
    _check_kind(kind, shape)
    one = np.array([0.0, 1.0])
    if kind in ("HOLD", "LINEAR") or (kind in EASES and shape in ("QUADRATIC", "SINE")):
        if kind == "HOLD":
            interp, ease = "CONSTANT", "AUTO"
        elif kind == "LINEAR":
            interp, ease = "LINEAR", "AUTO"
        else:
            interp, ease = ("QUAD" if shape == "QUADRATIC" else "SINE"), kind
        return NativeForm(one, one.copy(), np.zeros(2), np.zeros(2), (interp,), (ease,))
    if kind == "JUMP":
        j = _jump(jump_at)
        return NativeForm(np.array([0.0, j, 1.0]), np.array([0.0, 1.0, 1.0]), np.zeros(3), np.zeros(3),
                          ("CONSTANT", "CONSTANT"), ("AUTO", "AUTO"))
    kw = dict(shape=shape, m=m, n=n, samples=samples, ease_in_frames=ease_in_frames,
              ease_out_frames=ease_out_frames, length=length)
    if kind == "SKETCHED":
        from ..common.hermite_fit import fit_hermite
        ts = _sketch(samples)[0]
        tk, al, sl = fit_hermite(lambda t: alpha(kind, t, **kw), 0.0, 1.0, tol, df=lambda t: dalpha(kind, t, **kw),
                                 initial=ts)
        return NativeForm(tk, al, sl, sl.copy(), ("BEZIER",) * (len(tk) - 1), ("AUTO",) * (len(tk) - 1))
    if kind in EASES and shape == "DURATION":
        n_in, n_out, L = _durations(kind, ease_in_frames, ease_out_frames, length)
        tk = np.array([0.0, n_in / L, 1.0 - n_out / L, 1.0])
        tk = tk[np.concatenate([[True], np.diff(tk) > 1e-9])]  # drop empty phases
        tk[-1] = 1.0
    else:
        tk = one
    al = alpha(kind, tk, **kw)
    sl = dalpha(kind, tk, **kw)
    return NativeForm(tk, al, sl, sl.copy(), ("BEZIER",) * (len(tk) - 1), ("AUTO",) * (len(tk) - 1))


@dataclass(frozen=True)
class KeyPlan:
    """New keys of one F-curve (value space): pass to keys.hermite_keys, keep originals where not `changed`."""

    frames: np.ndarray
    values: np.ndarray
    slopes_in: np.ndarray
    slopes_out: np.ndarray
    source: np.ndarray
    changed_in: np.ndarray
    changed_out: np.ndarray
    mode: np.ndarray  # per key, index into interpolations/easings of the segment the key starts
    interpolations: tuple[str, ...]
    easings: tuple[str, ...]

    @property
    def interpolation(self) -> list[str]:
        """Blender interpolation of the segment each key starts."""
        return list(np.array(self.interpolations, dtype=object)[self.mode])

    @property
    def easing(self) -> list[str]:
        """Blender easing of the segment each key starts."""
        return list(np.array(self.easings, dtype=object)[self.mode])


def _segment_forms(kind: str, L: np.ndarray, **kw) -> tuple[np.ndarray, ...]:
    """Per-segment knots T, α, dα/dT in and out (S, K), a keep mask (S, K) and the K-1 piece modes."""
    S = len(L)
    if kind in EASES and kw["shape"] == "DURATION":
        n_in = _finite("ease_in_frames", kw["ease_in_frames"]) if kind in ("EASE_IN", "EASE_IN_OUT") else 0.0
        n_out = _finite("ease_out_frames", kw["ease_out_frames"]) if kind in ("EASE_OUT", "EASE_IN_OUT") else 0.0
        _check_durations(n_in, n_out, L)
        Lc = L[:, None]
        tk = np.concatenate([np.zeros((S, 1)), n_in / Lc, 1.0 - n_out / Lc, np.ones((S, 1))], axis=1)
        al = ease_duration_profile(tk * Lc, n_in, n_out, Lc)
        sl = Lc * ease_duration_profile(tk * Lc, n_in, n_out, Lc, derivative=True)
        keep = np.concatenate([np.ones((S, 1), dtype=bool), np.diff(tk, axis=1) > 1e-9], axis=1)
        keep[:, -1] = True
        keep[:, -2] &= tk[:, -1] - tk[:, -2] > 1e-9  # an empty last phase: drop its start, keep T = 1
        return tk, al, sl, sl, keep, ("BEZIER",) * 3, ("AUTO",) * 3
    form = native_form(kind, **kw)
    rep = lambda a: np.broadcast_to(a, (S, len(form.T)))  # noqa: E731
    keep = np.ones((S, len(form.T)), dtype=bool)
    return rep(form.T), rep(form.alpha), rep(form.slope_in), rep(form.slope_out), keep, form.interpolation, form.easing


def _curve_starts(starts: Optional[Sequence[int]], n: int) -> np.ndarray:
    """Validated first-key indices of the F-curves in a concatenated key array ([0] for one F-curve)."""
    if starts is None:
        return np.zeros(1, dtype=np.intp)
    first = np.asarray(starts, dtype=np.intp).ravel()
    if len(first) == 0 or first[0] != 0 or np.any(np.diff(first) <= 0) or first[-1] >= max(n, 1):
        raise ValueError("starts must begin at 0 and increase strictly inside the keys")
    return first


def _auto_slopes_curves(f: np.ndarray, v: np.ndarray, tension: float, first: np.ndarray) -> np.ndarray:
    """auto_slopes of each F-curve of a concatenated key array (one-sided at every F-curve's ends)."""
    last = np.append(first[1:], len(f)) - 1
    s = np.empty_like(v)
    s[1:-1] = (v[2:] - v[:-2]) / (f[2:] - f[:-2])
    s[first] = (v[first + 1] - v[first]) / (f[first + 1] - f[first])
    s[last] = (v[last] - v[last - 1]) / (f[last] - f[last - 1])
    return (1.0 - tension) * s


def plan_keys(frames: Sequence[float], values: Sequence[float], segments: Sequence[bool], kind: str, *,
              shape: str = "QUADRATIC", slopes: str = "EXPLICIT", m: float = 0.0, n: float = 0.0,
              tension: float = 0.0, jump_at: float = 0.5, samples=None, ease_in_frames: float = 0.0,
              ease_out_frames: float = 0.0, tol: float = DEFAULT_TOL,
              starts: Optional[Sequence[int]] = None) -> KeyPlan:
    """Keys of an F-curve whose segments flagged in `segments` (N-1 bools) follow the kinegraph.

    `source[k]` is the original key index of new key k (-1 for inserted keys); `changed_in`/`changed_out`
    say whether the handle arriving at/leaving key k (and for out also its interpolation) is new.
    SPLINE with slopes='AUTO' uses `auto_slopes` over all keys of the F-curve (value space).
    `starts` plans many F-curves in one call (no per-curve Python loop): the indices where each F-curve's
    keys begin in the concatenated `frames`/`values` (first 0); segments between F-curves must be False,
    and AUTO slopes are one-sided at each F-curve's ends, as for each F-curve alone.
    """
    f = np.asarray(frames, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    seg = np.asarray(segments, dtype=bool)
    _check_kind(kind, shape)
    if slopes not in ("EXPLICIT", "AUTO"):
        raise ValueError(f"unknown slope control {slopes!r}; expected EXPLICIT or AUTO")
    if f.ndim != 1 or len(f) == 0:
        raise ValueError("the F-curve has no keys")
    first = _curve_starts(starts, len(f))
    if len(f) < 2 or np.any(np.diff(np.append(first, len(f))) < 2):
        raise ValueError("a kinegraph needs at least 2 keys (one segment)")
    if v.shape != f.shape or seg.shape != (len(f) - 1,):
        raise ValueError("frames, values (N) and segments (N-1) do not match")
    if not (np.isfinite(f).all() and np.isfinite(v).all()):
        raise ValueError("key frames and values must be finite")
    within = np.ones(len(f) - 1, dtype=bool)
    within[first[1:] - 1] = False
    if np.any(np.diff(f)[within] <= 0):
        raise ValueError("key frames must be strictly increasing")
    if seg[~within].any():
        raise ValueError("a segment cannot join two F-curves")
    if not seg.any():
        raise ValueError("no key segment selected (select at least 2 neighbouring keys)")
    tension = _finite("tension", tension)
    N = len(f)
    idx = np.flatnonzero(seg)
    L, dv = np.diff(f)[idx], np.diff(v)[idx]
    scale = (dv / L)[:, None]
    tk, al, sl_in, sl_out, keep, interp, ease = _segment_forms(
        kind, L, shape=shape, m=m, n=n, jump_at=jump_at, samples=samples, ease_in_frames=ease_in_frames,
        ease_out_frames=ease_out_frames, tol=tol)
    K = tk.shape[1]
    s_out_k = np.zeros(N)
    s_in_k = np.zeros(N)
    if kind == "SPLINE" and slopes == "AUTO":
        s_auto = auto_slopes(f, v, tension) if len(first) == 1 else _auto_slopes_curves(f, v, tension, first)
        s_out_k[idx], s_in_k[idx + 1] = s_auto[idx], s_auto[idx + 1]
    else:
        s_out_k[idx] = sl_out[:, 0] * scale[:, 0]
        s_in_k[idx + 1] = sl_in[:, -1] * scale[:, 0]
    mode_k = np.zeros(N, dtype=np.intp)  # 0: BEZIER/AUTO (unchanged segments), 1 + i: piece i of the form
    mode_k[idx] = 1
    ch_in = np.concatenate([[False], seg])
    ch_out = np.concatenate([seg, [False]])
    # inner knots of every selected segment, flattened where kept
    inner = keep[:, 1:-1]
    rows = np.nonzero(inner)
    j = rows[1] + 1
    seg_of = idx[rows[0]]
    order_key = np.concatenate([np.arange(N, dtype=np.float64), seg_of + tk[:, 1:-1][inner]])
    order = np.argsort(order_key, kind="stable")
    cat = lambda a, b: np.concatenate([a, b])[order]  # noqa: E731
    in_f = f[seg_of] + L[rows[0]] * tk[:, 1:-1][inner]
    in_v = v[seg_of] + dv[rows[0]] * al[:, 1:-1][inner]
    sc = scale[rows[0], 0]
    n_inner = len(j)
    return KeyPlan(
        frames=cat(f, in_f), values=cat(v, in_v),
        slopes_in=cat(s_in_k, sl_in[:, 1:-1][inner] * sc), slopes_out=cat(s_out_k, sl_out[:, 1:-1][inner] * sc),
        source=cat(np.arange(N), np.full(n_inner, -1)),
        changed_in=cat(ch_in, np.ones(n_inner, dtype=bool)), changed_out=cat(ch_out, np.ones(n_inner, dtype=bool)),
        mode=cat(mode_k, 1 + j), interpolations=("BEZIER",) + tuple(interp), easings=("AUTO",) + tuple(ease),
    )
