"""Free rigid bodies colliding with each other (core.dynamics.body_contact, issue 17): boxes dropped on boxes come to
rest stacked, a head-on collision keeps the linear momentum and separates at e times the approach speed.

The penetration is measured independently of the solver by the separating-axis test of two boxes (the overlap along
the 15 axes: 3 + 3 face normals and the 9 edge cross products; the smallest is how deep they are inside each other)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from keyanim_addon.core.dynamics import body_contact as BC
from keyanim_addon.core.dynamics import rigid
from keyanim_addon.core.rotation.quaternion import quat_to_matrix

H = 1.0 / 192.0   # the bake's step: 24 fps, 8 steps a frame


def box(size) -> tuple[np.ndarray, np.ndarray]:
    """A box's 8 corners about its centre and its 12 outward-wound triangles."""
    c = np.array(list(itertools.product(*[(-s / 2, s / 2) for s in size])))
    faces = []
    for axis in range(3):
        for sign in (0, 1):
            a, b, d, e = [k for k in range(8) if (k >> (2 - axis)) & 1 == sign]
            for t in ([a, b, e], [a, e, d]):
                p = c[t]
                faces.append(t if np.cross(p[1] - p[0], p[2] - p[0]) @ p[0] > 0 else [t[0], t[2], t[1]])
    return c, np.array(faces)


def bodies(sizes, density: float = 500.0):
    """Masses, principal moments and shapes of boxes."""
    mass = [density * float(np.prod(s)) for s in sizes]
    return mass, [np.diag(rigid.box_inertia(m, s)) for m, s in zip(mass, sizes)], [BC.shape(*box(s)) for s in sizes]


def yaw(angle: float) -> list[float]:
    return [math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]


def sat_depth(run, sizes, a: int, b: int) -> np.ndarray:
    """How deep boxes a and b are inside each other at each sample (≤ 0: apart), by the separating-axis test."""
    t = run.trajectory
    ra, rb = quat_to_matrix(t.quats[:, a]), quat_to_matrix(t.quats[:, b])
    ha, hb = np.array(sizes[a]) / 2, np.array(sizes[b]) / 2
    d = t.centres[:, b] - t.centres[:, a]
    axes = [ra[:, :, i] for i in range(3)] + [rb[:, :, i] for i in range(3)]
    axes += [np.cross(ra[:, :, i], rb[:, :, j]) for i in range(3) for j in range(3)]
    depth = np.full(len(d), np.inf)
    for ax in axes:
        ln = np.linalg.norm(ax, axis=1)
        ok = ln > 1e-9
        u = ax / np.maximum(ln, 1e-300)[:, None]
        reach = (np.abs(np.einsum("tji,tj->ti", ra, u)) * ha).sum(1) \
            + (np.abs(np.einsum("tji,tj->ti", rb, u)) * hb).sum(1)
        over = reach - np.abs(np.einsum("ti,ti->t", d, u))
        depth = np.where(ok, np.minimum(depth, over), depth)
    return depth


def lowest(run, size, b: int) -> np.ndarray:
    """The lowest corner's height of box b at each sample."""
    t = run.trajectory
    c, _ = box(size)
    return (t.centres[:, b, 2, None] + np.einsum("tij,kj->tki", quat_to_matrix(t.quats[:, b]), c)[..., 2]).min(1)


@pytest.mark.parametrize("offset, turn, restitution", [((0.0, 0.0), 0.0, 0.0), ((0.0, 0.0), 0.0, 0.5),
                                                       ((0.3, 0.0), 0.0, 0.0), ((0.15, -0.1), 0.3, 0.5)])
