"""Joint limits of core.dynamics.joints (issue 17): a rod released horizontal onto its hinge's upper limit arrives
with the angular speed energy conservation gives, then stays there (restitution 0) or rebounds to the apex its
restitution gives; a rod swung up against a limit leaves it at once and swings back to the mirrored angle; a slider
falling onto its lower limit stops on it with the arrival's kinetic energy lost, and leaves it when its rail drops
faster than gravity (the closed-form relative motion); a limit never touched changes nothing; bad limits refused
(ball joints' Euler-angle limits: test_joint_ball_limits)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from keyanim_addon.core.dynamics import joints as J
from keyanim_addon.core.dynamics import rigid
from keyanim_addon.core.rotation.quaternion import matrix_to_quat, quat_to_matrix

G = 9.81
H = 1 / (24 * 16)  # the Blender bake's step: 16 per frame at 24 fps


def roty(a: float) -> np.ndarray:
    return np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0], [-math.sin(a), 0.0, math.cos(a)]])


def still(steps: int, where=(0.0, 0.0, 0.0)) -> J.Kinematic:
    return J.Kinematic(np.tile(np.asarray(where, float), (steps + 1, 1, 1)), np.tile(np.eye(3), (steps + 1, 1, 1, 1)))


def rod_run(a0: float, steps: int, limits=None, restitution: float = 0.0, omega0: float = 0.0, m: float = 2.0,
            length: float = 1.0):
    """A rod hinged at its top end (the origin) about y, tilted a0 from hanging down; its hinge angle per step
    read from the rotations (atan2 of the matrix, independent of the core's), the run and the pivot moment."""
    inertia = np.diag(rigid.box_inertia(m, (0.05, 0.05, length)))
    r = roty(a0)
    c = r @ [0.0, 0.0, -length / 2]
    joint = J.make_joint("HINGE", -1, 0, (0, 0, 0), (0, 1, 0), (np.zeros(3), np.eye(3)), (c, r), limits,
                         restitution)
    v0 = np.cross([0.0, omega0, 0.0], c)
    run = J.simulate([m], [inertia], [c], [v0], matrix_to_quat(r[None]), [[0.0, omega0, 0.0]], [joint], H, steps,
                     kinematic=still(steps))
    rr = quat_to_matrix(run.trajectory.quats[:, 0])
    angle = np.unwrap(np.arctan2(rr[:, 0, 2], rr[:, 0, 0])) - a0
    return run, angle, inertia[0] + m * length ** 2 / 4


def test_a_rod_released_horizontal_stops_on_its_hinge_limit_with_the_energy_speed():
    m, length, top = 2.0, 1.0, math.pi / 3
    steps = 24 * 16 * 2
    run, angle, i_pivot = rod_run(-math.pi / 2, steps, (-0.1, top), m=m, length=length)
    closed = math.sqrt(2 * m * G * (length / 2) * math.sin(top) / i_pivot)
    t_hit, joint, side, arrival, rebound = run.events[0]
    after = angle[run.trajectory.times > t_hit]
    rest = np.abs(run.trajectory.omega[run.trajectory.times > t_hit + H, 0, 1]).max()
    print(f"rod onto its limit: {len(run.events)} hit at t = {t_hit:.4f} s, arrival {arrival:.6f} rad/s against "
          f"{closed:.6f} ({abs(arrival / closed - 1):.1e}), past the limit by {(after - top).max():.1e} rad after "
          f"(overshoot {run.overshoot.max():.1e}), angular speed after {rest:.1e}, joint residual "
          f"{run.residual.max():.1e}")
    assert (joint, side, rebound) == (0, "upper", 0.0) and len(run.events) == 1
    assert abs(arrival / closed - 1) < 1e-4  # measured 1.4e-5 (step 1/384 s)
    assert (angle - top).max() < 1e-10 and np.abs(after - top).max() < 1e-10  # measured 2e-16: it stays on it
    assert run.overshoot.max() < 1e-10 and rest < 1e-9 and run.residual.max() < 1e-10


@pytest.mark.parametrize("e", [0.5, 1.0])
def test_a_rod_rebounds_from_its_limit_to_the_apex_its_restitution_gives(e):
    m, length, top = 2.0, 1.0, math.pi / 3
    steps = 24 * 16 * 3
    run, angle, i_pivot = rod_run(-math.pi / 2, steps, (-math.pi / 2 - 0.1, top), e, m=m, length=length)
    _, _, _, arrival, rebound = run.events[0]
    t1 = run.events[0][0]
    t2 = run.events[1][0]
    flight = (run.trajectory.times > t1) & (run.trajectory.times < t2)
    apex = angle[flight].min()  # -π/2 + apex: the height from sin, energy from the rebound speed
    # ½·I·(e·ω)² = m·g·(l/2)·(sin θmax − sin θapex) with θ measured from horizontal
    closed = math.asin(math.sin(top) - i_pivot * (e * arrival) ** 2 / (m * G * length))
    second = run.events[1][3]
    energy = J.energy([m], [np.diag(rigid.box_inertia(m, (0.05, 0.05, length)))], run.trajectory)
    drift = np.abs(energy - energy[0]).max() / (m * G * length / 2)
    print(f"restitution {e}: energy within {drift:.1e} of m·g·l/2 over the run; rebound {-rebound / arrival:.12f} of the arrival, apex {apex:.6f} rad against "
          f"{closed:.6f} ({abs(apex - closed):.1e}), second arrival {second:.6f} against the rebound {-rebound:.6f} "
          f"({abs(second / -rebound - 1):.1e}); {len(run.events)} hits; overshoot {run.overshoot.max():.1e}")
    assert abs(-rebound / arrival - e) < 1e-12
    assert abs(apex - closed) < 1e-4  # measured 6.3e-6 (e 0.5) and 1.7e-5 (e 1): sampled at steps of 1/384 s
    assert abs(second / -rebound - 1) < 1e-6  # measured 2e-8 and 4e-8: the flight between hits keeps energy
    if e == 1.0:
        assert drift < 1e-4  # measured 2.5e-5 over 4 elastic hits in 3 s
    assert (angle - top).max() < 1e-10 and run.overshoot.max() < 1e-10


def test_a_rod_swung_up_against_its_limit_leaves_it_and_swings_to_the_mirrored_angle():
    top = 0.5
    steps = 24 * 16 * 3
    run, angle, i_pivot = rod_run(0.0, steps, (-2.0, top), 0.0, omega0=4.0)
    t_hit = run.events[0][0]
    after = run.trajectory.times > t_hit
    low = angle[after].min()
    at_limit = (np.abs(angle[after] - top) < 1e-9).sum()
    print(f"rod swung up: hit {top} rad at t = {t_hit:.4f} s, at the limit for {at_limit} samples after, swung back "
          f"to {low:.6f} rad (closed form {-top}, {abs(low + top):.1e}); {len(run.events)} hits")
    assert at_limit <= 1  # gravity pulls it away at once
    assert abs(low + top) < 1e-4  # measured 2.2e-6: from rest at the limit, energy kept to the mirrored angle
    assert len(run.events) == 1 and (angle - top).max() < 1e-10


def test_a_slider_falling_onto_its_limit_stops_there_with_the_arrival_energy_lost():
    m, drop = 3.0, 0.4
    steps = 24 * 16
    c0 = np.array([0.5, 0.0, 2.0])
    joint = J.make_joint("SLIDER", -1, 0, c0, (0, 0, 1), (np.zeros(3), np.eye(3)), (c0, roty(0.2)), (-drop, 0.3))
    moments = np.diag(rigid.box_inertia(m, (0.2, 0.3, 0.4)))
    run = J.simulate([m], [moments], [c0], [[0.0, 0.0, 0.0]], matrix_to_quat(roty(0.2)[None]), [[0.0, 0.0, 0.0]],
                     [joint], H, steps, kinematic=still(steps))
    t = run.trajectory
    z = t.centres[:, 0, 2] - c0[2]
    t_hit, _, side, arrival, _ = run.events[0]
    e = J.energy([m], [moments], t)
    lost = 0.5 * m * arrival ** 2
    print(f"slider onto its limit: hit at t = {t_hit:.6f} s (closed form {math.sqrt(2 * drop / G):.6f}), arrival "
          f"{arrival:.6f} m/s against {math.sqrt(2 * G * drop):.6f}, at the limit after within "
          f"{np.abs(z[t.times > t_hit] + drop).max():.1e} m, speed {np.abs(t.velocities[t.times > t_hit]).max():.1e}; "
          f"energy after {e[-1] - e[0]:+.6f} J against the arrival's {-lost:.6f} J")
    assert side == "lower" and len(run.events) == 1
    assert abs(t_hit - math.sqrt(2 * drop / G)) < 1e-9  # measured 1e-15: free fall is exact for the integrator
    assert abs(arrival - math.sqrt(2 * G * drop)) < 1e-9
    assert np.abs(z[t.times > t_hit] + drop).max() < 1e-12 and (-drop - z).max() < 1e-12
    assert np.abs(t.velocities[t.times > t_hit]).max() < 1e-12
    assert abs(e[-1] - e[0] + lost) < 1e-9 and abs(e[-1] - (e[0] - m * G * drop)) < 1e-9


def test_a_slider_leaves_its_limit_when_its_rail_drops_faster_than_gravity():
    m, drop, jerk, t_drop = 1.0, 0.2, 4.0 * G, 0.3
    steps = 24 * 16
    t = H * np.arange(steps + 1)
    fall = np.where(t > t_drop, -jerk * (t - t_drop) ** 3 / 6, 0.0)  # the rail's downward acceleration grows
    kin = J.Kinematic(np.stack([np.zeros_like(t), np.zeros_like(t), fall], axis=1)[:, None],
                      np.tile(np.eye(3), (steps + 1, 1, 1, 1)))
    joint = J.make_joint("SLIDER", -1, 0, (0, 0, 0), (0, 0, 1), (np.zeros(3), np.eye(3)), (np.zeros(3), np.eye(3)),
                         (-drop, math.inf))
    c0 = np.array([0.0, 0.0, -drop])
    run = J.simulate([m], [[0.1, 0.1, 0.1]], [c0], [[0, 0, 0]], [[1.0, 0, 0, 0]], [[0, 0, 0]], [joint], H,
                     steps, kinematic=kin)
    rel = run.trajectory.centres[:, 0, 2] - fall
    t_leave = t_drop + G / jerk  # from then on the rail falls faster than the body would
    closed = np.where(t > t_leave, -drop + jerk * (t - t_leave) ** 3 / 6, -drop)
    err = np.abs(rel - closed).max()
    print(f"slider on a dropping rail: on its limit until {t_leave} s (within "
          f"{np.abs(rel[t <= t_leave] + drop).max():.1e} m), then off it as the closed form within {err:.1e} m over "
          f"{np.ptp(closed):.2f} m; {len(run.events)} hits")
    assert np.abs(rel[t <= t_leave] + drop).max() < 1e-12
    assert err < 1e-4  # measured 1.0e-5: the body leaves within a step of t_leave
    assert not run.events


def test_limits_never_touched_change_nothing():
    steps = 24 * 16
    free, a_free, _ = rod_run(-0.6, steps)
    wide, a_wide, _ = rod_run(-0.6, steps, (-0.5, 1.3), 0.5)
    c0 = np.array([0.0, 0.0, 1.0])
    runs = []
    for limits in (None, (-5.0, 5.0)):
        joint = J.make_joint("SLIDER", -1, 0, c0, (1, 0, -1), (np.zeros(3), np.eye(3)), (c0, np.eye(3)), limits)
        runs.append(J.simulate([1.0], [[0.1, 0.2, 0.3]], [c0], [[0.0, 1.0, 0.0]], [[1.0, 0, 0, 0]], [[0, 0, 1.0]],
                               [joint], H, steps, kinematic=still(steps)))
    print(f"limits never touched: hinge {a_free.min():.2f}..{a_free.max():.2f} rad within (-0.5, 1.3), slider "
          f"{np.ptp(runs[0].trajectory.centres[:, 0, 0]):.2f} m within ±5: trajectories identical")
    assert a_free.min() > -0.4 and a_free.max() < 1.25 and not wide.events and not runs[1].events
    for a, b in ((free, wide), tuple(runs)):
        for name in ("centres", "velocities", "quats", "omega"):
            assert np.array_equal(getattr(a.trajectory, name), getattr(b.trajectory, name)), name


def test_bad_limits_are_refused():
    pose = (np.zeros(3), np.eye(3))
    with pytest.raises(ValueError, match="above its upper"):
        J.make_joint("HINGE", -1, 0, (0, 0, 0), (0, 1, 0), pose, pose, (0.5, -0.5))
    with pytest.raises(ValueError, match="must be numbers"):
        J.make_joint("HINGE", -1, 0, (0, 0, 0), (0, 1, 0), pose, pose, (math.nan, 0.5))
    with pytest.raises(ValueError, match="rest pose"):
        J.make_joint("SLIDER", -1, 0, (0, 0, 0), (0, 1, 0), pose, pose, (0.1, 0.5))
    with pytest.raises(ValueError, match="middle Euler angle"):  # gimbal lock: test_joint_ball_limits has the rest
        J.make_joint("BALL", -1, 0, (0, 0, 0), (0, 1, 0), pose, pose, (-1.6, 1.6))
    with pytest.raises(ValueError, match="restitution"):
        J.make_joint("HINGE", -1, 0, (0, 0, 0), (0, 1, 0), pose, pose, (-0.5, 0.5), 1.5)
    joint = J.make_joint("HINGE", -1, 0, (0, 0, 0), (0, 1, 0), pose, (np.array([0, 0, -0.5]), np.eye(3)), (-0.2, 0.2))
    with pytest.raises(ValueError, match="beyond its upper limit"):  # started from another pose than the rest
        J.simulate([1.0], [[0.1, 0.1, 0.01]], [roty(0.5) @ [0, 0, -0.5]], [[0, 0, 0]],
                   matrix_to_quat(roty(0.5)[None]), [[0, 0, 0]], [joint], H, 10, kinematic=still(10))
