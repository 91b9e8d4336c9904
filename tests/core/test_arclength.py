"""Arc length against closed forms (circle, helix, ellipse via scipy.special.ellipe), scipy.integrate.quad, and retiming bounds."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import ellipe

from keyanim_addon.core.path import arclength as al
from keyanim_addon.core.path import blending as b
from keyanim_addon.core.kinegraph import graphs as kinegraph


class Analytic:
    """A closed-form curve u ∈ [0, 1] with an uneven parametrization φ(u) = (u + u²)/2 · turns·2π."""

    frames = np.array([0.0, 1.0])

    def __init__(self, radius: float = 2.0, pitch: float = 0.0, turns: float = 1.0, ratio: float = 1.0) -> None:
        self.r, self.c, self.turns, self.ratio = radius, pitch, turns, ratio

    def _phi(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = 2 * np.pi * self.turns
        return k * (u + u * u) / 2, k * (0.5 + u)

    def evaluate(self, u):
        p, _ = self._phi(np.asarray(u, float))
        return np.stack([self.r * np.cos(p), self.ratio * self.r * np.sin(p), self.c * p], axis=1)

    def derivative(self, u):
        p, dp = self._phi(np.asarray(u, float))
        return np.stack([-self.r * np.sin(p), self.ratio * self.r * np.cos(p), self.c + 0 * p], axis=1) * dp[:, None]


def test_gauss_circle_and_helix_within_1e_9_relative() -> None:
    """Circle 2πr and helix turns·2π·sqrt(r² + c²): adaptive Gauss error ≤ 1e-9 relative (measured ≈ 1e-15)."""
    circle = al.arc_length(Analytic(2.0), 0, 1, "GAUSS")
    assert abs(circle.length - 4 * np.pi) / (4 * np.pi) < 1e-9
    helix = Analytic(1.5, pitch=0.3, turns=3.0)
    exact = 3 * 2 * np.pi * np.hypot(1.5, 0.3)
    table = al.arc_length(helix, 0, 1, "GAUSS")
    assert abs(table.length - exact) / exact < 1e-9
    assert table.error < 1e-9 * exact


def test_gauss_ellipse_equals_scipy_complete_elliptic_integral() -> None:
    """Ellipse a=2, b=1: 4a·E(1 - b²/a²) (scipy.special.ellipe): relative error ≤ 1e-9."""
    table = al.arc_length(Analytic(2.0, ratio=0.5), 0, 1, "GAUSS")
    exact = 4 * 2.0 * ellipe(1 - 0.25)
    assert abs(table.length - exact) / exact < 1e-9


def test_chords_error_falls_as_one_over_n_squared_and_estimate_is_close() -> None:
    """Chord error on the circle vs sample count (stated: N=64 → 2.5e-3, 256 → 1.6e-4, 1024 → 1e-5, 4096 → 6e-7 relative).

    The chord sum is always short; the Richardson estimate is within 20 % of the true error.
    """
    exact = 4 * np.pi
    errors = []
    for n in (64, 256, 1024, 4096):
        table = al.arc_length(Analytic(2.0), 0, 1, "CHORDS", samples=n)
        true = exact - table.length
        assert true > 0
        assert abs(table.error - true) < 0.2 * true
        errors.append(true / exact)
    rates = np.log(np.array(errors[:-1]) / np.array(errors[1:])) / np.log(4)
    assert np.all(rates > 1.9), rates
    assert errors[-1] < 1e-6


def test_even_spacing_beats_uniform_parameter_samples() -> None:
    """Chords over samples even in arc length: error 0.8 × that of samples even in u (theory for speed ∝ 1+2u: 8/10)."""
    curve = Analytic(2.0)
    even = al.arc_length(curve, 0, 1, "CHORDS", samples=200)
    u = np.linspace(0, 1, 200)
    naive = np.sum(np.linalg.norm(np.diff(curve.evaluate(u), axis=0), axis=1))
    assert 4 * np.pi - even.length < 0.82 * (4 * np.pi - naive)


def test_keyed_path_length_equals_scipy_quad() -> None:
    """A Catmull-Rom keyed path: Gauss length equals scipy.integrate.quad of |Q'| per segment (rel ≤ 1e-10)."""
    frames = np.array([0.0, 12.0, 30.0, 41.0, 60.0])
    values = np.array([[0, 0, 0], [3, 1, 0], [5, 4, 1], [2, 6, 2], [0, 3, 0.0]])
    seg = b.catmull_rom_segments(frames, values, "CENTRIPETAL")
    ref = sum(quad(lambda x: np.linalg.norm(seg.derivative([x])[0]), a, c, epsabs=1e-13, epsrel=1e-13)[0]
              for a, c in zip(frames[:-1], frames[1:]))
    table = al.arc_length(seg, 0, 60, "GAUSS")
    assert abs(table.length - ref) / ref < 1e-10
    part = al.arc_length(seg, 5.0, 33.0, "GAUSS")
    ref_part = quad(lambda x: np.linalg.norm(seg.derivative([x])[0]), 5.0, 33.0, points=[12.0, 30.0], epsrel=1e-13)[0]
    assert abs(part.length - ref_part) / ref_part < 1e-10


