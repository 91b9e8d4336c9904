"""Rigid bodies that collide: impacts of a body's vertices on a level ground or on triangles (static or moving),
resolved by impulses with restitution and Coulomb friction at the contact points (so an off-centre contact
makes the body spin), between torque-free flights integrated exactly per axis (`rigid.free_rotation`).

Each step every body flies freely (x + v·t + g·t²/2, the splitting rotation); a body whose vertices would end
the step behind a surface has its time of impact found by bisection, its contacts (the vertices within
`contact_tol` of a surface) get sequential impulses (normal impulses ≥ 0 aiming at −e·uₙ, or 0 below
`rest_speed`, friction impulses within μ times the normal one), and it flies on for the rest of the step, up to
`max_impacts` times. A vertex still behind a surface after that is pushed out along the surface normal.

With `faces` (each body's triangles) the body's sharp edges meet the triangles' sharp edges and the triangles'
sharp vertices meet the body's faces too (`edge_contact`: a box across a ridge, a spike under a box), in the same
bisection, impulses and push-out; the vertex pairs then leave out a triangle whose plane a vertex starts behind.
Without `faces` the contacts are at the body's vertices only (a body's edge on a collider's edge, or a collider's
vertex on a body's face, is not detected).

Assumptions: bodies are convex-ish (the far side of a sharp edge is the middle of its two faces), triangles are
two-sided (the side the body's centre starts a sub-step on is the outside of a vertex pair), and a vertex is
inside the ground when it is below it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from . import collide, edge_contact
from .rigid import Trajectory, _axis_rotation, _bodies, _matrix, _sequence, _state, check_run

BISECTIONS = 24
SETTLE = 1e-3


@dataclass
class Surfaces:
    """What the bodies collide with: a level ground at height z (or None) and triangles per step (S, T, 3, 3)
    (S = 1: static)."""
    ground: Optional[float] = None
    triangles: Optional[np.ndarray] = None

    def at(self, step: int, frac: np.ndarray) -> Optional[np.ndarray]:
        """Triangles at `frac` (B,) of the way through a step, per body (B, T, 3, 3); None without triangles."""
        if self.triangles is None:
            return None
        if len(self.triangles) == 1:
            return self.triangles[0][None]
        a, b = self.triangles[step], self.triangles[step + 1]
        return a[None] + np.asarray(frac)[:, None, None, None] * (b - a)[None]

    def grid(self, step: int) -> collide.Broadphase:
        """The broadphase of the triangles' boxes over a step (both ends), built once for static triangles."""
        key = 0 if len(self.triangles) == 1 else step
        cache = self.__dict__.setdefault("_grids", {})
        if key not in cache:
            cache.clear()
            a, b = self.triangles[key], self.triangles[min(key + 1, len(self.triangles) - 1)]
            cache[key] = collide.Broadphase(np.minimum(a.min(axis=1), b.min(axis=1)),
                                            np.maximum(a.max(axis=1), b.max(axis=1)))
        return cache[key]

    def speed(self, step: int, h: float) -> float:
        """The largest speed of a triangle's corner over the step (0 for static triangles)."""
        if self.triangles is None or len(self.triangles) == 1:
            return 0.0
        return float(np.linalg.norm(self.triangles[step + 1] - self.triangles[step], axis=-1).max()) / h

    def velocity(self, step: int, h: float) -> Optional[np.ndarray]:
        """Each triangle's velocity over the step (its centroid's), (T, 3)."""
        if self.triangles is None or len(self.triangles) == 1:
            return None if self.triangles is None else np.zeros((self.triangles.shape[1], 3))
        return (self.triangles[step + 1].mean(axis=1) - self.triangles[step].mean(axis=1)) / h


@dataclass
class ContactRun:
    """A contact run: the trajectory and every impact (body, time, point, normal, impulse magnitude)."""
    trajectory: Trajectory
    impacts: list = field(default_factory=list)


