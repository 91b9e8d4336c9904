"""Jointed bodies colliding by edges and faces, not only by vertices (core.dynamics.joints with `faces`, issue 17):
a rod hinged at one end (or on a ball joint) swings down onto a sharp ridge (a triangular prism) across it, onto a
collider's spike under its face, and onto another link's sharp edge; with its faces it stops on each (an independent
measure: how far the ridge's line, the spike's tip or the other link's edge lies inside the rod's box, every step),
where its vertices alone sank or passed through; the energy does not rise at the impacts."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from keyanim_addon.core.dynamics import joints as J
from keyanim_addon.core.dynamics import rigid
from keyanim_addon.core.dynamics.rigid_contact import Surfaces
from keyanim_addon.core.rotation.quaternion import matrix_to_quat, quat_to_matrix

from .test_joint_limits import H, still
from .test_joint_links import corners, faces

ROD = (1.0, 0.1, 0.1)
"""The rod's edge lengths: along x from its hinge at the origin (about y), released level."""
RIDGE_X, RIDGE_Z = 0.6, -0.3
"""Where the ridge line (along y) and the spike's tip are."""
STEPS = 220


def prism(x: float = RIDGE_X, top: float = RIDGE_Z, half: float = 0.2, base: float = -0.6,
          width: float = 0.5) -> np.ndarray:
    """A triangular prism lying along y (8 triangles): its sharp top edge at (x, ·, top), its base 2·half wide at
    z = base, from y = −width to width."""
    a, b, c = np.array([x - half, 0, base]), np.array([x + half, 0, base]), np.array([x, 0, top])
    y = np.array([0, width, 0])
    quads = [(a, c), (c, b), (b, a)]
    out = []
    for p, q in quads:
        out += [[p - y, q - y, q + y], [p - y, q + y, p + y]]
    out += [[a - y, b - y, c - y], [a + y, c + y, b + y]]
    return np.array(out)