def test_two_boxes_dropped_one_on_the_other_rest_stacked(offset, turn, restitution):
    """Two equal 1 m boxes, the top one 0.5 m above the other (corner on corner, flush on one side, or turned 0.3 rad so
    that only edges cross; restitution 0 or 0.5, bouncing): two seconds later the top box rests on the lower one,
    its bottom face on the lower's top within 1e-9 m, never inside it by more than 1e-9 m (measured 0 m by
    the separating-axis test), the lower one on the ground; both still (speed below 1e-9 m/s, measured 2e-16)."""
    sizes = [(1.0, 1.0, 1.0), (1.0, 1.0, 1.0)]
    mass, moments, shapes = bodies(sizes)
    run = BC.simulate(mass, moments, shapes, [(0, 0, 0.5), (offset[0], offset[1], 2.0)], np.zeros((2, 3)),
                      [yaw(0.0), yaw(turn)], np.zeros((2, 3)), H, 384, ground=0.0, restitution=restitution,
                      friction=0.5)
    t = run.trajectory
    deep = sat_depth(run, sizes, 0, 1)
    gap = lowest(run, sizes[1], 1)[-1] - 1.0
    print(f"stack {offset} {turn} e={restitution}: deepest {deep.max():.1e} m, end gap {gap:.1e} m, speed "
          f"{np.abs(t.velocities[-1]).max():.1e} m/s, {len(run.impacts)} impacts")
    assert deep.max() <= 1e-9
    assert abs(gap) <= 1e-9 and abs(lowest(run, sizes[0], 0)[-1]) <= 1e-9
    assert np.abs(t.velocities[-1]).max() <= 1e-9 and np.abs(t.omega[-1]).max() <= 1e-9
    assert np.allclose(t.centres[-1, 1, :2], offset, atol=1e-9)
    assert {i[5] for i in run.impacts if i[0] == 1} == {0}   # the top box hit the lower one, not the ground


@pytest.mark.parametrize("e", [0.0, 0.5, 1.0])
def test_head_on_collision_keeps_momentum_and_separates_at_e_times_the_approach(e):
    """Zero gravity: a 1 m box at 1.5 m/s meets a smaller box at −2 m/s face on, centres on one line: the linear
    momentum stays that of the start within 1e-12 relative at every step (measured 1e-16) and the separation speed
    is e × 3.5 m/s within 1e-9 (measured 1e-15): Newton's restitution between two bodies. They never overlap (the
    separating-axis depth ≤ 1e-9); with e = 0 they meet (depth 0 within 1e-9), with e > 0 they turn back at the step
    in which they would meet, up to the approach × the step (0.018 m) early (measured 0.015 m)."""
    sizes = [(1.0, 1.0, 1.0), (0.6, 0.8, 0.7)]
    mass, moments, shapes = bodies(sizes)
    run = BC.simulate(mass, moments, shapes, [(0, 0, 0), (2.0, 0, 0)], [(1.5, 0, 0), (-2.0, 0, 0)],
                      np.tile([1.0, 0, 0, 0], (2, 1)), np.zeros((2, 3)), H, 192, gravity=(0, 0, 0), restitution=e,
                      friction=0.3)
    t = run.trajectory
    p = np.einsum("b,tbi->ti", np.array(mass), t.velocities)
    drift = np.abs(p - p[0]).max() / np.abs(p[0]).max()
    sep = t.velocities[-1, 1, 0] - t.velocities[-1, 0, 0]
    print(f"head-on e={e}: momentum drift {drift:.1e}, separation {sep:.15f} (closed form {e * 3.5}), "
          f"deepest {sat_depth(run, sizes, 0, 1).max():.1e}")
    assert drift <= 1e-12
    assert abs(sep - e * 3.5) <= 1e-9
    deep = sat_depth(run, sizes, 0, 1).max()
    assert -(3.5 * H if e > 0 else 1e-9) <= deep <= 1e-9
    assert np.abs(t.omega[-1]).max() <= 1e-9


