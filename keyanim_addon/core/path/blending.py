"""Parametric blending of keyed values in R^m (course section 3), each also as per-segment Hermite data.

Single blends take two end values X, Y (and controls) and an array of parameters t in [0, 1].
Keyed paths take key frames (n+1,) and key values (n+1, m) and return `Segments`: value and slope
(per frame) at both ends of every segment, which is exactly what a cubic Bézier key pair holds when
its handles sit at 1/3 and 2/3 of the interval. `BlenderChannel` evaluates Blender's own Bézier
F-curve keys (handles anywhere) so that the path a user keyed can be measured exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Optional, Sequence

import numpy as np

HERMITE_MATRIX = np.array([[2.0, -2.0, 1.0, 1.0], [-3.0, 3.0, -2.0, -1.0], [0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
BEZIER_MATRIX = np.array([[-1.0, 3.0, -3.0, 1.0], [3.0, -6.0, 3.0, 0.0], [-3.0, 3.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
BSPLINE_MATRIX = np.array([[-1.0, 3.0, -3.0, 1.0], [3.0, -6.0, 3.0, 0.0], [-3.0, 0.0, 3.0, 0.0], [1.0, 4.0, 1.0, 0.0]]) / 6.0
CATMULL_ROM_ALPHA = {"UNIFORM": 0.0, "CENTRIPETAL": 0.5, "CHORDAL": 1.0}


def _t(t: Sequence[float] | float) -> np.ndarray:
    """Parameters as a float64 column (k, 1), checked finite."""
    arr = np.atleast_1d(np.asarray(t, dtype=np.float64))
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ValueError("t must be a finite scalar or 1-D array")
    return arr[:, None]


def _v(*values: Sequence[float]) -> list[np.ndarray]:
    """End and control values as float64 rows (m,), checked finite and of equal size."""
    rows = [np.atleast_1d(np.asarray(v, dtype=np.float64)) for v in values]
    if any(r.ndim != 1 for r in rows) or len({r.shape for r in rows}) != 1:
        raise ValueError("values must be vectors of the same size")
    if not all(np.all(np.isfinite(r)) for r in rows):
        raise ValueError("values must be finite (no NaN or inf)")
    return rows


def power_basis(t: Sequence[float] | float) -> np.ndarray:
    """Rows [t³, t², t, 1] for each t: the left factor of every matrix form."""
    c = _t(t)
    return np.hstack([c**3, c**2, c, np.ones_like(c)])


def linear(x: Sequence[float], y: Sequence[float], t: Sequence[float] | float) -> np.ndarray:
    """p(t) = (1-t)X + tY, shape (k, m)."""
    x, y = _v(x, y)
    c = _t(t)
    return (1.0 - c) * x + c * y


def sine_ease(t: Sequence[float] | float) -> np.ndarray:
    """The sinusoidal ease parameter (1 - cos πt)/2: zero slope at both keys (Blender's SINE EASE_IN_OUT)."""
    return (1.0 - np.cos(np.pi * _t(t)[:, 0])) / 2.0


def sinusoidal(x: Sequence[float], y: Sequence[float], t: Sequence[float] | float) -> np.ndarray:
    """Linear blend with the eased parameter (1 - cos πt)/2."""
    return linear(x, y, sine_ease(t))


def quadratic(x: Sequence[float], c: Sequence[float], y: Sequence[float], t: Sequence[float] | float) -> np.ndarray:
    """p(t) = (1-t)²X + 2t(1-t)C + t²Y."""
    x, c, y = _v(x, c, y)
    s = _t(t)
    return (1 - s) ** 2 * x + 2 * s * (1 - s) * c + s**2 * y


def cubic(x: Sequence[float], c: Sequence[float], d: Sequence[float], y: Sequence[float],
          t: Sequence[float] | float) -> np.ndarray:
    """p(t) = (1-t)³X + 3t(1-t)²C + 3t²(1-t)D + t³Y (cubic Bézier blending)."""
    x, c, d, y = _v(x, c, d, y)
    s = _t(t)
    return (1 - s) ** 3 * x + 3 * s * (1 - s) ** 2 * c + 3 * s**2 * (1 - s) * d + s**3 * y


def hermite(x: Sequence[float], y: Sequence[float], s: Sequence[float], r: Sequence[float],
            t: Sequence[float] | float) -> np.ndarray:
    """The course's matrix form [t³ t² t 1]·M_H·[X Y S R]ᵀ (S, R: tangents per unit t)."""
    geometry = np.stack(_v(x, y, s, r))
    return power_basis(t) @ HERMITE_MATRIX @ geometry


def parabolic(p0: Sequence[float], p1: Sequence[float], p2: Sequence[float], p3: Sequence[float],
              t: Sequence[float] | float) -> np.ndarray:
    """Overhauser's parabolic blending between P1 and P2 with uniform knots: (1-t)·q012 + t·q123."""
    p0, p1, p2, p3 = _v(p0, p1, p2, p3)
    s = _t(t)
    # Parabola through P0, P1, P2 at parameters -1, 0, 1 and through P1, P2, P3 at 0, 1, 2, read at s.
    q1 = p1 + s * (p2 - p0) / 2 + s**2 * (p0 - 2 * p1 + p2) / 2
    q2 = p1 + s * (-3 * p1 + 4 * p2 - p3) / 2 + s**2 * (p1 - 2 * p2 + p3) / 2
    return (1 - s) * q1 + s * q2


def bezier(points: Sequence[Sequence[float]], t: Sequence[float] | float) -> np.ndarray:
    """Bézier curve of any degree with control polygon `points` (n+1, m), by de Casteljau."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or len(pts) < 2 or not np.all(np.isfinite(pts)):
        raise ValueError("a Bézier curve needs at least two finite control points (n+1, m)")
    s = _t(t)[:, :, None]
    work = np.broadcast_to(pts, (len(s),) + pts.shape).copy()
    for _ in range(len(pts) - 1):
        work = (1 - s) * work[:, :-1] + s * work[:, 1:]
    return work[:, 0]


def bezier_derivative(points: Sequence[Sequence[float]], t: Sequence[float] | float) -> np.ndarray:
    """dB/dt of the Bézier curve: n times the Bézier of the control differences."""
    pts = np.asarray(points, dtype=np.float64)
    return (len(pts) - 1) * bezier(np.diff(pts, axis=0), t)


def bspline(p0: Sequence[float], p1: Sequence[float], p2: Sequence[float], p3: Sequence[float],
            t: Sequence[float] | float) -> np.ndarray:
    """One uniform cubic B-spline segment [t³ t² t 1]·M_B·[P0..P3]ᵀ."""
    return power_basis(t) @ BSPLINE_MATRIX @ np.stack(_v(p0, p1, p2, p3))


@dataclass(frozen=True)
class Segments:
    """A piecewise curve in time: per segment i over [frames[i], frames[i+1]] its end values and slopes.

    Slopes are d(value)/d(frame). easing "BEZIER" means the cubic Hermite of that data (written exactly
    as Bézier keys); "SINE" means p0 + (p1 - p0)·(1 - cos πt)/2 (Blender's SINE, EASE_IN_OUT, exact).
    """

    frames: np.ndarray
    p0: np.ndarray
    p1: np.ndarray
    v0: np.ndarray
    v1: np.ndarray
    easing: str = "BEZIER"

    @property
    def dimension(self) -> int:
        return self.p0.shape[1]

    def locate(self, frames: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Segment index, local parameter in [0, 1] and segment length for each frame (clamped to the range)."""
        f = np.clip(np.asarray(frames, dtype=np.float64), self.frames[0], self.frames[-1])
        idx = np.clip(np.searchsorted(self.frames, f, side="right") - 1, 0, len(self.frames) - 2)
        h = self.frames[idx + 1] - self.frames[idx]
        return idx, (f - self.frames[idx]) / h, h

    @cached_property
    def _columns(self) -> np.ndarray:
        """p0, p1, v0, v1 as (4, m, n): a frame's segment data is one gather, and each dimension a long row
        (a (k,) weight broadcast over (k, m) rows runs numpy's inner loop m elements at a time)."""
        return np.ascontiguousarray(np.stack([self.p0.T, self.p1.T, self.v0.T, self.v1.T]))

    def evaluate(self, frames: Sequence[float]) -> np.ndarray:
        """Values (k, m) at the given frames."""
        idx, t, h = self.locate(frames)
        p0, p1, v0, v1 = np.take(self._columns, idx, axis=2)
        if self.easing == "SINE":
            return (p0 + (p1 - p0) * ((1 - np.cos(np.pi * t)) / 2)).T
        t2, t3 = t * t, t * t * t
        return ((2 * t3 - 3 * t2 + 1) * p0 + (-2 * t3 + 3 * t2) * p1
                + ((t3 - 2 * t2 + t) * h) * v0 + ((t3 - t2) * h) * v1).T

    def derivative(self, frames: Sequence[float]) -> np.ndarray:
        """d(value)/d(frame), (k, m), exact."""
        idx, t, h = self.locate(frames)
        p0, p1, v0, v1 = np.take(self._columns, idx, axis=2)
        if self.easing == "SINE":
            return ((p1 - p0) * (np.pi * np.sin(np.pi * t) / (2 * h))).T
        t2 = t * t
        return (((6 * t2 - 6 * t) / h) * (p0 - p1) + (3 * t2 - 4 * t + 1) * v0 + (3 * t2 - 2 * t) * v1).T


def _keys(frames: Sequence[float], values: Sequence[Sequence[float]], minimum: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Key frames (n+1,) and values (n+1, m), checked: finite, strictly increasing, enough keys."""
    f = np.asarray(frames, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 1:
        v = v[:, None]
    if f.ndim != 1 or v.ndim != 2 or len(f) != len(v):
        raise ValueError("frames (n,) and values (n, m) must have the same number of keys")
    if len(f) < minimum:
        raise ValueError(f"at least {minimum} keys are needed, got {len(f)}")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(v))):
        raise ValueError("key frames and values must be finite (no NaN or inf)")
    if np.any(np.diff(f) <= 0):
        raise ValueError("key frames must be strictly increasing (coincident keys)")
    return f, v


def _from_key_slopes(f: np.ndarray, v: np.ndarray, slope_out: np.ndarray, slope_in: np.ndarray) -> Segments:
    """Segments through the keys with the slope leaving key i (slope_out[i]) and arriving at key i+1."""
    return Segments(f, v[:-1].copy(), v[1:].copy(), slope_out, slope_in)


def linear_segments(frames: Sequence[float], values: Sequence[Sequence[float]]) -> Segments:
    """Straight lines between consecutive keys at constant speed per segment."""
    f, v = _keys(frames, values)
    slope = np.diff(v, axis=0) / np.diff(f)[:, None]
    return _from_key_slopes(f, v, slope, slope)


def sine_segments(frames: Sequence[float], values: Sequence[Sequence[float]]) -> Segments:
    """Straight lines between keys with the sinusoidal ease (stops at every key)."""
    f, v = _keys(frames, values)
    zero = np.zeros((len(f) - 1, v.shape[1]))
    return Segments(f, v[:-1].copy(), v[1:].copy(), zero, zero.copy(), easing="SINE")


def quadratic_segments(frames: Sequence[float], values: Sequence[Sequence[float]]) -> Segments:
    """Quadratic blending with controls from the keys: keys 0, 2, 4 ... are passed, keys 1, 3 ... are C.

    A segment runs from the frame of key 2i to that of key 2i+2; the control key's frame is not used.
    """
    f, v = _keys(frames, values, minimum=3)
    if len(f) % 2 != 1:
        raise ValueError("QUADRATIC needs an odd number of keys: passed, control, passed, ...")
    x, c, y = v[0:-1:2], v[1::2], v[2::2]
    knots = f[::2]
    h = np.diff(knots)[:, None]
    return Segments(knots, x.copy(), y.copy(), 2 * (c - x) / h, 2 * (y - c) / h)


def cubic_segments(frames: Sequence[float], values: Sequence[Sequence[float]]) -> Segments:
    """Cubic blending with controls from the keys: keys 0, 3, 6 ... are passed, the two keys between are C, D."""
    f, v = _keys(frames, values, minimum=4)
    if len(f) % 3 != 1:
        raise ValueError("CUBIC needs 3n+1 keys: passed, C, D, passed, ...")
    x, c, d, y = v[0:-1:3], v[1::3], v[2::3], v[3::3]
    knots = f[::3]
    h = np.diff(knots)[:, None]
    return Segments(knots, x.copy(), y.copy(), 3 * (c - x) / h, 3 * (y - d) / h)


def hermite_segments(frames: Sequence[float], values: Sequence[Sequence[float]],
                     tangents: Optional[Sequence[Sequence[float]]] = None, tension: float = 0.0) -> Segments:
    """Hermite blending through every key with tangent S_i (value per frame) at key i.

    Without explicit tangents the system assumes them (course section 2, technique b): the line from the
    previous to the next key, scaled by (1 - tension) (cardinal spline); one-sided chords at the ends.
    """
    f, v = _keys(frames, values)
    if tangents is not None:
        s = np.asarray(tangents, dtype=np.float64).reshape(v.shape)
        if not np.all(np.isfinite(s)):
            raise ValueError("tangents must be finite")
    else:
        if not np.isfinite(tension):
            raise ValueError("tension must be finite")
        s = np.empty_like(v)
        s[1:-1] = (v[2:] - v[:-2]) / (f[2:] - f[:-2])[:, None]
        s[0] = (v[1] - v[0]) / (f[1] - f[0])
        s[-1] = (v[-1] - v[-2]) / (f[-1] - f[-2])
        s = (1.0 - tension) * s
    return _from_key_slopes(f, v, s[:-1].copy(), s[1:].copy())


def parabolic_segments(frames: Sequence[float], values: Sequence[Sequence[float]]) -> Segments:
    """Parabolic blending (Overhauser) in key time: on [f_i, f_i+1] blend the parabolas through keys i-1..i+1 and i..i+2.

    At each key both blended parabolas pass the key, so the slope there is the slope of the parabola
    through its neighbours (first and last segment use their single parabola): C1 cubic in time.
    """
    f, v = _keys(frames, values)
    if len(f) == 2:
        return linear_segments(f, v)
    # Slope at the middle frame of the parabola through three keys, and at its two outer frames.
    f0, f1, f2 = f[:-2, None], f[1:-1, None], f[2:, None]
    a, b, c = v[:-2], v[1:-1], v[2:]
    d01, d12 = (b - a) / (f1 - f0), (c - b) / (f2 - f1)
    curvature = (d12 - d01) / (f2 - f0)
    middle = d01 + curvature * (f1 - f0)
    s = np.empty_like(v)
    s[1:-1] = middle
    s[0] = d01[0] - curvature[0] * (f1[0] - f0[0])
    s[-1] = d12[-1] + curvature[-1] * (f2[-1] - f1[-1])
    return _from_key_slopes(f, v, s[:-1].copy(), s[1:].copy())


def _reflected(v: np.ndarray) -> np.ndarray:
    """Keys with a phantom key reflected at each end: P_-1 = 2P_0 - P_1, P_n+1 = 2P_n - P_n-1."""
    return np.vstack([2 * v[0] - v[1], v, 2 * v[-1] - v[-2]])


def catmull_rom_segments(frames: Sequence[float], values: Sequence[Sequence[float]],
                         parametrization: str = "UNIFORM") -> Segments:
    """Catmull-Rom through every key, knots spaced by |P_i+1 - P_i|^α (UNIFORM 0, CENTRIPETAL ½, CHORDAL 1).

    Each segment's knot interval maps linearly onto its key frames; phantom end keys are reflected.
    Tangent at P_i in the knot parameter (Barry-Goldman): chord differences weighted by the knot spacing;
    for UNIFORM it is the course's (P_i+1 - P_i-1)/2.
    """
    if parametrization not in CATMULL_ROM_ALPHA:
        raise ValueError(f"parametrization must be one of {sorted(CATMULL_ROM_ALPHA)}")
    f, v = _keys(frames, values)
    p = _reflected(v)
    chord = np.linalg.norm(np.diff(p, axis=0), axis=1)
    if CATMULL_ROM_ALPHA[parametrization] > 0 and np.any(chord[1:-1] == 0):
        raise ValueError("coincident key values (zero-length segment) have no centripetal/chordal knot spacing")
    du = chord ** CATMULL_ROM_ALPHA[parametrization] if parametrization != "UNIFORM" else np.ones_like(chord)
    # Tangent at p[j] for j = 1..n+1 (the real keys): uses du[j-1] (left) and du[j] (right).
    left, right = du[:-1, None], du[1:, None]
    dl = (p[1:-1] - p[:-2]) / left
    dr = (p[2:] - p[1:-1]) / right
    tangent = dl - (p[2:] - p[:-2]) / (left + right) + dr
    h = np.diff(f)[:, None]
    seg_du = du[1:-1, None]
    return _from_key_slopes(f, v, tangent[:-1] * seg_du / h, tangent[1:] * seg_du / h)


def bspline_segments(frames: Sequence[float], values: Sequence[Sequence[float]]) -> Segments:
    """Uniform cubic B-spline with the keys as control points, one segment per key interval.

    With reflected phantom end keys the curve starts at the first key and ends at the last; it passes
    near, not through, the keys between.
    """
    f, v = _keys(frames, values)
    p = _reflected(v)
    ends = (p[:-2] + 4 * p[1:-1] + p[2:]) / 6
    tangent = (p[2:] - p[:-2]) / 2
    h = np.diff(f)[:, None]
    return Segments(f, ends[:-1].copy(), ends[1:].copy(), tangent[:-1] / h, tangent[1:] / h)


def bezier_curve_segments(frames: Sequence[float], values: Sequence[Sequence[float]]) -> Segments:
    """Hermite data of the single Bézier curve of at most 4 keys (cubic: one exact segment), timed first to last key.

    Fewer than 4 keys are degree-elevated; more keys make a curve of higher degree: use bezier_curve_keys.
    """
    f, v = _keys(frames, values)
    if len(v) > 4:
        raise ValueError(f"a Bézier curve of {len(v)} keys has degree {len(v) - 1}: fit it with bezier_curve_keys")
    elevated = v
    while len(elevated) < 4:
        n = len(elevated)
        i = np.arange(1, n)[:, None] / n
        elevated = np.vstack([elevated[0], i * elevated[:-1] + (1 - i) * elevated[1:], elevated[-1]])
    span = f[-1] - f[0]
    return Segments(f[[0, -1]], elevated[[0]], elevated[[-1]],
                    3 * (elevated[[1]] - elevated[[0]]) / span, 3 * (elevated[[3]] - elevated[[2]]) / span)


MODES = ("LINEAR", "SINE", "QUADRATIC", "CUBIC", "HERMITE", "PARABOLIC", "CATMULL_ROM", "BEZIER", "BSPLINE")


def path_segments(mode: str, frames: Sequence[float], values: Sequence[Sequence[float]],
                  tension: float = 0.0, parametrization: str = "UNIFORM", tol: float = 1e-6) -> Segments:
    """The Segments of one interpolation `mode` through (or near) the keys: the operator's single entry.

    Every mode is exact except BEZIER with more than 4 keys, which is fitted within `tol` (absolute).
    """
    if mode == "LINEAR":
        return linear_segments(frames, values)
    if mode == "SINE":
        return sine_segments(frames, values)
    if mode == "QUADRATIC":
        return quadratic_segments(frames, values)
    if mode == "CUBIC":
        return cubic_segments(frames, values)
    if mode == "HERMITE":
        return hermite_segments(frames, values, tension=tension)
    if mode == "PARABOLIC":
        return parabolic_segments(frames, values)
    if mode == "CATMULL_ROM":
        return catmull_rom_segments(frames, values, parametrization)
    if mode == "BEZIER":
        return bezier_curve_keys(frames, values, tol)
    if mode == "BSPLINE":
        return bspline_segments(frames, values)
    raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")


def key_slopes(segments: Segments) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per key (n+1): frames, values (n+1, m), slope arriving and slope leaving, for Bézier key writing.

    The curve must be continuous (each segment ends where the next starts), which all modes here are.
    """
    values = np.vstack([segments.p0, segments.p1[-1:]])
    slope_in = np.vstack([segments.v0[:1], segments.v1])
    slope_out = np.vstack([segments.v0, segments.v1[-1:]])
    return segments.frames, values, slope_in, slope_out


def _cubic(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, p3: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Value and d/ds of the cubic Bézier with control values p0..p3 at parameter s (all broadcast)."""
    a, b, c = _power_basis(p0, p1, p2, p3)
    return _horner(p0, a, b, c, s)


def _power_basis(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, p3: np.ndarray) -> tuple:
    """(a, b, c) with the Bézier p0..p3 = p0 + a s + b s² + c s³."""
    return 3 * (p1 - p0), 3 * (p2 - 2 * p1 + p0), p3 - p0 + 3 * (p1 - p2)


def _horner(p0: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """p0 + a s + b s² + c s³ and its d/ds, by Horner's rule (8 array operations instead of about 30)."""
    value = c * s
    value += b
    value *= s
    value += a
    slope = 3 * c * s
    slope += 2 * b
    slope *= s
    slope += a
    value *= s
    value += p0
    return value, slope


_EASINGS = {"SINE", "QUAD", "CUBIC"}


def _eased(kind: str, easing: str, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Blender's easing weight and its dt-derivative for SINE/QUAD/CUBIC (AUTO = EASE_IN, as Blender does)."""
    def ease_in(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if kind == "SINE":
            return 1 - np.cos(x * np.pi / 2), np.pi / 2 * np.sin(x * np.pi / 2)
        power = 2 if kind == "QUAD" else 3
        return x**power, power * x ** (power - 1)

    if easing in ("AUTO", "EASE_IN"):
        return ease_in(t)
    if easing == "EASE_OUT":
        w, d = ease_in(1 - t)
        return 1 - w, d
    w, d = ease_in(np.minimum(2 * t, 1.0))
    w2, d2 = ease_in(np.minimum(2 - 2 * t, 1.0))
    low = t < 0.5
    return np.where(low, w / 2, 1 - w2 / 2), np.where(low, d, d2)


@dataclass(frozen=True)
class BlenderChannel:
    """One F-curve's keys as Blender stores them (co, handles, per-key interpolation/easing), evaluated as Blender does.

    BEZIER segments are the parametric cubic (frame(s), value(s)) with Blender's handle correction
    (handles shortened so that their frames do not overlap), solved for s at each frame.
    """

    co: np.ndarray
    handle_left: np.ndarray
    handle_right: np.ndarray
    interpolation: tuple[str, ...]
    easing: tuple[str, ...]

    def __post_init__(self) -> None:
        co = np.asarray(self.co, dtype=np.float64)
        if co.ndim != 2 or co.shape[1] != 2 or len(co) < 2:
            raise ValueError("a keyed channel needs at least two keys")
        if not np.all(np.isfinite(co)) or not np.all(np.isfinite(self.handle_left)) or not np.all(np.isfinite(self.handle_right)):
            raise ValueError("key values and handles must be finite (no NaN or inf)")
        if np.any(np.diff(co[:, 0]) <= 0):
            raise ValueError("key frames must be strictly increasing (coincident keys)")
        bad = set(self.interpolation[:-1]) - {"BEZIER", "LINEAR"} - _EASINGS
        if bad:
            raise ValueError(f"interpolation {sorted(bad)} makes the path jump or bounce; use BEZIER, LINEAR, SINE, QUAD or CUBIC")

        object.__setattr__(self, "_controls", self._bezier_controls())
        interp, easing = np.asarray(self.interpolation[:-1]), np.asarray(self.easing[:-1])
        groups = [(kind, ease, (interp == kind) & (easing == ease)) for kind in _EASINGS for ease in set(easing[interp == kind])]
        object.__setattr__(self, "_linear", interp == "LINEAR")
        object.__setattr__(self, "_eased_groups", groups)

    @property
    def frames(self) -> np.ndarray:
        return np.asarray(self.co, dtype=np.float64)[:, 0]

    @staticmethod
    def _solve(f: np.ndarray, x1: np.ndarray, x2: np.ndarray, x3: np.ndarray, x4: np.ndarray,
               span: np.ndarray) -> np.ndarray:
        """The Bézier parameter s where frame(s) = f: safeguarded Newton (frame(s) is monotonic after correction)."""
        lo, hi = np.zeros_like(f), np.ones_like(f)
        f = f - x1
        zero = np.zeros_like(x1)
        a, b, c = _power_basis(zero, x2 - x1, x3 - x1, x4 - x1)
        s = np.clip(f / span, 0.0, 1.0)
        for _ in range(60):
            x, dx = _horner(zero, a, b, c, s)
            err = x - f
            if np.all(np.abs(err) <= 1e-13 * span):
                break
            lo, hi = np.where(err < 0, s, lo), np.where(err > 0, s, hi)
            step = s - np.divide(err, dx, out=np.full_like(s, -1.0), where=dx > 0)
            s = np.where((step > lo) & (step < hi), step, 0.5 * (lo + hi))
        return s

    def _bezier_controls(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per segment the four (frame, value) control points after Blender's handle correction."""
        co = np.asarray(self.co, dtype=np.float64)
        v1, v4 = co[:-1], co[1:]
        h1 = v1 - np.asarray(self.handle_right, dtype=np.float64)[:-1]
        h2 = v4 - np.asarray(self.handle_left, dtype=np.float64)[1:]
        span = v4[:, 0] - v1[:, 0]
        both = np.abs(h1[:, 0]) + np.abs(h2[:, 0])
        fac = np.where(both > span, span / np.where(both > 0, both, 1.0), 1.0)[:, None]
        return v1, v1 - fac * h1, v4 - fac * h2, v4

    def evaluate(self, frames: Sequence[float], derivative: bool = False) -> np.ndarray:
        """Value (or d value / d frame) at each frame; constant outside the keys, as Blender extrapolates."""
        f_all = np.asarray(frames, dtype=np.float64)
        kf = self.frames
        f = np.clip(f_all, kf[0], kf[-1])
        i = np.clip(np.searchsorted(kf, f, side="right") - 1, 0, len(kf) - 2)
        v1, v2, v3, v4 = (a[i] for a in self._controls)
        span = v4[:, 0] - v1[:, 0]
        s = self._solve(f, v1[:, 0], v2[:, 0], v3[:, 0], v4[:, 0], span)
        _, dx = _cubic(v1[:, 0], v2[:, 0], v3[:, 0], v4[:, 0], s)
        y, dy = _cubic(v1[:, 1], v2[:, 1], v3[:, 1], v4[:, 1], s)
        t = (f - v1[:, 0]) / span
        rise = v4[:, 1] - v1[:, 1]
        value = y.copy()
        slope = np.divide(dy, dx, out=np.zeros_like(dy), where=dx != 0)
        lin = self._linear[i]
        if lin.any():
            value[lin] = (v1[:, 1] + t * rise)[lin]
            slope[lin] = (rise / span)[lin]
        for kind, ease, mask in self._eased_groups:
            sel = mask[i]
            w, dw = _eased(kind, ease, t[sel])
            value[sel] = v1[sel, 1] + w * rise[sel]
            slope[sel] = dw * rise[sel] / span[sel]
        outside = (f_all < kf[0]) | (f_all > kf[-1])
        if derivative:
            return np.where(outside, 0.0, slope)
        return value


@dataclass(frozen=True)
class KeyedPath:
    """A vector property keyed per channel (each channel with its own key frames), as one curve in time."""

    channels: tuple[BlenderChannel, ...]

    @property
    def frames(self) -> np.ndarray:
        """The union of all channels' key frames: where the path may be only C1 (or C0)."""
        return np.unique(np.concatenate([c.frames for c in self.channels]))

    @property
    def dimension(self) -> int:
        return len(self.channels)

    def evaluate(self, frames: Sequence[float]) -> np.ndarray:
        """Positions (k, m) at the frames."""
        return np.stack([c.evaluate(frames) for c in self.channels], axis=1)

    def derivative(self, frames: Sequence[float]) -> np.ndarray:
        """Velocities d position / d frame (k, m); one-sided (from the right) at key frames."""
        return np.stack([c.evaluate(frames, derivative=True) for c in self.channels], axis=1)


def split_blender_segment(co0: Sequence[float], right0: Sequence[float], left1: Sequence[float],
                          co1: Sequence[float], frame: float) -> tuple[np.ndarray, ...]:
    """Split one Blender Bézier segment (after its handle correction) at `frame`, keeping the curve exactly.

    Returns (first key's new right handle, split point, its left handle, its right handle, second key's
    new left handle), all (frame, value), by de Casteljau at the parameter where the segment reaches `frame`.
    """
    ch = BlenderChannel(np.array([co0, co1], dtype=np.float64), np.array([co0, left1], dtype=np.float64),
                        np.array([right0, co1], dtype=np.float64), ("BEZIER", "BEZIER"), ("AUTO", "AUTO"))
    v1, v2, v3, v4 = (a[0] for a in ch._bezier_controls())
    if not v1[0] < frame < v4[0]:
        raise ValueError(f"frame {frame:g} is not inside the segment {v1[0]:g}..{v4[0]:g}")
    lo, hi = 0.0, 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        x, _ = _cubic(v1[0], v2[0], v3[0], v4[0], np.float64(mid))
        lo, hi = (lo, mid) if x > frame else (mid, hi)
    s = 0.5 * (lo + hi)
    a, b, c = v1 + s * (v2 - v1), v2 + s * (v3 - v2), v3 + s * (v4 - v3)
    d, e = a + s * (b - a), b + s * (c - b)
    point = d + s * (e - d)
    return a, point, d, e, c


def bezier_curve_keys(frames: Sequence[float], values: Sequence[Sequence[float]], tol: float) -> Segments:
    """The single Bézier curve of all keys (see bezier_curve_segments) as few Hermite segments as stay within tol."""
    from ..common import hermite_fit

    f, v = _keys(frames, values)
    if len(v) <= 4:
        return bezier_curve_segments(f, v)
    span = f[-1] - f[0]
    tk, vk, sk = hermite_fit.fit_hermite(lambda x: bezier(v, (x - f[0]) / span), f[0], f[-1],
                                         tol / np.sqrt(v.shape[1]),
                                         df=lambda x: bezier_derivative(v, (x - f[0]) / span) / span)
    return Segments(tk, vk[:-1], vk[1:], sk[:-1], sk[1:])
