"""Kinegraph core against the course formulas, Blender's easing equations (BLI easing.cc) and scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.interpolate import CubicHermiteSpline, PchipInterpolator

from keyanim_addon.core.kinegraph import graphs as kg

T = np.linspace(0.0, 1.0, 2001)


# Blender's easing functions, transcribed from source/blender/blenlib/intern/easing.cc (Penner),
# with begin=0, change=1, duration=1.
def _quad_in(t):
    return t * t


def _quad_out(t):
    return -t * (t - 2)


def _quad_in_out(t):
    s = t / 0.5
    return np.where(s < 1, 0.5 * s * s, -0.5 * ((s - 1) * ((s - 1) - 2) - 1))


def _sine_in(t):
    return -np.cos(t * np.pi / 2) + 1


def _sine_out(t):
    return np.sin(t * np.pi / 2)


def _sine_in_out(t):
    return -0.5 * (np.cos(np.pi * t) - 1)


def _cubic_in(t):
    return t * t * t


def _cubic_out(t):
    s = t - 1
    return s * s * s + 1


BLENDER = {
    ("QUADRATIC", "EASE_IN"): _quad_in, ("QUADRATIC", "EASE_OUT"): _quad_out,
    ("QUADRATIC", "EASE_IN_OUT"): _quad_in_out, ("SINE", "EASE_IN"): _sine_in,
    ("SINE", "EASE_OUT"): _sine_out, ("SINE", "EASE_IN_OUT"): _sine_in_out,
    ("CUBIC", "EASE_IN"): _cubic_in, ("CUBIC", "EASE_OUT"): _cubic_out,
}


@pytest.mark.parametrize("shape, kind", sorted(BLENDER))
def test_eases_equal_blender_easing_equations(shape: str, kind: str) -> None:
    err = np.abs(kg.alpha(kind, T, shape=shape) - BLENDER[shape, kind](T)).max()
    assert err < 1e-15, err  # measured 0 to 2.2e-16: the course's (corrected) formulas are Blender's


def test_quadratic_ease_in_out_is_the_course_formula() -> None:
    """Course: 2T² for T <= 0.5, 1 - 2(1-T)² = -1 + 4T - 2T² above (corrected from 2T - 2T²)."""
    course = np.where(T <= 0.5, 2 * T**2, 1 - 2 * (1 - T) ** 2)
    assert np.abs(kg.alpha("EASE_IN_OUT", T) - course).max() < 1e-15
    assert kg.alpha("EASE_IN_OUT", np.array([1.0]))[0] == 1.0  # the printed 2T - 2T² would end at 0


def test_sine_forms_are_the_course_formulas() -> None:
    assert np.abs(kg.alpha("EASE_OUT", T, shape="SINE") - np.sin(T * np.pi / 2)).max() < 1e-15
    assert np.abs(kg.alpha("EASE_IN", T, shape="SINE") - (1 - np.cos(T * np.pi / 2))).max() < 1e-15
    assert np.abs(kg.alpha("EASE_IN_OUT", T, shape="SINE") - (1 - np.cos(np.pi * T)) / 2).max() < 1e-15


@pytest.mark.parametrize("m, n", [(0.0, 0.0), (1.0, 1.0), (2.5, -0.5), (-1.0, 3.0)])
def test_spline_kinegraph_is_the_hermite_cubic(m: float, n: float) -> None:
    ref = CubicHermiteSpline([0.0, 1.0], [0.0, 1.0], [m, n])
    assert np.abs(kg.alpha("SPLINE", T, m=m, n=n) - ref(T)).max() < 1e-14
    assert np.abs(kg.dalpha("SPLINE", T, m=m, n=n) - ref(T, 1)).max() < 1e-13


def test_cubic_ease_in_out_is_smoothstep() -> None:
    assert np.abs(kg.alpha("EASE_IN_OUT", T, shape="CUBIC") - (3 * T**2 - 2 * T**3)).max() < 1e-15


def test_hold_linear_jump() -> None:
    assert np.all(kg.alpha("HOLD", T)[:-1] == 0) and kg.alpha("HOLD", T)[-1] == 1
    assert np.array_equal(kg.alpha("LINEAR", T), T)
    a = kg.alpha("JUMP", T, jump_at=0.3)
    assert np.all(a[T < 0.3] == 0) and np.all(a[T >= 0.3] == 1)


ALL_SMOOTH = [("LINEAR", "QUADRATIC", {}), ("SPLINE", "QUADRATIC", {"m": 2.0, "n": -1.0})] + [
    (k, s, {"ease_in_frames": 6.0, "ease_out_frames": 9.0, "length": 24.0} if s == "DURATION" else {})
    for k in kg.EASES for s in kg.SHAPES
] + [("SKETCHED", "QUADRATIC", {"samples": ([0, 0.2, 0.5, 1], [0, 0.5, 0.4, 1])})]


@pytest.mark.parametrize("kind, shape, kw", ALL_SMOOTH)
def test_dalpha_matches_central_differences(kind: str, shape: str, kw: dict) -> None:
    h = 1e-6
    t = np.linspace(0.01, 0.99, 491)
    num = (kg.alpha(kind, t + h, shape=shape, **kw) - kg.alpha(kind, t - h, shape=shape, **kw)) / (2 * h)
    # Smooth points agree to ~1e-10; where α'' jumps (piecewise forms) the difference quotient itself
    # errs by up to h·|jump of α''| (measured 8e-6 for the sketch), hence the bound.
    assert np.abs(kg.dalpha(kind, t, shape=shape, **kw) - num).max() < 2e-5


def test_ease_durations_closed_forms() -> None:
    """n_in = n_out = L/2 is the quadratic ease in+out; n_in = L is the quadratic ease in."""
    L = 30.0
    f = T * L
    assert np.abs(kg.ease_duration_profile(f, 15, 15, L) - kg.alpha("EASE_IN_OUT", T)).max() < 1e-15
    assert np.abs(kg.ease_duration_profile(f, L, 0, L) - kg.alpha("EASE_IN", T)).max() < 1e-15
    assert np.abs(kg.ease_duration_profile(f, 0, L, L) - kg.alpha("EASE_OUT", T)).max() < 1e-15
    assert np.abs(kg.ease_duration_profile(f, 0, 0, L) - T).max() < 1e-15


def test_ease_durations_accelerate_cruise_decelerate() -> None:
    L, a, b = 40.0, 8.0, 12.0
    v = lambda x: kg.ease_duration_profile(np.atleast_1d(x), a, b, L, derivative=True)[0]  # noqa: E731
    cruise = 1.0 / (L - (a + b) / 2)
    assert v(0.0) == 0.0 and v(L) == 0.0
    assert abs(v(20.0) - cruise) < 1e-15
    # continuous velocity at the phase changes, constant acceleration inside each ramp
    for x in (a, L - b):
        assert abs(v(x - 1e-9) - v(x + 1e-9)) < 1e-9
    assert abs((v(6.0) - v(2.0)) / 4.0 - cruise / a) < 1e-14
    # distance covered = integral of the speed = 1
    dist, _ = quad(v, 0.0, L, points=[a, L - b])
    assert abs(dist - 1.0) < 1e-12
    assert abs(kg.ease_duration_profile(np.array([L]), a, b, L)[0] - 1.0) < 1e-15


def test_auto_slopes_unequal_spacing() -> None:
    """Chord slope of v = t² through t[i-1], t[i+1] is t[i-1] + t[i+1], whatever the spacing."""
    f = np.array([0.0, 1.0, 5.0, 6.0, 14.0])
    s = kg.auto_slopes(f, f**2)
    assert np.allclose(s[1:-1], f[:-2] + f[2:], rtol=0, atol=1e-13)
    assert np.isclose(s[0], f[1] + f[0]) and np.isclose(s[-1], f[-1] + f[-2])
    assert np.allclose(kg.auto_slopes(f, 3 * f + 2), 3.0)  # a straight line keeps its slope
    assert np.allclose(kg.auto_slopes(f, f**2, tension=0.25), 0.75 * s)
    both = kg.auto_slopes(f, np.stack([f**2, 3 * f], axis=1))
    assert both.shape == (5, 2) and np.allclose(both[:, 0], s)


def test_sketched_is_pchip() -> None:
    ts = np.array([0.0, 0.1, 0.35, 0.6, 0.8, 1.0])
    al = np.array([0.0, 0.3, 0.35, 0.9, 0.7, 1.0])
    ref = PchipInterpolator(ts, al)
    a = kg.alpha("SKETCHED", T, samples=(ts, al))
    assert np.abs(a - ref(T)).max() < 1e-14  # measured ~1e-16
    assert np.abs(kg.dalpha("SKETCHED", T, samples=(ts, al)) - ref(T, 1)).max() < 1e-12
    mono = kg.alpha("SKETCHED", T, samples=(ts, np.maximum.accumulate(al)))
    assert np.all(np.diff(mono) >= -1e-15)


# --- native forms, evaluated with an independent evaluator of Blender's interpolation modes ---

def _bezier_segment(t0, v0, t1, v1, s0, s1, t):
    """Blender's BEZIER between two keys with FREE handles at 1/3 and 2/3 (de Casteljau on the handles)."""
    h = t1 - t0
    P = np.array([[t0, v0], [t0 + h / 3, v0 + s0 * h / 3], [t1 - h / 3, v1 - s1 * h / 3], [t1, v1]])
    u = (t - t0) / h  # the handles' frames are evenly spaced, so x(u) is linear
    pts = [P[i][None, :] for i in range(4)]
    uu = u[:, None]
    while len(pts) > 1:
        pts = [(1 - uu) * a + uu * b for a, b in zip(pts[:-1], pts[1:])]
    return pts[0][:, 1]