def test_a_tumbling_box_dropped_on_a_resting_one():
    """A 0.5 m box spinning about a tilted axis falls onto a 1.2 × 1.2 × 0.4 m slab resting on the ground: it lands on
    it (corners and edges first), tumbles and comes to rest on it; never inside it by more than 1e-4 m (the bound of
    the rotation's second-order error over a step; measured 5e-13), the slab never below the ground (it rocks on the
    off-centre hit, lifting its centre by 2e-4 m at most) and back on it (centre within 1e-9 m of 0.2 m), the top
    box on the slab within 1e-4 m (measured 6e-17) and both still after 3 s (1e-14 m/s)."""
    sizes = [(1.2, 1.2, 0.4), (0.5, 0.5, 0.5)]
    mass, moments, shapes = bodies(sizes)
    run = BC.simulate(mass, moments, shapes, [(0, 0, 0.2), (0.1, 0.0, 1.2)], np.zeros((2, 3)),
                      [yaw(0.0), [math.cos(0.3), math.sin(0.3) * 0.6, math.sin(0.3) * 0.8, 0.0]],
                      [(0, 0, 0), (3.0, -2.0, 1.0)], H, 576, ground=0.0, restitution=0.3, friction=0.6)
    t = run.trajectory
    deep = sat_depth(run, sizes, 0, 1)
    print(f"tumbling drop: deepest {deep.max():.1e} m, slab height {np.abs(t.centres[:, 0, 2] - 0.2).max():.1e} off, "
          f"end top {lowest(run, sizes[1], 1)[-1] - 0.4:.1e} above the slab, "
          f"speed {np.abs(t.velocities[-1]).max():.1e}")
    assert deep.max() <= 1e-4
    assert lowest(run, sizes[0], 0).min() >= -1e-9 and abs(t.centres[-1, 0, 2] - 0.2) <= 1e-9
    assert abs(lowest(run, sizes[1], 1)[-1] - 0.4) <= 1e-4
    assert np.abs(t.velocities[-1]).max() <= 1e-6


@pytest.mark.parametrize("n, restitution", [(5, 0.0), (3, 0.3)])
def test_a_tower_dropped_at_once_stands(n, restitution):
    """n 0.5 m boxes, each 0.1 m above the one below, 0.02 m further along x and turned 0.1 rad more about z, all
    let go at once (restitution 0 or 0.3: the boxes hit the ground and each other several times in the same steps):
    after 2 s they stand as a tower, each centre within 1e-6 m of 0.25 + 0.5·k in height (measured 7e-15), never
    inside each other by more than 1e-5 m (measured 3e-15 and 2.4e-7 m), still (below 1e-6 m/s, measured 3e-14 and
    1e-11). A bounce decided row by row instead of per pair of bodies toppled five boxes (e = 0.3); an edge lying
    across the lower box's top edges held by the lines' normal instead of the face's let the three sink 5.7 mm."""
    sizes = [(0.5, 0.5, 0.5)] * n
    mass, moments, shapes = bodies(sizes)
    run = BC.simulate(mass, moments, shapes, [(0.02 * k, 0, 0.25 + 0.6 * k) for k in range(n)], np.zeros((n, 3)),
                      [yaw(0.1 * k) for k in range(n)], np.zeros((n, 3)), H, 384, ground=0.0,
                      restitution=restitution, friction=0.5)
    t = run.trajectory
    deep = max(sat_depth(run, sizes, k, k + 1).max() for k in range(n - 1))
    height = np.abs(t.centres[-1, :, 2] - (0.25 + 0.5 * np.arange(n))).max()
    print(f"tower of {n}, e={restitution}: deepest {deep:.1e} m, heights off by {height:.1e} m, speed "
          f"{np.abs(t.velocities[-1]).max():.1e} m/s")
    assert deep <= 1e-5 and height <= 1e-6
    assert np.abs(t.velocities[-1]).max() <= 1e-6


def test_bad_input_is_refused():
    """A body that is not convex, too many bodies for one group, and bodies that start inside each other are refused
    with the reason."""
    c, f = box((1, 1, 1))
    dented = c.copy()
    dented[0] *= 0.2                      # a corner pushed in: the box is no longer convex
    with pytest.raises(ValueError, match="not convex"):
        BC.shape(dented, f)
    mass, moments, shapes = bodies([(1, 1, 1)] * (BC.MAX_BODIES + 1))
    n = len(mass)
    with pytest.raises(ValueError, match=f"at most {BC.MAX_BODIES}"):
        BC.simulate(mass, moments, shapes, [(2.0 * k, 0, 0) for k in range(n)], np.zeros((n, 3)),
                    np.tile([1.0, 0, 0, 0], (n, 1)), np.zeros((n, 3)), H, 10)
    mass, moments, shapes = bodies([(1, 1, 1)] * 2)
    with pytest.raises(ValueError, match="inside each other"):
        BC.simulate(mass, moments, shapes, [(0, 0, 0), (0.5, 0.2, 0.1)], np.zeros((2, 3)),
                    np.tile([1.0, 0, 0, 0], (2, 1)), np.zeros((2, 3)), H, 10)


