"""Links of a jointed chain colliding with each other (core.dynamics.joints with `faces`, issue 17): the vertices of
each link against the triangles of every link that is not its joint partner, as contact rows beside the ground's.
A three-link chain folds so that its last link falls onto its first: with the links' faces it stays outside it (an
independent inside-the-box test of every corner, every step) with the joints held; without them it passes through."""

from __future__ import annotations

import itertools
import math

import numpy as np

from keyanim_addon.core.dynamics import joints as J
from keyanim_addon.core.dynamics import rigid
from keyanim_addon.core.dynamics.rigid_contact import Surfaces
from keyanim_addon.core.rotation.quaternion import matrix_to_quat, quat_to_matrix

from .test_joint_limits import H, still

SIZES = [(1.0, 0.1, 0.1), (0.1, 0.1, 0.5), (0.8, 0.06, 0.1)]
CENTRES = [(0.5, 0.0, 0.0), (1.0, 0.0, 0.3), (0.6, 0.0, 0.6)]


def corners(size) -> np.ndarray:
    """The 8 corners (8, 3) of a box of edge lengths `size` about its centre."""
    return np.array(list(itertools.product(*[(-s / 2, s / 2) for s in size])))


def faces(size) -> np.ndarray:
    """The box's 12 triangles (12, 3, 3), two per face."""
    c = corners(size)
    out = []
    for axis in range(3):
        for sign in (0, 1):
            quad = [k for k in range(8) if (k >> (2 - axis)) & 1 == sign]
            a, b, d, e = (c[k] for k in quad)
            out += [[a, b, e], [a, e, d]]
    return np.array(out)


def folding_chain(with_faces: bool, steps: int = 24 * 16):
    """Link 0 (along x from a fixed hinge at the origin, held level by its hinge limit), link 1 standing up from its
    tip (its hinge lets it lean back 0.6 rad), link 2 lying back over link 0 from link 1's top: link 2 folds down onto
    link 0. The run."""
    mass = [DENSITY * np.prod(s) for s in SIZES]
    moments = [np.diag(rigid.box_inertia(m, s)) for m, s in zip(mass, SIZES)]
    eye = (np.zeros(3), np.eye(3))
    poses = [(np.array(c), np.eye(3)) for c in CENTRES]
    joints = [J.make_joint("HINGE", -1, 0, (0, 0, 0), (0, 1, 0), eye, poses[0], (-1.0, 0.0)),
              J.make_joint("HINGE", 0, 1, (1.0, 0, 0.05), (0, 1, 0), poses[0], poses[1], (-0.6, 0.0)),
              J.make_joint("HINGE", 1, 2, (1.0, 0, 0.6), (0, 1, 0), poses[1], poses[2])]
    return J.simulate(mass, moments, CENTRES, np.zeros((3, 3)), np.tile([1.0, 0, 0, 0], (3, 1)), np.zeros((3, 3)),
                      joints, H, steps, kinematic=still(steps), hull=[corners(s) for s in SIZES],
                      faces=[faces(s) for s in SIZES] if with_faces else None, restitution=0.0, friction=0.3)


DENSITY = 500.0


def depth_inside(run, a: int, b: int) -> np.ndarray:
    """How deep the deepest corner of box a is inside box b at each step (≤ 0: outside), by each corner's position
    in b's frame against b's half sizes."""
    t = run.trajectory
    ra, rb = quat_to_matrix(t.quats[:, a]), quat_to_matrix(t.quats[:, b])
    p = t.centres[:, a, None] + np.einsum("tij,kj->tki", ra, corners(SIZES[a]))
    local = np.einsum("tji,tkj->tki", rb, p - t.centres[:, b, None])
    return (np.array(SIZES[b]) / 2 - np.abs(local)).min(axis=2).max(axis=1)


def test_a_folding_chain_link_lands_on_another_and_stays_outside_it():
    run = folding_chain(True)
    free = folding_chain(False)
    deep = np.maximum(depth_inside(run, 2, 0), depth_inside(run, 0, 2))
    deep_free = np.maximum(depth_inside(free, 2, 0), depth_inside(free, 0, 2))
    t = run.trajectory
    touch = np.flatnonzero(deep > -1e-6)
    last = t.times > t.times[-1] - 0.25
    spin = float(np.abs(t.omega[last, 2]).max())
    print(f"folding chain: link 2 first touches link 0 at t = {t.times[touch[0]] if len(touch) else None:.4f} s; "
          f"deepest corner inside the other {deep.max():+.1e} m (without the links' faces {deep_free.max():+.4f} m); "
          f"gap over the last 0.25 s {-deep[last].max():.1e}..{-deep[last].min():.1e} m, link 2 turning at most "
          f"{spin:.1e} rad/s there; {len(run.impacts)} impacts; joints within {run.residual.max():.1e}; penetration "
          f"reported {run.penetration.max():.1e}")
    assert len(touch) and deep_free.max() > 0.01  # it does reach link 0, and would pass into it
    assert deep.max() < 1e-9  # measured 1.2e-16: outside within the joints' tolerance
    assert np.abs(deep[last]).max() < 1e-9 and spin < 1e-9  # measured 1.2e-16 m, 9.4e-15 rad/s: it rests on it
    assert run.residual.max() < 1e-10


def test_a_box_dropped_on_a_resting_one_is_met_by_the_resting_ones_corners():
    """A 1 m box dropped at 3 m/s onto a resting 0.4 m box (no joints: every pair of bodies is a link pair), its
    face lands on the small box's top corners. Those corners are rows only if their reach counts the falling box's
    travel too, not only their own body's (still) speed: with just their own the step ended 1e-2 m behind and the
    run stopped ("the joints could not be held" at t = 0.089 s). Measured: they stack, no corner of the small box
    deeper than 5.6e-17 m inside the big box at any step, the big box at rest (3.7e-15 m/s) 0.9 m up, its bottom on
    the small box's top."""
    sizes = [(0.4, 0.4, 0.4), (1.0, 1.0, 1.0)]
    mass = [DENSITY * np.prod(s) for s in sizes]
    moments = [np.diag(rigid.box_inertia(m, s)) for m, s in zip(mass, sizes)]
    steps = 24 * 16
    run = J.simulate(mass, moments, [(0.0, 0.0, 0.2), (0.1, 0.05, 1.2)], np.array([[0.0, 0, 0], [0, 0, -3.0]]),
                     np.tile([1.0, 0, 0, 0], (2, 1)), np.zeros((2, 3)), [], H, steps, hull=[corners(s) for s in sizes],
                     faces=[faces(s) for s in sizes], surfaces=Surfaces(0.0, None), restitution=0.0, friction=0.5)
    t = run.trajectory
    rb = quat_to_matrix(t.quats[:, 1])
    small = t.centres[:, 0, None] + np.einsum("tij,kj->tki", quat_to_matrix(t.quats[:, 0]), corners(sizes[0]))
    local = np.einsum("tji,tkj->tki", rb, small - t.centres[:, 1, None])
    inside = (0.5 - np.abs(local)).min(axis=2).max(axis=1)      # deepest small-box corner inside the big box
    print(f"resting box's corners inside the falling one at most {inside.max():+.1e} m; big box ends at "
          f"{t.centres[-1, 1]} moving {np.abs(t.velocities[-1]).max():.1e} m/s")
    assert inside.max() < 1e-9
    assert abs(t.centres[-1, 1, 2] - 0.9) < 1e-6 and np.abs(t.velocities[-1]).max() < 1e-6
