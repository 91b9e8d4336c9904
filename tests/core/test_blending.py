"""Blendings against their defining formulas, scipy (BPoly, CubicHermiteSpline, BSpline) and independent constructions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BPoly, BSpline, CubicHermiteSpline

from keyanim_addon.core.path import blending as b
from keyanim_addon.core.kinegraph import graphs as kinegraph

RNG = np.random.default_rng(4)
T = np.linspace(0.0, 1.0, 101)
FRAMES = np.array([1.0, 8.0, 20.0, 27.0, 45.0, 52.0, 70.0])
VALUES = RNG.normal(size=(7, 3)) * 3


def test_power_basis_hermite_matrix_is_the_hermite_basis() -> None:
    """[t³ t² t 1]·M_H gives h00, h01, h10, h11 of the textbook Hermite basis (err 0 to 1e-15)."""
    w = b.power_basis(T) @ b.HERMITE_MATRIX
    expected = np.stack([2 * T**3 - 3 * T**2 + 1, -2 * T**3 + 3 * T**2, T**3 - 2 * T**2 + T, T**3 - T**2], axis=1)
    assert np.max(np.abs(w - expected)) < 1e-15


def test_linear_and_sinusoidal_formulas() -> None:
    """p = (1-t)X + tY; sinusoidal uses t' = (1 - cos πt)/2, which has zero slope at both keys."""
    x, y = np.array([1.0, -2.0]), np.array([4.0, 3.0])
    assert np.allclose(b.linear(x, y, T), np.outer(1 - T, x) + np.outer(T, y), atol=1e-15)
    tt = (1 - np.cos(np.pi * T)) / 2
    assert np.allclose(b.sinusoidal(x, y, T), np.outer(1 - tt, x) + np.outer(tt, y), atol=1e-15)
    slope = np.gradient(b.sinusoidal(x, y, [0, 1e-6, 1 - 1e-6, 1])[:, 0], [0, 1e-6, 1 - 1e-6, 1])
    assert abs(slope[0]) < 1e-5 and abs(slope[-1]) < 1e-5


def test_quadratic_and_cubic_equal_scipy_bernstein() -> None:
    """The course's quadratic (C) and corrected cubic (C, D) blendings are Bernstein polynomials (scipy BPoly)."""
    x, c, d, y = RNG.normal(size=(4, 3))
    quad = BPoly(np.stack([x, c, y])[:, None, :], [0, 1])(T)
    cub = BPoly(np.stack([x, c, d, y])[:, None, :], [0, 1])(T)
    assert np.max(np.abs(b.quadratic(x, c, y, T) - quad)) < 1e-14
    assert np.max(np.abs(b.cubic(x, c, d, y, T) - cub)) < 1e-14


def test_hermite_matrix_form_equals_scipy_cubic_hermite() -> None:
    """[t³ t² t 1]·M_H·[X Y S R]ᵀ equals scipy's CubicHermiteSpline with slopes S, R (course example c: S=2, R=0)."""
    x, y, s, r = np.array([0.0]), np.array([1.0]), np.array([2.0]), np.array([0.0])
    ref = CubicHermiteSpline([0, 1], [x, y], [s, r])(T)
    assert np.max(np.abs(b.hermite(x, y, s, r, T) - ref)) < 1e-15
    xs = RNG.normal(size=(4, 3))
    ref3 = CubicHermiteSpline([0, 1], xs[:2], xs[2:])(T)
    assert np.max(np.abs(b.hermite(*xs, T) - ref3)) < 1e-14


def test_uniform_parabolic_blending_is_uniform_catmull_rom() -> None:
    """Overhauser's blend of two parabolas with uniform knots is the uniform Catmull-Rom segment (basis matrix)."""
    p = RNG.normal(size=(4, 2))
    cr_matrix = 0.5 * np.array([[-1, 3, -3, 1], [2, -5, 4, -1], [-1, 0, 1, 0], [0, 2, 0, 0]])
    ref = b.power_basis(T) @ cr_matrix @ p
    assert np.max(np.abs(b.parabolic(*p, T) - ref)) < 1e-14