def tris_of(size, centre) -> np.ndarray:
    """A box's 12 triangles (12, 3, 3) about `centre`: a collider given as triangles."""
    c, f = box(size)
    return (c + np.array(centre))[f]


def convex_depth(va: np.ndarray, vb: np.ndarray, axes: np.ndarray) -> float:
    """How deep two convex vertex sets are inside each other along the candidate separating axes (≤ 0: apart)."""
    axes = axes[np.linalg.norm(axes, axis=1) > 1e-9]
    axes = axes / np.linalg.norm(axes, axis=1, keepdims=True)
    pa, pb = va @ axes.T, vb @ axes.T
    return float((np.minimum(pa.max(0), pb.max(0)) - np.maximum(pa.min(0), pb.min(0))).min())


QUAD = np.array([[[-2.0, -2.0, 0.0], [2.0, -2.0, 0.0], [2.0, 2.0, 0.0]], [[-2.0, -2.0, 0.0], [2.0, 2.0, 0.0],
                                                                          [-2.0, 2.0, 0.0]]])
"""A 4 × 4 m quad at z = 0 as two triangles (open edges: a floor mesh that is no closed box)."""


@pytest.mark.parametrize("offset, turn, restitution, quad", [((0.0, 0.0), 0.0, 0.0, False),
                                                             ((0.15, -0.1), 0.3, 0.5, False),
                                                             ((0.15, -0.1), 0.3, 0.5, True)])
def test_two_boxes_stack_on_a_floor_given_as_triangles(offset, turn, restitution, quad):
    """The stack of test_two_boxes_dropped_one_on_the_other_rest_stacked on a floor given as the 12 triangles of a
    4 × 4 × 0.2 m box (its top at 0), or as a quad of two triangles, instead of the ground option: never inside
    each other or the floor by more than 1e-9 m (separating axes; the lower box's lowest corner; measured 1e-15 m),
    resting stacked, and the end state that of the ground option within 1e-9 m (measured 9e-15 m)."""
    sizes = [(1.0, 1.0, 1.0), (1.0, 1.0, 1.0)]
    mass, moments, shapes = bodies(sizes)
    start = ([(0, 0, 0.5), (offset[0], offset[1], 2.0)], np.zeros((2, 3)), [yaw(0.0), yaw(turn)], np.zeros((2, 3)))
    floor = QUAD if quad else tris_of((4.0, 4.0, 0.2), (0.0, 0.0, -0.1))
    mesh = BC.simulate(mass, moments, shapes, *start, H, 384, restitution=restitution, friction=0.5, triangles=floor)
    plane = BC.simulate(mass, moments, shapes, *start, H, 384, ground=0.0, restitution=restitution, friction=0.5)
    t = mesh.trajectory
    deep = max(sat_depth(mesh, sizes, 0, 1).max(), -lowest(mesh, sizes[0], 0).min())
    off = np.abs(t.centres[-1] - plane.trajectory.centres[-1]).max()
    print(f"floor {'quad' if quad else 'box'} {offset} {turn} e={restitution}: deepest {deep:.1e} m, end off the ground option's by "
          f"{off:.1e} m, speed {np.abs(t.velocities[-1]).max():.1e}")
    assert deep <= 1e-9
    assert abs(lowest(mesh, sizes[1], 1)[-1] - 1.0) <= 1e-9 and abs(lowest(mesh, sizes[0], 0)[-1]) <= 1e-9
    assert off <= 1e-9 and np.abs(t.velocities[-1]).max() <= 1e-9
    assert BC.COLLIDER not in {i[5] for i in plane.impacts}


