"""Core rotation maths against closed forms, scipy.spatial.transform and mathutils (measured errors noted)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from keyanim_addon.core import rotation as rot

RNG = np.random.default_rng(5)
ORDERS = rot.EULER_ORDERS


def _sp(q: np.ndarray) -> Rotation:
    """scipy Rotation from Blender (w, x, y, z) quaternions (scipy 1.13 is scalar-last)."""
    return Rotation.from_quat(np.roll(np.asarray(q), -1, axis=-1))


def _rand_quats(n: int) -> np.ndarray:
    q = RNG.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _mathutils():
    pytest.importorskip("bpy")
    import mathutils
    return mathutils


def _elementary(axis: str, a: float) -> np.ndarray:
    """Closed-form right-handed rotation matrix about a coordinate axis."""
    c, s = math.cos(a), math.sin(a)
    return {"X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


# ------------------------------------------------------------ algebra and Rodrigues

def test_rodrigues_matches_scipy_rotvec_and_matrix_product():
    aa = np.concatenate([RNG.uniform(-4, 4, (200, 1)), RNG.normal(size=(200, 3))], axis=1)
    r = RNG.normal(size=(200, 3))
    n = aa[:, 1:] / np.linalg.norm(aa[:, 1:], axis=1, keepdims=True)
    ref = Rotation.from_rotvec(aa[:, :1] * n).apply(r)
    assert np.max(np.abs(rot.rodrigues(aa, r) - ref)) < 1e-13          # measured 2.2e-15
    m = rot.axis_angle_to_matrix(aa)
    assert np.max(np.abs(np.einsum("nij,nj->ni", m, r) - ref)) < 1e-13
    q = rot.axis_angle_to_quat(aa)
    assert np.max(np.abs(rot.quat_to_matrix(q) - m)) < 1e-13


def test_quaternion_product_is_matrix_product():
    a, b = _rand_quats(100), _rand_quats(100)
    lhs = rot.quat_to_matrix(rot.quat_mul(a, b))
    rhs = rot.quat_to_matrix(a) @ rot.quat_to_matrix(b)
    assert np.max(np.abs(lhs - rhs)) < 1e-14                           # measured 8.9e-16
    assert np.max(np.abs(rot.quat_to_matrix(a) - _sp(a).as_matrix())) < 1e-14


def test_quat_angle_matches_scipy_and_is_precise_for_tiny_angles():
    a, b = _rand_quats(100), _rand_quats(100)
    ref = (_sp(a).inv() * _sp(b)).magnitude()
    assert np.max(np.abs(rot.quat_angle(a, b) - ref)) < 1e-12
    tiny = rot.axis_angle_to_quat(np.array([1e-9, 0.3, -0.2, 0.9]))
    assert rot.quat_angle(np.array([1.0, 0, 0, 0]), tiny) == pytest.approx(1e-9, rel=1e-6)
    assert rot.quat_angle(a, -a).max() < 1e-15                         # q and -q: same orientation


def test_log_exp_round_trip():
    q = rot.hemisphere_fix(_rand_quats(100))
    q = np.where(q[:, :1] < 0, -q, q)
    assert np.max(np.abs(rot.quat_exp(rot.quat_log(q)) - q)) < 1e-14
    v = rot.quat_log(q)
    assert np.allclose(2 * v, _sp(q).as_rotvec(), atol=1e-12)


# ------------------------------------------------------------ Euler orders

@pytest.mark.parametrize("order", ORDERS)
def test_euler_order_is_its_matrix_product(order):
    e = RNG.uniform(-3, 3, (50, 3))
    got = rot.euler_to_matrix(e, order)
    axis = {"X": 0, "Y": 1, "Z": 2}
    for n in range(len(e)):
        a, b, c = (_elementary(ch, e[n, axis[ch]]) for ch in order)
        assert np.max(np.abs(got[n] - c @ b @ a)) < 1e-14             # R = R_C R_B R_A
    idx = [axis[ch] for ch in order]
    ref = Rotation.from_euler(order.lower(), e[:, idx]).as_matrix()     # scipy extrinsic = Blender
    assert np.max(np.abs(got - ref)) < 1e-14
    assert np.max(np.abs(rot.quat_to_matrix(rot.euler_to_quat(e, order)) - got)) < 1e-14


def test_course_roll_pitch_yaw_is_blender_zxy():
    roll, pitch, yaw = 0.4, -0.7, 1.1
    course = _elementary("Y", yaw) @ _elementary("X", pitch) @ _elementary("Z", roll)
    got = rot.euler_to_matrix(np.array([pitch, yaw, roll]), "ZXY")
    assert np.max(np.abs(got - course)) < 1e-15


@pytest.mark.parametrize("order", ORDERS)
def test_euler_matches_mathutils(order):
    mu = _mathutils()
    e = RNG.uniform(-3, 3, (30, 3))
    m = rot.euler_to_matrix(e, order)
    q = rot.euler_to_quat(e, order)
    for n in range(len(e)):
        me = mu.Euler(e[n], order)
        assert np.max(np.abs(np.array(me.to_matrix()) - m[n])) < 5e-7     # mathutils is float32
        mq = np.array(me.to_quaternion())
        assert min(np.abs(mq - q[n]).max(), np.abs(mq + q[n]).max()) < 5e-7
        back = np.array(mu.Matrix(m[n].tolist()).to_euler(order))
        assert rot.quat_angle(rot.euler_to_quat(back, order), q[n]) < 2e-6


@pytest.mark.parametrize("order", ORDERS)
def test_euler_round_trips_including_gimbal_lock(order):
    e = RNG.uniform(-1.5, 1.5, (300, 3))
    q = rot.euler_to_quat(e, order)
    back = rot.matrix_to_euler(rot.quat_to_matrix(q), order)
    assert np.max(np.abs(back - e)) < 1e-12                            # principal range: identical
    ref = Rotation.from_matrix(rot.quat_to_matrix(q)).as_euler(order.lower())
    axis = {"X": 0, "Y": 1, "Z": 2}
    assert np.max(np.abs(back[:, [axis[c] for c in order]] - ref)) < 1e-12
    mid = axis[order[1]]
    lock = RNG.uniform(-3, 3, (50, 3))
    lock[:, mid] = math.pi / 2 * np.sign(RNG.normal(size=50))
    m = rot.euler_to_matrix(lock, order)
    got = rot.euler_to_matrix(rot.matrix_to_euler(m, order), order)
    assert np.max(np.abs(got - m)) < 1e-7                              # measured 1.1e-8 near lock


def test_all_conversions_round_trip():
    q = _rand_quats(500)
    q = np.where(q[:, :1] < 0, -q, q)
    assert np.max(np.abs(rot.matrix_to_quat(rot.quat_to_matrix(q)) - q)) < 1e-14
    aa = rot.quat_to_axis_angle(q)
    assert np.max(rot.quat_angle(rot.axis_angle_to_quat(aa), q)) < 1e-14
    assert np.max(np.abs(rot.axis_angle_to_matrix(aa) - rot.quat_to_matrix(q))) < 1e-13
    for mode in ("QUATERNION", "AXIS_ANGLE") + ORDERS:
        ch = rot.to_mode(q, mode)
        assert np.max(rot.quat_angle(rot.from_mode(ch, mode), q)) < 1e-12, mode


# ------------------------------------------------------------ continuity filters

@pytest.mark.parametrize("order", ORDERS)
def test_euler_filter_gives_continuous_track_through_the_pole(order):
    t = np.linspace(0, 1, 400)
    axis = {"X": 0, "Y": 1, "Z": 2}
    e = np.zeros((400, 3))
    e[:, axis[order[1]]] = np.linspace(0, 2.6, 400)                    # middle angle 0..149°, past 90°
    e[:, axis[order[0]]] = 3.0 * t
    e[:, axis[order[2]]] = -2.0 * t + 6.0                              # start beyond π
    q = rot.euler_to_quat(e, order)
    raw = rot.matrix_to_euler(rot.quat_to_matrix(q), order)
    assert np.max(np.abs(np.diff(raw, axis=0))) > 3.0                  # principal values jump
    filt = rot.euler_filter(np.vstack([e[:1], raw[1:]]), order)
    assert np.max(np.abs(np.diff(filt, axis=0))) < 0.05
    assert np.max(np.abs(filt - e)) < 1e-9                              # recovers the original track
    assert np.max(rot.quat_angle(rot.euler_to_quat(filt, order), q)) < 1e-12


def test_hemisphere_fix_and_axis_angle_filter():
    q = rot.slerp(np.array([1.0, 0, 0, 0]), rot.axis_angle_to_quat(np.array([3.0, 0, 0, 1])), np.linspace(0, 1, 50))
    flipped = q * np.where(RNG.random(50) < 0.5, -1.0, 1.0)[:, None]
    fixed = rot.hemisphere_fix(flipped)
    assert np.max(np.abs(fixed - q * np.sign(fixed[0, 0]))) < 1e-15
    aa = rot.quat_to_axis_angle(flipped)
    aa[::3] = np.concatenate([-aa[::3, :1] + 2 * math.pi, -aa[::3, 1:]], axis=1)
    filt = rot.axis_angle_filter(aa)
    assert np.max(np.abs(np.diff(filt, axis=0))) < 0.1
    assert np.max(rot.quat_angle(rot.axis_angle_to_quat(filt), q)) < 1e-12


# ------------------------------------------------------------ interpolation

def _ref_quats():
    return rot.euler_to_quat(np.array([[0.0, 0, 0], [0.3, 1.2, -0.4], [2.0, -0.5, 1.0], [-1.0, 0.4, 2.9]]), "XYZ")


def test_slerp_constant_speed_and_scipy_agreement():
    q = _ref_quats()
    k = np.array([0.0, 10.0, 14.0, 30.0])
    t = np.linspace(0, 30, 3001)
    got = rot.interpolate("SLERP", k, q, t)
    ref = Slerp(k, _sp(rot.hemisphere_fix(q)))(t)
    assert np.max(rot.quat_angle(got, np.roll(ref.as_quat(), 1, axis=-1))) < 1e-12   # measured 7e-16
    speed = rot.angular_speed(t, got)
    for i in range(3):
        inside = (t > k[i] + 0.05) & (t < k[i + 1] - 0.05)
        chord = rot.quat_angle(q[i], q[i + 1]) / (k[i + 1] - k[i])
        assert np.max(np.abs(speed[inside] - chord)) < 1e-9 * max(chord, 1)


def test_slerp_matches_mathutils():
    mu = _mathutils()
    a, b = _rand_quats(20), _rand_quats(20)
    b = np.where((rot.quat_dot(a, b) < 0)[:, None], -b, b)             # mathutils takes the short arc
    for f in (0.1, 0.5, 0.77):
        got = rot.slerp(a, b, np.full(20, f))
        for n in range(20):
            ref = np.array(mu.Quaternion(a[n]).slerp(mu.Quaternion(b[n]), f))
            assert rot.quat_angle(got[n], ref) < 2e-6                   # float32: measured 4e-7 rad


def test_kinegraph_timing_reparametrises_slerp():
    q = _ref_quats()[:2]
    k = np.array([0.0, 1.0])
    t = np.linspace(0, 1, 101)
    ease = lambda big_t: 3 * big_t ** 2 - 2 * big_t ** 3
    got = rot.interpolate("SLERP", k, q, t, alpha=ease)
    assert np.max(rot.quat_angle(got, rot.slerp(q[0], q[1], ease(t)))) < 1e-15
    assert rot.angular_speed(t, got)[[0, -1]].max() < 0.05              # eased: starts and ends slowly


def test_squad_interpolates_keys_with_continuous_angular_velocity():
    q = _ref_quats()
    k = np.array([0.0, 10.0, 14.0, 30.0])                               # uneven spacing
    assert np.max(rot.quat_angle(rot.interpolate("SQUAD", k, q, k), q)) < 1e-14
    h = 1e-5
    for ki in k[1:-1]:
        qs = rot.interpolate("SQUAD", k, q, np.array([ki - h, ki, ki + h]))
        w_left = 2 * rot.quat_log(rot.quat_mul(rot.quat_conj(qs[0]), qs[1])) / h
        w_right = 2 * rot.quat_log(rot.quat_mul(rot.quat_conj(qs[1]), qs[2])) / h
        assert np.linalg.norm(w_left - w_right) < 1e-4 * np.linalg.norm(w_left)   # measured 8e-6 rel
    t = np.linspace(0, 30, 30001)
    speed = rot.angular_speed(t, rot.interpolate("SQUAD", k, q, t))
    assert np.max(np.abs(np.diff(speed))) < 2e-3                        # measured 3.5e-4 (slerp: 0.19)


def test_squad_even_spacing_is_shoemakes_formula():
    q = rot.hemisphere_fix(_ref_quats())
    k = np.arange(4.0)
    s_out, s_in = rot.squad_controls(k, q)
    i = 1
    qi_inv = rot.quat_conj(q[i])
    shoemake = rot.quat_mul(q[i], rot.quat_exp(-(rot.quat_log(rot.quat_mul(qi_inv, q[i + 1]))
                                                 + rot.quat_log(rot.quat_mul(qi_inv, q[i - 1]))) / 4))
    assert np.max(np.abs(s_out[i] - shoemake)) < 1e-14
    assert np.max(np.abs(s_in[i - 1] - shoemake)) < 1e-14


def test_nlerp_is_componentwise_and_shortest_arc_matters():
    q0 = np.array([1.0, 0, 0, 0])
    q1 = -rot.axis_angle_to_quat(np.array([math.radians(170), 0, 0, 1]))   # stored with opposite sign
    k = np.array([0.0, 1.0])
    mid = np.array([0.5])
    short = rot.interpolate("NLERP", k, np.array([q0, q1]), mid)
    long = rot.interpolate("NLERP", k, np.array([q0, q1]), mid, shortest=False)
    assert math.degrees(rot.quat_angle(q0, short)[0]) == pytest.approx(85.0, abs=1e-9)
    assert math.degrees(rot.quat_angle(q0, long)[0]) == pytest.approx(95.0, abs=1e-9)
    raw = (q0 + q1) / np.linalg.norm(q0 + q1)
    assert np.max(np.abs(long[0] - raw)) < 1e-15


def test_axis_fixed_and_axis_then_angle():
    k = np.array([0.0, 4.0])
    aa = np.array([[0.2, 0, 0, 2.0], [2.5, 0, 0, 1.0]])
    t = np.linspace(0, 4, 81)
    got = rot.interpolate("AXIS_FIXED", k, aa, t)
    th = 0.2 + (2.5 - 0.2) * t / 4
    ref = Rotation.from_rotvec(th[:, None] * np.array([0, 0, 1.0]))
    assert np.max(rot.quat_angle(got, np.roll(ref.as_quat(), 1, -1))) < 1e-14
    with pytest.raises(ValueError, match="one rotation axis"):
        rot.interpolate("AXIS_FIXED", k, np.array([[0.2, 0, 0, 1.0], [1.0, 0, 1, 0]]), t)
    aa2 = np.array([[0.5, 1.0, 0, 0], [1.5, 0, 1.0, 0]])
    got2 = rot.interpolate("AXIS_THEN_ANGLE", k, aa2, t)
    phi = (math.pi / 2) * t / 4                                          # axis on the X→Y great arc
    axis = np.stack([np.cos(phi), np.sin(phi), 0 * phi], axis=1)
    ref2 = Rotation.from_rotvec((0.5 + t / 4)[:, None] * axis)
    assert np.max(rot.quat_angle(got2, np.roll(ref2.as_quat(), 1, -1))) < 1e-14
    aa3 = np.array([[0.5, 1.0, 0, 0], [-5.0, -1.0, 0, 0]])              # -5 rad about -X = +5 = -1.28
    got3 = rot.interpolate("AXIS_FIXED", k, aa3, np.array([2.0]))
    half = 0.5 + 0.5 * (5.0 - 2 * math.pi - 0.5)
    assert rot.quat_angle(got3, rot.axis_angle_to_quat(np.array([half, 1.0, 0, 0])))[0] < 1e-14


@pytest.mark.parametrize("order", ORDERS)
def test_euler_mode_is_componentwise(order):
    k = np.array([0.0, 2.0, 5.0])
    e = np.array([[0.0, 0.1, 0.2], [1.0, -0.5, 0.3], [0.2, 0.9, -1.1]])
    t = np.linspace(0, 5, 51)
    tracks = rot.interpolate_euler(k, e, t, order=order)
    ref = np.stack([np.interp(t, k, e[:, c]) for c in range(3)], axis=1)
    assert np.max(np.abs(tracks - ref)) < 1e-15
    got = rot.interpolate("EULER", k, e, t, order=order)
    assert np.max(rot.quat_angle(got, rot.euler_to_quat(ref, order))) < 1e-14


def test_gimbal_closeness_and_ranges():
    e = np.array([[0.3, math.radians(85), 1.0], [0.3, 0.0, 1.0]])
    assert np.degrees(rot.gimbal_closeness(e, "XYZ")) == pytest.approx([5.0, 90.0])
    t = np.arange(11.0)
    track = np.zeros((11, 3))
    track[:, 0] = np.radians(np.array([0, 10, 82, 89, 95, 30, 0, 0, -85, -70, 0.0]))   # ZXY: middle is X
    ranges = rot.near_gimbal_lock(t, track, "ZXY", math.radians(10))
    assert ranges == [(2.0, 4.0, pytest.approx(1.0)), (8.0, 8.0, pytest.approx(5.0))]


# ------------------------------------------------------------ bad input

@pytest.mark.parametrize("call, reason", [
    (lambda: rot.quat_normalize(np.zeros(4)), "zero quaternion"),
    (lambda: rot.quat_normalize(np.array([np.nan, 0, 0, 1.0])), "NaN"),
    (lambda: rot.axis_angle_to_quat(np.array([1.0, 0, 0, 0])), "zero rotation axis"),
    (lambda: rot.interpolate("SLERP", np.array([0.0]), np.array([[1.0, 0, 0, 0]]), np.zeros(3)), "at least two keys"),
    (lambda: rot.interpolate("SLERP", np.array([0.0, 0.0]), _rand_quats(2), np.zeros(3)), "strictly increasing"),
    (lambda: rot.interpolate("SLERP", np.array([0.0, 1.0]), _rand_quats(3), np.zeros(3)), "one key per key time"),
    (lambda: rot.interpolate("CUBIC", np.array([0.0, 1.0]), _rand_quats(2), np.zeros(3)), "unknown interpolation mode"),
    (lambda: rot.euler_to_matrix(np.zeros(3), "XXY"), "unknown Euler order"),
    (lambda: rot.interpolate("EULER", np.array([0.0, 1.0]), np.zeros((2, 4)), np.zeros(3)), "shape"),
])
def test_bad_input_raises_with_reason(call, reason):
    with pytest.raises(ValueError, match=reason):
        call()


def test_non_unit_quaternions_are_normalized_like_blender():
    q = np.array([[2.0, 0, 0, 0], [0, 0, 0, 3.0]])
    got = rot.interpolate("SLERP", np.array([0.0, 1.0]), q, np.array([0.5]))
    assert rot.quat_angle(got, rot.axis_angle_to_quat(np.array([math.pi / 2, 0, 0, 1.0])))[0] < 1e-15


# ------------------------------------------------------------ fitting native keys

@pytest.mark.parametrize("target", rot.ROTATION_MODES)
@pytest.mark.parametrize("mode", ["SLERP", "SQUAD"])
def test_fit_rotation_stays_within_bound_in_every_target_mode(mode, target):
    q = _ref_quats()
    q[2] *= -1                                                          # a key stored with the other sign
    k = np.array([1.0, 21.0, 30.0, 60.0])
    f = lambda t: rot.interpolate(mode, k, q, t)
    fitted = rot.fit_rotation(f, k, target, math.radians(0.05))
    t = np.linspace(1, 60, 59 * 50 + 1)                                 # 50 per frame, not the fit's grid
    ch = rot.evaluate_channel_keys(fitted, t)
    err = np.degrees(rot.quat_angle(rot.from_mode(ch, target), f(t)))
    assert err.max() <= 0.05                                            # measured 0.0013-0.043° (9-33 keys)
    assert math.degrees(fitted.max_error) == pytest.approx(err.max(), abs=2e-3)
    assert set(k) <= set(fitted.frames)
    assert np.diff(fitted.frames).min() >= rot.MIN_KEY_SPACING             # Blender merges keys < 0.01 apart
    assert len(fitted.frames) < 60                                      # far fewer than one key per frame
    if target == "QUATERNION" or target == "AXIS_ANGLE":
        assert np.max(np.abs(np.diff(ch, axis=0))) < 0.05              # sign/axis continuous


def test_fit_rotation_euler_track_is_exact_with_two_keys_per_interval():
    k = np.array([0.0, 10.0, 25.0])
    e = np.array([[0.0, 0.2, 0.1], [1.5, -0.4, 2.0], [0.3, 0.3, -1.0]])
    ease = lambda big_t: 3 * big_t ** 2 - 2 * big_t ** 3
    track = lambda t: rot.interpolate_euler(k, e, t, alpha=ease, order="YZX")
    quat = lambda t: rot.euler_to_quat(track(t), "YZX")
    fitted = rot.fit_rotation(quat, k, "YZX", channel_fn=track)
    assert list(fitted.frames) == list(k)                               # a cubic kinegraph is one Bézier segment
    t = np.linspace(0, 25, 1001)
    assert np.max(np.abs(rot.evaluate_channel_keys(fitted, t) - track(t))) < 1e-9


def test_fit_rotation_keeps_the_kink_at_a_slerp_key():
    q = _ref_quats()[:3]
    k = np.array([0.0, 10.0, 20.0])
    fitted = rot.fit_rotation(lambda t: rot.interpolate("SLERP", k, q, t), k, "QUATERNION")
    i = int(np.flatnonzero(fitted.frames == 10.0)[0])
    assert np.linalg.norm(fitted.slopes_in[i] - fitted.slopes_out[i]) > 0.01   # broken handles, no overshoot


def test_fit_rotation_bad_input():
    f = lambda t: rot.interpolate("SLERP", np.array([0.0, 1.0]), _rand_quats(2), t)
    with pytest.raises(ValueError, match="unknown rotation mode"):
        rot.fit_rotation(f, np.array([0.0, 1.0]), "QUAT")
    with pytest.raises(ValueError, match="error bound"):
        rot.fit_rotation(f, np.array([0.0, 1.0]), "XYZ", bound=0.0)


def test_fit_rotation_refuses_keys_blender_would_merge():
    k = np.array([0.0, 10.0])
    through = rot.euler_to_quat(np.array([[0.0, math.radians(89.9999), 0.0]]), "XYZ")[0]
    q = np.array([rot.euler_to_quat(np.array([-1.0, 1.2, 0.5]), "XYZ"), through])
    f = lambda t: rot.interpolate("SLERP", np.array([0.0, 5.0, 10.0]),
                                  np.array([q[0], q[1], rot.euler_to_quat(np.array([1.0, 1.2, -0.5]), "XYZ")]), t)
    with pytest.raises(ValueError, match="gimbal lock"):
        rot.fit_rotation(f, np.array([0.0, 5.0, 10.0]), "XYZ")
    assert len(rot.fit_rotation(f, np.array([0.0, 5.0, 10.0]), "QUATERNION").frames) < 20   # fine as quaternion


def test_axis_angle_fit_starting_at_the_identity_needs_no_extra_keys():
    k = np.array([0.0, 20.0])
    q = np.array([[1.0, 0, 0, 0], rot.euler_to_quat(np.array([0.9, -0.4, 1.3]), "XYZ")])
    f = lambda t: rot.interpolate("SQUAD", np.array([0.0, 20.0, 30.0]),
                                  np.vstack([q, rot.euler_to_quat(np.array([[0.1, 0.2, 0.3]]), "XYZ")]), t)
    fitted = rot.fit_rotation(f, np.array([0.0, 20.0, 30.0]), "AXIS_ANGLE")
    assert np.diff(fitted.frames).min() > 0.5                          # no cluster at the identity


@pytest.mark.parametrize("mode", rot.ROTATION_MODES)
def test_equivalence_map_keeps_every_orientation(mode):
    q = _rand_quats(30)
    ch = rot.to_mode(q, mode)
    stored = ch[0]
    if mode == "QUATERNION":
        target = -stored
    elif mode == "AXIS_ANGLE":
        target = np.concatenate([[-stored[0] + 2 * math.pi], -0.5 * stored[1:]])
    else:
        target = rot.euler_equivalent(stored, mode) + np.array([2 * math.pi, 0.0, -2 * math.pi])
    scale, offset = rot.equivalence_map(mode, stored, target)
    mapped = scale * ch + offset
    assert np.max(np.abs(mapped[0] - target)) < 1e-12
    assert np.max(rot.quat_angle(rot.from_mode(mapped, mode), q)) < 1e-12     # the whole motion unchanged
    other = rot.to_mode(q[1:2], mode)[0]
    assert rot.equivalence_map(mode, stored, other) is None


@pytest.mark.parametrize("mode, target", [("EULER", "ZXY"), ("AXIS_FIXED", "AXIS_ANGLE"), ("NLERP", "QUATERNION")])
@pytest.mark.parametrize("kind, shape", [("EASE_IN_OUT", "SINE"), ("EASE_IN", "QUADRATIC"), ("SPLINE", "CUBIC")])
def test_native_keys_blend_the_keys_exactly(mode, target, kind, shape):
    k = np.array([0.0, 7.0, 20.0])
    q = _ref_quats()[:3]
    q[1] *= -1
    keys_in = {"EULER": rot.to_mode(q, "ZXY"), "NLERP": q,
               "AXIS_FIXED": np.array([[0.3, 0, 0.6, 0.8], [2.9, 0, 0.6, 0.8], [-2.0, 0, -0.6, -0.8]])}[mode]
    from keyanim_addon.core.kinegraph import graphs as kinegraph
    alpha = lambda big_t: kinegraph.alpha(kind, big_t, shape=shape, m=0.5, n=2.0)
    native = rot.native_keys(k, rot.linear_keys(mode, keys_in, "ZXY"), target, kind, shape=shape, m=0.5, n=2.0)
    t = np.linspace(0, 20, 401)
    exact = rot.interpolate(mode, k, keys_in, t, alpha=alpha, order="ZXY")
    assert np.max(rot.quat_angle(rot.from_mode(rot.evaluate_channel_keys(native, t), target), exact)) < 1e-12
    assert len(native.frames) == 3
    if kind == "SPLINE":                                                # Bézier: the slopes carry the kinegraph
        hermite = rot.ChannelKeys(target, native.frames, native.values, native.slopes_in, native.slopes_out, 0, 0)
        assert np.max(np.abs(rot.evaluate_channel_keys(hermite, t) - rot.evaluate_channel_keys(native, t))) < 1e-12
    else:
        assert native.interpolation[:2] == ({"SINE": "SINE", "QUADRATIC": "QUAD"}[shape],) * 2


@pytest.mark.parametrize("order", ORDERS)
def test_euler_compatible_matches_mathutils_to_euler_with_compat(order):
    mu = _mathutils()
    e = RNG.uniform(-1.4, 1.4, (40, 3))
    ref = rot.euler_equivalent(e, order) + 2 * math.pi * RNG.integers(-2, 3, (40, 3)) + RNG.normal(0, 0.05, (40, 3))
    m = rot.euler_to_matrix(e, order)
    ours = rot.euler_compatible(rot.matrix_to_euler(m, order), ref, order)
    for n in range(40):
        theirs = np.array(mu.Matrix(m[n].tolist()).to_euler(order, mu.Euler(ref[n], order)))
        assert np.max(np.abs(ours[n] - theirs)) < 2e-5                   # mathutils is float32: measured 1.1e-6


# ------------------------------------------------------------ timings: hold, jump, sketch, ease durations

from keyanim_addon.core.kinegraph import graphs as _kg  # noqa: E402
from keyanim_addon.core.rotation.timing import Timing  # noqa: E402

K3 = np.array([0.0, 10.0, 24.0, 33.0])


def _duration_alpha(f: np.ndarray, n_in: float, n_out: float, length: float) -> np.ndarray:
    """Closed form: accelerate uniformly over n_in frames, cruise, decelerate over n_out (continuous speed)."""
    v = 1.0 / (length - 0.5 * (n_in + n_out))
    return np.where(f < n_in, 0.5 * v * f * f / n_in,
                    np.where(f > length - n_out, 1.0 - 0.5 * v * (length - f) ** 2 / n_out, v * (f - 0.5 * n_in)))


def test_ease_durations_time_slerp_in_frames_per_interval():
    q = _ref_quats()[:4]
    timing = Timing("EASE_IN_OUT", "DURATION", ease_in_frames=3.0, ease_out_frames=4.0)
    t = np.linspace(0.0, 33.0, 3301)
    got = rot.interpolate("SLERP", K3, q, t, alpha=timing)
    qf = rot.hemisphere_fix(q)
    idx = np.clip(np.searchsorted(K3, t, side="right") - 1, 0, 2)
    length = np.diff(K3)[idx]
    want = _duration_alpha(t - K3[idx], 3.0, 4.0, length)
    turned = rot.quat_angle(qf[idx], got) / rot.quat_angle(qf[idx], qf[idx + 1])
    assert np.max(np.abs(turned - want)) < 1e-9                          # measured 4e-16


def test_hold_and_jump_native_keys_are_the_keys_held():
    q = _ref_quats()[:4]
    for kind, jump in (("HOLD", 1.0), ("JUMP", 0.37)):
        timing = Timing(kind, jump_at=0.37)
        f = rot.interpolator("SLERP", K3, q, alpha=timing)
        ch = rot.stepped_channels(f, K3, "XYZ", rot.to_mode(q[:1], "XYZ")[0])
        keys = rot.native_keys(K3, ch, "XYZ", timing=timing)
        jumps = K3[:-1] + jump * np.diff(K3)
        want_frames = K3 if kind == "HOLD" else np.sort(np.concatenate([K3, jumps]))
        assert np.allclose(keys.frames, want_frames, atol=1e-12)
        assert set(keys.interpolation[:-1]) == {"CONSTANT"}
        t = np.linspace(0.0, 33.0, 33 * 24 + 1)
        t = t[np.abs(t[:, None] - jumps[None, :]).min(axis=1) > 1e-6]
        i = np.clip(np.searchsorted(jumps, t, side="right") if kind == "JUMP" else
                    np.searchsorted(K3, t, side="right") - 1, 0, 3)
        exact = rot.hemisphere_fix(q)[i]                                  # held key (JUMP: after its jump)
        err = rot.quat_angle(rot.from_mode(rot.evaluate_channel_keys(keys, t), "XYZ"), exact)
        assert err.max() < 1e-12


@pytest.mark.parametrize("mode, target", [("EULER", "ZXY"), ("AXIS_FIXED", "AXIS_ANGLE"), ("NLERP", "QUATERNION")])
def test_ease_duration_native_keys_are_exact(mode, target):
    q = _ref_quats()[:4]
    keys_in = {"EULER": rot.to_mode(q, "ZXY"), "NLERP": q,
               "AXIS_FIXED": np.array([[0.3, 0, 0.6, 0.8], [2.9, 0, 0.6, 0.8], [-2.0, 0, -0.6, -0.8],
                                       [1.0, 0, 0.6, 0.8]])}[mode]
    timing = Timing("EASE_IN_OUT", "DURATION", ease_in_frames=2.5, ease_out_frames=5.0)
    native = rot.native_keys(K3, rot.linear_keys(mode, keys_in, "ZXY"), target, timing=timing)
    t = np.linspace(0, 33, 3301)
    exact = rot.interpolate(mode, K3, keys_in, t, alpha=timing, order="ZXY")
    assert np.max(rot.quat_angle(rot.from_mode(rot.evaluate_channel_keys(native, t), target), exact)) < 1e-12
    assert len(native.frames) == 4 + 2 * 3                               # two phase keys per interval


SKETCH = (np.linspace(0.0, 1.0, 9), np.array([0.0, 0.02, 0.1, 0.35, 0.5, 0.55, 0.7, 0.95, 1.0]))


def test_sketched_native_keys_stay_within_the_bound():
    q = _ref_quats()[:4]
    timing = Timing("SKETCHED", samples=SKETCH)
    f = rot.interpolator("NLERP", K3, q, alpha=timing)
    native = rot.native_keys(K3, rot.linear_keys("NLERP", q), "QUATERNION", timing=timing, quat_fn=f)
    t = np.linspace(0, 33, 33 * 50 + 1)
    err = np.degrees(rot.quat_angle(rot.from_mode(rot.evaluate_channel_keys(native, t), "QUATERNION"), f(t)))
    assert err.max() <= 0.05                        # measured 5e-14°: the PCHIP sketch is piecewise cubic
    assert math.degrees(native.max_error) == pytest.approx(err.max(), abs=2e-3)
    with pytest.raises(ValueError, match="needs quat_fn"):
        rot.native_keys(K3, rot.linear_keys("NLERP", q), "QUATERNION", timing=timing)


@pytest.mark.parametrize("timing", [Timing("SKETCHED", samples=SKETCH),
                                    Timing("EASE_IN", "DURATION", ease_in_frames=4.0),
                                    Timing("EASE_IN_OUT", "DURATION", ease_in_frames=2.0, ease_out_frames=3.0)])
@pytest.mark.parametrize("target", ["QUATERNION", "XYZ", "AXIS_ANGLE"])
def test_fit_rotation_with_sketch_and_durations_stays_within_bound(timing, target):
    q = _ref_quats()[:4]
    f = rot.interpolator("SQUAD", K3, q, alpha=timing)
    fitted = rot.fit_rotation(f, K3, target)
    t = np.linspace(0, 33, 33 * 50 + 1)
    err = np.degrees(rot.quat_angle(rot.from_mode(rot.evaluate_channel_keys(fitted, t), target), f(t)))
    assert err.max() <= 0.05                                            # measured 0.025-0.047°
    assert len(fitted.frames) < 60


@pytest.mark.parametrize("mode, target", [("SLERP", "QUATERNION"), ("SQUAD", "QUATERNION"),
                                          ("AXIS_THEN_ANGLE", "AXIS_ANGLE"), ("SQUAD", "ZXY")])
def test_uniform_fit_matches_the_adaptive_fit(mode, target):
    rng = np.random.default_rng(11)
    k = np.cumsum(np.concatenate([[1.0], rng.integers(5, 60, 12)])).astype(float)
    q = rot.hemisphere_fix(_rand_quats(13))
    src = rot.to_mode(q, "AXIS_ANGLE") if mode == "AXIS_THEN_ANGLE" else q
    f = rot.interpolator(mode, k, src)
    direct = rot.axis_angle_interpolator(mode, k, src) if target == "AXIS_ANGLE" else None
    t = np.linspace(k[0], k[-1], int(k[-1] - k[0]) * 50 + 1)
    fits = {m: rot.fit_rotation(f, k, target, channel_fn=direct, method=m) for m in ("UNIFORM", "ADAPTIVE")}
    for m, fit in fits.items():
        err = np.degrees(rot.quat_angle(rot.from_mode(rot.evaluate_channel_keys(fit, t), target), f(t)))
        assert err.max() <= 0.05, m
        assert np.diff(fit.frames).min() >= rot.MIN_KEY_SPACING
    print(mode, target, {m: len(fit.frames) for m, fit in fits.items()})
    assert len(fits["UNIFORM"].frames) <= 1.1 * len(fits["ADAPTIVE"].frames)


def test_axis_angle_interpolator_gives_the_interpolated_channels():
    k = np.array([0.0, 10.0, 20.0])
    aa = np.array([[0.3, 1.0, 0, 0], [2.0, 0, 1.0, 0], [-1.0, 0, 0, 1.0]])
    t = np.linspace(0, 20, 201)
    ch = rot.axis_angle_interpolator("AXIS_THEN_ANGLE", k, aa)(t)
    assert np.max(rot.quat_angle(rot.axis_angle_to_quat(ch), rot.interpolate("AXIS_THEN_ANGLE", k, aa, t))) < 1e-14
    assert np.max(np.abs(np.diff(ch, axis=0))) < 0.05                   # continuous channels
    assert np.allclose(np.linalg.norm(ch[:, 1:], axis=1), 1.0)


@pytest.mark.parametrize("call, reason", [
    (lambda: rot.native_keys(K3, rot.linear_keys("NLERP", _ref_quats()[:4]), "QUATERNION",
                             timing=Timing("EASE_IN_OUT", "DURATION", ease_in_frames=6.0, ease_out_frames=4.0)),
     "longer than the segment"),
    (lambda: rot.interpolate("SLERP", K3, _ref_quats()[:4], np.array([1.0]),
                             alpha=Timing("EASE_IN", "DURATION", ease_in_frames=-1.0)), "negative"),
    (lambda: rot.native_keys(K3, rot.linear_keys("NLERP", _ref_quats()[:4]), "QUATERNION",
                             timing=Timing("JUMP", jump_at=1.0)), "strictly between"),
    (lambda: rot.native_keys(K3, rot.linear_keys("NLERP", _ref_quats()[:4]), "QUATERNION",
                             timing=Timing("JUMP", jump_at=0.001)), "closer than"),
    (lambda: rot.native_keys(K3, rot.linear_keys("NLERP", _ref_quats()[:4]), "QUATERNION",
                             timing=Timing("SKETCHED", samples=([0.0, 0.5, 0.5], [0.0, 1.0, 1.0])),
                             quat_fn=lambda t: t), "strictly increasing"),
    (lambda: rot.fit_rotation(lambda t: rot.interpolate("SLERP", K3, _ref_quats()[:4], t), K3, "QUATERNION",
                              method="FAST"), "unknown fit method"),
])
def test_timing_bad_input_raises_with_reason(call, reason):
    with pytest.raises(ValueError, match=reason):
        call()


def test_timing_recipe_round_trip():
    timing = Timing("SKETCHED", "SINE", 0.5, 2.0, 0.3, SKETCH, 1.0, 2.0)
    back = Timing.from_recipe(timing.recipe())
    assert back.kind == "SKETCHED" and back.jump_at == 0.3 and back.ease_out_frames == 2.0
    assert np.array_equal(back.samples[0], SKETCH[0]) and np.array_equal(back.samples[1], SKETCH[1])
    assert np.array_equal(back(np.linspace(0, 1, 11)), timing(np.linspace(0, 1, 11)))


@pytest.mark.parametrize("timing", [Timing("EASE_IN_OUT", "SINE"),
                                    Timing("EASE_IN_OUT", "DURATION", ease_in_frames=2.0, ease_out_frames=3.0)])
def test_squad_timed_to_start_and_end_at_rest_is_still_at_every_key(timing):
    q = _ref_quats()[:4]
    f = rot.interpolator("SQUAD", K3, q, alpha=timing)
    h = 1e-4
    t = np.linspace(0, 33, 3301)
    mean = float(np.mean(rot.angular_speed(t, f(t))))
    for key in K3[1:-1]:
        for side in (-1.0, 1.0):
            speed = float(rot.quat_angle(f(np.array([key + side * h])), f(np.array([key])))[0]) / h
            assert speed < 1e-3 * mean                                  # both sides at rest: C1 at the key
