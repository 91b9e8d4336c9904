"""Arc length of a keyed path (course section 4): chords or adaptive Gauss-Legendre, its inverse, and retiming.

A curve is anything with `evaluate(u) -> (k, m)`, `derivative(u) -> (k, m)` and `frames` (the
parameters where it may be only C1, e.g. key frames); its parameter u is the original frame.
`arc_length(curve, u0, u1, method)` returns an `ArcLengthTable` with s(u), u(s) and an error estimate.
`retime(...)` turns a speed profile into the new parameter per frame, and `fit_retimed(...)` writes the
retimed motion as few Hermite knots as keep speed and position within their bounds.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Optional, Protocol, Sequence

import numpy as np

from ..common import hermite_fit
from ..kinegraph import graphs as kinegraph

METHODS = ("CHORDS", "GAUSS")
SPEEDS = ("CONSTANT", "EASE", "KINEGRAPH")
GAUSS_ORDER = 8
_FINE = 1
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(GAUSS_ORDER)


class Curve(Protocol):
    """What arc length needs from a path: positions, exact velocities, and its break parameters."""

    frames: np.ndarray

    def evaluate(self, u: Sequence[float]) -> np.ndarray: ...

    def derivative(self, u: Sequence[float]) -> np.ndarray: ...


def _speed(curve: Curve, u: np.ndarray) -> np.ndarray:
    """|Q'(u)| at each u."""
    return np.linalg.norm(curve.derivative(u), axis=1)