def test_bezier_any_degree_equals_scipy_bpoly() -> None:
    """de Casteljau of 7 control points equals scipy's Bernstein polynomial, derivative too (err < 1e-13)."""
    ref = BPoly(VALUES[:, None, :], [0, 1])
    assert np.max(np.abs(b.bezier(VALUES, T) - ref(T))) < 1e-13
    assert np.max(np.abs(b.bezier_derivative(VALUES, T) - ref.derivative()(T))) < 1e-12


def test_bspline_segment_matches_basis_matrix_and_scipy() -> None:
    """The B-spline segment equals scipy's uniform cubic BSpline between its middle knots (err < 1e-14)."""
    p = RNG.normal(size=(4, 3))
    spline = BSpline(np.arange(-3.0, 5.0), p, 3)
    assert np.max(np.abs(b.bspline(*p, T) - spline(T))) < 1e-14


def _check_segments(seg: b.Segments, frames: np.ndarray, ref: np.ndarray, tol: float) -> float:
    """Max error of seg.evaluate against reference values; asserts it is below tol."""
    err = float(np.max(np.abs(seg.evaluate(frames) - ref)))
    assert err < tol, err
    return err


def _dense(frames: np.ndarray, per: int = 40) -> np.ndarray:
    return np.unique(np.concatenate([np.linspace(a, c, per) for a, c in zip(frames[:-1], frames[1:])]))


def test_linear_segments_equal_numpy_interp() -> None:
    f = _dense(FRAMES)
    ref = np.stack([np.interp(f, FRAMES, VALUES[:, j]) for j in range(3)], axis=1)
    _check_segments(b.linear_segments(FRAMES, VALUES), f, ref, 1e-13)


def test_sine_segments_are_the_sinusoidal_blend_per_segment() -> None:
    seg = b.sine_segments(FRAMES, VALUES)
    f = np.linspace(FRAMES[2], FRAMES[3], 50)
    ref = b.sinusoidal(VALUES[2], VALUES[3], (f - FRAMES[2]) / (FRAMES[3] - FRAMES[2]))
    _check_segments(seg, f, ref, 1e-14)
    assert np.max(np.abs(seg.derivative(FRAMES[:-1]))) < 1e-14


def test_quadratic_and_cubic_segments_use_control_keys() -> None:
    """Keys between passed keys are the course's C (and D): each segment equals its blending formula."""
    seg = b.quadratic_segments(FRAMES, VALUES)
    assert np.array_equal(seg.frames, FRAMES[::2])
    f = np.linspace(FRAMES[2], FRAMES[4], 33)
    ref = b.quadratic(VALUES[2], VALUES[3], VALUES[4], (f - FRAMES[2]) / (FRAMES[4] - FRAMES[2]))
    _check_segments(seg, f, ref, 1e-13)
    seg3 = b.cubic_segments(FRAMES, VALUES)
    f = np.linspace(FRAMES[3], FRAMES[6], 33)
    ref = b.cubic(*VALUES[3:7], (f - FRAMES[3]) / (FRAMES[6] - FRAMES[3]))
    _check_segments(seg3, f, ref, 1e-13)
    with pytest.raises(ValueError, match="odd number"):
        b.quadratic_segments(FRAMES[:4], VALUES[:4])
    with pytest.raises(ValueError, match="3n\\+1"):
        b.cubic_segments(FRAMES[:5], VALUES[:5])


def test_hermite_segments_equal_scipy_with_course_chord_slopes() -> None:
    """Default tangents: the line from the previous to the next key (kinegraph.auto_slopes), C1, via scipy."""
    seg = b.hermite_segments(FRAMES, VALUES)
    slopes = kinegraph.auto_slopes(FRAMES, VALUES)
    f = _dense(FRAMES)
    _check_segments(seg, f, CubicHermiteSpline(FRAMES, VALUES, slopes)(f), 1e-12)
    half = b.hermite_segments(FRAMES, VALUES, tension=0.5)
    _check_segments(half, f, CubicHermiteSpline(FRAMES, VALUES, 0.5 * slopes)(f), 1e-12)