def spike(x: float = RIDGE_X, top: float = RIDGE_Z, half: float = 0.15, base: float = -0.6) -> np.ndarray:
    """A square pyramid (6 triangles) with its tip up at (x, 0, top)."""
    tip = np.array([x, 0, top])
    c = [np.array([x + sx * half, sy * half, base]) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    out = [[c[k], c[(k + 1) % 4], tip] for k in range(4)]
    return np.array(out + [[c[0], c[2], c[1]], [c[0], c[3], c[2]]])


def rod_run(surfaces=None, with_faces: bool = True, others=(), steps: int = STEPS, e: float = 0.0,
            kind: str = "HINGE"):
    """The rod hinged at the origin about y (or on a ball joint there: `kind`), released level, with `others`
    (size, centre, rotation, density, hinge axis) hung on hinges through their centres. The run, its time per step
    (s), the masses and the principal moments."""
    bodies = [(ROD, np.array([ROD[0] / 2, 0, 0]), np.eye(3), 500.0, (0, 1, 0), np.zeros(3))]
    bodies += [(s, np.asarray(c, float), rot, rho, axis, np.asarray(c, float)) for s, c, rot, rho, axis in others]
    mass = [rho * np.prod(s) for s, _, _, rho, _, _ in bodies]
    moments = [np.diag(rigid.box_inertia(m, s)) for m, (s, *_) in zip(mass, bodies)]
    eye = (np.zeros(3), np.eye(3))
    joints = [J.make_joint(kind if k == 0 else "HINGE", -1, k, pivot, axis, eye, (c, rot))
              for k, (_, c, rot, _, axis, pivot) in enumerate(bodies)]
    quats = matrix_to_quat(np.array([rot for _, _, rot, *_ in bodies]))
    n = len(bodies)
    start = time.perf_counter()
    run = J.simulate(mass, moments, [c for _, c, *_ in bodies], np.zeros((n, 3)), quats, np.zeros((n, 3)), joints,
                     H, steps, kinematic=still(steps), hull=[corners(s) for s, *_ in bodies],
                     surfaces=surfaces, faces=[faces(s) for s, *_ in bodies] if with_faces else None,
                     restitution=e, friction=0.5)
    return run, (time.perf_counter() - start) / steps, mass, moments


def inside_rod(run, points: np.ndarray, body: int = 0, size=ROD) -> np.ndarray:
    """How deep the deepest of `points` (world (P, 3), or per step (S+1, P, 3)) lies inside the body's box at
    each step (≤ 0: outside), by the points' positions in its frame against its half sizes."""
    t = run.trajectory
    rot = quat_to_matrix(t.quats[:, body])
    pts = np.broadcast_to(points, (len(t.times),) + np.shape(points)[-2:])
    local = np.einsum("tji,tkj->tki", rot, pts - t.centres[:, body, None])
    return (np.array(size) / 2 - np.abs(local)).min(axis=2).max(axis=1)


def corners_inside_prism(run, tris: np.ndarray) -> np.ndarray:
    """How deep the rod's deepest corner lies inside the convex collider `tris` at each step (its planes)."""
    t = run.trajectory
    rot = quat_to_matrix(t.quats[:, 0])
    p = t.centres[:, 0, None] + np.einsum("tij,kj->tki", rot, corners(ROD))
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    centre = tris.reshape(-1, 3).mean(axis=0)
    n *= np.sign(np.einsum("ij,ij->i", tris[:, 0] - centre, n))[:, None]  # outward
    out = np.einsum("tkj,fj->tkf", p, n) - np.einsum("fj,fj->f", tris[:, 0], n)
    return (-out.max(axis=2)).max(axis=1)


def ridge_line(n: int = 4001) -> np.ndarray:
    return np.stack([np.full(n, RIDGE_X), np.linspace(-0.5, 0.5, n), np.full(n, RIDGE_Z)], axis=1)


def energy_rise(run, mass, moments) -> float:
    """The largest rise of the total energy across an impact (from the step before it to the step after it),
    relative to the energy the rod loses falling its half length."""
    e = J.energy(np.array(mass), np.array(moments), run.trajectory)
    t = run.trajectory.times
    rises = [e[np.searchsorted(t, hit[0]) + 1] - e[np.searchsorted(t, hit[0]) - 1] for hit in run.impacts]
    return max(rises, default=0.0) / (mass[0] * 9.81 * ROD[0] / 2)


def above_bottom(run, points: np.ndarray) -> float:
    """How far the highest of `points` (world (P, 3)) within the rod's footprint rises above its bottom face over
    the run (> 0: into the rod, not bounded by its thickness as `inside_rod` is)."""
    t = run.trajectory
    rot = quat_to_matrix(t.quats[:, 0])
    local = np.einsum("tji,tkj->tki", rot, points[None] - t.centres[:, 0, None])
    over = (np.abs(local[..., 0]) <= ROD[0] / 2) & (np.abs(local[..., 1]) <= ROD[1] / 2)
    return float(np.where(over, local[..., 2] + ROD[2] / 2, -np.inf).max())


@pytest.mark.parametrize("kind", ["HINGE", "BALL"])
def test_a_hinged_rod_swinging_onto_a_sharp_ridge_stops_on_it_where_its_vertices_sank(kind):
    tris = prism()
    run, per_step, mass, moments = rod_run(Surfaces(None, tris), kind=kind)
    # the vertices alone: the run stops at t = 0.281 s ("the joints could not be held": a corner deep in the prism)
    vertex, per_step_v, _, _ = rod_run(Surfaces(None, tris), with_faces=False, steps=100, kind=kind)
    deep = np.maximum(inside_rod(run, ridge_line()), corners_inside_prism(run, tris))
    sank = above_bottom(vertex, ridge_line())
    t = run.trajectory
    touch = np.flatnonzero(deep > -1e-6)
    last = t.times > t.times[-1] - 0.1
    rise = energy_rise(run, mass, moments)
    print(f"rod ({kind}) onto a ridge: touches at t = {t.times[touch[0]]:.4f} s, deepest point inside the other "
          f"{deep.max():+.1e} m (reported {run.penetration.max():.1e}); vertices only: the ridge {sank:.4f} m "
          f"above the rod's bottom face by t = {vertex.trajectory.times[-1]:.3f} s; resting spin "
          f"{np.abs(t.omega[last]).max():.1e} rad/s; energy rise {rise:.1e}; "
          f"{len(run.impacts)} impacts; joints {run.residual.max():.1e}; {per_step * 1e3:.2f} ms/step "
          f"(vertices only {per_step_v * 1e3:.2f})")
    assert len(touch) and sank > 0.05  # the vertices alone: the ridge 0.0701 m into the 0.1 m rod by t = 0.26 s
    assert deep.max() < 1e-9  # measured 1.4e-17 m hinged, 8.5e-16 m on the ball (2.8e-17, 9.2e-16 reported)
    assert np.abs(t.omega[last]).max() < 1e-9  # measured 1.4e-17, 5.6e-14 rad/s: it rests on the ridge
    assert rise < 0.0  # measured −0.38: the hit (e = 0) takes energy out
    assert run.residual.max() < 1e-10


def test_a_collider_spike_under_a_face_of_the_rod_stops_it():
    tris = spike()
    run, _, mass, moments = rod_run(Surfaces(None, tris))
    vertex, _, _, _ = rod_run(Surfaces(None, tris), with_faces=False, steps=100)
    tip = np.array([[RIDGE_X, 0.0, RIDGE_Z]])
    deep = np.maximum(inside_rod(run, tip), corners_inside_prism(run, tris))
    t = run.trajectory
    last = t.times > t.times[-1] - 0.1
    print(f"rod onto a spike: tip inside the rod at most {deep.max():+.1e} m (vertices only "
          f"{above_bottom(vertex, tip):.4f} m above its bottom face by t = {vertex.trajectory.times[-1]:.3f} s), "
          f"resting spin {np.abs(t.omega[last]).max():.1e} rad/s, "
          f"energy rise {energy_rise(run, mass, moments):.1e}, {len(run.impacts)} impacts")
    assert above_bottom(vertex, tip) > 0.05  # measured 0.0701 m into the rod by t = 0.26 s
    assert deep.max() < 1e-9  # measured 4.2e-17 m
    assert np.abs(t.omega[last]).max() < 1e-9  # measured 1.4e-17 rad/s
    assert energy_rise(run, mass, moments) < 0.0  # measured −0.38


@pytest.mark.parametrize("e", [0.0, 0.5])
def test_two_links_crossing_edge_to_edge_do_not_pass_through_each_other(e):
    """The rod swings onto a heavy bar along y turned 45° about its length (a sharp top edge), hung on a hinge
    through its centre: the rod's bottom edges cross the bar's top edge."""
    size, turn = (0.1, 1.0, 0.1), math.pi / 4
    c, s = math.cos(turn), math.sin(turn)
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    centre = (RIDGE_X, 0.0, RIDGE_Z - 0.05 * math.sqrt(2))
    bar = [(size, centre, rot, 5e4, (0, 1, 0))]
    run, per_step, mass, moments = rod_run(None, others=bar, e=e)
    vertex, per_step_v, _, _ = rod_run(None, with_faces=False, others=bar, e=e)

    def bar_edges(r):
        t = r.trajectory
        rb = quat_to_matrix(t.quats[:, 1])
        ys = np.linspace(-0.5, 0.5, 4001)
        # the bar's four long edges, in its frame at (±0.05, y, ±0.05)
        local = np.concatenate([np.stack([np.full_like(ys, sx), ys, np.full_like(ys, sz)], axis=1)
                                for sx in (-0.05, 0.05) for sz in (-0.05, 0.05)])
        return t.centres[:, 1, None] + np.einsum("tij,kj->tki", rb, local)

    deep = inside_rod(run, bar_edges(run))
    passed = inside_rod(vertex, bar_edges(vertex))
    rise = energy_rise(run, mass, moments)
    print(f"impacts (arrival, rebound): {[(round(i[4], 6), round(i[5], 6)) for i in run.impacts]}")
    print(f"links edge to edge (e = {e}): bar's edges inside the rod at most {deep.max():+.1e} m (vertices only "
          f"{passed.max():.4f} m), energy rise {rise:.1e}, {len(run.impacts)} impacts, joints "
          f"{run.residual.max():.1e}; {per_step * 1e3:.2f} ms/step (vertices only {per_step_v * 1e3:.2f})")
    assert passed.max() > 0.04  # the vertices alone: the bar's edge ≥ 0.049 m into the rod (0.05 saturates)
    assert deep.max() < 1e-9  # measured −8.6e-15 m (e = 0, resting on it), −4.3e-4 m (e = 0.5, bounced off)
    assert rise < 0.0  # measured −0.38 (e = 0), −0.070 (e = 0.5, the largest of its two hits)
    t_hit, body, point, normal, arrival, rebound = run.impacts[0]
    assert body == 0 and abs(rebound + e * arrival) < 1e-9 * arrival  # measured body 0, 4e-16 relative
    assert run.residual.max() < 1e-10
