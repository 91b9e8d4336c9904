"""Particles under forces: gravity, point fields, drag, springs between particles and to a moving anchor.

State: positions x and velocities v, (N, 3) each, for N particles at once. Accelerations are functions
a(t, x, v) -> (N, 3) built from the force helpers below and summed with `combine`. Two integrators:
classic RK4 (4th order, the default) and semi-implicit (symplectic) Euler v += a·h, x += v·h
(1st order, energy-stable for undamped springs). Times are in seconds.

`follow_through` is the spring-mass-damper that makes an object lag behind and overshoot its keyed
motion: x'' = -ω0² (x - a(t)) - 2ζω0 (x' - a'(t)) + g, with ω0 = 2π·frequency and damping ratio ζ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

Accel = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
Anchor = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
METHODS = ("RK4", "SYMPLECTIC_EULER")


def _vec3(value: Sequence[float], name: str) -> np.ndarray:
    """A finite 3-vector; ValueError naming `name` otherwise."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise ValueError(f"{name} must be a finite 3-vector, got {value!r}")
    return arr


def _state(x: np.ndarray, name: str) -> np.ndarray:
    """Finite (N, 3) vectors (a copy); ValueError naming `name` otherwise."""
    arr = np.array(x, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != 3 or not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite (N, 3) vectors, got shape {np.shape(x)}")
    return arr


def gravity(g: Sequence[float] = (0.0, 0.0, -9.81)) -> Accel:
    """Uniform field: the same acceleration g on every particle."""
    g = _vec3(g, "gravity")
    return lambda t, x, v: np.broadcast_to(g, x.shape)


def point_field(center: Sequence[float], strength: float, softening: float = 1e-3) -> Accel:
    """Inverse-square field toward `center` (strength > 0 attracts, < 0 repels, like gravity or charge).

    a = strength · (c - x) / (|c - x|² + ε²)^(3/2), ε = softening keeps it finite at the centre.
    """
    c = _vec3(center, "center")
    if not (math.isfinite(strength) and softening >= 0 and math.isfinite(softening)):
        raise ValueError("strength must be finite and softening a finite non-negative length")

    def accel(t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        r = c - x
        d2 = np.einsum("ij,ij->i", r, r) + softening ** 2
        return strength * r / (d2 * np.sqrt(d2))[:, None]

    return accel


def drag(coefficient: float, wind: Sequence[float] = (0.0, 0.0, 0.0)) -> Accel:
    """Linear drag toward the wind velocity: a = -coefficient · (v - wind), coefficient in 1/s."""
    if not (coefficient >= 0 and math.isfinite(coefficient)):
        raise ValueError("drag coefficient must be finite and non-negative")
    w = _vec3(wind, "wind")
    return lambda t, x, v: -coefficient * (v - w)


def springs(pairs: np.ndarray, rest: np.ndarray, stiffness: np.ndarray, damping: np.ndarray,
            mass: np.ndarray) -> Accel:
    """Damped springs between particle pairs (S, 2): Hooke force along each spring plus damping of the
    stretch rate, divided by each particle's mass (N,). Stiffness and damping per spring (or scalars)."""
    pairs = np.asarray(pairs, dtype=np.int64)
    if pairs.ndim != 2 or pairs.shape[1] != 2 or (pairs[:, 0] == pairs[:, 1]).any():
        raise ValueError("spring pairs must be (S, 2) indices of two different particles")
    mass = np.asarray(mass, dtype=np.float64)
    if mass.ndim != 1 or not (mass > 0).all() or not np.isfinite(mass).all():
        raise ValueError("masses must be positive and finite, one per particle")
    if pairs.size and (pairs.min() < 0 or pairs.max() >= len(mass)):
        raise ValueError(f"spring pairs must index the {len(mass)} particles")
    rest, k, c = (np.broadcast_to(np.asarray(a, dtype=np.float64), (len(pairs),)) for a in (rest, stiffness, damping))
    if not ((rest >= 0).all() and (k >= 0).all() and (c >= 0).all()):
        raise ValueError("rest lengths, stiffness and damping must be non-negative")
    i, j = pairs[:, 0], pairs[:, 1]

    def accel(t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        d = x[j] - x[i]
        length = np.linalg.norm(d, axis=1)
        u = d / np.maximum(length, 1e-300)[:, None]
        rate = np.einsum("ij,ij->i", v[j] - v[i], u)
        f = (k * (length - rest) + c * rate)[:, None] * u
        out = np.zeros_like(x)
        np.add.at(out, i, f)
        np.add.at(out, j, -f)
        return out / mass[:, None]

    return accel


def combine(*accels: Accel, pinned: Optional[np.ndarray] = None) -> Accel:
    """The sum of several accelerations; particles flagged in `pinned` (N,) get none."""
    def accel(t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        total = np.zeros_like(x)
        for a in accels:
            total = total + a(t, x, v)
        if pinned is not None:
            total[np.asarray(pinned, dtype=bool)] = 0.0
        return total

    return accel


@dataclass(frozen=True)
class Plane:
    """A collider: the half-space behind the plane through `point` with unit `normal` is solid.

    A particle found behind it after a step is rewound to the moment it crossed (its normal motion over
    the step taken as uniformly accelerated), its normal velocity reversed and scaled by `restitution`,
    then moved on for the rest of the step; its tangential velocity is scaled by (1 - `friction`).
    Exact for a constant normal acceleration such as gravity on a level floor.
    """

    point: Sequence[float] = (0.0, 0.0, 0.0)
    normal: Sequence[float] = (0.0, 0.0, 1.0)
    restitution: float = 0.8
    friction: float = 0.0

    def __post_init__(self) -> None:
        n = _vec3(self.normal, "normal")
        if not np.linalg.norm(n) > 0:
            raise ValueError("the plane normal must not be zero")
        object.__setattr__(self, "normal", n / np.linalg.norm(n))
        object.__setattr__(self, "point", _vec3(self.point, "point"))
        if not (0 <= self.restitution <= 1 and 0 <= self.friction <= 1):
            raise ValueError("restitution and friction must be within 0..1")

    def apply(self, x0: np.ndarray, v0: np.ndarray, x1: np.ndarray, v1: np.ndarray,
              h: float) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities (N, 3) at the end of a step of length h from (x0, v0) to (x1, v1)."""
        x, v, _ = self.resolve(x0, v0, x1, v1, h)
        return x, v

    def resolve(self, x0: np.ndarray, v0: np.ndarray, x1: np.ndarray, v1: np.ndarray,
                h: float) -> tuple[np.ndarray, np.ndarray, Optional["Impacts"]]:
        """Like apply, and the impacts of the step (None if nothing hit)."""
        n = self.normal
        d1 = (x1 - self.point) @ n
        hit = d1 < 0
        if not hit.any():
            return x1, v1, None
        x, v = x1.copy(), v1.copy()
        d0 = np.maximum((x0[hit] - self.point) @ n, 0.0)
        u0, u1 = v0[hit] @ n, v1[hit] @ n
        acc = (u1 - u0) / h
        tau = _first_root(0.5 * acc, u0, d0, h)
        ui = u0 + acc * tau
        rest = h - tau
        u_out = np.where(ui < 0, -self.restitution * ui, ui)
        depth = np.maximum(u_out * rest + 0.5 * acc * rest ** 2, 0.0)
        tangential = v1[hit] - u1[:, None] * n
        x[hit] += (depth - d1[hit])[:, None] * n
        v[hit] = (1.0 - self.friction) * tangential + (u_out + acc * rest)[:, None] * n
        w = (tau / h)[:, None]
        t0_, t1_ = x0[hit] - (d0[:, None] * n), x1[hit] - (d1[hit][:, None] * n)
        at = t0_ + w * (t1_ - t0_)
        vt = (v0[hit] - u0[:, None] * n) + w * (tangential - (v0[hit] - u0[:, None] * n))
        v_in = vt + ui[:, None] * n
        v_out = (1.0 - self.friction) * vt + u_out[:, None] * n
        return x, v, Impacts(np.flatnonzero(hit), tau, at, v_in, v_out)


@dataclass(frozen=True)
class Impacts:
    """Particles that hit a collider within one step: indices, time into the step, where, velocity in and out."""

    index: np.ndarray
    tau: np.ndarray
    position: np.ndarray
    velocity_in: np.ndarray
    velocity_out: np.ndarray


def _first_root(a: np.ndarray, b: np.ndarray, c: np.ndarray, h: float) -> np.ndarray:
    """The first t in [0, h] with a t² + b t + c = 0 (c ≥ 0 before, negative at h); h if none is found."""
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = np.sqrt(np.maximum(b * b - 4 * a * c, 0.0))
        q = -0.5 * (b + np.copysign(disc, b))
        roots = np.stack([np.where(q != 0, c / q, np.inf), np.where(a != 0, q / a, np.inf)], axis=-1)
    roots = np.where((roots >= 0) & (roots <= h), roots, np.inf).min(axis=-1)
    linear = np.where(b < 0, -c / np.where(b < 0, b, -1.0), h)
    return np.clip(np.where(np.isfinite(roots), roots, linear), 0.0, h)


def integrate(accel: Accel, x0: np.ndarray, v0: np.ndarray, t0: float, t1: float, steps: int,
              method: str = "RK4", pinned: Optional[np.ndarray] = None, colliders: Sequence[Plane] = (),
              impacts: Optional[list] = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (steps+1,), positions and velocities (steps+1, N, 3) from t0 to t1 in equal steps.

    Pinned particles keep their start position and velocity zero; after each step every collider
    pushes the particles behind it back out. Each impact is appended to `impacts` (if a list is given)
    as (particle, time, position, velocity in, velocity out).
    """
    x, v = _state(x0, "positions"), _state(v0, "velocities")
    if x.shape != v.shape:
        raise ValueError(f"positions {x.shape} and velocities {v.shape} differ in shape")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0) or int(steps) < 1:
        raise ValueError("need finite t0 < t1 and at least one step")
    pin = np.zeros(len(x), dtype=bool) if pinned is None else np.asarray(pinned, dtype=bool)
    if pin.shape != (len(x),):
        raise ValueError(f"pinned needs one flag per particle ({len(x)})")
    v[pin] = 0.0
    a = combine(accel, pinned=pin)
    n = int(steps)
    h = (t1 - t0) / n
    times = t0 + h * np.arange(n + 1)
    xs, vs = np.empty((n + 1,) + x.shape), np.empty((n + 1,) + x.shape)
    xs[0], vs[0] = x, v
    for s in range(n):
        t = times[s]
        if method == "RK4":
            k1x, k1v = v, a(t, x, v)
            k2x, k2v = v + 0.5 * h * k1v, a(t + 0.5 * h, x + 0.5 * h * k1x, v + 0.5 * h * k1v)
            k3x, k3v = v + 0.5 * h * k2v, a(t + 0.5 * h, x + 0.5 * h * k2x, v + 0.5 * h * k2v)
            k4x, k4v = v + h * k3v, a(t + h, x + h * k3x, v + h * k3v)
            x = x + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
            v = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        else:
            v = v + h * a(t, x, v)
            x = x + h * v
        for plane in colliders:
            x, v, hits = plane.resolve(xs[s], vs[s], x, v, h)
            x[pin], v[pin] = xs[0][pin], 0.0
            if hits is not None and impacts is not None:
                for k, i in enumerate(hits.index):
                    if not pin[i]:
                        impacts.append((int(i), float(t + hits.tau[k]), hits.position[k], hits.velocity_in[k],
                                        hits.velocity_out[k]))
        if not (np.isfinite(x).all() and np.isfinite(v).all()):
            raise ValueError(f"the simulation diverged at t = {t + h:.6g} s: use more steps")
        xs[s + 1], vs[s + 1] = x, v
    return times, xs, vs


def steps_for(omega: float, duration: float, min_steps: int = 1, max_h_omega: float = 0.2) -> int:
    """Steps over `duration` so that ω·h ≤ max_h_omega (RK4 error about (ωh)⁴/120 per radian)."""
    if not (duration > 0 and omega >= 0 and math.isfinite(omega)):
        raise ValueError("need a positive duration and a finite non-negative ω")
    return max(int(min_steps), int(math.ceil(omega * duration / max_h_omega)))


def check_spring(frequency: float, damping_ratio: float,
                 gravity_accel: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """ValueError unless frequency > 0 and damping ratio >= 0 are finite; the gravity as an array."""
    if not (frequency > 0 and math.isfinite(frequency)):
        raise ValueError(f"frequency must be positive and finite, got {frequency}")
    if not (damping_ratio >= 0 and math.isfinite(damping_ratio)):
        raise ValueError(f"damping ratio must be non-negative and finite, got {damping_ratio}")
    return _vec3(gravity_accel, "gravity")


def follow_through(anchor: Anchor, t0: float, t1: float, frequency: float, damping_ratio: float,
                   gravity_accel: Sequence[float] = (0.0, 0.0, 0.0), steps: Optional[int] = None,
                   method: str = "RK4") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A mass on a spring-damper pulled along by an anchor(t) -> (positions (n, 3), velocities (n, 3)).

    Starts at the anchor with its velocity; returns times, positions and velocities (steps+1, 3). The anchor
    is evaluated once, vectorised, at every half step (all the times RK4 needs).
    """
    g = check_spring(frequency, damping_ratio, gravity_accel)
    omega = 2.0 * math.pi * frequency
    n = steps_for(omega, t1 - t0) if steps is None else int(steps)

    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0) or n < 1:
        raise ValueError("need finite t0 < t1 and at least one step")
    half = 0.5 * (t1 - t0) / n
    pa, va = (_state(a, "anchor") for a in anchor(t0 + half * np.arange(2 * n + 1)))
    if pa.shape != (2 * n + 1, 3) or va.shape != pa.shape:
        raise ValueError("the anchor must return (n, 3) positions and velocities for n times")

    def accel(t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        k = int(round((t - t0) / half))
        return -omega ** 2 * (x - pa[k]) - 2.0 * damping_ratio * omega * (v - va[k]) + g

    times, xs, vs = integrate(accel, pa[:1], va[:1], t0, t1, n, method)
    return times, xs[:, 0], vs[:, 0]


def fit_trajectory(frames: np.ndarray, positions: np.ndarray, slopes: np.ndarray,
                   tol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Few C1 Hermite keys (frames, values (K, m), slopes per frame) within tol of the piecewise Hermite
    through dense samples (frames (n,), positions and slopes (n, m)), e.g. a simulation's output."""
    from ..common.hermite_fit import fit_hermite, hermite_eval

    frames = np.asarray(frames, dtype=np.float64)
    x, s = np.asarray(positions, dtype=np.float64), np.asarray(slopes, dtype=np.float64)
    if frames.ndim != 1 or len(frames) < 2 or np.any(np.diff(frames) <= 0):
        raise ValueError("need at least two strictly increasing sample frames")
    if x.ndim != 2 or x.shape != s.shape or len(x) != len(frames):
        raise ValueError(f"positions and slopes must be (n, m) with n = {len(frames)}")
    if not (tol > 0 and np.isfinite(tol)):
        raise ValueError(f"tolerance must be positive, got {tol}")
    step = max(1, len(frames) // 16)
    return fit_hermite(lambda t: hermite_eval(t, frames, x, s), frames[0], frames[-1], tol,
                       initial=frames[::step])


def fit_with_breaks(frames: np.ndarray, positions: np.ndarray, slopes: np.ndarray, tol: float,
                    breaks: Sequence[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = (),
                    min_gap: float = 0.02) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """fit_trajectory split at breaks (frame, position, slope in, slope out), e.g. impacts: key frames,
    values, slopes in and slopes out; at a break the slopes differ, samples closer than min_gap frames
    to a break are dropped (Blender merges keys that close)."""
    frames = np.asarray(frames, dtype=np.float64)
    x, s = np.asarray(positions, dtype=np.float64), np.asarray(slopes, dtype=np.float64)
    cuts = sorted((float(f), np.asarray(p, float), np.asarray(a, float), np.asarray(b, float))
                  for f, p, a, b in breaks if frames[0] + min_gap < f < frames[-1] - min_gap)
    edges = [(frames[0], x[0], s[0], s[0])] + cuts + [(frames[-1], x[-1], s[-1], s[-1])]
    tk, vk, s_in, s_out = [], [], [], []
    for (fa, xa, _, out_a), (fb, xb, in_b, _) in zip(edges[:-1], edges[1:]):
        inside = (frames > fa + min_gap) & (frames < fb - min_gap)
        seg_f = np.concatenate([[fa], frames[inside], [fb]])
        seg_x = np.concatenate([xa[None], x[inside], xb[None]])
        seg_s = np.concatenate([out_a[None], s[inside], in_b[None]])
        kf, kv, ks = fit_trajectory(seg_f, seg_x, seg_s, tol)
        if tk:
            s_out[-1] = ks[0]
            kf, kv, ks = kf[1:], kv[1:], ks[1:]
        tk.extend(kf)
        vk.extend(kv)
        s_in.extend(ks)
        s_out.extend(ks)
    return np.array(tk), np.array(vk), np.array(s_in), np.array(s_out)

