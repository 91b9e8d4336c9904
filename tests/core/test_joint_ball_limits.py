"""Ball joints with Euler-angle limits in core.dynamics.joints (issue 17): each bound of an Euler angle (Blender's
Limit Rotation, in its Euler order) is a one-sided row whose Jacobian is the inverse Euler-rate matrix's row, checked
against finite differences in all six orders; a rod on a ball joint whose only reachable bound is a hinge-like stop
arrives with the energy-conservation speed, never passes the bound, stays on it (restitution 0) or rebounds with e
times its arrival, as the hinge of test_joint_limits does, and leaves a bound it is swung against at once; a limit
between two moving links holds; an inverted rod falls into the corner of two bounds and rests there with both
pressed, its energy never rising; limits that have no such model are refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from keyanim_addon.core.dynamics import joints as J
from keyanim_addon.core.dynamics import rigid
from keyanim_addon.core.rotation import euler
from keyanim_addon.core.rotation.quaternion import matrix_to_quat, quat_to_matrix

from .test_joint_limits import G, H, roty, rod_run, still

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def turn(v: np.ndarray) -> np.ndarray:
    """The rotation matrix of the rotation vector v (Rodrigues)."""
    angle = float(np.linalg.norm(v))
    k = np.asarray(v) / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * kx @ kx


def test_the_limit_rows_are_the_euler_angles_rates_in_every_order():
    rng = np.random.default_rng(7)
    worst, eps = 0.0, 1e-6
    for order in ORDERS:
        for _ in range(20):
            ra, rb, fp, fc = (turn(rng.normal(size=3)) for _ in range(4))
            joint = J.Joint("BALL", -1, 0, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.eye(3),
                            order=order, parent_frame=fp, child_frame=fc)
            wa, wb = rng.normal(size=3), rng.normal(size=3)
            angles, rows = J._euler_coordinates(joint, ra, rb)
            ahead = J._euler_coordinates(joint, turn(wa * eps) @ ra, turn(wb * eps) @ rb)[0]
            behind = J._euler_coordinates(joint, turn(-wa * eps) @ ra, turn(-wb * eps) @ rb)[0]
            rate = np.array([math.remainder(x, 2 * math.pi) for x in ahead - behind]) / (2 * eps)
            worst = max(worst, float(np.abs(rate - rows.T @ (wb - wa)).max() / (1.0 + np.abs(rate).max())))
            assert np.allclose(euler.euler_to_matrix(angles, order), fp.T @ ra.T @ rb @ fc, atol=1e-12)
    print(f"ball limit rows vs central differences over 6 orders × 20 poses: {worst:.1e} relative")
    assert worst < 1e-8  # measured 1.6e-10 (the differences' own error, eps 1e-6)


def ball_rod(a0: float, steps: int, lower, upper, restitution: float = 0.0, m: float = 2.0, length: float = 1.0,
             omega0: float = 0.0):
    """test_joint_limits.rod_run's rod (hinged at its top end, the origin, tilted a0 about y, spun omega0 about y)
    on a BALL joint whose limits bound the Euler angles (order YXZ: y first, x in the middle) of its world rotation:
    its angle about y per step, the run and the pivot moment."""
    inertia = np.diag(rigid.box_inertia(m, (0.05, 0.05, length)))
    r = roty(a0)
    c = r @ [0.0, 0.0, -length / 2]
    joint = J.make_joint("BALL", -1, 0, (0, 0, 0), (0, 0, 1), (np.zeros(3), np.eye(3)), (c, r), (lower, upper),
                         restitution, order="YXZ", frames=(np.eye(3), r))
    run = J.simulate([m], [inertia], [c], [np.cross([0.0, omega0, 0.0], c)], matrix_to_quat(r[None]),
                     [[0.0, omega0, 0.0]], [joint], H, steps, kinematic=still(steps))
    rr = quat_to_matrix(run.trajectory.quats[:, 0])
    return run, np.unwrap(np.arctan2(rr[:, 0, 2], rr[:, 0, 0])), inertia[0] + m * length ** 2 / 4


@pytest.mark.parametrize("e", [0.0, 0.5])
def test_a_rod_on_a_limited_ball_joint_stops_on_the_bound_as_on_a_hinge_limit(e):
    m, length, a0, top = 2.0, 1.0, -math.pi / 2, math.pi / 3
    steps = 24 * 16 * 2
    run, angle, i_pivot = ball_rod(a0, steps, (-0.3, a0 - 0.1, -0.3), (0.3, a0 + top, 0.3), e, m, length)
    hinge, hinge_angle, _ = rod_run(a0, steps, (-0.1, top), e, m=m, length=length)
    closed = math.sqrt(2 * m * G * (length / 2) * math.sin(top) / i_pivot)
    t_hit, joint, side, arrival, rebound = run.events[0]
    past = float((angle - a0 - top).max())
    energy = J.energy([m], [np.diag(rigid.box_inertia(m, (0.05, 0.05, length)))], run.trajectory)
    rise = float(energy.max() - energy[0])
    off_plane = float(np.abs(run.trajectory.omega[:, 0, [0, 2]]).max())
    vs_hinge = float(np.abs(angle - a0 - hinge_angle).max())
    print(f"ball rod onto its y bound (e {e}): {len(run.events)} hits, the first at t = {t_hit:.6f} s (hinge "
          f"{hinge.events[0][0]:.6f}), arrival {arrival:.6f} rad/s against the energy's {closed:.6f} "
          f"({abs(arrival / closed - 1):.1e}), rebound {-rebound / arrival:.15f} of it; past the bound "
          f"{past:.1e} rad (overshoot {run.overshoot.max():.1e}); energy at most {rise:+.1e} J above the start's; off "
          f"its plane {off_plane:.1e} rad/s; off the hinge's run {vs_hinge:.1e} rad; joint residual "
          f"{run.residual.max():.1e}")
    assert (joint, side) == (0, "upper y")
    assert abs(arrival / closed - 1) < 1e-4  # measured 1.4e-5 (step 1/384 s), as the hinge
    assert abs(-rebound - e * arrival) < 1e-12 * arrival  # measured exact
    assert past < 1e-12 and run.overshoot.max() < 1e-12  # measured 2.2e-16
    assert rise < 1e-6 * m * G * length  # measured 1.8e-15 J, 1e-7 J (e 0.5): the hits only take energy
    assert vs_hinge < 1e-8 and off_plane < 1e-12  # measured 1e-13: the same motion as on a limited hinge
    if e == 0.0:
        after = run.trajectory.times > t_hit
        assert len(run.events) == 1 and np.abs(angle[after] - a0 - top).max() < 1e-12  # it stays on the bound
    else:
        assert len(run.events) > 2


def test_a_rod_swung_up_against_a_ball_bound_leaves_it_and_swings_to_the_mirrored_angle():
    top = 0.5
    run, angle, _ = ball_rod(0.0, 24 * 16 * 3, (-0.3, -2.0, -0.3), (0.3, top, 0.3), omega0=4.0)
    after = run.trajectory.times > run.events[0][0]
    low = angle[after].min()
    at_limit = int((np.abs(angle[after] - top) < 1e-9).sum())
    print(f"rod swung up against its ball bound: {len(run.events)} hit, on the bound for {at_limit} samples after, "
          f"swung back to {low:.6f} rad (closed form {-top}, {abs(low + top):.1e})")
    assert len(run.events) == 1 and at_limit <= 1  # gravity pulls it away at once
    assert abs(low + top) < 1e-4 and (angle - top).max() < 1e-12  # measured 1.7e-6 (the hinge's 2.2e-6)


def test_a_ball_limit_on_a_dynamic_parent_holds_between_two_links():
    """A two-link chain of rods on ball joints, the second limited to ±0.4 rad on each angle of its turn against the
    first: the turn stays within the bounds (both links move, so the rows act on both), the bounds are met, the
    joints hold and the energy stays below the start's but for the integrator's error."""
    m, length, steps = 1.0, 1.0, 24 * 16
    inertia = np.diag(rigid.box_inertia(m, (0.05, 0.05, length)))
    r0, r1 = roty(-1.2), roty(-1.2) @ euler.euler_to_matrix(np.array([0.2, 0.0, 0.0]), "XYZ")
    c0 = r0 @ [0.0, 0.0, -0.5]
    tip = r0 @ [0.0, 0.0, -1.0]
    c1 = tip + r1 @ [0.0, 0.0, -0.5]
    joints = [J.make_joint("BALL", -1, 0, (0, 0, 0), (0, 0, 1), (np.zeros(3), np.eye(3)), (c0, r0)),
              J.make_joint("BALL", 0, 1, tip, (0, 0, 1), (c0, r0), (c1, r1), (-0.4, 0.4), 0.0, order="XYZ",
                           frames=(r0, r1))]
    run = J.simulate([m, m], [inertia, inertia], [c0, c1], np.zeros((2, 3)), matrix_to_quat(np.array([r0, r1])),
                     [[0.0, 0.0, 0.0], [0.0, 3.0, 1.0]], joints, H, steps, kinematic=still(steps))
    rr = quat_to_matrix(run.trajectory.quats)
    turn_angles = euler.matrix_to_euler(np.einsum("tji,tjk->tik", rr[:, 0], rr[:, 1]), "XYZ")
    energy = J.energy([m, m], [inertia, inertia], run.trajectory)
    print(f"ball limit between two links: {len(run.events)} hits ({sorted({e[2] for e in run.events})}); turn "
          f"within ±0.4 + {np.abs(turn_angles).max() - 0.4:.1e} rad; joints within {run.residual.max():.1e}; "
          f"energy at most {energy.max() - energy[0]:+.1e} J above the start's")
    assert run.events and np.abs(turn_angles).max() < 0.4 + 1e-12  # measured 6.1e-13 past (5 hits)
    assert run.residual.max() < 1e-10 and energy.max() - energy[0] < 1e-5 * m * G * length  # 1.4e-12, 4.5e-6 J


def test_an_inverted_rod_falls_into_the_corner_of_two_bounds_and_rests_there():
    """Standing on its ball joint, slightly tilted, it falls onto the x bound, slides along it onto the y bound and
    rests in their corner with both pressed by gravity: the corner's pose (height m·g·(l/2)·cos x·cos y) is the
    final energy, and the energy never rises on the way."""
    m, length, steps = 2.0, 1.0, 24 * 16 * 2
    inertia = np.diag(rigid.box_inertia(m, (0.05, 0.05, length)))
    hi_x, hi_y = 0.4, 0.5
    r = euler.euler_to_matrix(np.array([0.05, 0.03, 0.0]), "XYZ")
    c = r @ [0.0, 0.0, length / 2]
    joint = J.make_joint("BALL", -1, 0, (0, 0, 0), (0, 0, 1), (np.zeros(3), np.eye(3)), (c, r),
                         ((-hi_x, -hi_y, -math.inf), (hi_x, hi_y, math.inf)), 0.0, order="XYZ",
                         frames=(np.eye(3), r))
    run = J.simulate([m], [inertia], [c], [[0, 0, 0]], matrix_to_quat(r[None]), [[0, 0, 0]], [joint], H, steps,
                     kinematic=still(steps))
    t = run.trajectory
    rr = quat_to_matrix(t.quats[:, 0])
    angles = euler.matrix_to_euler(rr, "XYZ")
    energy = J.energy([m], [inertia], t)
    corner = m * G * (length / 2) * math.cos(hi_x) * math.cos(hi_y)
    sides = [side for _, _, side, _, _ in run.events]
    last = t.times > t.times[-1] - 0.25
    print(f"inverted rod: hits {sides} at t = {[round(e[0], 4) for e in run.events]}; ends at x {angles[-1, 0]:.15f}, "
          f"y {angles[-1, 1]:.15f} (corner {hi_x}, {hi_y}); past the bounds {run.overshoot.max():.1e}; spin at the "
          f"end {np.abs(t.omega[last]).max():.1e} rad/s; energy at the end {energy[-1]:.12f} J against the corner's "
          f"{corner:.12f} ({energy[-1] - corner:+.1e}), at most {energy.max() - energy[0]:+.1e} J above the start's")
    assert "upper x" in sides and "upper y" in sides
    assert np.abs(angles[last] - [hi_x, hi_y, 0.0])[:, :2].max() < 1e-12  # measured 1e-16: both held
    assert run.overshoot.max() < 1e-12 and np.abs(t.omega[last]).max() < 1e-9
    assert abs(energy[-1] - corner) < 1e-9  # measured 1e-15: at rest in the corner
    before = t.times < run.events[0][0]
    assert energy[~before].max() <= energy[before].max() + 1e-12  # the hits and the sliding only take energy
    assert energy.max() - energy[0] < 1e-5 * m * G * length  # measured 2.1e-5 J (1.1e-6): the free fall's error


def test_ball_limits_without_a_model_are_refused():
    pose = (np.zeros(3), np.eye(3))
    ball = lambda lo, hi, order="XYZ": J.make_joint("BALL", -1, 0, (0, 0, 0), (0, 0, 1), pose, pose, (lo, hi), 0.0,
                                                    order=order)
    wide = math.radians(86)
    with pytest.raises(ValueError, match=r"middle Euler angle \(Y of XYZ\) within ±85°"):
        ball((-0.5, -wide, -0.5), (0.5, wide, 0.5))
    with pytest.raises(ValueError, match=r"middle Euler angle \(X of ZXY\)"):
        ball((-math.inf, -0.5, -0.5), (0.3, 0.5, 0.5), "ZXY")
    with pytest.raises(ValueError, match="lower z limit 0.5 is above its upper limit -0.5"):
        ball((-0.5, -0.5, 0.5), (0.5, 0.5, -0.5))
    with pytest.raises(ValueError, match="must be numbers"):
        ball((math.nan, -0.5, -0.5), (0.5, 0.5, 0.5))
    with pytest.raises(ValueError, match=r"rest pose \(x = 0\) is outside its limits 0.1..0.5"):
        ball((0.1, -0.5, -0.5), (0.5, 0.5, 0.5))
    with pytest.raises(ValueError, match="unknown Euler order"):
        ball((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5), "XXY")
    ok = ball(-0.5, 0.5)  # two numbers bound all three angles
    assert ok.euler_lower == (-0.5,) * 3 and ok.euler_upper == (0.5,) * 3 and ok.lower == -math.inf
    assert abs(J.euler_reach((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5)) - 1.5) < 1e-15
    assert abs(J.euler_reach((3.0, -0.5, -math.inf), (3.5, 0.5, math.inf)) - 2 * math.pi - 0.5) < 1e-15