EASE_FN = {("QUAD", "EASE_IN"): _quad_in, ("QUAD", "EASE_OUT"): _quad_out, ("QUAD", "EASE_IN_OUT"): _quad_in_out,
           ("SINE", "EASE_IN"): _sine_in, ("SINE", "EASE_OUT"): _sine_out, ("SINE", "EASE_IN_OUT"): _sine_in_out}


def _evaluate_keys(frames, values, s_in, s_out, interp, easing, t):
    """Value of a key list at frames t, mode by mode as Blender evaluates them."""
    out = np.empty_like(t)
    for i in range(len(frames) - 1):
        sel = (t >= frames[i]) & (t <= frames[i + 1])
        tt = t[sel]
        u = (tt - frames[i]) / (frames[i + 1] - frames[i])
        v0, v1 = values[i], values[i + 1]
        if interp[i] == "CONSTANT":
            out[sel] = np.where(tt < frames[i + 1], v0, v1)
        elif interp[i] == "LINEAR":
            out[sel] = v0 + (v1 - v0) * u
        elif interp[i] == "BEZIER":
            out[sel] = _bezier_segment(frames[i], v0, frames[i + 1], v1, s_out[i], s_in[i + 1], tt)
        else:
            out[sel] = v0 + (v1 - v0) * EASE_FN[interp[i], easing[i]](u)
    return out