@pytest.mark.parametrize("method,tol", [("GAUSS", 1e-10), ("CHORDS", 1e-5)])
def test_inverse_recovers_the_circle_angle(method: str, tol: float) -> None:
    """u(s) on the circle: the angle reached is s/r (closed form); GAUSS to 1e-10 rad, CHORDS (4096) to 1e-5."""
    curve = Analytic(2.0)
    table = al.arc_length(curve, 0, 1, method)
    s = np.linspace(0, table.length, 501)
    u = table.u_of_s(s)
    angle = np.pi * (u + u * u)
    assert np.max(np.abs(angle - s / 2.0)) < tol
    assert np.max(np.abs(table.s_of_u(u) - s)) < 2 * tol * 2


def _path() -> b.Segments:
    frames = np.array([0.0, 10.0, 25.0, 40.0, 60.0, 72.0])
    values = np.array([[0, 0, 0], [3, 1, 0], [5, 4, 1], [2, 6, 2], [0, 3, 0.0], [1, 1, 1]])
    return b.hermite_segments(frames, values)


@pytest.mark.parametrize("method", al.METHODS)
def test_constant_speed_fit_meets_bounds_with_fewer_keys_than_frames(method: str) -> None:
    """Retimed to constant speed: fitted keys keep speed within 0.5 % and stay within 1e-4·diag of the path."""
    seg = _path()
    motion = al.retime(seg, 0, 72, al.speed_profile("CONSTANT", 72), method)
    diag = float(np.linalg.norm(np.ptp(seg.evaluate(np.linspace(0, 72, 2000)), axis=0)))
    fit = al.fit_retimed(motion, position_tol=1e-4 * diag)
    f = np.linspace(0, 72, 72 * 40 + 1)
    speed = np.linalg.norm(fit.derivative(f), axis=1)
    true_length = al.arc_length(seg, 0, 72, "GAUSS").length
    assert np.max(np.abs(speed / (true_length / 72) - 1)) < 0.005
    # Distance to the original path: nearest point on a dense sampling of it.
    dense = seg.evaluate(np.linspace(0, 72, 200001))
    pos = fit.evaluate(f[::7])
    nearest = np.min(np.linalg.norm(pos[:, None, :] - dense[None, ::10, :], axis=2), axis=1)
    assert np.max(nearest) < 1e-4 * diag + 1e-3
    assert len(fit.frames) < 72
    # The fitted motion passes every original key (a knot sits where it does).
    keys = seg.evaluate(seg.frames)
    at_knots = fit.evaluate(fit.frames)
    assert np.max(np.min(np.linalg.norm(keys[:, None] - at_knots[None], axis=2), axis=1)) < 1e-9


def test_ease_profile_speed_follows_ease_durations() -> None:
    """EASE 15 in / 10 out frames: speed = L·dα/dF of kinegraph.ease_duration_profile within 0.5 % of peak."""
    seg = _path()
    profile = al.speed_profile("EASE", 72, ease_in_frames=15, ease_out_frames=10)
    motion = al.retime(seg, 0, 72, profile)
    fit = al.fit_retimed(motion, position_tol=1e-3)
    f = np.linspace(0, 72, 2001)
    target = motion.table.length * kinegraph.ease_duration_profile(f, 15, 10, 72, derivative=True)
    speed = np.linalg.norm(fit.derivative(f), axis=1)
    assert np.max(np.abs(speed - target)) / target.max() < 0.005
    assert abs(speed[0]) < 0.005 * target.max() and abs(speed[-1]) < 0.005 * target.max()


