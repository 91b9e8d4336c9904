"""Particles (spheres of a radius) colliding with triangle meshes, static or moving, with restitution and friction.

Detection is continuous: within a step each particle moves along the chord of its (constant-acceleration)
parabola and the first time its sphere touches a triangle is solved exactly for that chord (face plane, edge
cylinders, vertex spheres), so no step can carry it through a wall however thin. Moving colliders are given as
triangles per step; within a step each triangle is taken to translate with its centroid's velocity (a rotating
or deforming collider is exact only at the steps; a final push-out keeps every sphere outside the triangles at
the end of each step). Triangles are two-sided: there is no inside, only the sides of each triangle.

Response: at an impact the normal relative velocity vn becomes −e·vn (0 below `rest_speed`), and the
tangential one loses up to μ·(1+e)|vn| (Coulomb impulse). A sphere resting on a triangle (within `skin`, not
leaving) gets the contact force instead: the normal acceleration is removed and kinetic friction μ·|aₙ| opposes
the sliding, or static friction holds it. The free flight x += v·h + a·h²/2, v += a·h is exact for constant
accelerations (gravity) and first order for forces that vary along the step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np

Accel = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
BROADPHASE_BUDGET_BYTES = 32e6
NO_HIT = np.inf
BRUTE_PAIRS = 4_000  # boxes × triangles up to which all pairs are tested (beyond: the grid, same pairs; it is the
# faster one from about 3000: 0.15 against 1.9 ms for 4 boxes on 8000 triangles, 0.2 against 12 ms for 10 on 20000)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products of (P, 3) arrays."""
    return np.einsum("ij,ij->i", a, b)


def closest_points(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Closest point of each triangle (a, b, c) to each point p, row by row (Ericson's region tests)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    bp = p - b
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    cp = p - c
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    denom = va + vb + vc
    with np.errstate(divide="ignore", invalid="ignore"):
        v = vb / denom
        w = vc / denom
        out = a + ab * v[:, None] + ac * w[:, None]
        regions = [
            (d1 <= 0) & (d2 <= 0), (d3 >= 0) & (d4 <= d3), (d6 >= 0) & (d5 <= d6),
            (vc <= 0) & (d1 >= 0) & (d3 <= 0), (vb <= 0) & (d2 >= 0) & (d6 <= 0),
            (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),
        ]
        values = [
            a, b, c, a + ab * (d1 / (d1 - d3))[:, None], a + ac * (d2 / (d2 - d6))[:, None],
            b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))[:, None],
        ]
    for mask, value in zip(reversed(regions), reversed(values)):
        out = np.where(mask[:, None], value, out)
    return out


def _ray_sphere(w0: np.ndarray, d: np.ndarray, r: np.ndarray, approach_tol: np.ndarray) -> np.ndarray:
    """First σ ≥ 0 with |w0 + σd| = r (inf if none); σ = 0 when already within r and approaching."""
    aa = _dot(d, d)
    bb = 2 * _dot(d, w0)
    cc = _dot(w0, w0) - r * r
    disc = bb * bb - 4 * aa * cc
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (-bb - np.sqrt(np.maximum(disc, 0.0))) / (2 * aa)
    s = np.where((disc >= 0) & (aa > 0) & (s >= 0), s, NO_HIT)
    return np.where((cc <= 0) & (bb < -approach_tol), 0.0, s)