def test_two_boxes_tumbling_onto_a_ridge_do_not_sink_into_it():
    """Two 0.4 m boxes, spinning (1 and 2.2 rad/s), dropped one above the other onto a ridge (a triangular prism
    1.2 m wide, 0.5 m high, 3 m long, given as 8 triangles) over the ground, e = 0: they hit the ridge, each other
    and the ground, and never sink into the ridge by more than 1e-4 m (the separating-axis depth of each box and
    the prism; the rotation's second-order error over a step at up to 10 rad/s is 5e-4 m; measured 3.5e-5 m) nor
    into each other (measured apart). Taking a triangle's outside as the side the body's centre is on alone (a box
    straddling the apex) pushed a box through the other slope: 2.2e-2 m deep, then flung 13 m away."""
    w, height, length = 1.2, 0.5, 3.0
    pv = np.array([[-w / 2, -length / 2, 0], [-w / 2, length / 2, 0], [w / 2, -length / 2, 0],
                   [w / 2, length / 2, 0], [0, -length / 2, height], [0, length / 2, height]])
    tris = [pv[[a, b, c]] for q in ((0, 2, 3, 1), (0, 4, 5, 1), (2, 3, 5, 4)) for a, b, c in
            ((q[0], q[1], q[2]), (q[0], q[2], q[3]))] + [pv[[0, 2, 4]], pv[[1, 3, 5]]]
    sizes = [(0.4, 0.4, 0.4), (0.4, 0.4, 0.4)]
    mass, moments, shapes = bodies(sizes)
    tilt = [math.cos(0.2), math.sin(0.2) * 0.6, math.sin(0.2) * 0.8, 0.0]
    run = BC.simulate(mass, moments, shapes, [(0.1, 0, 1.0), (0.05, 0.05, 1.5)], np.zeros((2, 3)), [yaw(0.0), tilt],
                      [(1, 0, 0), (0, 2, 1)], H, 480, ground=0.0, restitution=0.0, friction=0.3,
                      triangles=np.array(tris))
    t = run.trajectory
    c, _ = box(sizes[0])
    normals = np.cross(pv[[2, 4, 2]] - pv[[0, 0, 4]], pv[[1, 1, 3]] - pv[[0, 0, 4]])
    ridge_edges = np.array([pv[4] - pv[0], pv[2] - pv[0], pv[1] - pv[0], pv[4] - pv[2]])
    deep = []
    for s in range(len(t.times)):
        for b in range(2):
            r = quat_to_matrix(t.quats[s, b])
            axes = np.concatenate([r.T, normals, np.cross(r.T[:, None], ridge_edges[None]).reshape(-1, 3)])
            deep.append(convex_depth(t.centres[s, b] + c @ r.T, pv, axes))
    hit = {i[5] for i in run.impacts}
    print(f"ridge: deepest {max(deep):.1e} m into the ridge, {sat_depth(run, sizes, 0, 1).max():.1e} into each "
          f"other; impacts with {hit}")
    assert max(deep) <= 1e-4 and sat_depth(run, sizes, 0, 1).max() <= 1e-4
    assert {BC.COLLIDER, 0, 1} <= hit
    assert max(deep) > -1e-3                 # they did land on it


def test_a_keyed_platform_lifts_a_resting_stack():
    """Two 0.5 m boxes stacked at rest on a 2 × 2 × 0.2 m platform given as triangles, keyed to rise 0.5 m at
    0.5 m/s from t = 0.5 s (its triangles per step, moving linearly between the step ends) and stop: the stack
    rides on it, never inside the platform or each other by more than 1e-6 m (measured 3e-16 m), and ends on top of
    it, 0.5 m higher, within 1e-6 m (measured 0 m), still."""
    sizes = [(0.5, 0.5, 0.5), (0.5, 0.5, 0.5)]
    mass, moments, shapes = bodies(sizes)
    steps = 384
    time = H * np.arange(steps + 1)
    lift = np.clip(0.5 * (time - 0.5), 0.0, 0.5)
    floor = tris_of((2.0, 2.0, 0.2), (0.0, 0.0, -0.1))
    moving = floor[None] + lift[:, None, None, None] * np.array([0.0, 0.0, 1.0])
    run = BC.simulate(mass, moments, shapes, [(0, 0, 0.25), (0.05, 0, 0.75)], np.zeros((2, 3)),
                      [yaw(0.0), yaw(0.2)], np.zeros((2, 3)), H, steps, restitution=0.0, friction=0.5,
                      triangles=moving)
    t = run.trajectory
    below = lift - lowest(run, sizes[0], 0)
    deep = max(sat_depth(run, sizes, 0, 1).max(), below.max())
    end = np.abs(t.centres[-1, :, 2] - np.array([0.75, 1.25])).max()
    print(f"platform: deepest {deep:.1e} m, end heights off by {end:.1e} m, speed {np.abs(t.velocities[-1]).max():.1e}")
    assert deep <= 1e-6 and end <= 1e-6
    assert np.abs(t.velocities[-1]).max() <= 1e-6
