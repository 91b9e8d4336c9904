"""Constraints (course section 6) against closed forms and independent references: projections onto planes,
spheres, polylines, Bézier paths (a dense reference) and triangles, aim angles, the polyhedron projection against
scipy's SLSQP; the solver on random satisfiable sets of 2-4 constraints (met to 1e-6) and on sets with a known
contradicting pair (named, on every frame, while the others still hold). Randomised cases run on fixed seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from keyanim_addon.core.constraints import geometry as geo
from keyanim_addon.core.constraints import kinds as k
from keyanim_addon.core.constraints import linear, solver
from keyanim_addon.core.constraints.aim import track_to

TOL = 1e-6


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_in_plane_is_the_orthogonal_projection():
    rng = np.random.default_rng(1)
    p0 = rng.normal(size=(50, 3)) * 3
    c, n = np.array([0.3, -1.0, 2.0]), _unit([1.0, 2.0, -0.5])
    sol = solver.solve([k.InPlane(point=c, normal=n)], p0)
    expected = p0 - ((p0 - c) @ n)[:, None] * n
    assert np.abs(sol.position - expected).max() < 1e-12
    one_side = solver.solve([k.InPlane(point=c, normal=n, side=1)], p0)
    above = (p0 - c) @ n >= 0
    assert np.abs(one_side.position[above] - p0[above]).max() == 0
    assert np.abs(one_side.position[~above] - expected[~above]).max() < 1e-12


def test_on_top_of_a_sphere_is_the_radial_projection_plus_the_shape_depth():
    rng = np.random.default_rng(2)
    p0 = rng.normal(size=(40, 3)) * 4
    centre, r = np.array([1.0, 2.0, -1.0]), 1.5
    origin = solver.solve([k.OnTop(surface="SPHERE", point=centre, radius=r)], p0)
    expected = centre + r * _unit(p0 - centre)
    assert np.abs(origin.position - expected).max() < 1e-12
    assert np.abs(geo.project_on_sphere(p0, centre, r) - expected).max() < 1e-12
    ball = 0.25 * _unit(rng.normal(size=(400, 3)))            # a ball of radius 0.25 around the origin
    ball = np.concatenate([ball, 0.25 * _unit(centre - p0)])  # with its exact contact points included
    res = solver.solve([k.OnTop(surface="SPHERE", point=centre, radius=r, shape=ball)], p0)
    assert np.abs(np.linalg.norm(res.position - centre, axis=1) - (r + 0.25)).max() < 1e-3  # sampled ball
    assert res.residuals.max() < TOL


def test_on_top_of_a_plane_rests_the_lowest_point():
    shape = np.array([[0.0, 0, -0.4], [0.3, 0, 0.2], [0, 0.5, 0.1]])
    rot = np.broadcast_to(np.eye(3), (3, 3, 3))
    p0 = np.array([[0.0, 0, 5], [1, 2, -3], [0, 0, 0.1]])
    sol = solver.solve([k.OnTop(surface="PLANE", point=[0, 0, 1.0], normal=[0, 0, 1], shape=shape)], p0, rot)
    assert np.abs(sol.position[:, 2] - 1.4).max() < 1e-12 and np.abs(sol.position[:, :2] - p0[:, :2]).max() == 0


def test_nearest_on_polyline_closed_form():
    v = np.array([[0.0, 0, 0], [2, 0, 0], [2, 2, 0]])
    p = np.array([[1.0, 1.0, 3.0], [3.0, 1.0, 0.0], [-1.0, -1.0, 0.0], [5.0, 5.0, 1.0]])
    expected = np.array([[1.0, 0, 0], [2, 1, 0], [0, 0, 0], [2, 2, 0]])
    assert np.abs(geo.nearest_on_polyline(p, v) - expected).max() < 1e-15


@pytest.mark.parametrize("seed", range(6))
def test_nearest_on_bezier_matches_a_dense_reference(seed):
    rng = np.random.default_rng(seed)
    segs = rng.normal(size=(3, 4, 3))
    segs[1:, 0] = segs[:-1, 3]
    p = rng.normal(size=(60, 3)) * 2
    q, s, t = geo.nearest_on_bezier(p, segs)
    dense_t = np.linspace(0, 1, 20001)
    dense = geo.bezier_eval(segs, np.repeat(np.arange(3), len(dense_t)), np.tile(dense_t, 3))
    ref = np.sqrt(((p[:, None] - dense[None]) ** 2).sum(-1)).min(axis=1)
    got = np.linalg.norm(p - q, axis=1)
    assert np.abs(geo.bezier_eval(segs, s, t) - q).max() == 0
    # the dense reference is at most (spacing / 2)² / (2·distance) above the true minimum; never below it
    assert (got <= ref + 1e-12).all() and (ref - got).max() < 1e-6


def test_triangle_heights_of_a_tilted_plane():
    a, b, c = 0.3, -0.2, 1.0
    xy = np.array([[-2.0, -2], [2, -2], [2, 2], [-2, 2]])
    corners = np.column_stack([xy, a * xy[:, 0] + b * xy[:, 1] + c])
    tris = corners[[[0, 1, 2], [0, 2, 3]]]
    pts = np.array([[0.5, 0.5, 9.0], [-1.9, 1.2, -4.0], [3.0, 0.0, 0.0]])
    h = geo.triangle_heights(pts, tris, np.array([0.0, 0, 1]))
    assert np.abs(h[:2] - (a * pts[:2, 0] + b * pts[:2, 1] + c)).max() < 1e-12 and np.isnan(h[2])


def test_aim_closed_form_and_angles():
    # a camera (looks along -Z, up +Y) at the origin aimed at +X with +Z up: -Z -> +X, +Y -> +Z, +X -> -Y
    rot = track_to(np.array([[1.0, 0, 0]]), np.array([0, 0, -1.0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0]),
                   np.eye(3)[None])
    assert np.abs(rot[0] - np.array([[0, 0, -1.0], [-1, 0, 0], [0, 1, 0]])).max() < 1e-15
    aim = k.Aim(target=[1.0, 0, 0], axis=[1.0, 0, 0], up=[0, 0, 1.0]).broadcast(5)
    theta = np.linspace(0.1, 3.0, 5)
    rz = np.zeros((5, 3, 3))
    rz[:, 0, 0] = rz[:, 1, 1] = np.cos(theta)
    rz[:, 1, 0], rz[:, 0, 1] = np.sin(theta), -np.sin(theta)
    rz[:, 2, 2] = 1
    assert np.abs(aim.residual(np.zeros((5, 3)), rz) - theta).max() < 1e-14
    rng = np.random.default_rng(3)
    p0 = rng.normal(size=(30, 3))
    target = rng.normal(size=(30, 3)) * 5
    sol = solver.solve([k.Aim(target=target)], p0)
    d = _unit(target - p0)
    look, up = sol.rotation @ np.array([0, 0, -1.0]), sol.rotation @ np.array([0, 1.0, 0])
    assert np.abs(look - d).max() < 1e-12
    assert np.abs(np.einsum("fk,fk->f", up, np.cross(d, [0, 0, 1.0]))).max() < 1e-12   # up in the plane of d, Z
    assert (up[:, 2] > 0).all()
    assert np.abs(np.einsum("fij,fkj->fik", sol.rotation, sol.rotation) - np.eye(3)).max() < 1e-12


@pytest.mark.parametrize("seed", range(8))
def test_polyhedron_projection_matches_slsqp(seed):
    rng = np.random.default_rng(seed)
    m = 5
    inside = rng.normal(size=3)
    a = _unit(rng.normal(size=(m, 3)))
    b = a @ inside + rng.uniform(0, 1, m)
    eq = np.zeros(m, dtype=bool)
    eq[0] = True
    b[0] = a[0] @ inside
    x0 = rng.normal(size=(4, 3)) * 3
    x, ok = linear.project_polyhedron(x0, np.broadcast_to(a, (4, m, 3)), np.broadcast_to(b, (4, m)), eq)
    assert ok.all()
    for f in range(4):
        cons = [{"type": "eq", "fun": lambda z: a[0] @ z - b[0]},
                {"type": "ineq", "fun": lambda z: b[1:] - a[1:] @ z}]
        ref = minimize(lambda z: ((z - x0[f]) ** 2).sum(), inside, constraints=cons, method="SLSQP",
                       options={"ftol": 1e-14, "maxiter": 500}).x
        assert np.abs(x[f] - ref).max() < 1e-6


def _satisfiable(rng: np.random.Generator, frames: int) -> tuple[list, np.ndarray]:
    """2-4 random constraints that a known point per frame (x*) satisfies, and that point (one frame when a path
    or a surface is among them: they are the same on every frame, x* is not)."""
    pool = ["plane", "halfspace", "bounds", "equal", "path", "bezier", "top", "aim"]
    picks = list(rng.choice(pool, size=rng.integers(2, 5), replace=False))
    if picks.count("path") + picks.count("bezier") + picks.count("top") > 1:   # one curved set at a time
        picks = [p for p in picks if p not in ("bezier", "top")] or ["plane", "aim"]
        picks = picks if len(picks) >= 2 else picks + ["aim"]
    if {"path", "bezier", "top"} & set(picks):
        frames = 1
    star = rng.normal(size=(frames, 3))
    cons = []
    for kind in picks:
        if kind == "plane":
            cons.append(k.InPlane(point=star, normal=_unit(rng.normal(size=3))))
        elif kind == "halfspace":
            n = _unit(rng.normal(size=3))
            cons.append(k.InPlane(point=star - rng.uniform(0, 1, (frames, 1)) * n, normal=n, side=1))
        elif kind == "bounds":
            i = int(rng.integers(3))
            cons.append(k.Bound(("location", i), star[:, i] - rng.uniform(0, 1, frames), kind="MIN"))
            cons.append(k.Bound(("location", i), star[:, i] + rng.uniform(0, 1, frames), kind="MAX"))
        elif kind == "equal":
            i = int(rng.integers(3))
            f, o = rng.uniform(0.5, 2), rng.normal()
            cons.append(k.Equal(("location", i), (star[:, i] - o) / f, factor=f, offset=o))
        elif kind in ("path", "bezier", "top"):
            cons.append(_through_star(kind, rng, star))
        else:
            cons.append(k.Aim(target=star + _unit(rng.normal(size=(frames, 3))) * 3))
    return cons, star


def _through_star(kind: str, rng: np.random.Generator, star: np.ndarray) -> k.Constraint:
    """A path or a surface through x* on every frame (one frame: the shared curve must pass x*)."""
    if kind == "top":
        return k.OnTop(surface="PLANE", point=star[0], normal=_unit(rng.normal(size=3)))
    d1, d2 = rng.normal(size=3), rng.normal(size=3)
    if kind == "path":
        return k.OnPath(polyline=np.array([star[0] - d1, star[0], star[0] + d2]))
    a = star[0] - d1
    return k.OnPath(bezier=np.array([[a, a + rng.normal(size=3), star[0] - 0.3 * d2, star[0]],
                                     [star[0], star[0] + 0.3 * d2, star[0] + d1, star[0] + d1 + d2]]))


@pytest.mark.parametrize("seed", range(40))
def test_satisfiable_sets_are_met(seed):
    rng = np.random.default_rng(seed)
    cons, star = _satisfiable(rng, 6)
    assert 2 <= len(cons) <= 5
    p0 = star + rng.normal(size=star.shape) * 2
    sol = solver.solve(cons, p0)
    assert sol.conflicts == []
    assert np.nan_to_num(sol.residuals, nan=1.0).max() <= TOL


def _pair(kind: str, frames: int):
    """A contradicting pair of constraints."""
    if kind == "min_above_max":
        return [k.Bound(("location", 1), 2.0, kind="MIN"), k.Bound(("location", 1), 1.0, kind="MAX")]
    if kind == "plane_misses_path":
        return [k.InPlane(point=[0, 0, 0.0], normal=[0, 0, 1.0]),
                k.OnPath(polyline=np.array([[-5.0, 0, 1], [5, 0, 1], [5, 5, 2]]))]
    if kind == "two_aims":
        return [k.Aim(target=[10.0, 0, 0]), k.Aim(target=[0.0, 10, 0])]
    return [k.InPlane(point=[0, 0, 0.0], normal=[0, 0, 1.0]), k.InPlane(point=[0, 0, 0.5], normal=[0, 0, -1.0])]


@pytest.mark.parametrize("kind", ["min_above_max", "plane_misses_path", "two_aims", "parallel_planes"])
@pytest.mark.parametrize("seed", range(3))
def test_contradicting_pairs_are_named(kind, seed):
    rng = np.random.default_rng(100 + seed)
    frames = 5
    pair = _pair(kind, frames)
    extra = [k.Bound(("location", 0), -1.0, kind="MIN"), k.Bound(("scale", 2), 3.0, kind="MAX")][:1 + seed % 2]
    cons = extra[:1] + pair + extra[1:]
    first = 1
    p0 = rng.normal(size=(frames, 3)) * 2
    values = {("scale", 2): rng.uniform(0, 6, frames)}
    sol = solver.solve(cons, p0, values=values)
    assert [c.members for c in sol.conflicts] == [(first, first + 1)]
    assert list(sol.conflicts[0].frames) == list(range(frames))
    others = [i for i in range(len(cons)) if i not in (first, first + 1)]
    assert sol.residuals[:, others].max() <= TOL
    # the contradicting pair is left unsolved, not pushed to a point satisfying neither: the free state is kept
    if kind == "min_above_max":
        assert np.abs(sol.position[:, 1] - p0[:, 1]).max() == 0


def test_partly_contradicting_frames():
    z = np.linspace(-1, 1, 11)
    path = k.OnPath(polyline=np.array([[0.0, 0, -0.5], [0, 0, 0.5]]))
    plane = k.InPlane(point=np.column_stack([np.zeros((11, 2)), z]), normal=[0, 0, 1.0])
    sol = solver.solve([path, plane], np.ones((11, 3)))
    meet = np.abs(z) <= 0.5
    assert [c.members for c in sol.conflicts] == [(0, 1)]
    assert list(sol.conflicts[0].frames) == list(np.flatnonzero(~meet))
    assert sol.residuals[meet].max() <= TOL and np.abs(sol.position[meet] - np.column_stack(
        [np.zeros((meet.sum(), 2)), z[meet]])).max() < TOL


def test_bad_input():
    with pytest.raises(ValueError, match="aim axis and the up axis"):
        k.Aim(target=[1, 0, 0], axis=[0, 0, 1], up=[0, 0, -2])
    with pytest.raises(ValueError, match="indices 0-2"):
        k.Bound(("location", 5), 1.0)
    with pytest.raises(ValueError, match="two distinct"):
        k.OnPath(polyline=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="normal"):
        k.InPlane(point=[0, 0, 0], normal=[0, 0, 0]).broadcast(2)
    with pytest.raises(ValueError, match="no values"):
        solver.solve([k.Bound(("scale", 0), 1.0)], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="positive radius"):
        k.OnTop(surface="SPHERE", point=[0, 0, 0], radius=0.0)


def test_polyhedron_with_repeated_equalities_needs_two_active_inequalities():
    """Two copies of the plane z = 0 (rank 1) and the corner x <= 0, y <= 0: the projection of (1, 1, 1) is the
    origin, which needs both inequalities active beside the (repeated) equality."""
    rows = np.array([[[0, 0, 1.0], [0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]]])
    x, ok = linear.project_polyhedron(np.array([[1.0, 1.0, 1.0]]), rows, np.zeros((1, 4)),
                                      np.array([True, True, False, False]))
    assert ok.all() and np.abs(x).max() < 1e-15


def test_triangle_heights_match_a_brute_force_search():
    """The grid-binned look-up against testing every triangle for every point (a bumpy grid and loose
    overlapping triangles; points inside, outside and on edges)."""
    rng = np.random.default_rng(7)
    n = 9
    xs = np.linspace(-2, 2, n + 1)
    z = 0.3 * rng.normal(size=(n + 1, n + 1))
    v = np.stack(np.meshgrid(xs, xs, indexing="ij") + [z], axis=-1)
    quads = [(v[i, j], v[i + 1, j], v[i + 1, j + 1], v[i, j + 1]) for i in range(n) for j in range(n)]
    tris = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    tris = np.concatenate([tris, rng.uniform(-2, 2, (20, 3, 3))])
    pts = np.concatenate([rng.uniform(-2.5, 2.5, (3000, 3)), v.reshape(-1, 3)])
    got = geo.triangle_heights(pts, tris, np.array([0, 0, 1.0]))
    t2, th = tris[:, :, :2], tris[:, :, 2]
    a, b, c = t2[:, 0], t2[:, 1], t2[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    q = pts[:, None, :2]
    w1 = ((q[..., 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (q[..., 1] - a[:, 1])) / det
    w2 = ((b[:, 0] - a[:, 0]) * (q[..., 1] - a[:, 1]) - (q[..., 0] - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
    w0 = 1 - w1 - w2
    inside = (w0 >= -1e-12) & (w1 >= -1e-12) & (w2 >= -1e-12)
    ref = np.where(inside, w0 * th[:, 0] + w1 * th[:, 1] + w2 * th[:, 2], -np.inf).max(axis=1)
    ref = np.where(np.isfinite(ref), ref, np.nan)
    assert np.array_equal(np.isnan(got), np.isnan(ref)) and np.isnan(got).sum() > 100
    assert np.nanmax(np.abs(got - ref)) < 1e-12


def test_aim_at_a_target_inside_a_resting_cube_settles():
    """A cube resting on a tilted ground aims at a target 7 cm from where it rests (inside the cube): each aim
    turns the cube, which changes its lowest corner, which moves the cube; the plain alternation of the two
    oscillated here (once reported as a contradiction), the damped one settles. Numbers from the benchmark."""
    def turn(axis: int, angle: float) -> np.ndarray:
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        m = np.eye(3)
        m[i, i] = m[j, j] = math.cos(angle)
        m[j, i], m[i, j] = math.sin(angle), -math.sin(angle)
        return m

    ground = turn(1, -0.05) @ turn(0, 0.1)                  # Blender's Euler XYZ (0.1, -0.05, 0)
    wall = turn(2, 0.2) @ turn(0, math.radians(80))         # (80°, 0, 0.2)
    cube = np.array([(x, y, z) for x in (-.2, .2) for y in (-.2, .2) for z in (-.2, .2)])
    cons = [k.OnTop(surface="PLANE", point=[0, 0, 0], normal=ground[:, 2], shape=cube),
            k.InPlane(point=[0, -3, 0], normal=wall[:, 2], side=1),
            k.Aim(target=[1.20435905, -2.81880283, 0.04246528], axis=[0, 1, 0], up=[0, 0, 1])]
    sol = solver.solve(cons, np.array([[-0.52954274, 4.16393518, 3.5005188]]))
    assert sol.conflicts == [] and sol.residuals.max() <= TOL
    # a target 14 cm from the cube's origin (half-diagonal 35 cm): the damped loop drifts, and is said not to
    # settle (never called a contradiction)
    cons[2] = k.Aim(target=[1.25073242, -2.85942483, -0.02269483], axis=[0, 1, 0], up=[0, 0, 1])
    sol = solver.solve(cons, np.array([[1.44800198, -2.31060243, -3.22739744]]))
    assert [(c.members, c.reason) for c in sol.conflicts] in ([], [((0, 1, 2), "unsettled")])