def _gauss(curve: Curve, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Gauss-Legendre integral of |Q'| over each [a_k, b_k] (vectorised, order GAUSS_ORDER)."""
    half = (b - a) / 2
    u = (a + b)[:, None] / 2 + half[:, None] * _NODES[None, :]
    return half * (_speed(curve, u.ravel()).reshape(u.shape) @ _WEIGHTS)


def _breaks(curve: Curve, u0: float, u1: float, smoothness: bool = False) -> np.ndarray:
    """u0, the curve's break parameters strictly inside (u0, u1), and u1.

    smoothness=True: every parameter where the curve's polynomial pieces join (a Proxy's knots), for integration.
    """
    inner = np.asarray(getattr(curve, "knots", curve.frames) if smoothness else curve.frames, dtype=np.float64)
    return np.concatenate([[u0], inner[(inner > u0) & (inner < u1)], [u1]])


@dataclass(frozen=True)
class ArcLengthTable:
    """s = A(u) as a table: Gauss between entries (GAUSS; slopes du/ds) or a monotone cubic through chord sums (CHORDS; ds/du = |Q'|)."""

    method: str
    u: np.ndarray
    s: np.ndarray
    error: float
    curve: Curve
    slopes: np.ndarray
    newton: Optional[np.ndarray] = None

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def s_of_u(self, u: Sequence[float]) -> np.ndarray:
        """Arc length from u[0] to each u."""
        q = np.clip(np.asarray(u, dtype=np.float64), self.u[0], self.u[-1])
        if self.method == "CHORDS":
            i = np.clip(np.searchsorted(self.u, q, side="right") - 1, 0, len(self.u) - 2)
            h = self.u[i + 1] - self.u[i]
            t = (q - self.u[i]) / h
            t2, t3 = t * t, t * t * t
            return ((2 * t3 - 3 * t2 + 1) * self.s[i] + (t3 - 2 * t2 + t) * self.slopes[i] * h
                    + (3 * t2 - 2 * t3) * self.s[i + 1] + (t3 - t2) * self.slopes[i + 1] * h)
        i = np.clip(np.searchsorted(self.u, q, side="right") - 1, 0, len(self.u) - 2)
        return self.s[i] + _gauss(self.curve, self.u[i], q)

    def _chord_inverse(self, s: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """CHORDS: invert the monotone cubic s(u) through the table (PCHIP slopes ds/du): u and du/ds.

        s(u) is smooth even where the path stops (there it is flat, u(s) is not), so this stays accurate.
        """
        target = np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)
        i = np.clip(np.searchsorted(self.s, target, side="right") - 1, 0, len(self.u) - 2)
        h = self.u[i + 1] - self.u[i]
        s0, s1, m0, m1 = self.s[i], self.s[i + 1], self.slopes[i] * h, self.slopes[i + 1] * h
        lo, hi = np.zeros_like(target), np.ones_like(target)
        t = np.where(s1 > s0, (target - s0) / np.where(s1 > s0, s1 - s0, 1.0), 0.0)
        for _ in range(60):
            t2, t3 = t * t, t * t * t
            value = (2 * t3 - 3 * t2 + 1) * s0 + (t3 - 2 * t2 + t) * m0 + (3 * t2 - 2 * t3) * s1 + (t3 - t2) * m1
            slope = (6 * t2 - 6 * t) * (s0 - s1) + (3 * t2 - 4 * t + 1) * m0 + (3 * t2 - 2 * t) * m1
            err = value - target
            if np.all(np.abs(err) <= 1e-13 * max(self.length, np.finfo(float).tiny)):
                break
            lo, hi = np.where(err < 0, t, lo), np.where(err > 0, t, hi)
            step = t - np.divide(err, slope, out=np.full_like(t, -1.0), where=slope > 0)
            t = np.where((step > lo) & (step < hi), step, 0.5 * (lo + hi))
        t2 = t * t
        slope = ((6 * t2 - 6 * t) * (s0 - s1) + (3 * t2 - 4 * t + 1) * m0 + (3 * t2 - 2 * t) * m1) / h
        return self.u[i] + t * h, np.divide(1.0, slope, out=np.full_like(slope, np.inf), where=slope > 0)

    def _inverse(self, s: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Cubic Hermite interpolation of u(s) in the table: u, du/ds, table index and the bracket [lo, hi]."""
        target = np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)
        i = np.clip(np.searchsorted(self.s, target, side="right") - 1, 0, len(self.u) - 2)
        lo, hi = self.u[i].copy(), self.u[i + 1].copy()
        ds = self.s[i + 1] - self.s[i]
        safe = np.where(ds > 0, ds, 1.0)
        t = np.where(ds > 0, (target - self.s[i]) / safe, 0.0)
        m0, m1 = self.slopes[i] * ds, self.slopes[i + 1] * ds
        u = ((2 * t**3 - 3 * t**2 + 1) * lo + (t**3 - 2 * t**2 + t) * m0 + (3 * t**2 - 2 * t**3) * hi + (t**3 - t**2) * m1)
        du = ((6 * t**2 - 6 * t) * lo + (3 * t**2 - 4 * t + 1) * m0 + (6 * t - 6 * t**2) * hi + (3 * t**2 - 2 * t) * m1) / safe
        return np.clip(u, lo, hi), np.where(ds > 0, du, 0.0), i, lo, hi

    def u_of_s(self, s: Sequence[float]) -> np.ndarray:
        """The parameter where the arc length reaches each s (inverse of s_of_u; clamped to [0, length]).

        CHORDS inverts its monotone cubic s(u) (so the retimed motion stays C1, also where the path stops);
        GAUSS interpolates with slopes du/ds = 1/|Q'| and polishes by safeguarded Newton to 1e-12·L in the
        table steps where the interpolation missed the arc length at the step's middle by more than 1e-11·L.
        """
        if self.method == "CHORDS":
            return self._chord_inverse(s)[0]
        u, _, i, lo, hi = self._inverse(s)
        target = np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)
        tol = 1e-12 * max(self.length, np.finfo(float).tiny)
        active = np.flatnonzero(self.newton[i]) if self.newton is not None else np.arange(len(u))
        for _ in range(40):
            if len(active) == 0:
                break
            ua, ia = u[active], i[active]
            err = self.s[ia] + _gauss(self.curve, self.u[ia], ua) - target[active]
            done = np.abs(err) <= tol
            if done.all():
                break
            lo[active] = np.where(err < 0, ua, lo[active])
            hi[active] = np.where(err > 0, ua, hi[active])
            v = _speed(self.curve, ua)
            newton = ua - np.divide(err, v, out=np.full_like(ua, np.inf), where=v > 0)
            ok = (newton > lo[active]) & (newton < hi[active])
            u[active] = np.where(done, ua, np.where(ok, newton, 0.5 * (lo[active] + hi[active])))
            active = active[~done]
        return u

    def du_ds(self, s: Sequence[float]) -> np.ndarray:
        """Derivative of u(s): 1/|Q'(u)| for GAUSS (exact), the interpolant's slope for CHORDS."""
        if self.method == "CHORDS":
            return self._chord_inverse(s)[1]
        v = _speed(self.curve, self.u_of_s(s))
        return np.divide(1.0, v, out=np.zeros_like(v), where=v > 0)


def _gauss_table(curve: Curve, u0: float, u1: float, rel_tol: float) -> ArcLengthTable:
    """Adaptive Gauss-Legendre: bisect every interval whose halves disagree with it by more than its share of tol."""
    edges = _breaks(curve, u0, u1, smoothness=True)
    a, b = edges[:-1], edges[1:]
    whole = _gauss(curve, a, b)
    if not whole.sum() > 0:
        raise ValueError("the path has zero length between these frames (all keys coincide)")
    total = float(whole.sum())
    accepted_a, accepted_b, accepted_v = [], [], []
    error = 0.0
    for _ in range(60):
        mid = (a + b) / 2
        left, right = _gauss(curve, a, mid), _gauss(curve, mid, b)
        diff = np.abs(left + right - whole)
        done = diff <= rel_tol * total * (b - a) / (u1 - u0)
        error += float(diff[done].sum())
        accepted_a += [a[done], mid[done]]
        accepted_b += [mid[done], b[done]]
        accepted_v += [left[done], right[done]]
        if done.all():
            break
        a, b = np.concatenate([a[~done], mid[~done]]), np.concatenate([mid[~done], b[~done]])
        whole = np.concatenate([left[~done], right[~done]])
    else:
        raise ValueError("adaptive Gauss-Legendre did not converge (is the path finite and piecewise smooth?)")
    a_all, b_all = (np.concatenate(x) for x in (accepted_a, accepted_b))
    order = np.argsort(a_all)
    coarse = np.concatenate([a_all[order], [b_all[order][-1]]])
    # A finer table (at least 4 steps per accepted interval, at most 1/8 of a frame each) makes the
    # Hermite inverse so good that Newton is only needed where a check at the step middles says so.
    counts = np.maximum(_FINE, np.ceil(np.diff(coarse) * 8)).astype(int)
    start = np.repeat(coarse[:-1], counts)
    step = np.repeat(np.diff(coarse) / counts, counts)
    index = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    u = np.concatenate([start + step * index, coarse[-1:]])
    s = np.concatenate([[0.0], np.cumsum(_gauss(curve, u[:-1], u[1:]))])
    v = _speed(curve, u)
    mean = max(s[-1], np.finfo(float).tiny) / (u1 - u0)
    # Guess slopes 1/|Q'|, the mean slope where the path nearly stops (Newton does the rest).
    slopes = np.where(v > 1e-6 * mean, 1.0 / np.maximum(v, 1e-300), 1.0 / mean)
    table = ArcLengthTable("GAUSS", u, s, error, curve, slopes, np.ones(len(u) - 1, dtype=bool))
    middle = 0.5 * (s[:-1] + s[1:])
    guess = table._inverse(middle)[0]
    i = np.arange(len(u) - 1)
    miss = np.abs(s[i] + _gauss(curve, u[i], guess) - middle)
    return replace(table, newton=miss > 1e-11 * max(s[-1], np.finfo(float).tiny))


def _chords(curve: Curve, u: np.ndarray) -> np.ndarray:
    """Accumulated chord lengths through the samples Q(u_j), from 0."""
    p = curve.evaluate(u)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def _chord_table(curve: Curve, u0: float, u1: float, samples: int) -> ArcLengthTable:
    """The course's forward differencing: chords over `samples` points spread evenly along the curve.

    A first pass with samples even in u gives an arc-length estimate; the second pass places the
    samples at even steps of that estimate and accumulates the chords. Every break parameter, and the
    first pass's samples inside steps longer than twice the even u step (where the path slows to a stop),
    stay in the table.
    The error estimate is Richardson's: chords converge as 1/N², so L - L_N ≈ (L_N - L_N/2)/3.
    """
    first = np.linspace(u0, u1, samples)
    s_first = _chords(curve, first)
    even = np.interp(np.linspace(0.0, s_first[-1], samples), s_first, first)
    wide = np.flatnonzero(np.diff(even) > 2 * (u1 - u0) / (samples - 1))
    gap = np.searchsorted(even, first, side="right") - 1
    fill = first[np.isin(gap, wide)]
    u = np.unique(np.concatenate([even, fill, _breaks(curve, u0, u1)]))
    s = _chords(curve, u)
    coarse = _chords(curve, u[::2] if (len(u) - 1) % 2 == 0 else np.append(u[::2], u[-1]))
    error = abs(s[-1] - coarse[-1]) / 3.0
    keep = np.concatenate([[True], np.diff(s) > 0])
    u, s = u[keep], s[keep]
    # Slopes ds/du: the exact speed |Q'| (so the timing is right where the path slows to a stop), kept
    # within Fritsch-Carlson's 3·(chord slope) on both sides so the cubic stays monotone.
    delta = np.diff(s) / np.diff(u)
    limit = 3 * np.minimum(np.concatenate([delta[:1], delta]), np.concatenate([delta, delta[-1:]]))
    return ArcLengthTable("CHORDS", u, s, error, curve, np.minimum(_speed(curve, u), limit))


def arc_length(curve: Curve, u0: float, u1: float, method: str = "GAUSS", *, rel_tol: float = 1e-12,
               samples: int = 4096) -> ArcLengthTable:
    """Arc-length table of `curve` over [u0, u1] by adaptive GAUSS (to rel_tol) or CHORDS (`samples` points)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    u0, u1 = float(u0), float(u1)
    if not (np.isfinite(u0) and np.isfinite(u1)) or not u1 > u0:
        raise ValueError(f"need a finite range u0 < u1, got {u0}, {u1}")
    frames = np.asarray(curve.frames, dtype=np.float64)
    if u0 < frames[0] - 1e-9 or u1 > frames[-1] + 1e-9:
        raise ValueError(f"range {u0:g}..{u1:g} lies outside the keys ({frames[0]:g}..{frames[-1]:g})")
    if not np.all(np.isfinite(curve.evaluate(np.array([u0, u1])))):
        raise ValueError("the path has NaN or infinite values")
    if method == "GAUSS":
        if not 0 < rel_tol < 1:
            raise ValueError("rel_tol must lie in (0, 1)")
        table = _gauss_table(curve, u0, u1, rel_tol)
    else:
        if samples < 3:
            raise ValueError("CHORDS needs at least 3 samples")
        table = _chord_table(curve, u0, u1, int(samples))
    if not table.length > 0:
        raise ValueError("the path has zero length between these frames (all keys coincide)")
    return table


@dataclass(frozen=True)
class SpeedProfile:
    """Distance over time: fraction of the path alpha(T) covered at normalized time T, and dalpha/dT."""

    alpha: Callable[[np.ndarray], np.ndarray]
    dalpha: Callable[[np.ndarray], np.ndarray]
    breaks: tuple[float, ...] = ()

    def inverse(self, a: Sequence[float]) -> np.ndarray:
        """T where alpha(T) = a (alpha must be non-decreasing): bisection, vectorised."""
        target = np.asarray(a, dtype=np.float64)
        lo, hi = np.zeros_like(target), np.ones_like(target)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            below = self.alpha(mid) < target
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        return 0.5 * (lo + hi)


def speed_profile(speed: str, length_frames: float, *, ease_in_frames: float = 0.0, ease_out_frames: float = 0.0,
                  kind: str = "EASE_IN_OUT", shape: str = "SINE", m: float = 0.0, n: float = 0.0) -> SpeedProfile:
    """CONSTANT speed, EASE (accelerate over ease_in_frames, cruise, brake over ease_out_frames), or any KINEGRAPH."""
    if speed == "CONSTANT":
        return SpeedProfile(lambda T: np.asarray(T, dtype=np.float64).copy(), lambda T: np.ones_like(np.asarray(T, dtype=np.float64)))
    if speed == "EASE":
        L = float(length_frames)
        kinegraph.ease_duration_profile(np.array([0.0]), ease_in_frames, ease_out_frames, L)
        return SpeedProfile(lambda T: kinegraph.ease_duration_profile(np.asarray(T) * L, ease_in_frames, ease_out_frames, L),
                            lambda T: L * kinegraph.ease_duration_profile(np.asarray(T) * L, ease_in_frames, ease_out_frames,
                                                                          L, derivative=True),
                            (ease_in_frames / L, 1 - ease_out_frames / L))
    if speed == "KINEGRAPH":
        if kind in ("HOLD", "JUMP"):
            raise ValueError(f"a {kind} kinegraph jumps: the object would teleport along the path")
        options = dict(shape=shape, m=m, n=n)
        kinegraph.alpha(kind, np.array([0.5]), **options)
        T = np.linspace(0, 1, 1001)
        if np.any(np.diff(kinegraph.alpha(kind, T, **options)) < -1e-12):
            raise ValueError("the kinegraph goes backwards (alpha decreases): choose slopes m, n with a monotonic curve")
        kinks = (0.5,) if kind == "EASE_IN_OUT" and shape == "QUADRATIC" else ()
        return SpeedProfile(lambda T: kinegraph.alpha(kind, T, **options), lambda T: kinegraph.dalpha(kind, T, **options),
                            kinks)
    raise ValueError(f"speed must be one of {', '.join(SPEEDS)}, got {speed!r}")


@dataclass(frozen=True)
class Retiming:
    """The retimed motion x(F) = Q(u(F)) over [frame_start, frame_end], with its exact velocity."""

    table: ArcLengthTable
    frame_start: float
    frame_end: float
    profile: SpeedProfile

    def _T(self, frames: np.ndarray) -> np.ndarray:
        return np.clip((np.asarray(frames, dtype=np.float64) - self.frame_start) / (self.frame_end - self.frame_start), 0, 1)

    def distance(self, frames: Sequence[float]) -> np.ndarray:
        """Target arc length travelled at each frame."""
        return self.table.length * self.profile.alpha(self._T(np.asarray(frames)))

    def target_speed(self, frames: Sequence[float]) -> np.ndarray:
        """Target speed (length per frame) at each frame."""
        return self.table.length * self.profile.dalpha(self._T(np.asarray(frames))) / (self.frame_end - self.frame_start)

    def parameter(self, frames: Sequence[float]) -> np.ndarray:
        """The original parameter (frame) u(F) the object is at in frame F."""
        return self.table.u_of_s(self.distance(frames))

    def position(self, frames: Sequence[float]) -> np.ndarray:
        """x(F) = Q(u(F)), (k, m)."""
        return self.table.curve.evaluate(self.parameter(frames))

    def velocity(self, frames: Sequence[float], side: float = 0.0) -> np.ndarray:
        """dx/dF = unit tangent · target speed.

        side = 0: the exact tangent Q'(u); side = ±1: the tangent leaving (+1) or arriving (-1) at a key
        the motion passes, where the path may turn. Where the path stands still (zero-speed key,
        zero-length segment) the direction of a tiny chord in arc length is used instead. CHORDS: the
        derivative of its own motion, Q'(u)·du/ds·ds/dF, whose speed carries the chord table's error.
        """
        f = np.asarray(frames, dtype=np.float64)
        u = self.parameter(f)
        if side != 0:
            u = self._one_sided(u, side)
        d = self.table.curve.derivative(u)
        if self.table.method == "CHORDS":
            rate = self.table.du_ds(self.distance(f))
            scale = self.table.length / (self.table.u[-1] - self.table.u[0])
            stuck = ~(rate * scale < 1e6) | (np.linalg.norm(d, axis=1) <= 1e-9 * scale)
            chord_v = d * (np.where(stuck, 0.0, rate) * self.target_speed(f))[:, None]
            if stuck.any():
                direction = self._chord_direction(f[stuck], side or 1.0)
                norm = np.linalg.norm(direction, axis=1, keepdims=True)
                chord_v[stuck] = np.divide(direction, norm, out=np.zeros_like(direction), where=norm > 0) \
                    * self.target_speed(f[stuck])[:, None]
            return chord_v
        norm = np.linalg.norm(d, axis=1)
        scale = self.table.length / (self.table.u[-1] - self.table.u[0])
        chord = norm <= 1e-9 * scale
        if chord.any():
            d[chord] = self._chord_direction(f[chord], side or 1.0)
            norm[chord] = np.linalg.norm(d[chord], axis=1)
        unit = np.divide(d, norm[:, None], out=np.zeros_like(d), where=norm[:, None] > 0)
        return unit * self.target_speed(f)[:, None]

    def _one_sided(self, u: np.ndarray, side: float) -> np.ndarray:
        """u snapped onto a nearby break parameter and moved a hair to `side`, so derivatives come from that side."""
        breaks = np.asarray(self.table.curve.frames, dtype=np.float64)
        span = self.table.u[-1] - self.table.u[0]
        k = np.clip(np.searchsorted(breaks, u), 1, len(breaks) - 1)
        near = np.where(np.abs(breaks[k] - u) < np.abs(breaks[k - 1] - u), breaks[k], breaks[k - 1])
        snapped = np.where(np.abs(near - u) <= 1e-6 * span, near, u)
        return np.clip(snapped + side * 1e-10 * span, self.table.u[0], self.table.u[-1])

    def _chord_direction(self, frames: np.ndarray, side: float) -> np.ndarray:
        """Direction of travel where the path stands still (zero-speed key, zero-length segment): a tiny chord in s."""
        s = self.distance(frames)
        eps = 1e-6 * self.table.length
        other = np.clip(s + side * eps, 0.0, self.table.length)
        other = np.where(np.abs(other - s) < eps / 2, np.clip(s - side * eps, 0.0, self.table.length), other)
        curve = self.table.curve
        chord = curve.evaluate(self.table.u_of_s(other)) - curve.evaluate(self.table.u_of_s(s))
        return chord * np.sign(other - s)[:, None]

    def break_frames(self) -> np.ndarray:
        """Frames where the motion may be only C1: it passes an original key, or the profile's acceleration jumps."""
        u = self.table.u
        breaks = np.asarray(self.table.curve.frames, dtype=np.float64)
        inner = breaks[(breaks > u[0]) & (breaks < u[-1])]
        T = self.profile.inverse(self.table.s_of_u(inner) / self.table.length)
        T = np.concatenate([T, [b for b in self.profile.breaks if 0 < b < 1]])
        return np.sort(self.frame_start + T * (self.frame_end - self.frame_start))


def retime(curve: Curve, frame_start: float, frame_end: float, profile: SpeedProfile, method: str = "GAUSS",
           *, samples: int = 4096, span: Optional[tuple[float, float]] = None) -> Retiming:
    """Retiming of `curve` between two frames (the spatial path and both end frames kept) to follow `profile`.

    The curve's parameter is the original frame, or runs over `span` (e.g. a Follow Path offset factor).
    """
    u0, u1 = (frame_start, frame_end) if span is None else span
    table = arc_length(curve, u0, u1, method, samples=samples)
    T = np.linspace(0, 1, 257)
    a = profile.alpha(T)
    if abs(a[0]) > 1e-9 or abs(a[-1] - 1) > 1e-9 or np.any(np.diff(a) < -1e-12):
        raise ValueError("the speed profile must rise monotonically from 0 at the start to 1 at the end")
    return Retiming(table, float(frame_start), float(frame_end), profile)


@dataclass(frozen=True)
class FittedMotion:
    """Hermite knots of the retimed motion: frames (K,), values (K, m), slopes arriving and leaving (K, m)."""

    frames: np.ndarray
    values: np.ndarray
    slopes_in: np.ndarray
    slopes_out: np.ndarray
    speed_error: float
    position_error: float

    def evaluate(self, frames: Sequence[float]) -> np.ndarray:
        """Positions of the fitted Hermite at the frames."""
        return _hermite(self, np.asarray(frames, dtype=np.float64), False)

    def derivative(self, frames: Sequence[float]) -> np.ndarray:
        """Velocities of the fitted Hermite at the frames."""
        return _hermite(self, np.asarray(frames, dtype=np.float64), True)


def _hermite(fit: FittedMotion, f: np.ndarray, derivative: bool) -> np.ndarray:
    """Piecewise Hermite with one-sided slopes (leaving key i, arriving at key i+1)."""
    tk = fit.frames
    i = np.clip(np.searchsorted(tk, f, side="right") - 1, 0, len(tk) - 2)
    h = (tk[i + 1] - tk[i])[:, None]
    t = ((f - tk[i]) / (tk[i + 1] - tk[i]))[:, None]
    p0, p1, m0, m1 = fit.values[i], fit.values[i + 1], fit.slopes_out[i] * h, fit.slopes_in[i + 1] * h
    if derivative:
        return ((6 * t**2 - 6 * t) * p0 + (3 * t**2 - 4 * t + 1) * m0 + (6 * t - 6 * t**2) * p1 + (3 * t**2 - 2 * t) * m1) / h
    return ((2 * t**3 - 3 * t**2 + 1) * p0 + (t**3 - 2 * t**2 + t) * m0 + (3 * t**2 - 2 * t**3) * p1 + (t**3 - t**2) * m1)


def _interval_errors(motion: Retiming, tk: np.ndarray, vk: np.ndarray, sk: np.ndarray, samples: int,
                     target: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Per fitted interval: max speed error (fraction of the profile's peak speed) and max position error.

    The speed is compared with the motion's own (target=False: what the fit can follow) or the profile's.
    """
    u = np.linspace(0, 1, samples + 2)[1:-1]
    f = (tk[:-1, None] + np.diff(tk)[:, None] * u).ravel()
    fit = FittedMotion(tk, vk, sk, sk, 0.0, 0.0)
    peak = np.max(motion.target_speed(np.linspace(motion.frame_start, motion.frame_end, 513)))
    reference = motion.target_speed(f) if target else np.linalg.norm(motion.velocity(f), axis=1)
    speed = np.abs(np.linalg.norm(fit.derivative(f), axis=1) - reference) / peak
    pos = np.linalg.norm(fit.evaluate(f) - motion.position(f), axis=1)
    return speed.reshape(-1, samples).max(axis=1), pos.reshape(-1, samples).max(axis=1)


def _min_step(a: float, b: float) -> float:
    """Shortest key interval Blender keeps: FCurve.update() merges keys closer than 0.01 frame; frames are float32."""
    return max(0.02, 2e-6 * max(abs(a), abs(b)))


def _spaced(a: float, inner: np.ndarray, b: float) -> np.ndarray:
    """a, the sorted inner frames at least _min_step from each other and from a and b, and b."""
    step = _min_step(a, b)
    kept = [a]
    for f in np.sort(inner):
        if f - kept[-1] >= step and b - f >= step:
            kept.append(float(f))
    return np.array(kept + [b])


def _runs(motion: Retiming, edges: np.ndarray) -> list[tuple[float, float, np.ndarray]]:
    """Split [start, end] at the break frames where the velocity jumps (a corner or a stop); keep smooth ones as knots."""
    inner = edges[1:-1]
    if len(inner) == 0:
        return [(edges[0], edges[-1], np.zeros(0))]
    peak = np.max(motion.target_speed(np.linspace(motion.frame_start, motion.frame_end, 513)))
    jump = np.linalg.norm(motion.velocity(inner, 1.0) - motion.velocity(inner, -1.0), axis=1) > 1e-5 * peak
    cuts = np.concatenate([[edges[0]], inner[jump], [edges[-1]]])
    smooth = inner[~jump]
    return [(a, b, smooth[(smooth > a) & (smooth < b)]) for a, b in zip(cuts[:-1], cuts[1:])]


def fit_retimed(motion: Retiming, *, speed_tol: float = 0.005, position_tol: float = 1e-4,
                max_knots: int = 2000, samples: int = 24) -> FittedMotion:
    """As few Hermite knots as keep speed within speed_tol (of peak speed) and position within position_tol.

    Knots sit wherever the motion passes an original key or the profile's acceleration jumps. Runs between
    velocity jumps (corners, stops) are fitted apart with hermite_fit, with one-sided slopes at their ends;
    hermite_fit meets the position bound, then every interval whose measured speed error exceeds 0.8·speed_tol
    (a margin for float32 keys) is split into ∛(error/bound) parts and the run is fitted again (≤ 16 rounds);
    intervals near the shortest Blender keeps (_min_step, 0.02 frame) are not split: the reported error says so.
    """
    if not (0 < speed_tol < 1 and position_tol > 0):
        raise ValueError("speed_tol must lie in (0, 1) and position_tol must be positive")
    edges = _spaced(motion.frame_start, motion.break_frames(), motion.frame_end)
    m = motion.table.curve.evaluate(edges[:1]).shape[1]
    frames, values, s_in, s_out = [edges[:1]], [motion.position(edges[:1])], [], [np.zeros((1, m))]
    worst_speed, worst_pos = 0.0, 0.0
    for a, b, knots in _runs(motion, edges):
        def df(t: np.ndarray, a: float = a, b: float = b) -> np.ndarray:
            out = motion.velocity(t)
            for edge, side in ((a, 1.0), (b, -1.0)):
                at = t == edge
                if at.any():
                    out[at] = motion.velocity(t[at], side)
            return out
        required, start = knots, None
        for _ in range(16):
            tk, vk, sk = hermite_fit.fit_hermite(motion.position, a, b, position_tol / 2 / np.sqrt(m), df=df,
                                                 knots=required, initial=start, max_knots=max_knots, samples=samples)
            speed_err, pos_err = _interval_errors(motion, tk, vk, sk, 4 * samples)
            bad = ((speed_err > 0.8 * speed_tol) | (pos_err > position_tol)) & (np.diff(tk) > 2 * _min_step(a, b))
            if not bad.any():
                break
            # Speed error of a cubic Hermite falls as h³: split each bad interval into enough parts at once.
            ratio = np.maximum(speed_err / (0.8 * speed_tol), pos_err / position_tol)[bad]
            a_bad, h_bad = tk[:-1][bad], np.diff(tk)[bad]
            parts = np.clip(np.minimum(np.ceil(1.25 * np.cbrt(ratio)), h_bad // _min_step(a, b)), 2, 64).astype(int)
            extra = np.concatenate([a_bad[k] + h_bad[k] * np.arange(1, n) / n for k, n in enumerate(parts)])
            required, start = np.concatenate([required, extra]), tk
        else:
            raise ValueError(f"cannot reach speed within {speed_tol:.2%} with at most {max_knots} knots per run")
        to_target, _ = _interval_errors(motion, tk, vk, sk, 4 * samples, target=True)
        worst_speed, worst_pos = max(worst_speed, float(to_target.max())), max(worst_pos, float(pos_err.max()))
        frames.append(tk[1:])
        values.append(vk[1:])
        s_out[-1] = np.vstack([s_out[-1][:-1], sk[:1]])
        s_in.append(sk[1:])
        s_out.append(sk[1:])
    slopes_in = np.vstack([s_out[0][:1]] + s_in)
    return FittedMotion(np.concatenate(frames), np.vstack(values), slopes_in, np.vstack(s_out),
                        worst_speed, worst_pos)


def measured_speed(frames: Sequence[float], positions: Sequence[Sequence[float]]) -> np.ndarray:
    """Speed |dx/dF| from sampled positions (k, m) by central differences (one-sided at the ends)."""
    f = np.asarray(frames, dtype=np.float64)
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 2 or len(p) != len(f) or len(f) < 3:
        raise ValueError("need at least 3 samples of positions (k, m) at k frames")
    return np.linalg.norm(np.gradient(p, f, axis=0), axis=1)


def hermite_proxy(curve: Curve, u0: float, u1: float, per_frame: int = 8) -> tuple[Curve, float]:
    """A fast stand-in for a slow curve on [u0, u1]: cubic Hermite through exact values and one-sided slopes.

    Samples `per_frame` per unit of u plus every break parameter (so corners stay corners); returns the
    proxy and its max deviation from the curve, measured at every interval's middle (where the error of a
    cubic Hermite with exact end data peaks).
    """
    from .blending import Segments

    if per_frame < 1:
        raise ValueError("per_frame must be at least 1")
    n = max(2, int(np.ceil((u1 - u0) * per_frame)) + 1)
    u = np.unique(np.concatenate([np.linspace(u0, u1, n), _breaks(curve, u0, u1)]))
    h = np.diff(u)
    values = curve.evaluate(u)
    leaving = curve.derivative(u[:-1])
    arriving = curve.derivative(u[1:] - np.minimum(1e-7, 1e-3 * h))
    proxy = Proxy(Segments(u, values[:-1], values[1:], leaving, arriving), _breaks(curve, u0, u1))
    q = u[:-1] + 0.5 * h
    error = float(np.max(np.linalg.norm(proxy.evaluate(q) - curve.evaluate(q), axis=1)))
    return proxy, error


@dataclass(frozen=True)
class Proxy:
    """A Segments stand-in that reports only the original curve's break parameters as its `frames`."""

    segments: "object"
    frames: np.ndarray

    @property
    def knots(self) -> np.ndarray:
        """Where the stand-in's cubic pieces join (its second derivative may jump there)."""
        return self.segments.frames

    def evaluate(self, u: Sequence[float]) -> np.ndarray:
        return self.segments.evaluate(u)

    def derivative(self, u: Sequence[float]) -> np.ndarray:
        return self.segments.derivative(u)


def fit_parameter(motion: Retiming, *, speed_tol: float = 0.005, position_tol: float = 1e-4,
                  max_knots: int = 2000, samples: int = 24) -> FittedMotion:
    """Hermite knots of the retimed *parameter* u(F) (one channel, e.g. a Follow Path offset factor).

    The bound on u is position_tol / max |Q'|, so the position stays within position_tol; intervals whose
    speed |Q'(u_fit)|·u_fit' misses the profile by more than 0.8·speed_tol are split, as in fit_retimed.
    """
    if not (0 < speed_tol < 1 and position_tol > 0):
        raise ValueError("speed_tol must lie in (0, 1) and position_tol must be positive")
    a, b = motion.frame_start, motion.frame_end
    table = motion.table
    steepest = float(np.max(_speed(table.curve, np.linspace(table.u[0], table.u[-1], 4097))))
    tol = position_tol / 2 / max(steepest, np.finfo(float).tiny)

    def du(t: np.ndarray) -> np.ndarray:
        return (table.du_ds(motion.distance(t)) * motion.target_speed(t))[:, None]

    required, start = _spaced(a, motion.break_frames(), b)[1:-1], None
    peak = np.max(motion.target_speed(np.linspace(a, b, 513)))
    grid = np.linspace(0, 1, 4 * samples + 2)[1:-1]
    for _ in range(16):
        tk, vk, sk = hermite_fit.fit_hermite(lambda t: motion.parameter(t)[:, None], a, b, tol, df=du,
                                             knots=required, initial=start, max_knots=max_knots, samples=samples)
        fit = FittedMotion(tk, vk, sk, sk, 0.0, 0.0)
        f = (tk[:-1, None] + np.diff(tk)[:, None] * grid).ravel()
        u_fit = fit.evaluate(f)[:, 0]
        speed = np.linalg.norm(table.curve.derivative(u_fit), axis=1) * np.abs(fit.derivative(f)[:, 0])
        speed_err = (np.abs(speed - motion.target_speed(f)) / peak).reshape(len(tk) - 1, -1).max(axis=1)
        pos_err = np.linalg.norm(table.curve.evaluate(u_fit) - motion.position(f), axis=1).reshape(len(tk) - 1, -1).max(axis=1)
        bad = ((speed_err > 0.8 * speed_tol) | (pos_err > position_tol)) & (np.diff(tk) > 2 * _min_step(a, b))
        if not bad.any():
            return FittedMotion(tk, vk, sk, sk, float(speed_err.max()), float(pos_err.max()))
        ratio = np.maximum(speed_err / (0.8 * speed_tol), pos_err / position_tol)[bad]
        a_bad, h_bad = tk[:-1][bad], np.diff(tk)[bad]
        parts = np.clip(np.minimum(np.ceil(1.25 * np.cbrt(ratio)), h_bad // _min_step(a, b)), 2, 64).astype(int)
        extra = np.concatenate([a_bad[k] + h_bad[k] * np.arange(1, n) / n for k, n in enumerate(parts)])
        required, start = np.concatenate([required, extra]), tk
    raise ValueError(f"cannot reach speed within {speed_tol:.2%} with at most {max_knots} knots")
