"""Spheres against triangles: bounce apexes against h·e²ᵏ, a ball sliding down a 30° ramp against the analytic
motion with friction μ (and held by static friction), fast particles at a thin wall, a moving floor, and the
geometric primitives against brute-force references."""

from __future__ import annotations

import math

import numpy as np
import pytest

from keyanim_addon.core.dynamics import collide

G = 9.81


def gravity(t, x, v):
    return np.broadcast_to([0.0, 0.0, -G], x.shape)


def quad(corners: np.ndarray) -> np.ndarray:
    """Two triangles (2, 3, 3) of the quadrilateral with corners in order."""
    c = np.asarray(corners, dtype=np.float64)
    return np.array([[c[0], c[1], c[2]], [c[0], c[2], c[3]]])


FLOOR = quad([[-50, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0]])


def test_closest_points_and_sweeps_match_brute_force():
    rng = np.random.default_rng(2)
    n = 300
    a, b, c = (rng.normal(size=(n, 3)) for _ in range(3))
    p = rng.normal(size=(n, 3)) * 2
    cp = collide.closest_points(p, a, b, c)
    uv = rng.uniform(size=(20000, 2))
    uv = np.where(uv.sum(axis=1, keepdims=True) > 1, 1 - uv, uv)
    best_err = 0.0
    for i in range(0, n, 15):
        pts = a[i] + uv[:, :1] * (b[i] - a[i]) + uv[:, 1:] * (c[i] - a[i])
        brute = np.linalg.norm(pts - p[i], axis=1).min()
        best_err = max(best_err, np.linalg.norm(cp[i] - p[i]) - brute)
        assert np.linalg.norm(cp[i] - p[i]) <= brute + 1e-12
    d = rng.normal(size=(n, 3)) * 3
    r = np.full(n, 0.3)
    s = collide.sweep(p, d, r, a, b, c)
    worst = 0.0
    for i in range(n):
        ts = np.linspace(0, 1, 4001)
        pts = p[i] + ts[:, None] * d[i]
        dist = np.linalg.norm(pts - collide.closest_points(pts, *(np.broadcast_to(q[i], pts.shape) for q in (a, b, c))),
                              axis=1)
        touching = np.flatnonzero(dist <= 0.3)
        if np.isfinite(s[i]):
            worst = max(worst, abs(np.linalg.norm(p[i] + s[i] * d[i] - collide.closest_points(
                (p[i] + s[i] * d[i])[None], a[i:i + 1], b[i:i + 1], c[i:i + 1])[0]) - 0.3))
            if dist[0] > 0.3:
                assert len(touching) and abs(ts[touching[0]] - s[i]) <= 1 / 4000 + 1e-12
        else:
            assert len(touching) == 0 or dist[0] <= 0.3
    print(f"closest points ≤ brute force (by {best_err:.1e}); sweep contacts at distance r within {worst:.1e}; "
          f"{int(np.isfinite(s).sum())} of {n} chords touch")
    assert worst < 1e-9


def test_bounce_apexes_follow_h_e_squared_per_bounce():
    e, h0, r = 0.8, 2.0, 0.1
    run = collide.simulate([[0, 0, h0 + r]], [[0, 0, 0]], r, FLOOR, 1 / 240, 240 * 6, gravity, restitution=e)
    z, vz = run.positions[:, 0, 2] - r, run.velocities[:, 0, 2]
    level = z + vz ** 2 / (2 * G)  # the apex of the current flight, exact between impacts for constant gravity
    impacts = [k for k, hits in enumerate(run.impacts) if hits]
    apexes = [level[k + 1] for k in impacts[:6]]
    want = [h0 * e ** (2 * (k + 1)) for k in range(6)]
    errs = [abs(a / w - 1) for a, w in zip(apexes, want)]
    print("apexes " + ", ".join(f"{a:.5f}/{w:.5f}" for a, w in zip(apexes, want)) + f"; worst {max(errs):.1e}")
    assert max(errs) < 1e-9
    assert (z > -1e-9).all()