def test_parabolic_segments_blend_time_parabolas() -> None:
    """On [f_i, f_i+1]: (1-w)·parabola(keys i-1..i+1) + w·parabola(keys i..i+2), parabolas from np.polyfit."""
    seg = b.parabolic_segments(FRAMES, VALUES)
    i = 3
    f = np.linspace(FRAMES[i], FRAMES[i + 1], 41)
    w = ((f - FRAMES[i]) / (FRAMES[i + 1] - FRAMES[i]))[:, None]
    q1 = np.stack([np.polyval(np.polyfit(FRAMES[i - 1:i + 2], VALUES[i - 1:i + 2, j], 2), f) for j in range(3)], axis=1)
    q2 = np.stack([np.polyval(np.polyfit(FRAMES[i:i + 3], VALUES[i:i + 3, j], 2), f) for j in range(3)], axis=1)
    _check_segments(seg, f, (1 - w) * q1 + w * q2, 1e-10)
    f0 = np.linspace(FRAMES[0], FRAMES[1], 21)
    q0 = np.stack([np.polyval(np.polyfit(FRAMES[:3], VALUES[:3, j], 2), f0) for j in range(3)], axis=1)
    _check_segments(seg, f0, q0, 1e-10)


def _barry_goldman(p: np.ndarray, knots: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Catmull-Rom segment P1..P2 by the Barry-Goldman pyramid (independent of the tangent formula)."""
    t0, t1, t2, t3 = knots
    u = u[:, None]

    def lerp(pa, pb, ta, tb):
        return (tb - u) / (tb - ta) * pa + (u - ta) / (tb - ta) * pb

    a1, a2, a3 = lerp(p[0], p[1], t0, t1), lerp(p[1], p[2], t1, t2), lerp(p[2], p[3], t2, t3)
    b1, b2 = lerp(a1, a2, t0, t2), lerp(a2, a3, t1, t3)
    return lerp(b1, b2, t1, t2)


@pytest.mark.parametrize("name", ["UNIFORM", "CENTRIPETAL", "CHORDAL"])
def test_catmull_rom_equals_barry_goldman_pyramid(name: str) -> None:
    """Each segment equals the pyramid evaluation with knots spaced |ΔP|^α, mapped linearly onto its frames."""
    seg = b.catmull_rom_segments(FRAMES, VALUES, name)
    alpha = b.CATMULL_ROM_ALPHA[name]
    i = 2
    p = VALUES[i - 1:i + 3]
    knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1) ** alpha)])
    f = np.linspace(FRAMES[i], FRAMES[i + 1], 41)
    u = knots[1] + (f - FRAMES[i]) / (FRAMES[i + 1] - FRAMES[i]) * (knots[2] - knots[1])
    _check_segments(seg, f, _barry_goldman(p, knots, u), 1e-12)


def test_uniform_catmull_rom_passes_keys_with_chord_slopes() -> None:
    """Through every key, slope (P_i+1 - P_i-1)/2 per unit parameter (the course's chord slope), reflected ends."""
    seg = b.catmull_rom_segments(FRAMES, VALUES)
    assert np.max(np.abs(seg.evaluate(FRAMES) - VALUES)) < 1e-13
    h = np.diff(FRAMES)
    leaving = seg.derivative(FRAMES[1:-1]) * h[1:, None]
    assert np.max(np.abs(leaving - (VALUES[2:] - VALUES[:-2]) / 2)) < 1e-12
    assert np.max(np.abs(seg.derivative(FRAMES[:1]) * h[0] - (VALUES[1] - VALUES[0]))) < 1e-12


def test_bspline_segments_equal_scipy_with_reflected_ends() -> None:
    """Uniform B-spline of the keys with phantom ends 2P0-P1, 2Pn-Pn-1: starts at P0, ends at Pn, near the rest."""
    seg = b.bspline_segments(FRAMES, VALUES)
    p = np.vstack([2 * VALUES[0] - VALUES[1], VALUES, 2 * VALUES[-1] - VALUES[-2]])
    spline = BSpline(np.arange(-3.0, len(p) + 1.0) - 0.0, p, 3)
    i = 4
    f = np.linspace(FRAMES[i], FRAMES[i + 1], 21)
    u = i + (f - FRAMES[i]) / (FRAMES[i + 1] - FRAMES[i])
    _check_segments(seg, f, spline(u), 1e-12)
    assert np.max(np.abs(seg.evaluate(FRAMES[[0, -1]]) - VALUES[[0, -1]])) < 1e-13


def test_bezier_curve_segments_exact_for_up_to_four_keys() -> None:
    """≤ 4 keys: one segment, equal to the Bézier curve of those keys (degree-elevated if fewer)."""
    for n in (2, 3, 4):
        seg = b.bezier_curve_segments(FRAMES[:n], VALUES[:n])
        f = np.linspace(FRAMES[0], FRAMES[n - 1], 31)
        ref = b.bezier(VALUES[:n], (f - FRAMES[0]) / (FRAMES[n - 1] - FRAMES[0]))
        _check_segments(seg, f, ref, 1e-13)


def test_key_slopes_continuous_where_the_mode_is_c1() -> None:
    """key_slopes gives one value per key; slopes arriving and leaving agree for HERMITE and PARABOLIC."""
    for mode in ("HERMITE", "PARABOLIC"):
        frames, values, s_in, s_out = b.key_slopes(b.path_segments(mode, FRAMES, VALUES))
        assert np.allclose(values, VALUES) and np.allclose(s_in, s_out, atol=1e-12)


@pytest.mark.parametrize("mode", b.MODES)
def test_bad_input_raises_value_error(mode: str) -> None:
    """One key, coincident key frames, NaN values: ValueError with a reason."""
    with pytest.raises(ValueError, match="at least"):
        b.path_segments(mode, FRAMES[:1], VALUES[:1])
    f = FRAMES.copy()
    f[3] = f[2]
    with pytest.raises(ValueError, match="increasing"):
        b.path_segments(mode, f, VALUES)
    v = VALUES.copy()
    v[1, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        b.path_segments(mode, FRAMES, v)
    with pytest.raises(ValueError):
        b.path_segments("NOPE", FRAMES, VALUES)


def test_centripetal_rejects_coincident_key_values() -> None:
    v = VALUES.copy()
    v[3] = v[2]
    with pytest.raises(ValueError, match="coincident"):
        b.catmull_rom_segments(FRAMES, v, "CENTRIPETAL")


def _channel(co, left, right, interp="BEZIER", easing="AUTO") -> b.BlenderChannel:
    n = len(co)
    return b.BlenderChannel(np.asarray(co, float), np.asarray(left, float), np.asarray(right, float),
                            (interp,) * n, (easing,) * n)


def test_blender_channel_third_handles_equal_hermite() -> None:
    """Handles at 1/3 of each interval: the channel is the cubic Hermite of (value, slope) (err < 1e-12)."""
    f, v, s = FRAMES, VALUES[:, 0], kinegraph.auto_slopes(FRAMES, VALUES[:, 0])
    hl = np.concatenate([[np.diff(f)[0]], np.diff(f)]) / 3
    hr = np.concatenate([np.diff(f), [np.diff(f)[-1]]]) / 3
    ch = _channel(np.stack([f, v], 1), np.stack([f - hl, v - s * hl], 1), np.stack([f + hr, v + s * hr], 1))
    x = _dense(f)
    ref = CubicHermiteSpline(f, v, s)
    assert np.max(np.abs(ch.evaluate(x) - ref(x))) < 1e-12
    assert np.max(np.abs(ch.evaluate(x[:-1], derivative=True) - ref.derivative()(x[:-1]))) < 1e-10


def test_blender_channel_free_handles_match_parametric_sampling() -> None:
    """Uneven handle frames: value at a frame equals the parametric Bézier (x(s), y(s)) sampled densely."""
    co = [[0.0, 0.0], [10.0, 2.0]]
    ch = _channel(co, [[-2, 0], [9.0, 3.0]], [[1.0, 1.5], [12, 2]])
    s = np.linspace(0, 1, 200001)
    x = 3 * s * (1 - s) ** 2 * 1.0 + 3 * s**2 * (1 - s) * 9.0 + s**3 * 10.0
    y = 3 * s * (1 - s) ** 2 * 1.5 + 3 * s**2 * (1 - s) * 3.0 + s**3 * 2.0
    q = np.linspace(0, 10, 57)
    assert np.max(np.abs(ch.evaluate(q) - np.interp(q, x, y))) < 1e-6


def test_blender_channel_handle_correction_shortens_overlapping_handles() -> None:
    """Handles reaching past the other key are scaled by len/(len1+len2), as Blender's correct_bezpart does."""
    long = _channel([[0.0, 0.0], [10.0, 1.0]], [[-1, 0], [-5.0, 1.0]], [[15.0, 3.0], [11, 1]])
    fixed = _channel([[0.0, 0.0], [10.0, 1.0]], [[-1, 0], [10 - 15 * 0.4, 1.0]], [[15.0 * 0.4, 3.0 * 0.4], [11, 1]])
    q = np.linspace(0, 10, 23)
    assert np.max(np.abs(long.evaluate(q) - fixed.evaluate(q))) < 1e-12


def test_blender_channel_easings_and_errors() -> None:
    """SINE EASE_IN_OUT equals the course's sinusoidal blend; QUAD AUTO is ease-in T²; CONSTANT is refused."""
    co = [[0.0, 1.0], [8.0, 5.0]]
    sine = _channel(co, co, co, "SINE", "EASE_IN_OUT")
    q = np.linspace(0, 8, 17)
    assert np.max(np.abs(sine.evaluate(q) - b.sinusoidal([1.0], [5.0], q / 8)[:, 0])) < 1e-14
    quad = _channel(co, co, co, "QUAD", "AUTO")
    assert np.max(np.abs(quad.evaluate(q) - (1 + 4 * (q / 8) ** 2))) < 1e-14
    with pytest.raises(ValueError, match="jump"):
        _channel(co, co, co, "CONSTANT")
    with pytest.raises(ValueError, match="finite"):
        _channel([[0.0, np.nan], [8.0, 5.0]], co, co)


def test_keyed_path_merges_channel_frames() -> None:
    """Channels keyed at different frames: the path's break frames are the union."""
    a = _channel([[0, 0], [10, 1]], [[0, 0], [10, 1]], [[0, 0], [10, 1]], "LINEAR")
    c = _channel([[0, 0], [4, 2], [10, 0]], [[0, 0], [4, 2], [10, 0]], [[0, 0], [4, 2], [10, 0]], "LINEAR")
    path = b.KeyedPath((a, c))
    assert np.array_equal(path.frames, [0, 4, 10])
    assert np.allclose(path.evaluate([2.0, 7.0]), [[0.2, 1.0], [0.7, 1.0]])


def test_split_blender_segment_keeps_the_curve() -> None:
    """Splitting a Bézier segment at a frame (de Casteljau) gives two segments equal to the original (err < 1e-12)."""
    co0, right0, left1, co1 = [0.0, 1.0], [4.0, 3.0], [7.0, -1.0], [10.0, 2.0]
    whole = _channel([co0, co1], [[-1, 1], left1], [right0, [11, 2]])
    r0, point, pl, pr, l1 = b.split_blender_segment(co0, right0, left1, co1, 3.7)
    assert abs(point[0] - 3.7) < 1e-12 and abs(point[1] - whole.evaluate([3.7])[0]) < 1e-12
    parts = _channel([co0, point, co1], [[-1, 1], pl, l1], [r0, pr, [11, 2]])
    q = np.linspace(0, 10, 101)
    assert np.max(np.abs(parts.evaluate(q) - whole.evaluate(q))) < 1e-12
    with pytest.raises(ValueError, match="inside"):
        b.split_blender_segment(co0, right0, left1, co1, 12.0)


def test_bezier_curve_keys_fit_within_bound() -> None:
    """7 keys (degree 6): fitted Hermite keys stay within the bound of the exact de Casteljau curve."""
    tol = 1e-4
    seg = b.bezier_curve_keys(FRAMES, VALUES, tol)
    f = np.linspace(FRAMES[0], FRAMES[-1], 5001)
    exact = b.bezier(VALUES, (f - FRAMES[0]) / (FRAMES[-1] - FRAMES[0]))
    err = np.max(np.linalg.norm(seg.evaluate(f) - exact, axis=1))
    assert err <= tol and len(seg.frames) < 40