FORMS = [("HOLD", "QUADRATIC", {}), ("LINEAR", "QUADRATIC", {}), ("JUMP", "QUADRATIC", {"jump_at": 0.37}),
         ("SPLINE", "QUADRATIC", {"m": 2.0, "n": -1.0})] + ALL_SMOOTH[2:]


@pytest.mark.parametrize("kind, shape, kw", FORMS)
def test_native_form_reproduces_alpha(kind: str, shape: str, kw: dict) -> None:
    form = kg.native_form(kind, shape=shape, **kw)
    got = _evaluate_keys(form.T, form.alpha, form.slope_in, form.slope_out, form.interpolation, form.easing, T)
    err = np.abs(got - kg.alpha(kind, T, shape=shape, **kw)).max()
    bound = kg.DEFAULT_TOL if kind == "SKETCHED" else 1e-14  # exact forms: measured <= 4e-16
    assert err <= bound, err
    if kind in kg.EASES and shape in ("QUADRATIC", "SINE"):
        assert form.interpolation == ({"QUADRATIC": "QUAD", "SINE": "SINE"}[shape],) and form.easing == (kind,)
    if kind in ("HOLD", "JUMP"):
        assert set(form.interpolation) == {"CONSTANT"}


def test_sketched_fit_uses_few_keys() -> None:
    ts = np.linspace(0, 1, 41)
    form = kg.native_form("SKETCHED", samples=(ts, np.sin(np.pi * ts / 2) ** 2))
    assert len(form.T) <= 14  # 41 samples; measured 12 keys at tol 1e-4 (18 before the greedy pass)