def tri_distances(q: np.ndarray, t: np.ndarray, side: np.ndarray,
                  face: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance (P,) of points q (P, 3) to triangles t (P, 3, 3), by the plane on the side `side` within the
    triangle's prism, else to its nearest edge or corner; the unit normal (P, 3) toward the outside; and the
    signed distance to the triangle's plane (≤ the distance; negative distances need it negative, and unlike the
    distance, which jumps where a point behind the plane leaves the triangle's prism, it is 1-Lipschitz). `face`:
    the triangles' unit normals (`_unit_faces`) when known."""
    cp = collide.closest_points(q, t[:, 0], t[:, 1], t[:, 2])
    if face is None:
        face = _unit_faces(t)
    off = q - cp
    plane = np.einsum("ij,ij->i", q - t[:, 0], face)
    inside = np.linalg.norm(off - plane[:, None] * face, axis=1) <= 1e-12 * (1.0 + np.abs(q).max(axis=1))
    length = np.linalg.norm(off, axis=1)
    d = np.where(inside, side * plane, length)
    n = np.where(inside[:, None], side[:, None] * face, off / np.maximum(length, 1e-300)[:, None])
    return d, n, side * plane


def _unit_faces(t: np.ndarray) -> np.ndarray:
    """Unit normals (P, 3) of triangles (P, 3, 3) by their winding."""
    face = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    face /= np.linalg.norm(face, axis=1, keepdims=True)
    return face


def _pair_distances(p: np.ndarray, side: np.ndarray, tris: np.ndarray,
                    pairs: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """tri_distances of each candidate pair's vertex of p (B, K, 3) to its triangle, on the side the pair
    started on."""
    pb, pk, pt = pairs
    return tri_distances(p[pb, pk], tris[pb if len(tris) > 1 else np.zeros_like(pb), pt], side)


def _distances(p: np.ndarray, side: np.ndarray, tris: Optional[np.ndarray], pairs: tuple, ground: Optional[float],
               feats: Optional[tuple] = None, ids: Optional[np.ndarray] = None,
               fpairs: Optional[edge_contact.FeaturePairs] = None) -> tuple[np.ndarray, ...]:
    """Signed distance (B, K) of every vertex p (B, K, 3) to the nearest surface, its unit normal (B, K, 3) toward
    the outside, the triangle index (−1: the ground, −2: none) and the contact points (the vertices). `side`
    holds the start side of each candidate pair; pairs = (body, vertex, triangle) index arrays of the
    candidates. With the bodies' features (`feats`, bodies `ids`, their pairs `fpairs`) the edge and face slots
    of `edge_contact` follow the K vertices in each array (B, K + E + F)."""
    dist, normal, which = _vertex_distances(p, side, tris, pairs, ground)
    if feats is None or fpairs is None:
        return dist, normal, which, p
    fd, fn, fpt, fw = edge_contact.slot_distances(feats[0], ids, p, tris, fpairs)
    return (np.concatenate([dist, fd], axis=1), np.concatenate([normal, fn], axis=1),
            np.concatenate([which, fw], axis=1), np.concatenate([p, fpt], axis=1))


def _vertex_distances(p: np.ndarray, side: np.ndarray, tris: Optional[np.ndarray], pairs: tuple,
                      ground: Optional[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The vertices' part of `_distances`."""
    b, k = p.shape[:2]
    dist = np.full((b, k), np.inf)
    normal = np.zeros((b, k, 3))
    which = np.full((b, k), -2)
    if ground is not None:
        dist = p[..., 2] - ground
        normal[..., 2] = 1.0
        which[:] = -1
    pb, pk, pt = pairs
    if tris is None or len(pb) == 0:
        return dist, normal, which
    d, n, _ = _pair_distances(p, side, tris, pairs)
    flat = pb * k + pk
    order = np.lexsort((d, flat))
    first = order[np.r_[True, flat[order][1:] != flat[order][:-1]]]
    fb, fk = pb[first], pk[first]
    better = d[first] < dist[fb, fk]
    fb, fk, first = fb[better], fk[better], first[better]
    dist[fb, fk], normal[fb, fk], which[fb, fk] = d[first], n[first], pt[first]
    return dist, normal, which


def _near_pairs(st: "_Bodies", ids: np.ndarray, pairs: tuple, side: np.ndarray, tris: Optional[np.ndarray],
                tau: np.ndarray, g: np.ndarray, tol: np.ndarray, tri_speed: float, feats: Optional[tuple] = None,
                fpairs: Optional[edge_contact.FeaturePairs] = None) -> tuple[tuple, np.ndarray, np.ndarray, object]:
    """The candidate pairs of bodies `ids` that can get behind their triangle within a flight of tau: a pair's
    distance is negative only while its plane distance is, which changes no faster than the vertex and the
    triangle move, so a pair whose plane distance at the start exceeds how far they can travel
    ((|v| + |ω|max·r + triangle speed)·τ + |g|τ²/2, |ω|max = |L|/Imin) stays outside all along; the others (and
    their sides), for the bisection of the time of impact; and each body's bound on that rate over the flight.
    The feature pairs (`fpairs`) are kept the same way by the distance between their features."""
    pb = pairs[0]
    omega = np.linalg.norm(st.m[ids], axis=1) / st.moments[ids].min(axis=1)
    reach = np.linalg.norm(st.hull[ids], axis=2).max(axis=1)
    speed = np.linalg.norm(st.v[ids], axis=1) + omega * reach + tri_speed
    rate = 1.01 * (speed + float(np.linalg.norm(g)) * tau)
    if tris is None or not (len(pb) or (fpairs is not None and (len(fpairs.eb) or len(fpairs.fb)))):
        return pairs, side, rate, fpairs
    *_, verts = st.flight(ids, np.zeros(len(ids)), g, order=2)
    travel = speed * tau + 0.5 * float(np.linalg.norm(g)) * tau * tau
    reach_of = 1.01 * travel + 2.0 * tol + 1e-9
    if len(pb):
        _, _, d0 = _pair_distances(verts, side, tris, pairs)
        keep = d0 <= reach_of[pb]
        pairs, side = tuple(a[keep] for a in pairs), side[keep]
    if fpairs is not None:
        _, se, sf = edge_contact.min_signed(feats[0], ids, verts, tris, fpairs, len(ids))
        fpairs = fpairs.edge_keep(se <= reach_of[fpairs.eb]).face_keep(sf <= reach_of[fpairs.fb])
    return pairs, side, rate, fpairs


class _Bodies:
    """Per-body state and constants of a contact run (component-major where the hot loop wants it)."""

    def __init__(self, mass, moments, hull, x, v, q, m):
        self.mass, self.moments, self.hull = mass, moments, hull
        self.x, self.v, self.q, self.m = x, v, q, m

    def flight(self, ids: np.ndarray, tau: np.ndarray, g: np.ndarray, order: int = 4) -> tuple[np.ndarray, ...]:
        """Poses of bodies `ids` after free flight of tau (per body): centres, velocities, quats, momenta,
        world vertices (order 2: the cheaper rotation, for the bisection)."""
        x = self.x[ids] + self.v[ids] * tau[:, None] + 0.5 * g * (tau * tau)[:, None]
        v = self.v[ids] + g * tau[:, None]
        q, m = _flow(self.q[ids], self.m[ids], self.moments[ids], tau, order)
        verts = x[:, None] + np.einsum("bij,bkj->bki", _matrix(q), self.hull[ids])
        return x, v, q, m, verts


def _flow(q: np.ndarray, m: np.ndarray, moments: np.ndarray, tau: np.ndarray,
          order: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """rigid.free_rotation with a time per body (B,): each exact axis rotation takes its own angle."""
    qq, mm = np.array(q.T), np.array(m.T)
    inv = 1.0 / moments.T
    for axis, f in _sequence(order):
        _axis_rotation(qq, mm, inv, axis, f * tau)
    qq /= np.sqrt((qq * qq).sum(axis=0))
    return qq.T, mm.T


def simulate(mass: np.ndarray, moments: np.ndarray, hull: np.ndarray, centres: np.ndarray, velocities: np.ndarray,
             quats: np.ndarray, omega: np.ndarray, h: float, steps: int, gravity=(0.0, 0.0, -9.81),
             surfaces: Surfaces = Surfaces(ground=0.0), restitution: float | np.ndarray = 0.5,
             friction: float | np.ndarray = 0.5, rest_speed: Optional[float] = None, max_impacts: int = 4,
             iterations: int = 10, t0: float = 0.0, step: Callable[[int], None] = lambda done: None,
             faces: Optional[list] = None) -> ContactRun:
    """Integrate B bodies (principal moments, vertices `hull` (B, K, 3) in the principal frame about the centre
    of mass) for `steps` steps of h under gravity, colliding with `surfaces`; quats map principal frame → world,
    omega is the world angular velocity at the start. With `faces` (per body its triangles (F, 3) as indices
    into its hull) the bodies' edges meet the triangles' edges and the triangles' vertices meet the bodies' faces
    too (`edge_contact`); without, only the vertices collide."""
    mass, moments = _bodies(mass, moments)
    nb = len(mass)
    hull = np.asarray(hull, dtype=np.float64)
    if hull.ndim != 3 or hull.shape[0] != nb or hull.shape[2] != 3 or hull.shape[1] < 1 or not np.isfinite(hull).all():
        raise ValueError(f"hull must be finite (B, K, 3) vertices for B = {nb} bodies, got {hull.shape}")
    x, v, q, w = _state(nb, centres, velocities, quats, omega)
    g, steps = check_run(nb, gravity, h, steps)
    e, mu = collide.contact_settings(nb, restitution, friction)
    tris = surfaces.triangles
    if tris is not None:
        tris = np.asarray(tris, dtype=np.float64)
        if tris.ndim == 3:
            tris = tris[None]
        if tris.ndim != 4 or tris.shape[2:] != (3, 3) or len(tris) not in (1, steps + 1) or not np.isfinite(tris).all():
            raise ValueError(f"triangles must be finite (T, 3, 3) or ({steps + 1}, T, 3, 3), got {np.shape(tris)}")
    surf = Surfaces(surfaces.ground, tris)
    feats = None
    if faces is not None and tris is not None:
        feats = (edge_contact.body_features(hull, list(faces)), edge_contact.collider_features(tris[0]))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    m = np.einsum("bji,bj->bi", _matrix(q), w) * moments
    st = _Bodies(mass, moments, hull, x, v, q, m)
    size = np.linalg.norm(hull, axis=2).max(axis=1)
    tol_c = 1e-4 * size + 1e-9
    slow = rest_speed if rest_speed is not None else 2.0 * float(np.linalg.norm(g)) * h + 1e-9
    out = Trajectory(t0 + h * np.arange(steps + 1), np.empty((steps + 1, nb, 3)), np.empty((steps + 1, nb, 3)),
                     np.empty((steps + 1, nb, 4)), np.empty((steps + 1, nb, 3)), np.empty((steps + 1, nb, 3)))
    run = ContactRun(out)

    def record(i: int) -> None:
        r = _matrix(st.q)
        out.centres[i], out.velocities[i], out.quats[i] = st.x, st.v, st.q
        out.omega[i] = np.einsum("bij,bj->bi", r, st.m / moments)
        out.momentum[i] = np.einsum("bij,bj->bi", r, st.m)

    record(0)
    every = np.arange(nb)
    for i in range(steps):
        *_, start_verts = st.flight(every, np.zeros(nb), g)
        start_centres = st.x.copy()
        wtri = surf.velocity(i, h)
        tri_speed = surf.speed(i, h)
        kick = _resting(st, start_verts, surf, i, tol_c, wtri, g, h, mu, slow, iterations, feats)
        done = np.zeros(nb)
        active = np.arange(nb)
        for it in range(max_impacts + 1):
            if not len(active):
                break
            tau = (1.0 - done[active]) * h
            xe, ve, qe, me, verts = st.flight(active, tau, g)
            pairs, side, fpairs = _candidates(st, active, verts, surf, i, done[active], feats=feats)
            dist, _, _, _ = _distances(verts, side, surf.at(i, np.ones(len(active))), pairs, surf.ground, feats,
                                       active, fpairs)
            hit = (dist.min(axis=1) < -tol_c[active]) & (it < max_impacts)
            free = active[~hit]
            st.x[free], st.v[free], st.q[free], st.m[free] = xe[~hit], ve[~hit], qe[~hit], me[~hit]
            done[free] = 1.0
            if not hit.any():
                break
            ids = active[hit]
            lo, hi = np.zeros(len(ids)), tau[hit]
            sub_pairs = _subset(pairs, hit)
            sub_side = side[hit[pairs[0]]] if len(pairs[0]) else side
            sub_f = None if fpairs is None else fpairs.subset(hit)
            sub_pairs, sub_side, rate, sub_f = _near_pairs(st, ids, sub_pairs, sub_side, surf.at(i, done[ids]), hi, g,
                                                           tol_c[ids], tri_speed, feats, sub_f)
            lo, hi = _bisect(st, ids, lo, hi, g, surf, i, done[ids], h, sub_pairs, sub_side, rate, tol_c[ids], feats,
                             sub_f)
            xc, vc, qc, mc, vert_c = st.flight(ids, lo, g)
            st.x[ids], st.v[ids], st.q[ids], st.m[ids] = xc, vc, qc, mc
            dc, nc, wc, vert_c = _distances(vert_c, sub_side, surf.at(i, done[ids] + lo / h), sub_pairs, surf.ground,
                                            feats, ids, sub_f)
            touching = dc < tol_c[ids, None] + 1e-9
            tri_v = np.zeros(dc.shape + (3,))
            if wtri is not None:
                tri_v = np.where((wc >= 0)[..., None], wtri[np.maximum(wc, 0)], 0.0)
            impulses = _impulses(st, ids, vert_c, nc, touching, tri_v, e, mu, slow, iterations)
            for j, b in enumerate(ids):
                if impulses[j] > 0:
                    k = np.flatnonzero(touching[j])
                    run.impacts.append((int(b), float(t0 + i * h + done[b] * h + lo[j]), vert_c[j, k].mean(axis=0),
                                        nc[j, k].mean(axis=0), float(impulses[j])))
            done[ids] = done[ids] + lo / h
            active = ids
        if kick is not None:
            st.v[kick[0]] += kick[1]
            st.m[kick[0]] += np.einsum("bji,bj->bi", _matrix(st.q[kick[0]]), kick[2])
        _push_out(st, surf, i, tol_c, (start_verts, start_centres), feats)
        if not (np.isfinite(st.x).all() and np.isfinite(st.q).all()):
            raise ValueError(f"the rigid-body contact run diverged at t = {t0 + (i + 1) * h:.6g} s")
        record(i + 1)
        step(i + 1)
    return run


def _bisect(st: _Bodies, ids: np.ndarray, lo: np.ndarray, hi: np.ndarray, g: np.ndarray, surf: Surfaces, i: int,
            done: np.ndarray, h: float, pairs: tuple, side: np.ndarray, rate: np.ndarray,
            tol: np.ndarray, feats: Optional[tuple] = None,
            fpairs: Optional[edge_contact.FeaturePairs] = None) -> tuple[np.ndarray, np.ndarray]:
    """Times of impact of bodies `ids` by up to BISECTIONS halvings of [lo, hi] (outside at lo, inside at hi), a body's
    ending once it can move no more than SETTLE × its contact tolerance over its bracket (`rate` × (hi − lo)):
    finer moves no contact point by more than that, and a contact counts within the whole tolerance. After each
    halving the pairs whose plane distance exceeds their body's `rate` × the new interval (+ 2 tol) are dropped:
    they cannot get behind within it, so the outcome is that of testing every pair, at the cost of the near ones."""
    pb, pk, pt = pairs
    nb = len(ids)
    target = SETTLE * tol
    # static triangles: each pair's triangle and its normal gathered once, pruned with the pairs
    fixed = surf.triangles is not None and len(surf.triangles) == 1 and len(pb) > 0
    if fixed:
        tp = surf.triangles[0][pt]
        fp = _unit_faces(tp)
    for _ in range(BISECTIONS):
        run = rate * (hi - lo) > target
        if not run.any():
            break
        mid = 0.5 * (lo + hi)
        *_, vm = st.flight(ids, mid, g, order=2)
        low = np.full(nb, np.inf) if surf.ground is None else (vm[..., 2] - surf.ground).min(axis=1)
        tris = surf.at(i, done + mid / h)
        if fixed and len(pb):
            d, _, plane = tri_distances(vm[pb, pk], tp, side, fp)
            np.minimum.at(low, pb, d)
        elif tris is not None and len(pb):
            d, _, plane = _pair_distances(vm, side, tris, (pb, pk, pt))
            np.minimum.at(low, pb, d)
        if fpairs is not None and tris is not None:
            flow, se, sf = edge_contact.min_signed(feats[0], ids, vm, tris, fpairs, nb)
            low = np.minimum(low, flow)
        inside = low < 0
        hi, lo = np.where(inside & run, mid, hi), np.where(~inside & run, mid, lo)
        if tris is not None and len(pb):
            keep = plane <= rate[pb] * (hi - lo)[pb] + 2.0 * tol[pb] + 1e-9
            pb, pk, pt, side = pb[keep], pk[keep], pt[keep], side[keep]
            if fixed:
                tp, fp = tp[keep], fp[keep]
        if fpairs is not None and tris is not None:
            reach = rate * (hi - lo) + 2.0 * tol + 1e-9
            fpairs = fpairs.edge_keep(se <= reach[fpairs.eb]).face_keep(sf <= reach[fpairs.fb])
    return lo, hi


def _subset(pairs: tuple, hit: np.ndarray) -> tuple:
    """The candidate pairs of the bodies flagged in `hit` (positions among the active ones), renumbered."""
    pb, pk, pt = pairs
    if not len(pb):
        return pairs
    renum = np.cumsum(hit) - 1
    keep = hit[pb]
    return renum[pb[keep]], pk[keep], pt[keep]


def _candidates(st: _Bodies, active: np.ndarray, verts_end: np.ndarray, surf: Surfaces, i: int,
                frac: np.ndarray, verts0: Optional[np.ndarray] = None,
                centres: Optional[np.ndarray] = None,
                feats: Optional[tuple] = None) -> tuple[tuple, np.ndarray, object]:
    """(body, vertex, triangle) candidates whose boxes over the sub-step overlap, with the outside of each pair:
    the side of the triangle's plane the body's centre is on at the start of the sub-step (or `centres`); and
    with the bodies' features (`feats`) their edge and face pairs (`edge_contact.pairs`), else None."""
    empty = (np.zeros(0, int), np.zeros(0, int), np.zeros(0, int))
    none = None if feats is None else edge_contact.empty_pairs()
    if surf.triangles is None:
        return empty, np.zeros(0), none
    if verts0 is None:
        verts0 = st.x[active][:, None] + np.einsum("bij,bkj->bki", _matrix(st.q[active]), st.hull[active])
        centres = st.x[active]
    t0 = surf.at(i, frac)
    lo = np.minimum(verts0.min(axis=1), verts_end.min(axis=1))
    hi = np.maximum(verts0.max(axis=1), verts_end.max(axis=1))
    pad = 1e-3 * (hi - lo).max(axis=1, keepdims=True) + 1e-9
    # one broadphase over the step's triangle boxes (both ends), then per (body, triangle) all its vertices
    pb, pt = surf.grid(i).pairs(lo - pad, hi + pad)
    if not len(pb):
        return empty, np.zeros(0), none
    reach = None
    if feats is not None:
        # how far behind its feature a pair may start and still have come from outside within the sub-step: the
        # vertices' and the triangles' travel over it, the pad and twice the contact tolerance
        reach = np.linalg.norm(verts_end - verts0, axis=2).max(axis=1) + pad[:, 0] + surf.speed(i, 1.0) \
            + 2e-4 * feats[0].size[active]
    fpairs = None if feats is None else edge_contact.pairs(feats[0], feats[1], active, verts0, verts_end, t0, pb,
                                                           pt, pad[:, 0], reach)
    k = st.hull.shape[1]
    pb, pt = np.repeat(pb, k), np.repeat(pt, k)
    pk = np.tile(np.arange(k), len(pb) // k)
    tri0 = t0[pb if len(t0) > 1 else np.zeros_like(pb), pt]
    face = np.cross(tri0[:, 1] - tri0[:, 0], tri0[:, 2] - tri0[:, 0])
    centre = verts0.mean(axis=1) if centres is None else centres
    s = np.sign(np.einsum("ij,ij->i", centre[pb] - tri0[:, 0], face))
    side = np.where(s == 0, 1.0, s)
    if feats is not None:
        # with the features, a vertex farther behind a triangle's plane at the start than it can travel is no contact
        # of it: inside a convex collider near an edge the deepest face is not the one the vertex came through
        plane = side * np.einsum("ij,ij->i", verts0[pb, pk] - tri0[:, 0], face) / np.linalg.norm(face, axis=1)
        keep = plane >= -reach[pb]
        pb, pk, pt, side = pb[keep], pk[keep], pt[keep], side[keep]
    return (pb, pk, pt), side, fpairs


def _resting(st: _Bodies, verts: np.ndarray, surf: Surfaces, i: int, tol_c: np.ndarray, wtri: Optional[np.ndarray],
             g: np.ndarray, h: float, mu: np.ndarray, slow: float, iterations: int,
             feats: Optional[tuple] = None) -> Optional[tuple]:
    """Contact forces of the vertices resting on a surface at the step's start (touching, not hitting faster
    than `slow`): impulses that stop them sinking over the step under gravity, with friction; half of them
    applied now (in place), the other half returned (bodies, Δv, ΔL world) for the step's end, so that they
    act as constant forces over the step."""
    every = np.arange(len(st.mass))
    pairs, side, fpairs = _candidates(st, every, verts, surf, i, np.zeros(len(every)), feats=feats)
    d, n, w, verts = _distances(verts, side, surf.at(i, np.zeros(len(every))), pairs, surf.ground, feats, every,
                                fpairs)
    omega = np.einsum("bij,bj->bi", _matrix(st.q), st.m / st.moments)
    tri_v0 = np.zeros(d.shape + (3,)) if wtri is None else np.where((w >= 0)[..., None], wtri[np.maximum(w, 0)], 0.0)
    un = np.einsum("bkj,bkj->bk", st.v[:, None] + np.cross(omega[:, None], verts - st.x[:, None]) - tri_v0, n)
    touching = (d < tol_c[:, None] + 1e-9) & (un >= -slow)
    if not touching.any():
        return None
    ids = np.flatnonzero(touching.any(axis=1))
    tri_v = np.zeros(d.shape + (3,))
    if wtri is not None:
        tri_v = np.where((w >= 0)[..., None], wtri[np.maximum(w, 0)], 0.0)
    v0, m0 = st.v[ids].copy(), st.m[ids].copy()
    st.v[ids] += g * h
    _impulses(st, ids, verts[ids], n[ids], touching[ids], tri_v[ids], np.zeros(len(st.mass)), mu, math.inf,
              iterations)
    dv = st.v[ids] - v0 - g * h
    dl = np.einsum("bij,bj->bi", _matrix(st.q[ids]), st.m[ids] - m0)
    st.v[ids], st.m[ids] = v0 + 0.5 * dv, m0 + 0.5 * (st.m[ids] - m0)
    return ids, 0.5 * dv, 0.5 * dl


def _impulses(st: _Bodies, ids: np.ndarray, verts: np.ndarray, normals: np.ndarray, touching: np.ndarray,
              tri_v: np.ndarray, e: np.ndarray, mu: np.ndarray, slow: float, iterations: int) -> np.ndarray:
    """Sequential impulses at the touching vertices of bodies `ids` (velocities and momenta updated in place):
    normal impulses ≥ 0 aiming at −e·uₙ (0 below `slow`), friction within μ of them; the total normal impulse
    per body."""
    r_mat = _matrix(st.q[ids])
    inv_world = np.einsum("bij,bj,bkj->bik", r_mat, 1.0 / st.moments[ids], r_mat)
    mass = st.mass[ids]
    v = st.v[ids].copy()
    L = np.einsum("bij,bj->bi", r_mat, st.m[ids])
    arm = verts - st.x[ids][:, None]
    nb, nk = touching.shape

    w = _mv(inv_world, L)
    u0 = np.einsum("bkj,bkj->bk", v[:, None] + np.cross(w[:, None], arm) - tri_v, normals)
    target = np.where(-u0 > slow, -e[ids, None] * u0, 0.0)
    jn = np.zeros((nb, nk))
    jt = np.zeros((nb, nk, 3))
    active_k = [k for k in np.flatnonzero(touching.any(axis=0))]
    inv_m = 1.0 / mass
    # per contact, constant over the sweeps: r × n, I⁻¹(r × n) and the normal effective mass
    pre = {}
    for k in active_k:
        n, r = normals[:, k], arm[:, k]
        rn = _cross(r, n)
        irn = _mv(inv_world, rn)
        pre[k] = (n, r, rn, irn, inv_m + _dot(_cross(irn, r), n))
    scale = 1e-12 * (mass * (np.linalg.norm(v, axis=1) + 1.0)).max()
    for _ in range(iterations):
        change = 0.0
        for k in active_k:
            on = touching[:, k]
            n, r, rn, irn, kn = pre[k]
            un = _dot(v + _cross(w, r) - tri_v[:, k], n)
            new = np.maximum(jn[:, k] + (target[:, k] - un) / kn, 0.0)
            d = np.where(on, new - jn[:, k], 0.0)
            jn[:, k] += d
            v += (d * inv_m)[:, None] * n
            w += d[:, None] * irn
            u = v + _cross(w, r) - tri_v[:, k]
            ut = u - _dot(u, n)[:, None] * n
            speed = np.sqrt(_dot(ut, ut))
            tdir = ut / np.maximum(speed, 1e-300)[:, None]
            irt = _mv(inv_world, _cross(r, tdir))
            kt = inv_m + _dot(_cross(irt, r), tdir)
            want = jt[:, k] - (speed / kt)[:, None] * tdir
            cap = mu[ids] * jn[:, k]
            mag = np.sqrt(_dot(want, want))
            want = want * np.minimum(1.0, cap / np.maximum(mag, 1e-300))[:, None]
            dt = np.where(on[:, None], want - jt[:, k], 0.0)
            jt[:, k] += dt
            v += dt * inv_m[:, None]
            w += _mv(inv_world, _cross(r, dt))
            change = max(change, float(np.abs(d).max()), float(np.abs(dt).max()))
        if change <= scale:
            break
    L = _mv(np.linalg.inv(inv_world), w)
    st.v[ids] = v
    st.m[ids] = np.einsum("bji,bj->bi", r_mat, L)
    return jn.sum(axis=1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (B, 3) arrays (np.cross costs more for such small arrays)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products of (B, 3) arrays."""
    return (a * b).sum(axis=1)


def _mv(m: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Matrix-vector products of (B, 3, 3) and (B, 3)."""
    return (m @ x[:, :, None])[:, :, 0]


def _push_out(st: _Bodies, surf: Surfaces, i: int, tol_c: np.ndarray, verts0: tuple,
              feats: Optional[tuple] = None) -> None:
    """Move bodies whose vertices end the step behind a surface (sides as at the step's start, `verts0`) back out
    along the deepest vertex's normal, and remove their velocity into it."""
    ids = np.arange(len(st.mass))
    *_, verts = st.flight(ids, np.zeros(len(ids)), np.zeros(3))
    pairs, side, fpairs = _candidates(st, ids, verts, surf, i, np.zeros(len(ids)), verts0[0], verts0[1], feats)
    d, n, _, _ = _distances(verts, side, surf.at(i, np.ones(len(ids))), pairs, surf.ground, feats, ids, fpairs)
    deep = d.argmin(axis=1)
    depth = d[ids, deep]
    bad = depth < -tol_c
    if bad.any():
        st.x[bad] += (-depth[bad])[:, None] * n[ids[bad], deep[bad]]
        un = np.einsum("bi,bi->b", st.v[bad], n[ids[bad], deep[bad]])
        st.v[bad] -= np.minimum(un, 0.0)[:, None] * n[ids[bad], deep[bad]]