@pytest.mark.parametrize("mu", [0.0, 0.2, 0.4])
def test_ball_on_a_30_degree_ramp_slides_as_the_analytic_motion(mu):
    theta, r = math.radians(30.0), 0.25
    down = np.array([math.cos(theta), 0.0, -math.sin(theta)])
    normal = np.array([math.sin(theta), 0.0, math.cos(theta)])
    side = np.array([0.0, 1.0, 0.0])
    corners = [c * 40 * down + s * 40 * side for c, s in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    ramp = quad(corners)
    start = -20 * down + 0.3 * side + r * normal
    run = collide.simulate([start], [[0, 0, 0]], r, ramp, 0.01, 300, gravity, restitution=0.5, friction=mu)
    t = run.times
    acc = G * (math.sin(theta) - mu * math.cos(theta))
    along = (run.positions[:, 0] - start) @ down
    off = (run.positions[:, 0] - start) @ normal
    err = np.abs(along - 0.5 * acc * t ** 2).max()
    print(f"μ={mu}: along-ramp error {err:.1e} m after {along[-1]:.3f} m, off the surface {np.abs(off).max():.1e}, "
          f"resting {run.resting.min()}..{run.resting.max()} of 1")
    assert err < 1e-9 * max(1.0, along[-1]) and np.abs(off).max() < 1e-9


def test_static_friction_holds_the_ball_on_the_ramp():
    theta, r = math.radians(30.0), 0.25
    down = np.array([math.cos(theta), 0.0, -math.sin(theta)])
    normal = np.array([math.sin(theta), 0.0, math.cos(theta)])
    ramp = quad([c * 40 * down + s * 40 * np.array([0, 1.0, 0]) for c, s in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    run = collide.simulate([r * normal], [[0, 0, 0]], r, ramp, 0.01, 200, gravity, friction=math.tan(theta) + 0.05)
    moved = np.linalg.norm(run.positions[:, 0] - r * normal, axis=1).max()
    print(f"μ = tan 30° + 0.05: moved {moved:.1e} m in 2 s")
    assert moved < 1e-12


@pytest.mark.parametrize("speed", [50.0, 1e3, 1e5])
def test_a_fast_particle_never_passes_a_thin_wall(speed):
    wall = quad([[0, -1, -1], [0, 1, -1], [0, 1, 1], [0, -1, 1]])
    rng = np.random.default_rng(5)
    n = 200
    x0 = np.c_[rng.uniform(-3, -0.05, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n)]
    v0 = np.c_[np.full(n, speed), rng.normal(0, 0.1 * speed, (n, 2))]
    run = collide.simulate(x0, v0, 0.02, wall, 1 / 24, 48, lambda t, x, v: np.zeros_like(x), restitution=1.0)
    ys, zs = run.positions[..., 1], run.positions[..., 2]
    behind = (run.positions[..., 0] > 0) & (np.abs(ys) < 1) & (np.abs(zs) < 1)
    crossed = np.zeros(n, bool)
    for k in range(len(run.times) - 1):
        p, q = run.positions[k], run.positions[k + 1]
        s = p[:, 0] / np.where(p[:, 0] != q[:, 0], p[:, 0] - q[:, 0], np.inf)
        y = p[:, 1] + s * (q[:, 1] - p[:, 1])
        zc = p[:, 2] + s * (q[:, 2] - p[:, 2])
        crossed |= (p[:, 0] < 0) & (q[:, 0] >= 0) & (np.abs(y) < 1) & (np.abs(zc) < 1)
    nimp = sum(len(hs) for hs in run.impacts)
    print(f"{speed:g} m/s ({speed / 24:.0f} m per step): {nimp} impacts, {int(crossed.sum())} crossings")
    assert not crossed.any() and not behind.any() and nimp > 0


def test_a_ball_on_a_rising_floor_never_ends_a_step_inside_it():
    steps, h, r = 240, 1 / 120, 0.1
    lift = np.minimum(np.arange(steps + 1) * h, 1.0) * 3.0  # the floor rises 3 m in 1 s, then stops
    tris = FLOOR[None] + np.array([0, 0, 1.0]) * lift[:, None, None, None]
    run = collide.simulate([[0, 0, 1.0]], [[0, 0, 0]], r, tris, h, steps, gravity, restitution=0.3)
    gap = run.positions[:, 0, 2] - r - lift
    print(f"rising floor: lowest gap {gap.min():.1e} m, final {gap[-1]:.1e} m, speed at the end "
          f"{abs(run.velocities[-1, 0, 2]):.1e} m/s")
    assert gap.min() > -1e-9 and gap[-1] < 1e-6


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="radius"):
        collide.simulate([[0, 0, 1]], [[0, 0, 0]], 0.0, FLOOR, 0.01, 10, gravity)
    with pytest.raises(ValueError, match="restitution"):
        collide.simulate([[0, 0, 1]], [[0, 0, 0]], 0.1, FLOOR, 0.01, 10, gravity, restitution=1.5)
    with pytest.raises(ValueError, match="degenerate"):
        collide.simulate([[0, 0, 1]], [[0, 0, 0]], 0.1, np.zeros((1, 3, 3)), 0.01, 10, gravity)
    with pytest.raises(ValueError, match="triangles must be"):
        collide.simulate([[0, 0, 1]], [[0, 0, 0]], 0.1, np.zeros((4, 2, 3, 3)), 0.01, 10, gravity)


def test_the_grid_broadphase_finds_the_same_pairs_as_all_against_all():
    rng = np.random.default_rng(8)
    centres = rng.uniform(-10, 10, (20000, 3))
    tris = centres[:, None] + rng.normal(0, 0.1, (20000, 3, 3))
    tlo, thi = tris.min(axis=1), tris.max(axis=1)
    x = rng.uniform(-12, 12, (400, 3))
    r = rng.uniform(0.01, 1.0, 400)
    r[:4] = 9.0  # boxes spanning most of the grid go all against all
    lo, hi = x - r[:, None], x + r[:, None]
    grid = set(zip(*(v.tolist() for v in collide.candidate_pairs(lo, hi, tlo, thi))))
    brute = set(zip(*(v.tolist() for v in collide._brute_pairs(lo, hi, tlo, thi, np.arange(400)))))
    print(f"grid broadphase: {len(grid)} pairs, all against all {len(brute)}")
    assert grid == brute and len(brute) > 1000