def test_plan_keys_value_space() -> None:
    frames = np.array([0.0, 10.0, 16.0, 40.0, 41.0])
    values = np.array([1.0, 3.0, 3.0, -2.0, 0.5])
    seg = np.array([True, True, True, False])
    kw = dict(shape="DURATION", ease_in_frames=2.0, ease_out_frames=3.0)
    plan = kg.plan_keys(frames, values, seg, "EASE_IN_OUT", **kw)
    t = np.linspace(0.0, 40.0, 8001)
    got = _evaluate_keys(plan.frames, plan.values, plan.slopes_in, plan.slopes_out, plan.interpolation,
                         plan.easing, t)
    i = np.clip(np.searchsorted(frames, t, side="right") - 1, 0, 2)
    L = frames[i + 1] - frames[i]
    ref = np.empty_like(t)
    for j in range(3):
        sel = i == j
        ref[sel] = values[j] + (values[j + 1] - values[j]) * kg.ease_duration_profile(
            t[sel] - frames[j], 2.0, 3.0, L[sel][0])
    assert np.abs(got - ref).max() < 1e-13
    assert list(plan.source[plan.source >= 0]) == [0, 1, 2, 3, 4]
    assert not plan.changed_out[plan.source == 3][0] and plan.changed_in[plan.source == 3][0]


def test_plan_keys_auto_slopes_is_cardinal_spline() -> None:
    frames = np.array([0.0, 4.0, 10.0, 11.0, 20.0])
    values = np.array([0.0, 2.0, -1.0, 0.0, 5.0])
    plan = kg.plan_keys(frames, values, [True] * 4, "SPLINE", slopes="AUTO", tension=0.5)
    s = 0.5 * np.array([2 / 4, -1 / 10, -2 / 7, 6 / 10, 5 / 9])  # (v[i+1]-v[i-1])/(f[i+1]-f[i-1]) by hand
    ref = CubicHermiteSpline(frames, values, s)
    t = np.linspace(0, 20, 4001)
    got = _evaluate_keys(plan.frames, plan.values, plan.slopes_in, plan.slopes_out, plan.interpolation,
                         plan.easing, t)
    assert np.abs(got - ref(t)).max() < 1e-13


@pytest.mark.parametrize("kind, kw", [
    ("SPLINE", dict(slopes="AUTO", tension=0.25)),
    ("EASE_IN_OUT", dict(shape="DURATION", ease_in_frames=1.0, ease_out_frames=1.5)),
    ("JUMP", dict(jump_at=0.3)),
    ("EASE_IN", dict(shape="SINE")),
])
def test_plan_keys_of_many_fcurves_at_once_equals_each_alone(kind: str, kw: dict) -> None:
    """`starts`: three F-curves (2, 5 and 4 keys, frames restarting) planned in one call give bit for bit the
    plans of each F-curve alone, inserted keys included (AUTO slopes one-sided at every F-curve's ends)."""
    rng = np.random.default_rng(11)
    curves = [np.cumsum(rng.uniform(4.0, 9.0, n)) for n in (2, 5, 4)]
    values = [rng.normal(size=len(c)) for c in curves]
    segs = [np.array([True]), np.array([True, False, True, True]), np.array([False, True, True])]
    alone = [kg.plan_keys(f, v, s, kind, **kw) for f, v, s in zip(curves, values, segs)]
    seg = np.concatenate([np.append(s, False) for s in segs])[:-1]
    many = kg.plan_keys(np.concatenate(curves), np.concatenate(values), seg, kind, starts=[0, 2, 7], **kw)
    for name in ("frames", "values", "slopes_in", "slopes_out", "changed_in", "changed_out"):
        assert np.array_equal(getattr(many, name), np.concatenate([getattr(p, name) for p in alone])), name
    assert many.interpolation == [x for p in alone for x in p.interpolation]
    assert many.easing == [x for p in alone for x in p.easing]
    want_source = np.concatenate([np.where(p.source >= 0, p.source + o, -1) for p, o in zip(alone, (0, 2, 7))])
    assert np.array_equal(many.source, want_source)
    assert (many.source < 0).sum() > 0 or kind in ("SPLINE", "EASE_IN")  # JUMP and DURATION insert keys