def sweep(p0: np.ndarray, d: np.ndarray, r: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """First fraction σ ∈ [0, 1] of the chord p0 → p0 + d at which a sphere of radius r touches the triangle,
    row by row; inf where it does not touch within the chord or is leaving."""
    tol = 1e-12 * (np.linalg.norm(d, axis=1) + r)
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    s0, sd = _dot(p0 - a, n), _dot(d, n)
    side = np.where(s0 != 0, np.sign(s0), -np.sign(sd))
    with np.errstate(divide="ignore", invalid="ignore"):
        sf = np.where(np.abs(s0) <= r, 0.0, (side * r - s0) / sd)
    ok = (side * sd < -tol) & (sf >= 0)
    sf = np.where(ok, sf, 0.0)
    q = p0 + sf[:, None] * d - (side * r)[:, None] * n
    u = np.cross(b - a, q - a)
    v = np.cross(c - b, q - b)
    w = np.cross(a - c, q - c)
    inside = (_dot(u, n) >= 0) & (_dot(v, n) >= 0) & (_dot(w, n) >= 0)
    best = np.where(ok & inside, sf, NO_HIT)
    for e0, e1 in ((a, b), (b, c), (c, a)):
        ev = e1 - e0
        ll = _dot(ev, ev)
        w0 = p0 - e0
        dp = d - ev * (_dot(d, ev) / ll)[:, None]
        wp = w0 - ev * (_dot(w0, ev) / ll)[:, None]
        s = _ray_sphere(wp, dp, r, tol)
        t = _dot(w0 + np.where(np.isfinite(s), s, 0.0)[:, None] * d, ev) / ll
        best = np.minimum(best, np.where((t >= 0) & (t <= 1), s, NO_HIT))
        best = np.minimum(best, _ray_sphere(w0, d, r, tol))
    return np.where(best <= 1.0, best, NO_HIT)


def _brute_pairs(lo: np.ndarray, hi: np.ndarray, tlo: np.ndarray, thi: np.ndarray,
                 ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Box-overlap pairs of the particles `ids` against every triangle, in chunks within BROADPHASE_BUDGET_BYTES."""
    rows = max(1, int(BROADPHASE_BUDGET_BYTES // (4 * max(len(tlo), 1))))
    pi, ti = [np.zeros(0, int)], [np.zeros(0, int)]
    for i0 in range(0, len(ids), rows):
        sel = ids[i0:i0 + rows]
        m = ((lo[sel, None] <= thi[None]) & (hi[sel, None] >= tlo[None])).all(axis=2)
        i, t = np.nonzero(m)
        pi.append(sel[i])
        ti.append(t)
    return np.concatenate(pi), np.concatenate(ti)


def _cells(c0: np.ndarray, c1: np.ndarray, dims: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every grid cell of the boxes spanning cells c0..c1 (inclusive): (linear cell id, box index) pairs."""
    span = c1 - c0 + 1
    n = span.prod(axis=1)
    owner = np.repeat(np.arange(len(c0)), n)
    local = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    sx, sy = span[owner, 0], span[owner, 1]
    ix = c0[owner, 0] + local % sx
    iy = c0[owner, 1] + (local // sx) % sy
    iz = c0[owner, 2] + local // (sx * sy)
    return ix + dims[0] * (iy + dims[1] * iz), owner


class Broadphase:
    """Box-overlap candidates against a fixed set of triangle boxes (tlo, thi), built once and queried per step.

    Small problems are tested all against all; larger ones through a uniform grid of cells about the typical
    triangle's size (at most 8 cells per triangle): each box is listed in the cells it spans and only boxes
    sharing a cell are compared. Particle boxes spanning more than a quarter of the grid go all against all.
    """

    def __init__(self, tlo: np.ndarray, thi: np.ndarray) -> None:
        self.tlo, self.thi = tlo, thi
        self.origin, self.top = tlo.min(axis=0), thi.max(axis=0)
        cell = max(float(np.median((thi - tlo).max(axis=1))), 1e-9 * float((self.top - self.origin).max()), 1e-300)
        dims = np.maximum(1, np.ceil((self.top - self.origin) / cell).astype(np.int64))
        while dims.prod() > 8 * len(tlo):
            cell *= 1.5
            dims = np.maximum(1, np.ceil((self.top - self.origin) / cell).astype(np.int64))
        self.cell, self.dims = cell, dims
        t0, t1 = self._span(tlo, thi)
        tc, tt = _cells(t0, t1, dims)
        order = np.argsort(tc, kind="stable")
        self.tc, self.tt = tc[order], tt[order]

    def _span(self, l: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First and last grid cell of each box, clipped to the grid."""
        c0 = np.clip(np.floor((l - self.origin) / self.cell).astype(np.int64), 0, self.dims - 1)
        c1 = np.clip(np.floor((h - self.origin) / self.cell).astype(np.int64), 0, self.dims - 1)
        return c0, c1

    def pairs(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(particle, triangle) index pairs whose boxes overlap."""
        tlo, thi = self.tlo, self.thi
        p_all = np.arange(len(lo))
        if len(lo) * len(tlo) <= BRUTE_PAIRS:
            return _brute_pairs(lo, hi, tlo, thi, p_all)
        near = p_all[((lo <= self.top) & (hi >= self.origin)).all(axis=1)]
        c0, c1 = self._span(lo[near], hi[near])
        big = (c1 - c0 + 1).prod(axis=1) > max(1, self.dims.prod() // 4)
        pb, tb = _brute_pairs(lo, hi, tlo, thi, near[big])
        small = near[~big]
        pc, owner = _cells(c0[~big], c1[~big], self.dims)
        first, last = np.searchsorted(self.tc, pc, "left"), np.searchsorted(self.tc, pc, "right")
        count = last - first
        pi = np.repeat(small[owner], count)
        ti = self.tt[np.repeat(first, count) + np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)]
        key = np.unique(pi.astype(np.int64) * len(tlo) + ti)
        pi, ti = key // len(tlo), key % len(tlo)
        keep = ((lo[pi] <= thi[ti]) & (hi[pi] >= tlo[ti])).all(axis=1)
        return np.concatenate([pi[keep], pb]), np.concatenate([ti[keep], tb])


def candidate_pairs(lo: np.ndarray, hi: np.ndarray, tlo: np.ndarray, thi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(particle, triangle) index pairs whose boxes overlap (a one-off `Broadphase`)."""
    if len(lo) == 0 or len(tlo) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    return Broadphase(tlo, thi).pairs(lo, hi)


@dataclass
class Collisions:
    """A collision run: sampled positions and velocities (steps+1, N, 3), and per step the impacts and the
    particles resting on a triangle."""
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    impacts: list = field(default_factory=list)
    resting: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    contacts: list = field(default_factory=list)
    """Every impact in time order: (particle, triangle, time, position, velocity in, velocity out)."""


def _colliders(triangles: np.ndarray, steps: int) -> np.ndarray:
    """Triangles (T, 3, 3) static or (steps+1, T, 3, 3) per step, checked; the per-step view."""
    tri = np.asarray(triangles, dtype=np.float64)
    if tri.ndim == 3:
        tri = np.broadcast_to(tri, (steps + 1,) + tri.shape)
    if tri.ndim != 4 or tri.shape[0] != steps + 1 or tri.shape[2:] != (3, 3) or tri.shape[1] < 1:
        raise ValueError(f"triangles must be (T, 3, 3) or ({steps + 1}, T, 3, 3), got {np.shape(triangles)}")
    if not np.isfinite(tri).all():
        raise ValueError("triangle coordinates must be finite")
    area = np.linalg.norm(np.cross(tri[0, :, 1] - tri[0, :, 0], tri[0, :, 2] - tri[0, :, 0]), axis=1)
    if (area <= 1e-14 * max(np.abs(tri[0]).max(), 1.0) ** 2).any():
        raise ValueError(f"{int((area <= 0).sum() or 1)} degenerate (zero-area) triangles: remove them first")
    return tri


def _nearest(x: np.ndarray, r: np.ndarray, tri: np.ndarray, reach: np.ndarray,
             grid: Broadphase) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per particle: distance to the nearest triangle within `reach` (inf if none), its unit normal (closest
    point → centre) and the triangle's index (−1 if none)."""
    n = len(x)
    pi, ti = grid.pairs(x - reach[:, None], x + reach[:, None])
    dist, normal, which = np.full(n, np.inf), np.zeros((n, 3)), np.full(n, -1)
    if len(pi) == 0:
        return dist, normal, which
    cp = closest_points(x[pi], tri[ti, 0], tri[ti, 1], tri[ti, 2])
    off = x[pi] - cp
    dd = np.linalg.norm(off, axis=1)
    order = np.lexsort((dd, pi))
    first = order[np.r_[True, pi[order][1:] != pi[order][:-1]]]
    face = np.cross(tri[ti[first], 1] - tri[ti[first], 0], tri[ti[first], 2] - tri[ti[first], 0])
    face /= np.linalg.norm(face, axis=1, keepdims=True)
    nrm = np.where((dd[first] > 1e-12 * (1 + r[pi[first]]))[:, None], off[first] / np.maximum(dd[first], 1e-300)[:, None],
                   face * np.where(_dot(off[first], face) < 0, -1.0, 1.0)[:, None])
    dist[pi[first]], normal[pi[first]], which[pi[first]] = dd[first], nrm, ti[first]
    return dist, normal, which


def contact_settings(count: int, restitution: "float | Sequence[float]",
                     friction: "float | Sequence[float]") -> tuple[np.ndarray, np.ndarray]:
    """Restitution and friction per body or particle (count,), each given once or per item, or ValueError unless
    every restitution lies in [0, 1] and every friction is finite and ≥ 0."""
    e = np.broadcast_to(np.asarray(restitution, dtype=np.float64), (count,)).copy()
    mu = np.broadcast_to(np.asarray(friction, dtype=np.float64), (count,)).copy()
    if not ((e >= 0).all() and (e <= 1).all() and (mu >= 0).all() and np.isfinite(mu).all()):
        raise ValueError(f"restitution must be within [0, 1] and friction finite and ≥ 0, got {e}, {mu}")
    return e, mu


def simulate(x0: np.ndarray, v0: np.ndarray, radius: float | np.ndarray, triangles: np.ndarray, h: float,
             steps: int, accel: Accel, restitution: float | np.ndarray = 0.5, friction: float | np.ndarray = 0.0,
             rest_speed: Optional[float] = None, max_impacts: int = 4, t0: float = 0.0,
             step: Callable[[int], None] = lambda done: None) -> Collisions:
    """Integrate N spheres for `steps` steps of h among triangles, static (T, 3, 3) or per step (steps+1, T, 3, 3).

    accel(t, x, v) -> (N, 3) accelerations (gravity, fields); restitution e ∈ [0, 1] and friction μ ≥ 0, a value
    or one per particle; rest_speed (default 2·|a|·h) is the impact speed below which a sphere stops bouncing
    and rests. step(i) is called after each step (a progress indicator).
    """
    x = np.array(x0, dtype=np.float64).reshape(-1, 3)
    v = np.array(v0, dtype=np.float64).reshape(-1, 3)
    n = len(x)
    r = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,)).astype(np.float64)
    if v.shape != x.shape or not (np.isfinite(x).all() and np.isfinite(v).all()):
        raise ValueError("positions and velocities must be finite (N, 3) arrays of the same shape")
    if not (np.isfinite(r).all() and (r > 0).all()):
        raise ValueError("every radius must be finite and positive")
    e, mu = contact_settings(n, restitution, friction)
    if not (math.isfinite(h) and h > 0) or int(steps) != steps or steps < 1:
        raise ValueError("time step must be positive and steps a positive integer")
    steps = int(steps)
    if (steps + 1) * n * 48 > 1e9:
        raise ValueError(f"{steps + 1} samples × {n} particles need {(steps + 1) * n * 48 / 1e6:.0f} MB, over 1 GB")
    tris = _colliders(triangles, steps)
    static = np.asarray(triangles).ndim == 3
    grid = _grid(tris[0], tris[0]) if static else None
    out = Collisions(t0 + h * np.arange(steps + 1), np.empty((steps + 1, n, 3)), np.empty((steps + 1, n, 3)))
    out.positions[0], out.velocities[0] = x, v
    resting_counts = np.zeros(steps, int)
    for i in range(steps):
        t = t0 + i * h
        a = np.array(accel(t, x, v), dtype=np.float64).reshape(n, 3)
        if not np.isfinite(a).all():
            raise ValueError(f"the accelerations are not finite at t = {t:g}")
        tri0, tri1 = tris[i], tris[i + 1]
        wtri = np.zeros((len(tri0), 3)) if static else (tri1.mean(axis=1) - tri0.mean(axis=1)) / h
        if not static:
            grid = _grid(tri0, tri1)
        slow = rest_speed if rest_speed is not None else 2.0 * np.linalg.norm(a, axis=1) * h + 1e-9
        slow = np.broadcast_to(slow, (n,))
        skin = 1e-6 * r + 1e-9
        x, v, a, resting = _rest(x, v, a, r, tri0, wtri, skin, slow, mu, h, grid)
        resting_counts[i] = int(resting.sum())
        x, v, hits, events = _advance(x, v, a, r, tri0, tri1, wtri, h, e, mu, slow, max_impacts, grid)
        x, v = _push_out(x, v, r, tri1, wtri, skin, grid)
        out.impacts.append(hits)
        out.contacts.extend((p, tr, t + dt, pos, vi, vo) for p, tr, dt, pos, vi, vo in events)
        out.positions[i + 1], out.velocities[i + 1] = x, v
        step(i + 1)
    out.resting = resting_counts
    return out


def _grid(tri0: np.ndarray, tri1: np.ndarray) -> Broadphase:
    """The broadphase of one step: each triangle's box over its positions at both ends of the step."""
    return Broadphase(np.minimum(tri0.min(axis=1), tri1.min(axis=1)), np.maximum(tri0.max(axis=1), tri1.max(axis=1)))


def _rest(x: np.ndarray, v: np.ndarray, a: np.ndarray, r: np.ndarray, tri: np.ndarray, wtri: np.ndarray,
          skin: np.ndarray, slow: np.ndarray, mu: np.ndarray, h: float, grid: Broadphase) -> tuple[np.ndarray, ...]:
    """Contact forces on spheres resting on a triangle: normal acceleration removed, Coulomb friction applied."""
    dist, nrm, which = _nearest(x, r, tri, r + skin, grid)
    w = np.where((which >= 0)[:, None], wtri[np.maximum(which, 0)], 0.0)
    u = v - w
    un, an = _dot(u, nrm), _dot(a, nrm)
    rest = (dist <= r + skin) & (np.abs(un) <= slow) & (an < 0)
    if not rest.any():
        return x, v, a, rest
    v, a = v.copy(), a.copy()
    k = rest
    nk = nrm[k]
    v[k] -= un[k, None] * nk
    a[k] -= an[k, None] * nk
    ut = u[k] - un[k, None] * nk
    speed = np.linalg.norm(ut, axis=1)
    limit = mu[k] * np.abs(an[k])
    at = a[k]
    at_mag = np.linalg.norm(at, axis=1)
    stick = (speed <= limit * h) & (at_mag <= limit)
    dirn = np.where((speed > 0)[:, None], ut / np.maximum(speed, 1e-300)[:, None],
                    at / np.maximum(at_mag, 1e-300)[:, None])
    a[k] = np.where(stick[:, None], 0.0, at - limit[:, None] * dirn)
    v[k] = np.where(stick[:, None], v[k] - ut, v[k])
    return x, v, a, rest


def _advance(x: np.ndarray, v: np.ndarray, a: np.ndarray, r: np.ndarray, tri0: np.ndarray, tri1: np.ndarray,
             wtri: np.ndarray, h: float, e: np.ndarray, mu: np.ndarray, slow: np.ndarray,
             max_impacts: int, grid: Broadphase) -> tuple[np.ndarray, np.ndarray, list, list]:
    """Free flight over one step with continuous detection and an impulse at each impact.

    The first touch is found on the chord of the step's parabola, then its time refined on the parabola against
    the tangent plane at the touch (exact for faces); after max_impacts impacts in a step the rest of it is
    dropped. Also returns the impacts as (particle, triangle, time into the step, position, v in, v out).
    """
    x, u = x.copy(), v.copy()
    done = np.zeros(len(x))
    hits: list = []
    events: list = []
    active = np.arange(len(x))
    for it in range(max_impacts + 1):
        tau = (1.0 - done[active]) * h
        d = u[active] * tau[:, None] + 0.5 * a[active] * (tau * tau)[:, None]
        p0 = x[active]
        end = p0 + d
        reach = r[active, None]
        lo, hi = np.minimum(p0, end) - reach, np.maximum(p0, end) + reach
        pi, ti = grid.pairs(lo, hi)
        sigma = np.full(len(active), NO_HIT)
        tri_hit = np.full(len(active), -1)
        if len(pi):
            frac = done[active][pi][:, None, None]
            tp = tri0[ti] + frac * (tri1[ti] - tri0[ti])
            rel = d[pi] - wtri[ti] * tau[pi, None]
            s = sweep(p0[pi], rel, r[active][pi], tp[:, 0], tp[:, 1], tp[:, 2])
            order = np.lexsort((s, pi))
            first = order[np.r_[True, pi[order][1:] != pi[order][:-1]]]
            sigma[pi[first]] = s[first]
            tri_hit[pi[first]] = ti[first]
        hit = np.isfinite(sigma)
        miss = ~hit
        ids = active[miss]
        x[ids] = end[miss]
        u[ids] = u[ids] + a[ids] * tau[miss, None]
        done[ids] = 1.0
        if not hit.any():
            break
        ids, s, tk, tt = active[hit], sigma[hit], tau[hit], tri_hit[hit]
        tc = s * tk
        frac = (done[ids] + s * (1.0 - done[ids]))[:, None, None]
        tp = tri0[tt] + frac * (tri1[tt] - tri0[tt])
        chord = p0[hit] + s[:, None] * d[hit]
        cp = closest_points(chord, tp[:, 0], tp[:, 1], tp[:, 2])
        off = chord - cp
        nrm = off / np.maximum(np.linalg.norm(off, axis=1), 1e-300)[:, None]
        t_hit = _on_parabola(p0[hit] - cp + wtri[tt] * tc[:, None], u[ids] - wtri[tt], a[ids], nrm, r[ids], tc, tk)
        dt = t_hit[:, None]
        x[ids] = p0[hit] + u[ids] * dt + 0.5 * a[ids] * dt * dt
        u[ids] = u[ids] + a[ids] * dt
        s = t_hit / tk
        rel = u[ids] - wtri[tt]
        vn = _dot(rel, nrm)
        incoming = vn < 0
        vn_new = np.where(-vn > slow[ids], -e[ids] * vn, 0.0)
        dvn = np.where(incoming, vn_new - vn, 0.0)
        ut = rel - vn[:, None] * nrm
        speed = np.linalg.norm(ut, axis=1)
        dvt = np.minimum(mu[ids] * dvn, speed)
        v_in = u[ids].copy()
        u[ids] = u[ids] + dvn[:, None] * nrm - (dvt / np.maximum(speed, 1e-300))[:, None] * ut
        hits.extend(zip(ids.tolist(), tt.tolist(), (-vn).tolist()))
        when = done[ids] * h + t_hit
        events.extend((int(p), int(tr), float(w), x[p].copy(), v_in[j], u[p].copy())
                      for j, (p, tr, w) in enumerate(zip(ids, tt, when)) if incoming[j])
        done[ids] = done[ids] + s * (1.0 - done[ids])
        active = ids
    return x, u, hits, events


def _on_parabola(offset: np.ndarray, rel_v: np.ndarray, a: np.ndarray, n: np.ndarray, r: np.ndarray,
                 t_chord: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Time of the touch on the parabola itself: the first root in [0, τ] of
    (offset + rel_v·t + a·t²/2)·n = r, the contact's tangent plane moving with the triangle (exact for faces);
    the chord's time where there is none."""
    qa, qb, qc = 0.5 * _dot(a, n), _dot(rel_v, n), _dot(offset, n) - r
    disc = qb * qb - 4 * qa * qc
    root = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        lin = np.where(qb != 0, -qc / qb, np.inf)
        r1 = np.where(np.abs(qa) > 1e-300, (-qb - root) / (2 * qa), lin)
        r2 = np.where(np.abs(qa) > 1e-300, (-qb + root) / (2 * qa), lin)
    r1 = np.where((r1 >= 0) & (r1 <= tau) & (disc >= 0), r1, np.inf)
    r2 = np.where((r2 >= 0) & (r2 <= tau) & (disc >= 0), r2, np.inf)
    t = np.minimum(r1, r2)
    return np.where(np.isfinite(t) & (qc >= 0), t, t_chord)


def _push_out(x: np.ndarray, v: np.ndarray, r: np.ndarray, tri: np.ndarray, wtri: np.ndarray,
              skin: np.ndarray, grid: Broadphase) -> tuple[np.ndarray, np.ndarray]:
    """Move spheres that end a step inside a triangle's reach (a collider that turned or deformed within the
    step) back to touching it, and remove their approaching normal velocity."""
    dist, nrm, which = _nearest(x, r, tri, r, grid)
    inside = dist < r - skin
    if not inside.any():
        return x, v
    x, v = x.copy(), v.copy()
    k = inside
    x[k] += (r[k] - dist[k])[:, None] * nrm[k]
    un = _dot(v[k] - wtri[which[k]], nrm[k])
    v[k] -= np.minimum(un, 0.0)[:, None] * nrm[k]
    return x, v