def test_kinegraph_profile_and_distance_closed_form() -> None:
    """KINEGRAPH EASE_IN_OUT SINE: distance travelled at frame F is L·(1 - cos πT)/2."""
    seg = _path()
    motion = al.retime(seg, 10, 60, al.speed_profile("KINEGRAPH", 50, kind="EASE_IN_OUT", shape="SINE"))
    f = np.linspace(10, 60, 101)
    T = (f - 10) / 50
    travelled = al.arc_length(seg, 10, 60).s_of_u(motion.parameter(f))
    assert np.max(np.abs(travelled - motion.table.length * (1 - np.cos(np.pi * T)) / 2)) < 1e-9


def test_bad_input() -> None:
    """Zero-length path, range outside the keys, unknown names, jumping or backward profiles: ValueError."""
    still = b.linear_segments([0.0, 10.0], [[1.0, 1.0], [1.0, 1.0]])
    with pytest.raises(ValueError, match="zero length"):
        al.arc_length(still, 0, 10)
    seg = _path()
    with pytest.raises(ValueError, match="outside"):
        al.arc_length(seg, -5, 10)
    with pytest.raises(ValueError, match="u0 < u1"):
        al.arc_length(seg, 10, 10)
    with pytest.raises(ValueError, match="method"):
        al.arc_length(seg, 0, 10, "SIMPSON")
    with pytest.raises(ValueError, match="speed"):
        al.speed_profile("FAST", 10)
    with pytest.raises(ValueError, match="teleport"):
        al.speed_profile("KINEGRAPH", 10, kind="HOLD")
    with pytest.raises(ValueError, match="backwards"):
        al.speed_profile("KINEGRAPH", 10, kind="SPLINE", m=-2.0, n=0.0)
    with pytest.raises(ValueError, match="longer"):
        al.speed_profile("EASE", 10, ease_in_frames=8, ease_out_frames=8)


def test_path_that_stops_and_starts_is_retimed_without_the_stop() -> None:
    """A hold (two equal keys) is a zero-length segment: constant speed passes it without stopping (documented)."""
    seg = b.hermite_segments([0.0, 10.0, 20.0, 30.0], [[0.0, 0], [4.0, 1], [4.0, 1], [8.0, 0]], tension=1.0)
    motion = al.retime(seg, 0, 30, al.speed_profile("CONSTANT", 30))
    fit = al.fit_retimed(motion, position_tol=1e-3)
    f = np.linspace(0, 30, 1201)
    speed = np.linalg.norm(fit.derivative(f), axis=1)
    assert np.max(np.abs(speed / (motion.table.length / 30) - 1)) < 0.005


def test_hermite_proxy_error_and_breaks() -> None:
    """The stand-in keeps the curve's breaks as its frames and reports a deviation it really has (±10 %)."""
    seg = _path()
    proxy, err = al.hermite_proxy(seg, 0, 72, per_frame=2)
    assert np.array_equal(proxy.frames, seg.frames)
    f = np.linspace(0, 72, 72 * 50 + 1)
    real = np.max(np.linalg.norm(proxy.evaluate(f) - seg.evaluate(f), axis=1))
    # A cubic path is reproduced by its cubic stand-in up to the arriving slopes, read 1e-7 before each knot.
    assert real < 1e-8 and err < 1e-8
    circle = Analytic(2.0)
    proxy, err = al.hermite_proxy(circle, 0, 1, per_frame=128)
    u = np.linspace(0, 1, 20001)
    real = np.max(np.linalg.norm(proxy.evaluate(u) - circle.evaluate(u), axis=1))
    assert 0.9 * real <= err <= 1.1 * real and err < 1e-6


def test_fit_parameter_constant_speed_along_a_sampled_curve() -> None:
    """A Follow-Path-like curve in its own parameter p ∈ [0, 1]: fitted p(F) keeps speed within 0.5 % and position 1e-4."""
    circle = Analytic(2.0)
    p = np.linspace(0, 1, 2049)
    curve = al.Proxy(b.catmull_rom_segments(p, circle.evaluate(p)), np.array([0.0, 1.0]))
    motion = al.retime(curve, 1, 61, al.speed_profile("CONSTANT", 60), span=(0.0, 1.0))
    fit = al.fit_parameter(motion, position_tol=1e-4 * 4)
    f = np.linspace(1, 61, 6001)
    pf = fit.evaluate(f)[:, 0]
    speed = np.linalg.norm(circle.derivative(pf), axis=1) * np.abs(fit.derivative(f)[:, 0])
    assert np.max(np.abs(speed / (4 * np.pi / 60) - 1)) < 0.005
    assert len(fit.frames) < 60