@pytest.mark.parametrize("starts, reason", [
    ([0, 1], "at least 2 keys"), ([1], "begin at 0"), ([0, 2, 2], "increase strictly"), ([0, 4], "inside"),
])
def test_plan_keys_starts_checked(starts, reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        kg.plan_keys([0.0, 1.0, 0.5, 2.0], [0.0, 1.0, 0.0, 1.0], [True, False, True], "LINEAR", starts=starts)


def test_plan_keys_segment_across_fcurves_refused() -> None:
    with pytest.raises(ValueError, match="cannot join two F-curves"):
        kg.plan_keys([0.0, 1.0, 0.5, 2.0], [0.0, 1.0, 0.0, 1.0], [True, True, True], "LINEAR", starts=[0, 2])


@pytest.mark.parametrize("call, reason", [
    (lambda: kg.alpha("WOBBLE", T), "unknown kinegraph kind"),
    (lambda: kg.alpha("EASE_IN", T, shape="ELASTIC"), "unknown ease shape"),
    (lambda: kg.alpha("SPLINE", T, m=np.nan), "finite"),
    (lambda: kg.alpha("SPLINE", T, n=np.inf), "finite"),
    (lambda: kg.alpha("JUMP", T, jump_at=1.0), "strictly between"),
    (lambda: kg.alpha("EASE_IN", T, shape="DURATION", ease_in_frames=-1, length=10), "negative"),
    (lambda: kg.alpha("EASE_IN_OUT", T, shape="DURATION", ease_in_frames=6, ease_out_frames=5, length=10),
     "longer than the segment"),
    (lambda: kg.alpha("SKETCHED", T), "needs samples"),
    (lambda: kg.alpha("SKETCHED", T, samples=([0, 0.5, 0.5, 1], [0, 1, 0, 1])), "strictly increasing"),
    (lambda: kg.alpha("LINEAR", np.array([np.nan])), "NaN"),
    (lambda: kg.auto_slopes([0.0, 0.0], [1.0, 2.0]), "strictly increasing"),
    (lambda: kg.plan_keys([], [], [], "LINEAR"), "no keys"),
    (lambda: kg.plan_keys([1.0], [1.0], [], "LINEAR"), "at least 2 keys"),
    (lambda: kg.plan_keys([1.0, 2.0], [1.0, 2.0], [False], "LINEAR"), "no key segment selected"),
    (lambda: kg.plan_keys([1.0, 2.0], [1.0, np.nan], [True], "LINEAR"), "finite"),
    (lambda: kg.plan_keys([0.0, 4.0], [0.0, 1.0], [True], "EASE_IN", shape="DURATION", ease_in_frames=5),
     "longer than the segment"),
])
def test_bad_input(call, reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        call()


def test_durations_filling_the_segment_drop_the_cruise() -> None:
    """3 + 4 = 7 frames: 3/7 and 1 - 4/7 differ only by round-off; the empty cruise must not become a key."""
    form = kg.native_form("EASE_IN_OUT", shape="DURATION", ease_in_frames=3.0, ease_out_frames=4.0, length=7.0)
    assert len(form.T) == 3 and np.all(np.diff(form.T) > 0.1)
    got = _evaluate_keys(form.T, form.alpha, form.slope_in, form.slope_out, form.interpolation, form.easing, T)
    want = kg.alpha("EASE_IN_OUT", T, shape="DURATION", ease_in_frames=3.0, ease_out_frames=4.0, length=7.0)
    assert np.abs(got - want).max() < 1e-14
